#!/usr/bin/env python3
"""Deterministic large test mesh for traversal benchmarks: a displaced UV sphere as .glb.

    python3 tools/peers/make_mesh.py --out /work/peers-out/sphere-1m.glb            # 1,048,576 triangles
    python3 tools/peers/make_mesh.py --lat 64 --lon 128 --out /tmp/sphere-16k.glb    # 16,384 triangles

Geometry (no randomness, so every run and every tracer sees the same triangles):
  * vertices on a latitude/longitude grid: `lat` rings between the poles (exclusive)
    of `lon` vertices each, plus one vertex per pole;
  * radius r(theta, phi) = 1 + 0.08 sin(7 theta) cos(5 phi) + 0.03 sin(23 theta + 2 phi)
    (theta = polar angle, phi = azimuth), a smooth bumpy blob of radius ~1 centred at 0;
  * triangles: a fan at each pole (lon triangles each) and two per grid quad,
    counter-clockwise seen from outside, so F = 2 * lat * lon triangles in total
    (lat = 512, lon = 1024 gives 1,048,576).
The file has one mesh, one node, one default-ish Lambert material (baseColor 0.8),
POSITION and uint32 indices only. Only the Python standard library is needed;
benches/common/mesh.rs builds the same triangles in Rust (same formula, same order).
"""
import argparse
import json
import math
import struct
import sys


def radius(theta, phi):
    return 1.0 + 0.08 * math.sin(7.0 * theta) * math.cos(5.0 * phi) + 0.03 * math.sin(23.0 * theta + 2.0 * phi)


def build(lat, lon):
    """Returns (positions as a flat list of floats, indices as a flat list of ints)."""
    pos = [0.0, radius(0.0, 0.0), 0.0]  # north pole (+Y), index 0
    for i in range(lat):
        theta = math.pi * (i + 1) / (lat + 1)
        st, ct = math.sin(theta), math.cos(theta)
        for j in range(lon):
            phi = 2.0 * math.pi * j / lon
            r = radius(theta, phi)
            # +Y up: y = cos(theta); x, z around the axis.
            pos += [r * st * math.cos(phi), r * ct, -r * st * math.sin(phi)]
    pos += [0.0, -radius(math.pi, 0.0), 0.0]  # south pole, last index
    south = 1 + lat * lon

    def v(i, j):
        return 1 + i * lon + (j % lon)

    idx = []
    for j in range(lon):  # north fan
        idx += [0, v(0, j), v(0, j + 1)]
    for i in range(lat - 1):
        for j in range(lon):
            a, b, c, d = v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j + 1)
            idx += [a, b, c, a, c, d]
    for j in range(lon):  # south fan
        idx += [v(lat - 1, j), south, v(lat - 1, j + 1)]
    return pos, idx


def write_glb(path, pos, idx):
    nverts, nidx = len(pos) // 3, len(idx)
    pos_bytes = struct.pack(f"<{len(pos)}f", *pos)
    idx_bytes = struct.pack(f"<{nidx}I", *idx)
    # min/max from the float32 values actually stored (the validator compares them exactly).
    stored = struct.unpack(f"<{len(pos)}f", pos_bytes)
    mn = [min(stored[k::3]) for k in range(3)]
    mx = [max(stored[k::3]) for k in range(3)]
    binary = pos_bytes + idx_bytes
    doc = {
        "asset": {"version": "2.0", "generator": "tools/peers/make_mesh.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "displaced-sphere"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]}],
        "materials": [{"name": "lambert", "pbrMetallicRoughness": {
            "baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0}}],
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(pos_bytes), "target": 34962},
            {"buffer": 0, "byteOffset": len(pos_bytes), "byteLength": len(idx_bytes), "target": 34963},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": nverts, "type": "VEC3", "min": mn, "max": mx},
            {"bufferView": 1, "componentType": 5125, "count": nidx, "type": "SCALAR"},
        ],
    }
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    binary += b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    with open(path, "wb") as fh:
        fh.write(struct.pack("<4sII", b"glTF", 2, total))
        fh.write(struct.pack("<I4s", len(js), b"JSON") + js)
        fh.write(struct.pack("<I4s", len(binary), b"BIN\0") + binary)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--lat", type=int, default=512, help="latitude rings (excluding the poles)")
    ap.add_argument("--lon", type=int, default=1024, help="vertices per ring")
    ap.add_argument("--out", required=True, help="output .glb (keep it outside the repository)")
    a = ap.parse_args(argv)
    if a.lat < 1 or a.lon < 3:
        sys.exit("need --lat >= 1 and --lon >= 3")
    pos, idx = build(a.lat, a.lon)
    write_glb(a.out, pos, idx)
    print(json.dumps({"out": a.out, "triangles": len(idx) // 3, "vertices": len(pos) // 3}))


if __name__ == "__main__":
    main()
