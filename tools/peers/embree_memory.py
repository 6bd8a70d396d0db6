#!/usr/bin/env python3
"""Embree's memory per triangle, from the process's resident set, for issue 5's
"bytes per triangle, compared with Embree's".

    /work/peers-venv/bin/python tools/peers/embree_memory.py [--meshes bunny,sphere-1m]

Embree 4.4 exposes no memory query through embreex, so this reads the resident
set (`/proc/self/statm`) at three points: before the geometry is created,
after (embreex's `TriangleMesh` copies the soup into Embree's vertex and index
buffers: 3 vertices and 3 indices per triangle, 48 B/tri), and after the commit
(the build; its temporaries are returned to the system by then, as Embree maps
its large build buffers itself). The last difference is the BVH with its leaf
triangles (robust flag on, as `embree_rays.py run` builds). Compare with the
project's `render info` memory: BVH nodes, leaf triangles, slot triangles and
shading data.
"""
import argparse
import gc
import json
import os
import sys

import numpy as np

sys.path.insert(0, "/work/shared/peers")
import embree_rays  # noqa: E402

MESHES = {
    "bunny": "/work/shared/assets/gltf/stanford/bunny.glb",
    "sphere-1m": "/work/peers-out/sphere-1m.glb",
}


def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", default="bunny,sphere-1m")
    a = ap.parse_args(argv)
    from embreex import rtcore as rtc, rtcore_scene as rtcs, mesh_construction as mc
    for name in a.meshes.split(","):
        path = MESHES.get(name, name)
        if not os.path.exists(path):
            print(f"skipping {name}: {path} is absent", file=sys.stderr)
            continue
        tris = np.ascontiguousarray(embree_rays.load_mesh_file(path), dtype=np.float32)
        n = len(tris)
        gc.collect()
        device = rtc.EmbreeDevice()
        scene = rtcs.EmbreeScene(device, robust=True)
        r0 = rss()
        mesh = mc.TriangleMesh(scene, tris)
        r1 = rss()
        scene.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32), output=True)
        r2 = rss()
        print(json.dumps({"mesh": name, "triangles": n, "geometry_bytes_per_tri": round((r1 - r0) / n, 1),
                          "bvh_bytes_per_tri": round((r2 - r1) / n, 1),
                          "total_bytes_per_tri": round((r2 - r0) / n, 1)}))
        del mesh, scene, device


if __name__ == "__main__":
    main()
