"""A tiny, dependency-free glTF 2.0 writer used by `generate.py`.

Python 3.11 standard library only. Output is deterministic: the same input
gives the same bytes (no timestamps, no dict-order or zlib-version effects;
PNGs use stored deflate blocks written here, not `zlib.compress`).

Conventions (glTF 2.0 spec, section 3.4): right-handed, +Y up, metres,
counter-clockwise triangles are front faces, cameras look down their local -Z.
"""

from __future__ import annotations

import base64
import json
import math
import struct
import zlib

# glTF component types (spec 3.6.2.2) and their struct codes / sizes.
BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT, UNSIGNED_INT, FLOAT = 5120, 5121, 5122, 5123, 5125, 5126
_CODE = {BYTE: "b", UNSIGNED_BYTE: "B", SHORT: "h", UNSIGNED_SHORT: "H", UNSIGNED_INT: "I", FLOAT: "f"}
_SIZE = {BYTE: 1, UNSIGNED_BYTE: 1, SHORT: 2, UNSIGNED_SHORT: 2, UNSIGNED_INT: 4, FLOAT: 4}
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
# Primitive modes (spec 3.7.2.1).
POINTS, LINES, LINE_LOOP, LINE_STRIP, TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN = range(7)
# Sampler constants (spec 3.8.4).
NEAREST, LINEAR = 9728, 9729
CLAMP_TO_EDGE, MIRRORED_REPEAT, REPEAT = 33071, 33648, 10497


def f32(x: float) -> float:
    """The double nearest to `x` after rounding to float32 (what a reader sees)."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


# ----------------------------------------------------------------------------- vectors
def add(a, b):
    return tuple(x + y for x, y in zip(a, b))


def sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def mul(a, s):
    return tuple(x * s for x in a)


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def length(a):
    return math.sqrt(dot(a, a))


def normalize(a):
    n = length(a)
    return tuple(x / n for x in a)


def tri_normal(p0, p1, p2):
    """Unnormalised geometric normal of a counter-clockwise triangle (front side)."""
    return cross(sub(p1, p0), sub(p2, p0))


def tri_area(p0, p1, p2):
    return 0.5 * length(tri_normal(p0, p1, p2))


def quat_axis_angle(axis, angle):
    """Unit quaternion [x, y, z, w] rotating by `angle` radians about `axis`."""
    ax = normalize(axis)
    s = math.sin(angle / 2.0)
    return [ax[0] * s, ax[1] * s, ax[2] * s, math.cos(angle / 2.0)]


def quat_from_basis(x, y, z):
    """Unit quaternion [x, y, z, w] of the rotation whose matrix columns are x, y, z."""
    m00, m10, m20 = x
    m01, m11, m21 = y
    m02, m12, m22 = z
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = [(m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s]
    elif m00 > m11 and m00 > m22:
        s = math.sqrt(1.0 + m00 - m11 - m22) * 2.0
        q = [0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s]
    elif m11 > m22:
        s = math.sqrt(1.0 + m11 - m00 - m22) * 2.0
        q = [(m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s]
    else:
        s = math.sqrt(1.0 + m22 - m00 - m11) * 2.0
        q = [(m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s]
    n = math.sqrt(sum(c * c for c in q))
    return [c / n for c in q]


def look_at(eye, target, up=(0.0, 1.0, 0.0)):
    """Rotation quaternion of a camera at `eye` looking at `target` (camera looks down -Z)."""
    f = normalize(sub(target, eye))
    z = mul(f, -1.0)
    x = normalize(cross(up, z))
    y = cross(z, x)
    return quat_from_basis(x, y, z)


def quat_rotate(q, v):
    x, y, z, w = q
    u = (x, y, z)
    t = mul(cross(u, v), 2.0)
    return add(add(v, mul(t, w)), cross(u, t))


# ----------------------------------------------------------------------------- meshes
class TriMesh:
    """Indexed triangles with optional per-vertex normals/uvs/colours (plain Python lists)."""

    def __init__(self):
        self.pos: list[tuple] = []
        self.nrm: list[tuple] = []
        self.uv: list[tuple] = []
        self.tri: list[tuple] = []

    def vertex(self, p, n=None, uv=None) -> int:
        self.pos.append(tuple(float(c) for c in p))
        if n is not None:
            self.nrm.append(normalize(n))
        if uv is not None:
            self.uv.append(tuple(float(c) for c in uv))
        return len(self.pos) - 1

    def flat_quad(self, p0, p1, p2, p3, uvs=None):
        """Quad p0 p1 p2 p3 counter-clockwise seen from its front; two triangles,
        each with its own vertices and its own geometric normal (exact for
        non-planar quads such as the measured Cornell walls)."""
        for a, b, c, ia, ib, ic in ((p0, p1, p2, 0, 1, 2), (p0, p2, p3, 0, 2, 3)):
            n = tri_normal(a, b, c)
            if uvs is None:
                i = [self.vertex(a, n), self.vertex(b, n), self.vertex(c, n)]
            else:
                i = [self.vertex(a, n, uvs[ia]), self.vertex(b, n, uvs[ib]), self.vertex(c, n, uvs[ic])]
            self.tri.append(tuple(i))

    def area(self) -> float:
        return sum(tri_area(self.pos[a], self.pos[b], self.pos[c]) for a, b, c in self.tri)

    def check_winding(self, what: str):
        """Every triangle's counter-clockwise normal must agree with its vertex normals."""
        if not self.nrm:
            return
        for a, b, c in self.tri:
            g = tri_normal(self.pos[a], self.pos[b], self.pos[c])
            s = add(add(self.nrm[a], self.nrm[b]), self.nrm[c])
            if dot(g, s) <= 0.0:
                raise AssertionError(f"{what}: triangle {(a, b, c)} winding disagrees with its normals")


def box_mesh(center, half, inward=False) -> TriMesh:
    """Axis-aligned box, flat normals, uv per face; faces point outward, or inward
    (reversed winding and normals) for a closed room seen from inside."""
    m = TriMesh()
    # Each face: outward normal n and in-plane axes u, v with u x v = n, so the
    # corners (-1,-1) (1,-1) (1,1) (-1,1) in (u, v) are counter-clockwise seen from n.
    faces = [
        ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
        ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
        ((0, 1, 0), (1, 0, 0), (0, 0, -1)),
        ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
        ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
        ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
    ]
    for n, u, v in faces:
        corners = []
        for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            corners.append(tuple(c + h * (nn + su * uu + sv * vv)
                                 for c, h, nn, uu, vv in zip(center, half, n, u, v)))
        uvs = [(0, 1), (1, 1), (1, 0), (0, 0)]
        normal = n
        if inward:
            corners.reverse()
            uvs.reverse()
            normal = mul(n, -1)
        base = len(m.pos)
        for p, t in zip(corners, uvs):
            m.vertex(p, normal, t)
        m.tri += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    m.check_winding("box")
    return m


def icosphere(level: int, radius: float = 1.0, center=(0.0, 0.0, 0.0), inward=False) -> TriMesh:
    """Icosahedron subdivided `level` times, vertices projected onto the sphere;
    normals are the exact sphere normals (outward, or inward with reversed winding)."""
    t = (1.0 + math.sqrt(5.0)) / 2.0
    verts = [normalize(v) for v in [
        (-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0),
        (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
        (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]]
    faces = [
        (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11),
        (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
        (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
        (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(level):
        cache: dict[tuple[int, int], int] = {}

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                verts.append(normalize(mul(add(verts[a], verts[b]), 0.5)))
                cache[key] = len(verts) - 1
            return cache[key]

        nf = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = nf
    m = TriMesh()
    for v in verts:
        m.vertex(add(center, mul(v, radius)), mul(v, -1.0) if inward else v)
    m.tri = [(a, c, b) for a, b, c in faces] if inward else list(faces)
    m.check_winding("icosphere")
    return m


def grid_mesh(nx, nz, size_x, size_z, y=0.0) -> TriMesh:
    """Flat (nx+1)x(nz+1)-vertex grid on y = const, facing +Y, centred at the origin."""
    m = TriMesh()
    for j in range(nz + 1):
        for i in range(nx + 1):
            x = -size_x / 2 + size_x * i / nx
            z = -size_z / 2 + size_z * j / nz
            m.vertex((x, y, z), (0, 1, 0), (i / nx, j / nz))
    for j in range(nz):
        for i in range(nx):
            a = j * (nx + 1) + i
            b, c, d = a + 1, a + nx + 1, a + nx + 2
            # (a, c, b) is counter-clockwise seen from +Y since +Z points towards the viewer.
            m.tri += [(a, c, b), (b, c, d)]
    m.check_winding("grid")
    return m


def floor_quad(size_x, size_z, y=0.0, center=(0.0, 0.0)) -> TriMesh:
    m = TriMesh()
    cx, cz = center
    hx, hz = size_x / 2, size_z / 2
    m.flat_quad((cx - hx, y, cz + hz), (cx + hx, y, cz + hz), (cx + hx, y, cz - hz), (cx - hx, y, cz - hz),
                uvs=[(0, 1), (1, 1), (1, 0), (0, 0)])
    return m


# ----------------------------------------------------------------------------- PNG
def png_bytes(width: int, height: int, rows: list[bytes], color_type: int) -> bytes:
    """PNG (8-bit; color_type 2 = RGB, 6 = RGBA) with stored (uncompressed) deflate
    blocks (RFC 1950/1951), so the bytes do not depend on the zlib version."""
    raw = b"".join(b"\x00" + r for r in rows)  # filter type 0 per scanline
    out = bytearray(b"\x78\x01")
    pos = 0
    while True:
        chunk = raw[pos:pos + 65535]
        pos += len(chunk)
        final = 1 if pos >= len(raw) else 0
        out += bytes([final]) + struct.pack("<HH", len(chunk), len(chunk) ^ 0xFFFF) + chunk
        if final:
            break
    out += struct.pack(">I", zlib.adler32(raw) & 0xFFFFFFFF)

    def chunk_(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, color_type, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk_(b"IHDR", ihdr) + chunk_(b"IDAT", bytes(out)) + chunk_(b"IEND", b"")


def srgb_to_linear(c8: int) -> float:
    """IEC 61966-2-1 sRGB decoding of an 8-bit value."""
    c = c8 / 255.0
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


# ----------------------------------------------------------------------------- document
class Gltf:
    """Accumulates one glTF document and its single binary buffer."""

    def __init__(self, copyright_: str | None = None):
        self.doc: dict = {"asset": {"version": "2.0", "generator": "ray-tracer scenes/generate.py"}}
        if copyright_:
            self.doc["asset"]["copyright"] = copyright_
        self.bin = bytearray()
        self.used: set[str] = set()

    def _list(self, key: str, item: dict) -> int:
        self.doc.setdefault(key, []).append(item)
        return len(self.doc[key]) - 1

    def view(self, data: bytes, target: int | None = None, stride: int | None = None) -> int:
        while len(self.bin) % 4:
            self.bin.append(0)
        v = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data)}
        if stride is not None:
            v["byteStride"] = stride
        if target is not None:
            v["target"] = target
        self.bin += data
        return self._list("bufferViews", v)

    @staticmethod
    def pack(values, ctype: int) -> bytes:
        flat = []
        for v in values:
            if isinstance(v, (tuple, list)):
                flat.extend(v)
            else:
                flat.append(v)
        return struct.pack("<" + _CODE[ctype] * len(flat), *flat)

    @staticmethod
    def _minmax(values, ctype):
        rows = [list(v) if isinstance(v, (tuple, list)) else [v] for v in values]
        cols = list(zip(*rows))
        if ctype == FLOAT:
            return [f32(min(c)) for c in cols], [f32(max(c)) for c in cols]
        return [min(c) for c in cols], [max(c) for c in cols]

    def accessor(self, values, ctype: int, atype: str, target: int | None = ARRAY_BUFFER,
                 minmax: bool = False, normalized: bool = False, name: str | None = None) -> int:
        bv = self.view(self.pack(values, ctype), target)
        a = {"bufferView": bv, "componentType": ctype, "count": len(values), "type": atype}
        if normalized:
            a["normalized"] = True
        if minmax:
            a["min"], a["max"] = self._minmax(values, ctype)
        if name:
            a["name"] = name
        return self._list("accessors", a)

    def indices(self, flat: list[int], ctype: int | None = None) -> int:
        if ctype is None:
            ctype = UNSIGNED_SHORT if max(flat) < 65535 else UNSIGNED_INT
        return self.accessor(flat, ctype, "SCALAR", ELEMENT_ARRAY_BUFFER)

    def primitive(self, m: TriMesh, material: int | None, uv=False, index_type=None) -> dict:
        attrs = {"POSITION": self.accessor(m.pos, FLOAT, "VEC3", minmax=True)}
        if m.nrm:
            attrs["NORMAL"] = self.accessor(m.nrm, FLOAT, "VEC3")
        if uv and m.uv:
            attrs["TEXCOORD_0"] = self.accessor(m.uv, FLOAT, "VEC2")
        p = {"attributes": attrs, "indices": self.indices([i for t in m.tri for i in t], index_type),
             "mode": TRIANGLES}
        if material is not None:
            p["material"] = material
        return p

    def mesh(self, name: str, primitives: list[dict]) -> int:
        return self._list("meshes", {"name": name, "primitives": primitives})

    def trimesh(self, name: str, m: TriMesh, material: int | None, uv=False) -> int:
        """One-primitive mesh; TEXCOORD_0 only with uv=True (textured materials)."""
        return self.mesh(name, [self.primitive(m, material, uv)])

    def node(self, name: str, **kw) -> int:
        n = {"name": name}
        for k, v in kw.items():
            if v is None:
                continue
            if k == "light":
                n.setdefault("extensions", {})["KHR_lights_punctual"] = {"light": v}
            else:
                n[k] = v
        return self._list("nodes", n)

    def scene(self, name: str, nodes: list[int], extras: dict | None = None, default=True) -> int:
        s = {"name": name, "nodes": nodes}
        if extras:
            s["extras"] = extras
        i = self._list("scenes", s)
        if default:
            self.doc["scene"] = i
        return i

    def material(self, name: str, base=(0.8, 0.8, 0.8), alpha=1.0, metallic=0.0, roughness=1.0,
                 emissive=None, strength=None, lecture: dict | None = None, **kw) -> int:
        """metallic 0, roughness 1 (the default) is Lambert with rho = baseColor."""
        m = {"name": name, "pbrMetallicRoughness": {
            "baseColorFactor": [float(c) for c in base] + [float(alpha)],
            "metallicFactor": float(metallic), "roughnessFactor": float(roughness)}}
        if emissive is not None:
            m["emissiveFactor"] = [float(c) for c in emissive]
        if strength is not None:
            m.setdefault("extensions", {})["KHR_materials_emissive_strength"] = {"emissiveStrength": float(strength)}
            self.used.add("KHR_materials_emissive_strength")
        for k, v in kw.items():
            if k == "base_texture":
                m["pbrMetallicRoughness"]["baseColorTexture"] = v
            else:
                m[k] = v
        if lecture is not None:
            m["extras"] = {"lecture": lecture}
        return self._list("materials", m)

    def camera_perspective(self, name: str, yfov: float, aspect: float | None = 1.0,
                           znear: float = 0.01, zfar: float | None = 1000.0) -> int:
        p = {"yfov": yfov, "znear": znear}
        if aspect is not None:
            p["aspectRatio"] = aspect
        if zfar is not None:
            p["zfar"] = zfar
        return self._list("cameras", {"name": name, "type": "perspective", "perspective": p})

    def camera_orthographic(self, name: str, xmag: float, ymag: float, znear=0.01, zfar=100.0) -> int:
        return self._list("cameras", {"name": name, "type": "orthographic",
                                      "orthographic": {"xmag": xmag, "ymag": ymag, "znear": znear, "zfar": zfar}})

    def light(self, name: str, kind: str, color=(1.0, 1.0, 1.0), intensity=1.0, range_=None,
              inner=None, outer=None) -> int:
        self.used.add("KHR_lights_punctual")
        li = {"name": name, "type": kind, "color": [float(c) for c in color], "intensity": float(intensity)}
        if range_ is not None:
            li["range"] = float(range_)
        if kind == "spot":
            li["spot"] = {"innerConeAngle": inner, "outerConeAngle": outer}
        ext = self.doc.setdefault("extensions", {}).setdefault("KHR_lights_punctual", {"lights": []})
        ext["lights"].append(li)
        return len(ext["lights"]) - 1

    def image_png(self, name: str, png: bytes, embed_in_buffer=False) -> int:
        if embed_in_buffer:
            return self._list("images", {"name": name, "mimeType": "image/png", "bufferView": self.view(png)})
        uri = "data:image/png;base64," + base64.b64encode(png).decode("ascii")
        return self._list("images", {"name": name, "uri": uri})

    def sampler(self, name: str, mag=NEAREST, min_=NEAREST, wrap_s=REPEAT, wrap_t=REPEAT) -> int:
        return self._list("samplers", {"name": name, "magFilter": mag, "minFilter": min_,
                                       "wrapS": wrap_s, "wrapT": wrap_t})

    def texture(self, name: str, image: int, sampler: int) -> int:
        return self._list("textures", {"name": name, "sampler": sampler, "source": image})

    # ------------------------------------------------------------------ output
    def _finish(self) -> dict:
        d = dict(self.doc)
        if self.used:
            d["extensionsUsed"] = sorted(self.used)
        # Key order: asset first, then alphabetical, so diffs stay readable.
        return {"asset": d["asset"], **{k: d[k] for k in sorted(d) if k != "asset"}}

    def _with_buffer(self, buf: dict) -> dict:
        d = self._finish()
        if self.bin:
            d["buffers"] = [buf]
            d = {"asset": d["asset"], **{k: d[k] for k in sorted(d) if k != "asset"}}
        return d

    @staticmethod
    def _dump(d: dict) -> str:
        return json.dumps(d, indent=1, ensure_ascii=True, allow_nan=False) + "\n"

    def gltf_embedded(self) -> bytes:
        buf = {"byteLength": len(self.bin),
               "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(self.bin)).decode("ascii")}
        return self._dump(self._with_buffer(buf)).encode("ascii")

    def gltf_external(self, bin_name: str) -> tuple[bytes, bytes]:
        buf = {"byteLength": len(self.bin), "uri": bin_name}
        return self._dump(self._with_buffer(buf)).encode("ascii"), bytes(self.bin)

    def glb(self) -> bytes:
        """GLB container (spec 4.4): header, JSON chunk (space-padded), BIN chunk (zero-padded)."""
        d = self._with_buffer({"byteLength": len(self.bin)})
        js = json.dumps(d, separators=(",", ":"), ensure_ascii=True, allow_nan=False).encode("ascii")
        js += b" " * (-len(js) % 4)
        bn = bytes(self.bin) + b"\x00" * (-len(self.bin) % 4)
        total = 12 + 8 + len(js) + 8 + len(bn)
        return (struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(js), 0x4E4F534A) + js
                + struct.pack("<II", len(bn), 0x004E4942) + bn)


# ----------------------------------------------------------------------------- 4x4 matrices
def mat_trs(t=(0.0, 0.0, 0.0), r=(0.0, 0.0, 0.0, 1.0), s=(1.0, 1.0, 1.0)):
    """Row-major 4x4 of T * R * S (glTF node TRS order, spec 3.5.3)."""
    x, y, z, w = r
    rm = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
          [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
          [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    return [[rm[i][0] * s[0], rm[i][1] * s[1], rm[i][2] * s[2], t[i]] for i in range(3)] + [[0.0, 0.0, 0.0, 1.0]]


def mat_mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def mat_point(m, p):
    return tuple(m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2] + m[i][3] for i in range(3))


def mat_det3(m):
    return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))


def mat_column_major(m):
    """glTF `matrix`: 16 floats, column-major."""
    return [m[r][c] for c in range(4) for r in range(4)]
