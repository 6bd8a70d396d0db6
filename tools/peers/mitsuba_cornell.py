#!/usr/bin/env python3
"""Mitsuba 3 reference renders of a glTF scene (made for the measured Cornell box).

    PY=/work/peers-venv/bin/python          # a venv with `pip install mitsuba`
    $PY tools/peers/mitsuba_cornell.py --variant scalar_rgb  --spp 64 --out /work/peers-out/cornell-mitsuba-scalar-64.exr
    $PY tools/peers/mitsuba_cornell.py --variant llvm_ad_rgb --spp 64 --out /work/peers-out/cornell-mitsuba-llvm-64.exr
    nice -n 19 $PY tools/peers/mitsuba_cornell.py --variant llvm_ad_rgb --spp 16384 --pass-spp 256 \\
        --time-limit 840 --out /work/peers-out/cornell-ref.exr          # converged reference

Mitsuba is a measuring instrument, not a dependency of the project; this script
only reads the project's scene file. It parses the glTF JSON with the standard
library (buffers: data URIs, .bin files or a .glb BIN chunk), flattens the default
scene's node tree to world-space triangles per primitive, writes them as binary
PLY files into --mesh-dir, and renders them with Mitsuba's `path` integrator
(max_depth -1 = unbounded). Russian roulette starts where the project's does
(`--rr-depth 4`: the continuation from the 4th vertex on, crates/render/src/
integrator/path.rs), not at Mitsuba's default rr_depth 5, so that both engines
run the same estimator; `--rr-depth 5` gives Mitsuba's default.

Conventions (as in ../shared/peers/README.md and the project's loader):
  * baseColorFactor.rgb -> `diffuse` reflectance (the Cornell box is Lambertian;
    a material with metallicFactor > 0 or a texture is reported and still
    treated as diffuse), wrapped in `twosided` so both faces reflect;
  * emissiveFactor x KHR_materials_emissive_strength is radiance -> `area`
    emitter (Mitsuba's area light emits from the front face, the
    counter-clockwise one as in glTF; doubleSided emissive materials are reported);
  * cameras look down local -Z with +Y up; glTF yfov is the vertical field of
    view -> `perspective` with fov_axis "y"; the first camera of the default
    scene in depth-first node order is used (the project's CameraSelector::Default);
  * box pixel filter, one sample = one camera ray; samples/s = width x height x spp / seconds.

Output: one JSON line with the timing (the timed render excludes scene loading;
llvm_ad_rgb's first render includes JIT compilation, so by default one warm-up
render with the same spp runs first and its time is reported as `cold_seconds`),
and the image as an RGB EXR. `cpu_seconds` is the process CPU time (all threads) of the
timed renders: a load-independent cost figure when the machine is shared.
"""
import argparse
import base64
import json
import math
import os
import struct
import sys
import time

DEFAULT_SCENE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scenes", "cornell-box.gltf")

COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
CTYPES = {5120: "b", 5121: "B", 5122: "h", 5123: "H", 5125: "I", 5126: "f"}


# ------------------------------------------------------------- glTF (stdlib) --

def load_gltf(path):
    """Returns (json document, list of buffer bytes)."""
    with open(path, "rb") as fh:
        raw = fh.read()
    bin_chunk = None
    if raw[:4] == b"glTF":
        _, _, total = struct.unpack_from("<4sII", raw, 0)
        off, doc = 12, None
        while off < total:
            length, kind = struct.unpack_from("<I4s", raw, off)
            body = raw[off + 8: off + 8 + length]
            if kind == b"JSON":
                doc = json.loads(body)
            elif kind == b"BIN\0":
                bin_chunk = body
            off += 8 + length
    else:
        doc = json.loads(raw)
    base = os.path.dirname(os.path.abspath(path))
    buffers = []
    for b in doc.get("buffers", []):
        uri = b.get("uri")
        if uri is None:
            buffers.append(bin_chunk)
        elif uri.startswith("data:"):
            buffers.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            from urllib.parse import unquote
            with open(os.path.join(base, unquote(uri)), "rb") as fh:
                buffers.append(fh.read())
    return doc, buffers


def read_accessor(doc, buffers, index):
    """List of tuples (or ints for SCALAR) of accessor `index`."""
    acc = doc["accessors"][index]
    if "sparse" in acc:
        raise SystemExit(f"accessor {index}: sparse accessors are not supported")
    n, ncomp, fmt = acc["count"], COMPONENTS[acc["type"]], CTYPES[acc["componentType"]]
    view = doc["bufferViews"][acc["bufferView"]]
    data = buffers[view["buffer"]]
    elem = struct.calcsize("<" + fmt * ncomp)
    stride = view.get("byteStride") or elem
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    out = [struct.unpack_from("<" + fmt * ncomp, data, start + i * stride) for i in range(n)]
    return [v[0] for v in out] if ncomp == 1 else out


def mat_mul(a, b):  # 4x4 row-major lists
    return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def node_local(node):
    """Row-major 4x4 local transform of a glTF node (matrix, or T * R * S)."""
    if "matrix" in node:
        m = node["matrix"]  # column-major
        return [[m[c * 4 + r] for c in range(4)] for r in range(4)]
    tx, ty, tz = node.get("translation", [0, 0, 0])
    x, y, z, w = node.get("rotation", [0, 0, 0, 1])
    sx, sy, sz = node.get("scale", [1, 1, 1])
    r = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    s = (sx, sy, sz)
    return [[r[i][0] * s[0], r[i][1] * s[1], r[i][2] * s[2], (tx, ty, tz)[i]] for i in range(3)] + [[0, 0, 0, 1]]


def walk(doc):
    """(node index, world matrix) of the default scene, depth first."""
    scene = doc["scenes"][doc.get("scene", 0)]
    ident = [[1.0 if i == j else 0.0 for j in range(4)] for i in range(4)]
    stack = [(n, ident) for n in reversed(scene["nodes"])]
    while stack:
        idx, parent = stack.pop()
        node = doc["nodes"][idx]
        world = mat_mul(parent, node_local(node))
        yield idx, world
        for c in reversed(node.get("children", [])):
            stack.append((c, world))


def xform(m, p):
    return tuple(m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2] + m[i][3] for i in range(3))


def det3(m):
    return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))


def flatten(doc, buffers):
    """Per primitive: dict(material, positions (world), faces); plus the first camera."""
    prims, camera, warnings = [], None, []
    for idx, world in walk(doc):
        node = doc["nodes"][idx]
        if "camera" in node and camera is None:
            camera = (doc["cameras"][node["camera"]], world)
        if "mesh" not in node:
            continue
        flip = det3(world) < 0  # mirrored instance: keep the winding's facing (glTF spec)
        for pi, prim in enumerate(doc["meshes"][node["mesh"]]["primitives"]):
            mode = prim.get("mode", 4)
            if mode != 4:
                warnings.append(f"mesh {node['mesh']} primitive {pi}: mode {mode} skipped (triangles only)")
                continue
            pos = [xform(world, p) for p in read_accessor(doc, buffers, prim["attributes"]["POSITION"])]
            ind = read_accessor(doc, buffers, prim["indices"]) if "indices" in prim else list(range(len(pos)))
            faces = [tuple(ind[k:k + 3]) for k in range(0, len(ind) - 2, 3)]
            if flip:
                faces = [(a, c, b) for a, b, c in faces]
            prims.append({"material": prim.get("material"), "positions": pos, "faces": faces,
                          "name": f"n{idx}-m{node['mesh']}-p{pi}"})
    return prims, camera, warnings


def write_ply(path, positions, faces):
    with open(path, "wb") as fh:
        fh.write((f"ply\nformat binary_little_endian 1.0\nelement vertex {len(positions)}\n"
                  "property float x\nproperty float y\nproperty float z\n"
                  f"element face {len(faces)}\nproperty list uchar uint vertex_indices\nend_header\n").encode())
        fh.write(b"".join(struct.pack("<3f", *p) for p in positions))
        fh.write(b"".join(struct.pack("<B3I", 3, *f) for f in faces))


# ---------------------------------------------------------------- mitsuba ----

def material_dicts(doc, mat_index, warnings):
    """(bsdf dict, emitter dict or None) of a glTF material (None = glTF default material)."""
    m = doc["materials"][mat_index] if mat_index is not None else {}
    pbr = m.get("pbrMetallicRoughness", {})
    rgb = pbr.get("baseColorFactor", [1, 1, 1, 1])[:3]
    name = m.get("name", f"material {mat_index}")
    if pbr.get("metallicFactor", 1.0) > 0:
        warnings.append(f"{name}: metallicFactor {pbr.get('metallicFactor', 1.0)} treated as diffuse")
    if "baseColorTexture" in pbr:
        warnings.append(f"{name}: base colour texture ignored")
    bsdf = {"type": "twosided", "material": {"type": "diffuse", "reflectance": {"type": "rgb", "value": rgb}}}
    strength = m.get("extensions", {}).get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0)
    e = [c * strength for c in m.get("emissiveFactor", [0, 0, 0])]
    emitter = None
    if max(e) > 0:
        emitter = {"type": "area", "radiance": {"type": "rgb", "value": e}}
        if m.get("doubleSided", False):
            warnings.append(f"{name}: doubleSided emitter, Mitsuba's area light emits from the front face only")
    return bsdf, emitter, e


def look_at_from(world):
    """origin, target, up of a glTF camera world matrix (looks down local -Z, +Y up)."""
    o = tuple(world[i][3] for i in range(3))
    fwd = tuple(-world[i][2] for i in range(3))
    up = tuple(world[i][1] for i in range(3))
    return o, tuple(o[i] + fwd[i] for i in range(3)), up


def build_scene(mi, args, doc, prims, camera, warnings):
    os.makedirs(args.mesh_dir, exist_ok=True)
    scene = {"type": "scene",
             "integrator": {"type": "path", "max_depth": -1, "rr_depth": args.rr_depth}}
    lights = []
    for p in prims:
        if not p["faces"]:
            continue
        ply = os.path.join(args.mesh_dir, p["name"] + ".ply")
        write_ply(ply, p["positions"], p["faces"])
        bsdf, emitter, e = material_dicts(doc, p["material"], warnings)
        shape = {"type": "ply", "filename": ply, "face_normals": True, "bsdf": bsdf}
        if emitter:
            shape["emitter"] = emitter
            lights.append({"shape": p["name"], "radiance": e, "triangles": len(p["faces"])})
        scene[p["name"]] = shape
    if camera is None:
        raise SystemExit("the scene has no camera: the reference must see what the project renders")
    cam, world = camera
    if cam.get("type") != "perspective":
        raise SystemExit("only perspective cameras are supported")
    yfov = cam["perspective"]["yfov"]
    o, t, up = look_at_from(world)
    scene["sensor"] = {
        "type": "perspective",
        "fov_axis": "y",
        "fov": math.degrees(yfov),
        "near_clip": cam["perspective"].get("znear", 1e-3),
        "to_world": mi.ScalarTransform4f().look_at(origin=list(o), target=list(t), up=list(up)),
        "film": {"type": "hdrfilm", "width": args.width, "height": args.height,
                 "pixel_format": "rgb", "rfilter": {"type": "box"}},
        "sampler": {"type": args.sampler, "sample_count": args.pass_spp or args.spp},
    }
    return scene, lights, {"origin": o, "target": t, "up": up, "yfov_deg": math.degrees(yfov)}


def set_llvm_target(dr, spec):
    """Points Dr.Jit's LLVM backend at another CPU, feature set and vector width
    (drjit-core's C++ `jit_llvm_set_target(const char *cpu, const char *features,
    uint32_t vector_width)`, which its Python module does not expose). Kernels
    compiled afterwards use it. Returns the spec as a dict."""
    import ctypes
    parts = spec.split(",")
    if len(parts) < 2 or not parts[-1].isdigit():
        raise SystemExit(f"--llvm-target {spec!r}: expected CPU,FEATURE[,FEATURE...],WIDTH")
    cpu, features, width = parts[0], ",".join(parts[1:-1]), int(parts[-1])
    lib = ctypes.CDLL(os.path.join(os.path.dirname(dr.__file__), "libdrjit-core.so"))
    fn = getattr(lib, "_Z19jit_llvm_set_targetPKcS0_j")
    fn.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_uint32]
    fn.restype = None
    fn(cpu.encode(), features.encode(), width)
    return {"cpu": cpu, "features": features, "vector_width": width}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default=DEFAULT_SCENE, help="glTF/GLB file (default: scenes/cornell-box.gltf)")
    ap.add_argument("--variant", default="llvm_ad_rgb", choices=["scalar_rgb", "llvm_ad_rgb"])
    ap.add_argument("--spp", type=int, default=64, help="total samples per pixel")
    ap.add_argument("--pass-spp", type=int, default=0,
                    help="render in passes of this many spp (different seeds) and average; "
                         "0 = one pass. Needed for large spp (memory) and for --time-limit")
    ap.add_argument("--time-limit", type=float, default=0.0,
                    help="seconds; stop after the pass that crosses it (0 = none)")
    ap.add_argument("--width", type=int, default=256)
    ap.add_argument("--height", type=int, default=256)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--sampler", default="independent", help="Mitsuba sampler plugin")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--warmup", type=int, default=-1,
                    help="untimed renders first (default: 1 for llvm_ad_rgb, 0 for scalar_rgb)")
    ap.add_argument("--rr-depth", type=int, default=4,
                    help="Mitsuba's rr_depth (default 4: the project's Russian roulette start; Mitsuba's own default is 5)")
    ap.add_argument("--mesh-dir", default="/work/peers-out/mitsuba-meshes")
    ap.add_argument("--llvm-target", default="",
                    help="CPU,FEATURES,WIDTH for llvm_ad_rgb's JIT (drjit-core's jit_llvm_set_target), e.g. "
                         "'haswell,+avx2,+fma,8' for 8 lanes of AVX2; default: the host's CPU and widest vectors")
    ap.add_argument("--out", required=True, help="EXR output")
    a = ap.parse_args(argv)

    if a.variant.startswith("llvm") and a.threads < 2:
        # Measured 2026-12-25 (Mitsuba 3.9.1, Dr.Jit 1.5.0): with one thread the
        # first llvm render never returns (no CPU used; also under valgrind).
        raise SystemExit("--threads 1 hangs Mitsuba 3.9.1's llvm variants here; use 2 or more")
    import mitsuba as mi
    import drjit as dr
    import numpy as np
    mi.set_variant(a.variant)
    dr.set_thread_count(a.threads)
    llvm_target = None
    if a.llvm_target:
        llvm_target = set_llvm_target(dr, a.llvm_target)

    t0 = time.perf_counter()
    doc, buffers = load_gltf(a.scene)
    prims, camera, warnings = flatten(doc, buffers)
    scene_dict, lights, cam_info = build_scene(mi, a, doc, prims, camera, warnings)
    scene = mi.load_dict(scene_dict)
    load_s = time.perf_counter() - t0
    for w in warnings:
        print("warning:", w, file=sys.stderr)

    pass_spp = a.pass_spp or a.spp
    warmup = a.warmup if a.warmup >= 0 else (1 if a.variant.startswith("llvm") else 0)
    cold = None
    for _ in range(warmup):
        t = time.perf_counter()
        np.array(mi.render(scene, spp=pass_spp, seed=a.seed + 1_000_003))
        cold = time.perf_counter() - t if cold is None else cold

    acc, done, seconds, cpu, passes = None, 0, 0.0, 0.0, 0
    while done < a.spp:
        spp = min(pass_spp, a.spp - done)
        t, c = time.perf_counter(), time.process_time()
        img = np.array(mi.render(scene, spp=spp, seed=a.seed + passes), dtype=np.float64)
        seconds += time.perf_counter() - t
        cpu += time.process_time() - c
        acc = img * spp if acc is None else acc + img * spp
        done += spp
        passes += 1
        if a.pass_spp and passes % 8 == 0:
            print(json.dumps({"progress_spp": done, "seconds": round(seconds, 2)}), file=sys.stderr, flush=True)
        if a.time_limit and seconds >= a.time_limit:
            break
    img = (acc / done).astype(np.float32)
    tmp = a.out + ".tmp.exr"
    mi.Bitmap(img, mi.Bitmap.PixelFormat.RGB).write(tmp)
    os.replace(tmp, a.out)
    samples = a.width * a.height * done
    print(json.dumps({
        "tool": "mitsuba_cornell", "mitsuba": mi.__version__, "variant": a.variant,
        "scene": os.path.relpath(a.scene), "width": a.width, "height": a.height, "spp": done,
        "passes": passes, "threads": a.threads, "sampler": a.sampler, "integrator": "path max_depth=-1",
        "samples": samples, "seconds": round(seconds, 4), "samples_per_s": round(samples / seconds, 1),
        "msamples_per_s": round(samples / seconds / 1e6, 4),
        "cpu_seconds": round(cpu, 4), "samples_per_cpu_s": round(samples / cpu, 1), "cold_seconds": cold and round(cold, 4),
        "load_seconds": round(load_s, 4), "mean_rgb": [float(x) for x in img.reshape(-1, 3).mean(axis=0)],
        "llvm_target": llvm_target,
        "lights": lights, "camera": cam_info, "out": a.out}))


if __name__ == "__main__":
    main()
