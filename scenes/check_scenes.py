#!/usr/bin/env python3
"""Independent checks of the generated scenes that the glTF-Validator does not make.

    python3 scenes/check_scenes.py [DIR]

Reads each file with its own minimal glTF reader (not gltfgen.py's data), flattens
the default scene to world-space triangles and checks: winding agrees with the
shading normals under every node transform (negative scales included); the closed
scenes are watertight and face the right way; triangle counts match expected.json;
the probes and camera framings stated in expected.json hold. Exits 1 on failure.
Python 3.11 standard library only.
"""

from __future__ import annotations

import base64
import json
import math
import os
import struct
import sys

sys.dont_write_bytecode = True
_FMT = {5120: "b", 5121: "B", 5122: "h", 5123: "H", 5125: "I", 5126: "f"}
_NC = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def load(path):
    data = open(path, "rb").read()
    if data[:4] == b"glTF":
        jlen = struct.unpack_from("<I", data, 12)[0]
        doc = json.loads(data[20:20 + jlen])
        blen = struct.unpack_from("<I", data, 20 + jlen)[0]
        buffers = [data[28 + jlen:28 + jlen + blen]]
    else:
        doc = json.loads(data)
        buffers = []
        for b in doc.get("buffers", []):
            uri = b["uri"]
            if uri.startswith("data:"):
                buffers.append(base64.b64decode(uri.split(",", 1)[1]))
            else:
                buffers.append(open(os.path.join(os.path.dirname(path), uri), "rb").read())
    return doc, buffers


def read_accessor(doc, buffers, i):
    a = doc["accessors"][i]
    n, code = _NC[a["type"]], _FMT[a["componentType"]]
    size = struct.calcsize("<" + code)
    out = [[0] * n for _ in range(a["count"])]
    if "bufferView" in a:
        bv = doc["bufferViews"][a["bufferView"]]
        stride = bv.get("byteStride", size * n)
        base = bv.get("byteOffset", 0) + a.get("byteOffset", 0)
        buf = buffers[bv["buffer"]]
        for k in range(a["count"]):
            out[k] = list(struct.unpack_from("<" + code * n, buf, base + k * stride))
    sp = a.get("sparse")
    if sp:
        iv, vv = doc["bufferViews"][sp["indices"]["bufferView"]], doc["bufferViews"][sp["values"]["bufferView"]]
        icode = _FMT[sp["indices"]["componentType"]]
        idx = struct.unpack_from("<" + icode * sp["count"], buffers[iv["buffer"]],
                                 iv.get("byteOffset", 0) + sp["indices"].get("byteOffset", 0))
        for j, k in enumerate(idx):
            out[k] = list(struct.unpack_from("<" + code * n, buffers[vv["buffer"]],
                                             vv.get("byteOffset", 0) + sp["values"].get("byteOffset", 0)
                                             + j * size * n))
    return out


def mat_of(node):
    if "matrix" in node:
        m = node["matrix"]
        return [[m[c * 4 + r] for c in range(4)] for r in range(4)]
    t = node.get("translation", [0, 0, 0])
    x, y, z, w = node.get("rotation", [0, 0, 0, 1])
    s = node.get("scale", [1, 1, 1])
    r = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    return [[r[i][0] * s[0], r[i][1] * s[1], r[i][2] * s[2], t[i]] for i in range(3)] + [[0, 0, 0, 1]]


def mmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def xf_point(m, p):
    return [m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2] + m[i][3] for i in range(3)]


def det3(m):
    return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))


def cofactor(m):
    """Cofactor matrix of the upper 3x3 = det * inverse transpose."""
    c = [[0.0] * 3 for _ in range(3)]
    for i in range(3):
        for j in range(3):
            r = [k for k in range(3) if k != i]
            s = [k for k in range(3) if k != j]
            c[i][j] = (-1) ** (i + j) * (m[r[0]][s[0]] * m[r[1]][s[1]] - m[r[0]][s[1]] * m[r[1]][s[0]])
    return c


def sub(a, b):
    return [x - y for x, y in zip(a, b)]


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def tri_indices(mode, n):
    """glTF 2.0 spec 3.7.2.1 triangle assembly."""
    if mode == 4:
        return [(i, i + 1, i + 2) for i in range(0, n - 2, 3)]
    if mode == 5:
        return [(i, i + 1 + i % 2, i + 2 - i % 2) for i in range(n - 2)]
    if mode == 6:
        return [(i + 1, i + 2, 0) for i in range(n - 2)]
    return []


def world_triangles(doc, buffers, scene=None):
    """[(mesh name, p0, p1, p2, shading-normal sum or None, material index)] in world space,
    plus cameras and lights as (name, world matrix)."""
    tris, cams, lights = [], [], []

    def visit(ni, parent):
        node = doc["nodes"][ni]
        m = mmul(parent, mat_of(node))
        if "camera" in node:
            cams.append((doc["cameras"][node["camera"]].get("name"), m))
        if "KHR_lights_punctual" in node.get("extensions", {}):
            li = doc["extensions"]["KHR_lights_punctual"]["lights"][node["extensions"]["KHR_lights_punctual"]["light"]]
            lights.append((li, m))
        if "mesh" in node:
            mesh = doc["meshes"][node["mesh"]]
            flip = det3(m) < 0
            # Normals map by the inverse transpose = cofactor / det; only the direction matters.
            cof = [[(-c if flip else c) for c in row] for row in cofactor(m)]
            for prim in mesh["primitives"]:
                mode = prim.get("mode", 4)
                if mode not in (4, 5, 6):
                    continue
                pos = read_accessor(doc, buffers, prim["attributes"]["POSITION"])
                nrm = read_accessor(doc, buffers, prim["attributes"]["NORMAL"]) if "NORMAL" in prim["attributes"] else None
                idx = [r[0] for r in read_accessor(doc, buffers, prim["indices"])] if "indices" in prim \
                    else list(range(len(pos)))
                for a, b, c in tri_indices(mode, len(idx)):
                    ia, ib, ic = idx[a], idx[b], idx[c]
                    if flip:
                        ib, ic = ic, ib  # negative determinant: keep front faces front
                    p = [xf_point(m, pos[k]) for k in (ia, ib, ic)]
                    ns = None
                    if nrm is not None:
                        ns = [0.0, 0.0, 0.0]
                        for k in (ia, ib, ic):
                            nk = [sum(cof[i][j] * nrm[k][j] for j in range(3)) for i in range(3)]
                            ns = [x + y for x, y in zip(ns, nk)]
                    tris.append((mesh.get("name"), *p, ns, prim.get("material")))
        for ch in node.get("children", []):
            visit(ch, m)

    s = doc["scenes"][doc.get("scene", 0) if scene is None else scene]
    ident = [[1.0 if i == j else 0.0 for j in range(4)] for i in range(4)]
    for ni in s["nodes"]:
        visit(ni, ident)
    return tris, cams, lights


def ray_hits(tris, o, d, t_max):
    """Moeller-Trumbore against all triangles (brute force); True when any hit in (eps, t_max)."""
    for _, p0, p1, p2, _, _ in tris:
        e1, e2 = sub(p1, p0), sub(p2, p0)
        pv = cross(d, e2)
        det = dot(e1, pv)
        if abs(det) < 1e-12:
            continue
        tv = sub(o, p0)
        u = dot(tv, pv) / det
        if u < 0 or u > 1:
            continue
        qv = cross(tv, e1)
        v = dot(d, qv) / det
        if v < 0 or u + v > 1:
            continue
        t = dot(e2, qv) / det
        if 1e-6 < t < t_max * (1 - 1e-6):  # exclude the end points: origin and light sit on no surface
            return True
    return False


def project(cam_m, yfov, aspect, p):
    """(u, v) image position, (0,0) top-left, of world p for a camera with world matrix cam_m."""
    rel = sub(p, [cam_m[0][3], cam_m[1][3], cam_m[2][3]])
    x, y, z = (dot([cam_m[0][k], cam_m[1][k], cam_m[2][k]], rel) for k in range(3))  # rotation^T (no scale)
    t = math.tan(yfov / 2)
    return 0.5 + 0.5 * (x / -z) / (t * aspect), 0.5 - 0.5 * (y / -z) / t, z


class Checker:
    def __init__(self):
        self.failures = 0

    def ok(self, cond, what):
        if not cond:
            self.failures += 1
            print(f"FAIL {what}")
        return cond


def edge_key(a, b):
    return tuple(round(c, 6) for c in a), tuple(round(c, 6) for c in b)


def check(dirname):
    ck = Checker()
    expected = json.load(open(os.path.join(dirname, "expected.json")))
    for fname in sorted(expected):
        if fname.startswith("_"):
            continue
        doc, buffers = load(os.path.join(dirname, fname))
        tris, cams, lights = world_triangles(doc, buffers)
        exp = expected[fname]
        n_bad = 0
        for name, p0, p1, p2, ns, _ in tris:
            g = cross(sub(p1, p0), sub(p2, p0))
            if ns is not None and dot(g, ns) <= 0 and dot(g, g) > 0:
                n_bad += 1
        ck.ok(n_bad == 0, f"{fname}: {n_bad} triangles whose winding disagrees with their normals")
        count = exp.get("triangles_in_scene", exp.get("triangles") if isinstance(exp.get("triangles"), int) else None)
        if count is not None:
            ck.ok(len(tris) == count, f"{fname}: {len(tris)} triangles, expected {count}")
        ck.ok(len(cams) >= 1, f"{fname}: no camera")
        emissive = any("emissiveFactor" in doc["materials"][t[5]] for t in tris if t[5] is not None)
        env = "environment" in doc["scenes"][doc.get("scene", 0)].get("extras", {})
        ck.ok(lights or emissive or env, f"{fname}: no light source")
        print(f"ok   {fname}: {len(tris)} triangles, {len(cams)} cameras, {len(lights)} punctual lights")
        if fname in ("sphere-inside-point.gltf", "box-emissive.gltf"):
            # Watertight: every directed edge appears once and its reverse once.
            edges = {}
            for _, p0, p1, p2, _, _ in tris:
                for a, b in ((p0, p1), (p1, p2), (p2, p0)):
                    k = edge_key(a, b)
                    edges[k] = edges.get(k, 0) + 1
            bad = [k for k, v in edges.items() if v != 1 or edges.get((k[1], k[0])) != 1]
            ck.ok(not bad, f"{fname}: {len(bad)} unmatched edges (not closed and consistently wound)")
            inward = all(dot(cross(sub(p1, p0), sub(p2, p0)), [-c for c in p0]) > 0 for _, p0, p1, p2, _, _ in tris)
            ck.ok(inward, f"{fname}: some triangle does not face the centre")
        if fname.startswith("lecture-point"):
            p = exp["floor_probe"]["point"]
            for li in exp["lights"]:
                d = sub(li["position"], p)
                dist = math.sqrt(dot(d, d))
                ck.ok(not ray_hits(tris, p, [c / dist for c in d], dist), f"{fname}: probe shadowed from {li['name']}")
            cam_node = doc["nodes"][[i for i, n in enumerate(doc["nodes"]) if "camera" in n][0]]
            del cam_node
            u, v, _ = project(cams[0][1], exp["camera"]["yfov"], 1.0, p)
            ck.ok(0 < u < 1 and 0 < v < 1, f"{fname}: probe out of view")
            ck.ok(abs(u - exp["floor_probe"]["image_uv"][0]) < 1e-9 and abs(v - exp["floor_probe"]["image_uv"][1]) < 1e-9,
                  f"{fname}: probe image position differs")
        if fname.startswith("spherical-light-") and "radius" in exp:
            # The emitter must stay out of the frame, so images compare floor pixels only.
            m = cams[0][1]
            inside = 0
            for _, p0, p1, p2, _, mat in tris:
                if "emissiveFactor" not in doc["materials"][mat]:
                    continue
                for q in (p0, p1, p2):
                    u, v, _ = project(m, exp["camera"]["yfov"], 1.0, q)
                    inside += 0 <= u <= 1 and 0 <= v <= 1
            ck.ok(inside == 0, f"{fname}: {inside} emitter vertices inside the frame")
        if fname.startswith("cornell-box"):
            m = cams[0][1]
            red = [t for t in tris if t[0] == "left_wall"]
            green = [t for t in tris if t[0] == "right_wall"]
            ur = project(m, exp["camera"]["yfov"], 1.0, [sum(t[1][k] + t[2][k] + t[3][k] for t in red) / (3 * len(red))
                                                          for k in range(3)])[0]
            ug = project(m, exp["camera"]["yfov"], 1.0, [sum(t[1][k] + t[2][k] + t[3][k] for t in green) / (3 * len(green))
                                                          for k in range(3)])[0]
            ck.ok(ur < 0.5 < ug, f"{fname}: red wall should be on the left, green on the right ({ur}, {ug})")
            lo = [min(t[k][1] for t in tris for k in (1, 2, 3))]
            ck.ok(abs(lo[0]) < 1e-9, f"{fname}: floor not at y = 0")
    print(f"{ck.failures} failures")
    return ck.failures


if __name__ == "__main__":
    here = os.path.dirname(os.path.abspath(__file__))
    sys.exit(1 if check(sys.argv[1] if len(sys.argv) > 1 else here) else 0)
