#!/usr/bin/env python3
"""Generates every glTF scene in this folder, and `expected.json` (their known answers).

    python3 scenes/generate.py            # (re)write the scenes next to this script
    python3 scenes/generate.py --out DIR  # write them elsewhere
    python3 scenes/generate.py --check    # regenerate into a temp dir, compare byte for byte

Python 3.11 standard library only; deterministic output. The generated files are
committed, so the renderer never needs Python. Conventions: glTF world (+Y up,
metres, right-handed), cameras look down their local -Z, CCW triangles are front
faces. Units: KHR_lights_punctual `color x intensity` is radiant intensity in W/sr
(point, spot; 1 cd read as 1 W/sr) or irradiance in W/m^2 (directional);
`emissiveFactor x emissiveStrength` is radiance in W/(m^2 sr). A material with
metallic 0 and roughness 1 is Lambert with albedo rho = baseColorFactor.

Lecture extras (../shared/LECTURE.md; the loader reads exactly this):
  material:  "extras": {"lecture": {"Ka": [r,g,b], "Kd": [r,g,b], "Km": [r,g,b],
                                    "s": 32.0, "lobe": "half-vector" | "mirror"}}
  scene:     "extras": {"lecture": {"Ia": [r,g,b], "k": 0.0},
                        "environment": {"radiance": [r,g,b]}}
"""

from __future__ import annotations

import argparse
import filecmp
import json
import math
import os
import re
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

sys.dont_write_bytecode = True  # keep scenes/ free of __pycache__
import gltfgen as g  # noqa: E402  (local module next to this script)
from gltfgen import Gltf, TriMesh  # noqa: E402

PI = math.pi
EXPECTED: dict = {}  # scene file -> its known answers, written to expected.json


def lecture_lambert(rho):
    """Lecture parameters that make the discrete model equal the integral one for
    Lambert (LECTURE.md, "How the two forms meet"): Kd = rho/pi, Ka = rho, Km = 0."""
    return {"Ka": [float(c) for c in rho], "Kd": [c / PI for c in rho], "Km": [0.0, 0.0, 0.0],
            "s": 1.0, "lobe": "half-vector"}


def scene_extras(ia=(0.0, 0.0, 0.0), k=0.0, env=None):
    e = {"lecture": {"Ia": [float(c) for c in ia], "k": float(k)}}
    if env is not None:
        e["environment"] = {"radiance": [float(c) for c in env]}
    return e


def project(eye, rot, yfov, aspect, p):
    """Image position (u, v) in [0, 1]^2, (0, 0) at the top-left, of world point p seen by
    a perspective camera at eye with rotation rot (camera looks down its local -Z)."""
    inv = [-rot[0], -rot[1], -rot[2], rot[3]]
    x, y, z = g.quat_rotate(inv, g.sub(p, eye))
    t = math.tan(yfov / 2.0)
    return [0.5 + 0.5 * (x / -z) / (t * aspect), 0.5 - 0.5 * (y / -z) / t]


def write(out: str, name: str, data: bytes):
    with open(os.path.join(out, name), "wb") as f:
        f.write(data)


# ============================================================================ Cornell box
# The measured Cornell box (https://www.graphics.cornell.edu/online/box/data.html) as
# encoded in ../shared/assets/cornell/measured-usd/cornell-box.usda (CC0, Pablo Delgado
# Kramer): coordinates in millimetres in the Cornell frame (y up, camera at z = -800
# looking +z). Each quad is listed in the usda's faceVertexIndices order, which is
# counter-clockwise seen from the side its normals point to (into the room).
CORNELL_QUADS_MM = {
    "floor": [[(552.8, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 559.2), (549.6, 0.0, 559.2)]],
    "ceiling": [[(556.0, 548.8, 559.2), (0.0, 548.8, 559.2), (0.0, 548.8, 0.0), (556.0, 548.8, 0.0)]],
    "back_wall": [[(0.0, 0.0, 559.2), (0.0, 548.8, 559.2), (556.0, 548.8, 559.2), (549.6, 0.0, 559.2)]],
    "left_wall": [[(552.8, 0.0, 0.0), (549.6, 0.0, 559.2), (556.0, 548.8, 559.2), (556.0, 548.8, 0.0)]],
    "right_wall": [[(0.0, 0.0, 559.2), (0.0, 0.0, 0.0), (0.0, 548.8, 0.0), (0.0, 548.8, 559.2)]],
    "short_box": [
        [(130.0, 165.0, 65.0), (82.0, 165.0, 225.0), (240.0, 165.0, 272.0), (290.0, 165.0, 114.0)],
        [(290.0, 0.0, 114.0), (290.0, 165.0, 114.0), (240.0, 165.0, 272.0), (240.0, 0.0, 272.0)],
        [(130.0, 0.0, 65.0), (130.0, 165.0, 65.0), (290.0, 165.0, 114.0), (290.0, 0.0, 114.0)],
        [(82.0, 0.0, 225.0), (82.0, 165.0, 225.0), (130.0, 165.0, 65.0), (130.0, 0.0, 65.0)],
        [(240.0, 0.0, 272.0), (240.0, 165.0, 272.0), (82.0, 165.0, 225.0), (82.0, 0.0, 225.0)]],
    "tall_box": [
        [(423.0, 330.0, 247.0), (265.0, 330.0, 296.0), (314.0, 330.0, 456.0), (472.0, 330.0, 406.0)],
        [(423.0, 0.0, 247.0), (423.0, 330.0, 247.0), (472.0, 330.0, 406.0), (472.0, 0.0, 406.0)],
        [(472.0, 0.0, 406.0), (472.0, 330.0, 406.0), (314.0, 330.0, 456.0), (314.0, 0.0, 456.0)],
        [(314.0, 0.0, 456.0), (314.0, 330.0, 456.0), (265.0, 330.0, 296.0), (265.0, 0.0, 296.0)],
        [(265.0, 0.0, 296.0), (265.0, 330.0, 296.0), (423.0, 330.0, 247.0), (423.0, 0.0, 247.0)]],
    # The usda lowers the light by 0.1 mm (548.8 -> 548.7) so it does not overlap the ceiling.
    "light": [[(343.0, 548.7, 332.0), (213.0, 548.7, 332.0), (213.0, 548.7, 227.0), (343.0, 548.7, 227.0)]],
}
# Usda normals (into the room), used only to check the winding above.
CORNELL_NORMAL_HINT = {"floor": (0, 1, 0), "ceiling": (0, -1, 0), "back_wall": (0, 0, -1),
                       "left_wall": (-1, 0, 0), "right_wall": (1, 0, 0), "light": (0, -1, 0)}
CORNELL_CAMERA_MM = (278.0, 273.0, -800.0)
# Lambert albedos as in the usda (= McGuire's and pbrt-v4's / Mitsuba's RGB Cornell box).
CORNELL_RHO = {"white": (0.725, 0.71, 0.68), "red": (0.63, 0.065, 0.05), "green": (0.14, 0.45, 0.091),
               "light": (0.78, 0.78, 0.78)}  # light's albedo: McGuire's .mtl Kd (the usda sets none)
CORNELL_LE = (17.0, 12.0, 4.0)  # light radiance, W/(m^2 sr)
CORNELL_YFOV = 2.0 * math.atan(12.5 / 35.0)  # 25 mm film, 35 mm focal length: 39.3077 deg


def cornell_to_gltf(p):
    """Cornell frame (mm) -> glTF (m): rotate 180 deg about +Y (a proper rotation, so the
    winding is kept), put the camera's x at 0: X = (278 - x)/1000, Y = y/1000, Z = -z/1000.
    Then the camera sits at (0, 0.273, 0.8) looking down -Z, the red wall on its left."""
    return ((CORNELL_CAMERA_MM[0] - p[0]) / 1000.0, p[1] / 1000.0, -p[2] / 1000.0)


def check_cornell_against_usda():
    """When the staged usda is present, check the hard-coded quads against it."""
    root = os.environ.get("RENDER_ASSETS") or os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                           "..", "..", "shared", "assets")
    path = os.path.join(root, "cornell", "measured-usd", "cornell-box.usda")
    if not os.path.exists(path):
        print(f"note: {path} absent; Cornell geometry not cross-checked", file=sys.stderr)
        return
    text = open(path, encoding="utf-8").read()
    pat = re.compile(r'def Mesh "(\w+)".*?faceVertexIndices = \[([^\]]*)\].*?point3f\[\] points = \[([^\]]*)\]', re.S)
    found = {}
    for m in pat.finditer(text):
        idx = [int(x) for x in m.group(2).split(",")]
        pts = [tuple(float(v) * 100.0 for v in p.split(",")) for p in re.findall(r"\(([^)]*)\)", m.group(3))]
        found[m.group(1)] = [pts[i] for i in idx]
    ours = []
    for name, quads in CORNELL_QUADS_MM.items():
        ours += [(name, q) for q in quads]
    flat = [q for _, q in ours]
    for name, q in found.items():
        if name == "light":
            q = [(x, y - 0.1, z) for x, y, z in q]  # the usda's -1e-3 unit translation
        if not any(all(max(abs(a - b) for a, b in zip(p, r)) < 1e-6 for p, r in zip(q, cand)) for cand in flat):
            raise AssertionError(f"Cornell quad {name} differs from {path}")
    if len(found) != len(flat):
        raise AssertionError(f"usda has {len(found)} quads, generator {len(flat)}")
    print(f"Cornell geometry matches {path} ({len(found)} quads)", file=sys.stderr)


def cornell(out: str, variant: str):
    gl = Gltf("Geometry: Cornell measured data via pablode/usd-assets cornell-box.usda (CC0)")
    mats = {}
    for key in ("white", "red", "green"):
        mats[key] = gl.material(key, CORNELL_RHO[key], lecture=lecture_lambert(CORNELL_RHO[key]))
    le_max = max(CORNELL_LE)
    if variant == "area":
        mats["light"] = gl.material("light", CORNELL_RHO["light"], emissive=[c / le_max for c in CORNELL_LE],
                                    strength=le_max, lecture=lecture_lambert(CORNELL_RHO["light"]))
    else:
        mats["light"] = gl.material("light-off", CORNELL_RHO["light"], lecture=lecture_lambert(CORNELL_RHO["light"]))
    material_of = {"left_wall": "red", "right_wall": "green", "light": "light"}
    children = []
    tris = 0
    for name, quads in CORNELL_QUADS_MM.items():
        m = TriMesh()
        for q in quads:
            p = [cornell_to_gltf(v) for v in q]
            m.flat_quad(*p)
        for a, b, c in m.tri:
            n = g.normalize(g.tri_normal(m.pos[a], m.pos[b], m.pos[c]))
            hint = CORNELL_NORMAL_HINT.get(name)
            if hint is not None:
                hint = (-hint[0], hint[1], -hint[2])  # the same 180-degree turn
                assert g.dot(n, hint) > 0.99, (name, n)
        tris += len(m.tri)
        mesh = gl.trimesh(name, m, mats[material_of.get(name, "white")])
        children.append(gl.node(name, mesh=mesh))
    cam = gl.camera_perspective("cornell-camera", CORNELL_YFOV, 1.0, znear=0.01, zfar=100.0)
    cam_pos = cornell_to_gltf(CORNELL_CAMERA_MM)
    children.append(gl.node("camera", camera=cam, translation=list(cam_pos)))
    light_quad = [cornell_to_gltf(v) for v in CORNELL_QUADS_MM["light"][0]]
    lx = abs(light_quad[0][0] - light_quad[1][0])
    lz = abs(light_quad[1][2] - light_quad[2][2])
    area = lx * lz
    info = {"triangles": tris, "camera": {"position": list(cam_pos), "yfov": CORNELL_YFOV, "aspect": 1.0},
            "albedo": {k: list(v) for k, v in CORNELL_RHO.items()}, "light_area_m2": area,
            "light_radiance": list(CORNELL_LE)}
    # Power of a Lambertian emitter of radiance L and area A: Phi = pi * A * L.
    phi = [PI * area * c for c in CORNELL_LE]
    info["area_light_power_W"] = phi
    if variant == "area":
        fname = "cornell-box.gltf"
        info["emissive_triangles"] = 2
    else:
        fname = "cornell-box-point.gltf"
        # A point light of intensity I emits Phi = 4 pi I: equal power means I = A L / 4.
        intensity = [area * c / 4.0 for c in CORNELL_LE]
        i_max = max(intensity)
        li = gl.light("ceiling-point", "point", [c / i_max for c in intensity], i_max)
        centre = (0.0, CORNELL_QUADS_MM["ceiling"][0][0][1] / 1000.0 - 0.05, -(227.0 + 332.0) / 2000.0)
        children.append(gl.node("point-light", light=li, translation=list(centre)))
        info.update({"point_light_position": list(centre), "point_light_intensity_W_sr": intensity,
                     "point_light_power_W": [4 * PI * c for c in intensity]})
        # Probe: the centre of the (switched-off) light quad, straight above the point light.
        # Direct (and discrete, k = 0) radiance there: (rho/pi) * I / d^2, cos = 1.
        q = (0.0, light_quad[0][1], centre[2])
        d = q[1] - centre[1]
        info["probe_light_quad_centre"] = {
            "point": list(q), "distance_m": d,
            "direct_radiance": [r / PI * i / (d * d) for r, i in zip(CORNELL_RHO["light"], intensity)],
            "image_uv": project(cam_pos, [0.0, 0.0, 0.0, 1.0], CORNELL_YFOV, 1.0, q)}
    root = gl.node("cornell_box", children=children)
    gl.scene("cornell", [root], scene_extras())
    write(out, fname, gl.gltf_embedded())
    EXPECTED[fname] = info


# ============================================================================ analytic spheres
def face_stats(m: TriMesh, center=(0.0, 0.0, 0.0)):
    """Plane distances h of the faces from the centre and the largest angle between a
    face's geometric normal and its vertex (shading) normals."""
    h_min, h_max, delta = float("inf"), 0.0, 0.0
    for a, b, c in m.tri:
        n = g.normalize(g.tri_normal(m.pos[a], m.pos[b], m.pos[c]))
        h = abs(g.dot(n, g.sub(m.pos[a], center)))
        h_min, h_max = min(h_min, h), max(h_max, h)
        for i in (a, b, c):
            delta = max(delta, math.acos(max(-1.0, min(1.0, g.dot(n, m.nrm[i])))))
    return h_min, h_max, delta


def furnace(out: str, rho: float, fname: str):
    level, radius, dist = 4, 1.0, 4.0
    gl = Gltf()
    mat = gl.material("lambert", (rho, rho, rho), lecture=lecture_lambert((rho, rho, rho)))
    m = g.icosphere(level, radius)
    sphere = gl.node("sphere", mesh=gl.trimesh("sphere", m, mat))
    yfov = PI / 4.0
    cam = gl.node("camera", camera=gl.camera_perspective("camera", yfov, 1.0), translation=[0.0, 0.0, dist])
    # Ia = 1 with Ka = rho: the lecture's ambient term is the unoccluded uniform
    # environment's answer, so the discrete model reads rho on the sphere as well.
    gl.scene("furnace", [sphere, cam], scene_extras(ia=(1.0, 1.0, 1.0), env=(1.0, 1.0, 1.0)))
    write(out, fname, gl.gltf_embedded())
    h_min, _, delta = face_stats(m)
    EXPECTED[fname] = {
        "sphere": {"center": [0, 0, 0], "radius": radius, "icosphere_level": level, "triangles": len(m.tri),
                   "inscribed_radius": h_min, "max_normal_deviation_rad": delta},
        "albedo": rho, "environment_radiance": 1.0,
        "camera": {"position": [0, 0, dist], "yfov": yfov, "aspect": 1.0},
        "sphere_angular_radius_rad": {"circumscribed": math.asin(radius / dist),
                                      "inscribed": math.asin(h_min / dist)},
        "expected": {"sphere": rho, "background": 1.0, "integrators": ["direct", "path", "discrete (Ia*Ka)"]},
        # Shading normals tilt the sampled hemisphere by up to delta below the face's
        # plane; the cosine-weighted share of that wedge is ~delta^2/4 (see README).
        "shading_normal_bias_bound": rho * delta * delta / 4.0,
    }


def sphere_inside(out: str):
    level, radius, rho, intensity = 5, 1.0, 0.5, PI
    gl = Gltf()
    mat = gl.material("lambert-0.5", (rho, rho, rho), lecture=lecture_lambert((rho, rho, rho)))
    m = g.icosphere(level, radius, inward=True)
    sphere = gl.node("sphere-inward", mesh=gl.trimesh("sphere-inward", m, mat))
    light = gl.node("centre-light", light=gl.light("centre", "point", (1, 1, 1), intensity), translation=[0, 0, 0])
    cam_pos = [0.0, 0.0, 0.5]
    cam = gl.node("camera", camera=gl.camera_perspective("camera", PI / 2.0, 1.0), translation=cam_pos)
    gl.scene("sphere-inside-point", [sphere, light, cam], scene_extras())
    fname = "sphere-inside-point.gltf"
    write(out, fname, gl.gltf_embedded())
    h_min, h_max, delta = face_stats(m)
    k = rho * intensity / (PI * radius * radius)  # direct radiance on the exact sphere
    EXPECTED[fname] = {
        "sphere": {"radius": radius, "icosphere_level": level, "triangles": len(m.tri), "inscribed_radius": h_min,
                   "max_normal_deviation_rad": delta, "normals": "inward, exact sphere normals at the vertices"},
        "albedo": rho, "point_light": {"position": [0, 0, 0], "intensity_W_sr": intensity},
        "camera": {"position": cam_pos, "yfov": PI / 2.0},
        "exact_sphere": {"direct": k, "path": k / (1 - rho), "discrete": k},
        # Flat faces: the distance to the light d lies in [h_min, R].
        "tessellated_bounds": {
            "direct_geometric_normal": [k * h_min / radius, k * radius * radius / (h_min * h_min)],
            "direct_shading_normal": [k, k * radius * radius / (h_min * h_min)],
            "path_geometric_normal": [k * h_min / radius / (1 - rho), k * radius ** 2 / h_min ** 2 / (1 - rho)],
        },
        "shading_normal_escape_bound": delta * delta / 4.0,
    }


def box_emissive(out: str):
    rho, le = 0.5, 0.5
    gl = Gltf()
    mat = gl.material("emitting-wall", (rho, rho, rho), emissive=(1.0, 1.0, 1.0), strength=le,
                      lecture=lecture_lambert((rho, rho, rho)))
    m = g.box_mesh((0, 0, 0), (1, 1, 1), inward=True)
    box = gl.node("room", mesh=gl.trimesh("room", m, mat))
    cam = gl.node("camera", camera=gl.camera_perspective("camera", PI / 2.0, 1.0), translation=[0.0, 0.0, 0.0])
    gl.scene("box-emissive", [box, cam], scene_extras())
    fname = "box-emissive.gltf"
    write(out, fname, gl.gltf_embedded())
    EXPECTED[fname] = {
        "albedo": rho, "emitted_radiance": le, "box": {"min": [-1, -1, -1], "max": [1, 1, 1], "triangles": 12},
        "camera": {"position": [0, 0, 0], "yfov": PI / 2.0},
        # L = Le * sum_{k<d} rho^k for max depth d (path segments, Mitsuba's count).
        "expected_by_max_depth": {str(d): le * sum(rho ** k for k in range(d)) for d in range(1, 9)},
        "expected_unbounded": le / (1 - rho),
    }


# ============================================================================ lecture point scenes
def lecture_point(out: str, phong: bool):
    gl = Gltf()
    s = 20.0
    rho_d_spec, rho_s = 0.5, 0.4
    km = rho_s * (s + 2.0) / (2.0 * PI)  # peak of the normalized lobe rho_s (s+2)/(2 pi) cos^s
    # Perceptual roughness of the Blinn-Phong exponent s for viewers that ignore extras:
    # alpha = sqrt(2/(s+2)) (Walter et al. 2007, eq. 14 inverse), roughness = sqrt(alpha).
    rough = math.sqrt(math.sqrt(2.0 / (s + 2.0)))

    def mat(name, rho, lobe=None):
        if not phong or lobe is None:
            return gl.material(name, rho, lecture=lecture_lambert(rho))
        rd = [c * rho_d_spec / max(rho) for c in rho]
        lec = {"Ka": rd, "Kd": [c / PI for c in rd], "Km": [km, km, km], "s": s, "lobe": lobe}
        return gl.material(name, rd, roughness=rough, lecture=lec)

    floor_m = mat("floor", (0.5, 0.5, 0.5))
    sphere_m = mat("sphere", (0.8, 0.3, 0.2), "half-vector")
    cube_m = mat("cube", (0.2, 0.5, 0.8), "mirror")
    floor = gl.node("floor", mesh=gl.trimesh("floor", g.floor_quad(8.0, 8.0), floor_m))
    sph = gl.node("sphere", mesh=gl.trimesh("sphere", g.icosphere(4, 0.5), sphere_m),
                  translation=[-0.6, 0.5, 0.0])
    cube = gl.node("cube", mesh=gl.trimesh("cube", g.box_mesh((0, 0, 0), (0.3, 0.3, 0.3)), cube_m),
                   translation=[0.7, 0.3, 0.2], rotation=g.quat_axis_angle((0, 1, 0), PI / 6))
    l1 = gl.node("warm-light", light=gl.light("warm", "point", (1.0, 0.8, 0.6), 4.0), translation=[-1.5, 2.5, 1.5])
    l2 = gl.node("cool-light", light=gl.light("cool", "point", (0.5, 0.7, 1.0), 3.0), translation=[2.0, 2.0, 1.0])
    eye, target = (0.0, 1.6, 4.0), (0.0, 0.3, 0.0)
    cam = gl.node("camera", camera=gl.camera_perspective("camera", 0.7, 1.0), translation=list(eye),
                  rotation=g.look_at(eye, target))
    gl.scene("lecture-point", [floor, sph, cube, l1, l2, cam], scene_extras())
    fname = "lecture-point-phong.gltf" if phong else "lecture-point.gltf"
    write(out, fname, gl.gltf_embedded())
    info = {"lights": [{"name": "warm", "position": [-1.5, 2.5, 1.5], "intensity_W_sr": [4.0, 3.2, 2.4]},
                       {"name": "cool", "position": [2.0, 2.0, 1.0], "intensity_W_sr": [1.5, 2.1, 3.0]}],
            "Ia": 0.0, "k": 0.0, "camera": {"position": list(eye), "target": list(target), "yfov": 0.7}}
    # A floor point in view that both lights reach unshadowed (checked in check_scenes.py).
    p = (0.0, 0.0, 1.5)
    e = [0.0, 0.0, 0.0]
    for li in info["lights"]:
        d = g.sub(li["position"], p)
        dist = g.length(d)
        cos = d[1] / dist
        e = [a + i * cos / (dist * dist) for a, i in zip(e, li["intensity_W_sr"])]
    info["floor_probe"] = {"point": list(p), "irradiance_W_m2": e,
                           "radiance": [0.5 / PI * c for c in e],
                           "image_uv": project(eye, g.look_at(eye, target), 0.7, 1.0, p),
                           "note": "floor point in view, unshadowed by sphere and cube; rho = 0.5; "
                                   "image_uv = (x, y) / (width, height), (0, 0) top-left"}
    if phong:
        info["phong"] = {"s": s, "Km": km, "rho_s": rho_s, "rho_d_max": rho_d_spec,
                         "sphere_lobe": "half-vector", "cube_lobe": "mirror", "roughnessFactor": rough}
        info["expected"] = "discrete differs from direct: see README (normalization of the lobe)"
    else:
        info["expected"] = "discrete == direct to float precision (point lights, k = 0, Kd = rho/pi, Km = 0)"
    EXPECTED[fname] = info


# ============================================================================ spherical lights
def projected_area_range(m: TriMesh, n_dirs=2000):
    """min / max over directions of the projected area 1/2 sum A_f |n_f . w| of a
    closed convex mesh (Fibonacci-sphere directions)."""
    faces = []
    for a, b, c in m.tri:
        nn = g.tri_normal(m.pos[a], m.pos[b], m.pos[c])
        faces.append(nn)  # |nn| = 2 A_f
    lo, hi = float("inf"), 0.0
    golden = PI * (3.0 - math.sqrt(5.0))
    for i in range(n_dirs):
        y = 1.0 - 2.0 * (i + 0.5) / n_dirs
        r = math.sqrt(1.0 - y * y)
        w = (r * math.cos(golden * i), y, r * math.sin(golden * i))
        pa = 0.25 * sum(abs(g.dot(nn, w)) for nn in faces)
        lo, hi = min(lo, pa), max(hi, pa)
    return lo, hi


SPHERE_LIGHT_I = 1.0  # W/sr
SPHERE_LIGHT_POS = (0.0, 1.0, 0.0)


def spherical_light(out: str, radius: float | None):
    gl = Gltf()
    floor_rho = 0.5
    floor_m = gl.material("floor", (floor_rho,) * 3, lecture=lecture_lambert((floor_rho,) * 3))
    floor = gl.node("floor", mesh=gl.trimesh("floor", g.floor_quad(10.0, 10.0), floor_m))
    eye, target = (0.0, 0.8, 2.5), (0.0, 0.0, 0.0)
    yfov = PI / 6.0
    cam = gl.node("camera", camera=gl.camera_perspective("camera", yfov, 1.0), translation=list(eye),
                  rotation=g.look_at(eye, target))
    info = {"floor_albedo": floor_rho, "light_center": list(SPHERE_LIGHT_POS), "intensity_W_sr": SPHERE_LIGHT_I,
            "camera": {"position": list(eye), "target": list(target), "yfov": yfov},
            "floor_radiance": "(rho/pi) * I * h / d^3, h = 1, d = |p - c|; 0.5/pi = 0.159155 below the light"}
    if radius is None:
        li = gl.node("point-light", light=gl.light("point", "point", (1, 1, 1), SPHERE_LIGHT_I),
                     translation=list(SPHERE_LIGHT_POS))
        nodes = [floor, li, cam]
        fname = "spherical-light-point.gltf"
        info["triangles_in_scene"] = 2
    else:
        m = g.icosphere(3, radius, SPHERE_LIGHT_POS)
        area = m.area()
        # A convex emitter of radiance L has intensity L * (projected area); its mean
        # projected area is area/4 (Cauchy), equal to pi r^2 for the exact sphere.
        le = SPHERE_LIGHT_I / (area / 4.0)
        lo, hi = projected_area_range(m)
        h_min, _, _ = face_stats(m, SPHERE_LIGHT_POS)
        # The polyhedron's solid angle lies between those of its inscribed (h_min) and
        # circumscribed (r) spheres, all above every floor point's horizon, so its
        # irradiance lies between theirs: E / E_point in [(h/r)^2, 1] * pi r^2 L / I.
        scale = PI * radius * radius * le / SPHERE_LIGHT_I
        bound = [scale * (h_min / radius) ** 2, scale]
        mat = gl.material("emitter", (0.0, 0.0, 0.0), emissive=(1.0, 1.0, 1.0), strength=le,
                          lecture=lecture_lambert((0.0, 0.0, 0.0)))
        sph = gl.node("sphere-light", mesh=gl.trimesh("sphere-light", m, mat))
        nodes = [floor, sph, cam]
        fname = f"spherical-light-{radius:g}.gltf"
        info.update({"radius": radius, "icosphere_level": 3, "emitter_triangles": len(m.tri),
                     "triangles_in_scene": len(m.tri) + 2, "mesh_area_m2": area,
                     "radiance": le, "radiance_exact_sphere": SPHERE_LIGHT_I / (PI * radius * radius),
                     "intensity_relative_range": [lo * le / SPHERE_LIGHT_I, hi * le / SPHERE_LIGHT_I],
                     "inscribed_radius": h_min, "floor_irradiance_ratio_bound": bound})
    gl.scene(fname[:-5], nodes, scene_extras())
    write(out, fname, gl.gltf_embedded())
    EXPECTED[fname] = info


# ============================================================================ feature scenes
def stage(gl: Gltf, eye=(0.0, 2.0, 5.0), target=(0.0, 0.3, 0.0), yfov=0.8, floor=True, light=True, camera=True):
    """Common floor, directional light and camera; returns root node ids."""
    nodes = []
    if floor:
        fm = gl.material("floor-grey", (0.5, 0.5, 0.5))
        nodes.append(gl.node("floor", mesh=gl.trimesh("floor", g.floor_quad(8.0, 8.0), fm)))
    if light:
        li = gl.light("sun", "directional", (1.0, 1.0, 1.0), 2.0)
        nodes.append(gl.node("sun", light=li, rotation=g.look_at((0, 0, 0), (-0.3, -1.0, -0.5))))
    if camera:
        cam = gl.camera_perspective("camera", yfov, 1.0)
        nodes.append(gl.node("camera", camera=cam, translation=list(eye), rotation=g.look_at(eye, target)))
    return nodes


def feature_instancing(out: str):
    gl = Gltf()
    mat = gl.material("orange", (0.8, 0.4, 0.1))
    cube = gl.trimesh("cube", g.box_mesh((0, 0, 0), (0.25, 0.25, 0.25)), mat)
    q45 = g.quat_axis_angle((0, 1, 0), PI / 4)
    q30 = g.quat_axis_angle((0, 1, 0), PI / 6)
    # Each instance: (name, parent chain of row-major matrices) for the expected answers.
    a = gl.node("inst-trs-a", mesh=cube, translation=[-1.5, 0.25, 0.0])
    b = gl.node("inst-trs-b", mesh=cube, translation=[-0.5, 0.5, 0.0], rotation=q45, scale=[1.0, 2.0, 1.0])
    m_group = g.mat_trs((1.0, 0.0, 0.0), g.quat_axis_angle((0, 1, 0), PI / 2))
    m_child = g.mat_trs((0.0, 0.25, -0.5))
    c = gl.node("inst-nested-trs", mesh=cube, translation=[0.0, 0.125, 0.5], scale=[0.5, 0.5, 0.5])
    d = gl.node("inst-nested-matrix", mesh=cube, matrix=g.mat_column_major(m_child))
    group = gl.node("group-matrix", matrix=g.mat_column_major(m_group), children=[c, d])
    e = gl.node("inst-deep", mesh=cube, translation=[0.5, 0.25, 0.0])
    inner = gl.node("group-inner", rotation=q30, children=[e])
    outer = gl.node("group-trs", translation=[0.0, 0.0, -1.5], children=[inner])
    nodes = [a, b, group, outer] + stage(gl)
    gl.scene("instancing", nodes, scene_extras())
    fname = "feature-instancing.gltf"
    write(out, fname, gl.gltf_embedded())
    worlds = {
        "inst-trs-a": g.mat_trs((-1.5, 0.25, 0.0)),
        "inst-trs-b": g.mat_trs((-0.5, 0.5, 0.0), q45, (1.0, 2.0, 1.0)),
        "inst-nested-trs": g.mat_mul(m_group, g.mat_trs((0.0, 0.125, 0.5), s=(0.5, 0.5, 0.5))),
        "inst-nested-matrix": g.mat_mul(m_group, m_child),
        "inst-deep": g.mat_mul(g.mat_mul(g.mat_trs((0.0, 0.0, -1.5)), g.mat_trs(r=q30)),
                               g.mat_trs((0.5, 0.25, 0.0))),
    }
    EXPECTED[fname] = {"mesh": "cube (12 triangles, half size 0.25)", "instances": len(worlds),
                       "triangles_unique": 12 + 2, "triangles_in_scene": 12 * len(worlds) + 2,
                       "instance_world_centres": {k: [round(c, 12) + 0.0 for c in g.mat_point(m, (0, 0, 0))]
                                                  for k, m in worlds.items()}}


def wedge_mesh() -> TriMesh:
    """Asymmetric closed triangular prism (flat normals, outward)."""
    m = TriMesh()
    p = [(0, 0, 0.3), (0.6, 0, 0.3), (0, 0.4, 0.3), (0, 0, -0.3), (0.6, 0, -0.3), (0, 0.4, -0.3)]
    def tri(a, b, c):
        n = g.tri_normal(p[a], p[b], p[c])
        m.tri.append((m.vertex(p[a], n), m.vertex(p[b], n), m.vertex(p[c], n)))
    tri(0, 1, 2)
    tri(3, 5, 4)
    for a, b, c, d in ((0, 3, 4, 1), (0, 2, 5, 3), (1, 4, 5, 2)):
        tri(a, b, c)
        tri(a, c, d)
    m.check_winding("wedge")
    # Outward check: every face normal points away from the centroid.
    cen = (0.2, 0.4 / 3, 0.0)
    for a, _, _ in m.tri:
        assert g.dot(m.nrm[a], g.sub(m.pos[a], cen)) > 0
    return m


def feature_negative_scale(out: str):
    gl = Gltf()
    mat = gl.material("teal", (0.1, 0.6, 0.6))
    wedge = gl.trimesh("wedge", wedge_mesh(), mat)
    cases = [
        ("original", [-2.0, 0.0, 0.0], [1.0, 1.0, 1.0]),
        ("mirror-x", [-0.8, 0.0, 0.0], [-1.0, 1.0, 1.0]),
        ("mirror-xyz", [0.4, 0.4, 0.0], [-1.0, -1.0, -1.0]),
        ("double-negative-xy", [1.0, 0.4, 0.0], [-1.0, -1.0, 1.0]),
    ]
    nodes, dets = [], {}
    for name, t, s in cases:
        nodes.append(gl.node(name, mesh=wedge, translation=t, scale=s))
        dets[name] = s[0] * s[1] * s[2]
    m = g.mat_trs((2.0, 0.0, 0.0), g.quat_axis_angle((0, 1, 0), PI / 2), (1.0, 1.0, -1.0))
    nodes.append(gl.node("mirror-z-matrix", mesh=wedge, matrix=g.mat_column_major(m)))
    dets["mirror-z-matrix"] = g.mat_det3(m)
    child = gl.node("nested-child-mirror-y", mesh=wedge, scale=[1.0, -1.0, 1.0], translation=[0.0, 0.4, 0.0])
    nodes.append(gl.node("nested-parent-mirror-x", translation=[0.0, 0.0, 1.5], scale=[-1.0, 1.0, 1.0],
                         children=[child]))
    dets["nested-child-mirror-y"] = 1.0
    nodes += stage(gl)
    gl.scene("negative-scale", nodes, scene_extras())
    fname = "feature-negative-scale.gltf"
    write(out, fname, gl.gltf_embedded())
    EXPECTED[fname] = {"mesh": "wedge (closed prism, 8 triangles, outward normals)",
                       "world_determinant_sign": {k: (1 if v > 0 else -1) for k, v in dets.items()},
                       "expected": "after loading, every triangle's winding normal agrees with its shading "
                                   "normal and points out of its wedge, for every instance",
                       "triangles_in_scene": 8 * len(dets) + 2}


def feature_strip_fan(out: str):
    gl = Gltf()
    mat = gl.material("violet", (0.5, 0.3, 0.8))
    nodes = []
    # TRIANGLE_STRIP, non-indexed: a 1.0 x 0.6 ribbon of 4 triangles facing +Z.
    # glTF strip triangle i = (v_i, v_{i+1+i%2}, v_{i+2-i%2}); vertices alternate top, bottom.
    strip = []
    for i in range(3):
        x = -2.5 + 0.5 * i
        strip += [(x, 1.0, 0.0), (x, 0.4, 0.0)]
    pos = gl.accessor(strip, g.FLOAT, "VEC3", minmax=True)
    nrm = gl.accessor([(0.0, 0.0, 1.0)] * len(strip), g.FLOAT, "VEC3")
    mesh = gl.mesh("strip", [{"attributes": {"POSITION": pos, "NORMAL": nrm}, "mode": g.TRIANGLE_STRIP,
                              "material": mat}])
    nodes.append(gl.node("strip", mesh=mesh))
    # TRIANGLE_FAN, u16-indexed: a regular hexagon of circumradius 0.3 (6 triangles).
    fan = [(-1.0, 0.7, 0.0)] + [(-1.0 + 0.3 * math.cos(k * PI / 3), 0.7 + 0.3 * math.sin(k * PI / 3), 0.0)
                                for k in range(6)]
    pos = gl.accessor(fan, g.FLOAT, "VEC3", minmax=True)
    nrm = gl.accessor([(0.0, 0.0, 1.0)] * len(fan), g.FLOAT, "VEC3")
    idx = gl.accessor([0, 1, 2, 3, 4, 5, 6, 1], g.UNSIGNED_SHORT, "SCALAR", g.ELEMENT_ARRAY_BUFFER)
    mesh = gl.mesh("fan", [{"attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": idx,
                            "mode": g.TRIANGLE_FAN, "material": mat}])
    nodes.append(gl.node("fan", mesh=mesh))
    # TRIANGLES, non-indexed, no NORMAL (flat shading): two triangles forming a 0.6 x 0.6 square.
    sq = [(0.0, 0.4, 0.0), (0.6, 0.4, 0.0), (0.6, 1.0, 0.0), (0.0, 0.4, 0.0), (0.6, 1.0, 0.0), (0.0, 1.0, 0.0)]
    sq = [(x - 0.3, y, z) for x, y, z in sq]
    pos = gl.accessor(sq, g.FLOAT, "VEC3", minmax=True)
    mesh = gl.mesh("triangles-non-indexed", [{"attributes": {"POSITION": pos}, "mode": g.TRIANGLES,
                                              "material": mat}])
    nodes.append(gl.node("triangles-non-indexed", mesh=mesh))
    # TRIANGLES, u8-indexed: the same square, plus one degenerate triangle (repeated index)
    # that a loader must drop and count.
    quad = [(1.0, 0.4, 0.0), (1.6, 0.4, 0.0), (1.6, 1.0, 0.0), (1.0, 1.0, 0.0)]
    pos = gl.accessor(quad, g.FLOAT, "VEC3", minmax=True)
    nrm = gl.accessor([(0.0, 0.0, 1.0)] * 4, g.FLOAT, "VEC3")
    idx = gl.accessor([0, 1, 2, 0, 2, 3, 2, 2, 3], g.UNSIGNED_BYTE, "SCALAR", g.ELEMENT_ARRAY_BUFFER)
    mesh = gl.mesh("triangles-u8", [{"attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": idx,
                                     "mode": g.TRIANGLES, "material": mat}])
    nodes.append(gl.node("triangles-u8", mesh=mesh))
    # TRIANGLES, u32-indexed: the same square at x = 2.
    quad = [(2.0, 0.4, 0.0), (2.6, 0.4, 0.0), (2.6, 1.0, 0.0), (2.0, 1.0, 0.0)]
    pos = gl.accessor(quad, g.FLOAT, "VEC3", minmax=True)
    nrm = gl.accessor([(0.0, 0.0, 1.0)] * 4, g.FLOAT, "VEC3")
    idx = gl.accessor([0, 1, 2, 0, 2, 3], g.UNSIGNED_INT, "SCALAR", g.ELEMENT_ARRAY_BUFFER)
    mesh = gl.mesh("triangles-u32", [{"attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": idx,
                                      "mode": g.TRIANGLES, "material": mat}])
    nodes.append(gl.node("triangles-u32", mesh=mesh))
    nodes += stage(gl, eye=(0.0, 0.7, 4.0), target=(0.0, 0.7, 0.0), yfov=0.9, floor=False)
    gl.scene("strip-fan", nodes, scene_extras())
    fname = "feature-strip-fan.gltf"
    write(out, fname, gl.gltf_embedded())
    hexa = 1.5 * math.sqrt(3.0) * 0.3 ** 2
    EXPECTED[fname] = {"triangles": {"strip": 4, "fan": 6, "triangles-non-indexed": 2, "triangles-u8": 2,
                                     "triangles-u32": 2},
                       "degenerate_dropped": 1, "triangles_total_after_drop": 16,
                       "areas_m2": {"strip": 0.6, "fan": hexa, "triangles-non-indexed": 0.36,
                                    "triangles-u8": 0.36, "triangles-u32": 0.36},
                       "all_face": "+Z (towards the camera)", "normals_absent": ["triangles-non-indexed"]}


def feature_sparse(out: str, no_view: bool):
    gl = Gltf()
    mat = gl.material("sand", (0.8, 0.7, 0.5))
    n = 8
    grid = g.grid_mesh(n, n, 2.0, 2.0)
    # Sparse displacement: the centre vertex up 0.5, its 8 neighbours up 0.25.
    disp = {}
    c = n // 2
    for dj in (-1, 0, 1):
        for di in (-1, 0, 1):
            i = (c + dj) * (n + 1) + (c + di)
            x, _, z = grid.pos[i]
            disp[i] = (x, 0.5 if (di, dj) == (0, 0) else 0.25, z)
    sparse_idx = sorted(disp)
    final = [disp.get(i, p) for i, p in enumerate(grid.pos)]
    mn, mx = Gltf._minmax(final, g.FLOAT)
    if no_view:
        # No bufferView: the base is all zeros (spec 3.6.2.3), the sparse part sets y only
        # where displaced; x and z of all others are 0, so use a tiny 3-vertex triangle.
        tri_pos = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)]
        iv2 = gl.view(Gltf.pack([1, 2], g.UNSIGNED_BYTE))
        vv2 = gl.view(Gltf.pack([tri_pos[1], tri_pos[2]], g.FLOAT))
        mn2, mx2 = Gltf._minmax(tri_pos, g.FLOAT)
        acc = {"componentType": g.FLOAT, "count": 3, "type": "VEC3", "min": mn2, "max": mx2,
               "sparse": {"count": 2, "indices": {"bufferView": iv2, "componentType": g.UNSIGNED_BYTE},
                          "values": {"bufferView": vv2}}}
        pos = gl._list("accessors", acc)
        mesh = gl.mesh("sparse-no-view", [{"attributes": {"POSITION": pos}, "mode": g.TRIANGLES, "material": mat}])
        nodes = [gl.node("sparse-no-view", mesh=mesh, translation=[-0.5, 0.2, 0.0])]
        nodes += stage(gl, eye=(0.0, 0.7, 3.0), target=(0.0, 0.5, 0.0), yfov=0.8)
        fname = "feature-sparse-no-view.gltf"
        info = {"triangle": [list(p) for p in tri_pos], "translation": [-0.5, 0.2, 0.0],
                "expected": "triangle (0,0,0) (1,0,0) (0,1,0) in mesh space; area 0.5; facing +Z",
                "triangles_in_scene": 3}
    else:
        base = gl.view(Gltf.pack(grid.pos, g.FLOAT), g.ARRAY_BUFFER)
        iv = gl.view(Gltf.pack(sparse_idx, g.UNSIGNED_BYTE))
        vv = gl.view(Gltf.pack([disp[i] for i in sparse_idx], g.FLOAT))
        acc = {"bufferView": base, "componentType": g.FLOAT, "count": len(grid.pos), "type": "VEC3",
               "min": mn, "max": mx,
               "sparse": {"count": len(sparse_idx), "indices": {"bufferView": iv, "componentType": g.UNSIGNED_BYTE},
                          "values": {"bufferView": vv}}}
        pos = gl._list("accessors", acc)
        idx = gl.indices([i for t in grid.tri for i in t])
        mesh = gl.mesh("bump", [{"attributes": {"POSITION": pos}, "indices": idx, "mode": g.TRIANGLES,
                                 "material": mat}])
        nodes = [gl.node("bump", mesh=mesh)]
        nodes += stage(gl, eye=(0.0, 2.0, 3.5), target=(0.0, 0.0, 0.0), yfov=0.8, floor=False)
        fname = "feature-sparse.gltf"
        info = {"grid": f"{n + 1}x{n + 1} vertices on y = 0, 2 m x 2 m, no NORMAL (flat shading)",
                "displaced_vertex_indices": sparse_idx,
                "displaced_y": {str(i): disp[i][1] for i in sparse_idx},
                "bounds_min": mn, "bounds_max": mx, "triangles_in_scene": 2 * n * n}
    gl.scene(fname[:-5], nodes, scene_extras())
    write(out, fname, gl.gltf_embedded())
    EXPECTED[fname] = info


def checker_png(size=4, alpha=False):
    """size x size texels, row 0 at the top (glTF uv (0,0) = the image's top-left corner).
    RGB: texel (0,0) red; elsewhere white where (row+col) even, sRGB grey 188 where odd.
    RGBA (alpha=True): orange, alpha 255 where (row+col) even, 0 where odd."""
    rows = []
    for r in range(size):
        row = bytearray()
        for c in range(size):
            if alpha:
                row += bytes((255, 160, 0, 255 if (r + c) % 2 == 0 else 0))
            elif (r, c) == (0, 0):
                row += bytes((255, 0, 0))
            else:
                row += bytes((255, 255, 255)) if (r + c) % 2 == 0 else bytes((188, 188, 188))
        rows.append(bytes(row))
    return g.png_bytes(size, size, rows, 6 if alpha else 2)


def textured_quad(gl: Gltf, name: str, x: float, uv_lo: float, uv_hi: float, material: int,
                  uv_u16=False, colors=None, with_uv=True) -> int:
    p = [(x - 0.4, 0.2, 0.0), (x + 0.4, 0.2, 0.0), (x + 0.4, 1.0, 0.0), (x - 0.4, 1.0, 0.0)]
    uv = [(uv_lo, uv_hi), (uv_hi, uv_hi), (uv_hi, uv_lo), (uv_lo, uv_lo)]
    attrs = {"POSITION": gl.accessor(p, g.FLOAT, "VEC3", minmax=True),
             "NORMAL": gl.accessor([(0.0, 0.0, 1.0)] * 4, g.FLOAT, "VEC3")}
    if not with_uv:
        pass
    elif uv_u16:
        attrs["TEXCOORD_0"] = gl.accessor([(round(u * 65535), round(v * 65535)) for u, v in uv],
                                          g.UNSIGNED_SHORT, "VEC2", normalized=True)
    else:
        attrs["TEXCOORD_0"] = gl.accessor(uv, g.FLOAT, "VEC2")
    if colors is not None:
        attrs["COLOR_0"] = gl.accessor(colors, g.UNSIGNED_BYTE, "VEC4", normalized=True)
    idx = gl.indices([0, 1, 2, 0, 2, 3])
    mesh = gl.mesh(name, [{"attributes": attrs, "indices": idx, "mode": g.TRIANGLES, "material": material}])
    return gl.node(name, mesh=mesh)


def feature_textured(out: str):
    gl = Gltf()
    gl.used.add("KHR_texture_transform")
    img = gl.image_png("checker-4x4", checker_png())
    s_rep = gl.sampler("nearest-repeat", wrap_s=g.REPEAT, wrap_t=g.REPEAT)
    s_mix = gl.sampler("nearest-mirror-clamp", wrap_s=g.MIRRORED_REPEAT, wrap_t=g.CLAMP_TO_EDGE)
    s_lin = gl.sampler("linear-clamp", mag=g.LINEAR, min_=g.LINEAR, wrap_s=g.CLAMP_TO_EDGE, wrap_t=g.CLAMP_TO_EDGE)
    t_rep = gl.texture("checker-repeat", img, s_rep)
    t_mix = gl.texture("checker-mirror-clamp", img, s_mix)
    t_lin = gl.texture("checker-linear", img, s_lin)
    m_rep = gl.material("repeat", (1, 1, 1), base_texture={"index": t_rep})
    m_mix = gl.material("mirror-clamp", (1, 1, 1), base_texture={"index": t_mix})
    xf = {"offset": [0.5, 0.0], "rotation": PI / 2, "scale": [2.0, 2.0]}
    m_xf = gl.material("texture-transform", (1, 1, 1), base_texture={
        "index": t_rep, "texCoord": 0, "extensions": {"KHR_texture_transform": xf}})
    m_col = gl.material("vertex-colour", (0.5, 0.5, 0.5))
    m_emi = gl.material("emissive-texture", (0.0, 0.0, 0.0), emissive=(1.0, 1.0, 1.0), strength=2.0,
                        emissiveTexture={"index": t_lin})
    nodes = [
        textured_quad(gl, "quad-repeat", -2.0, 0.0, 2.0, m_rep),
        textured_quad(gl, "quad-mirror-clamp", -1.0, -1.0, 2.0, m_mix),
        textured_quad(gl, "quad-transform-u16uv", 0.0, 0.0, 1.0, m_xf, uv_u16=True),
        textured_quad(gl, "quad-color0", 1.0, 0.0, 1.0, m_col,
                      colors=[(255, 0, 0, 255), (0, 255, 0, 255), (0, 0, 255, 255), (255, 255, 255, 255)], with_uv=False),
        textured_quad(gl, "quad-emissive-texture", 2.0, 0.0, 1.0, m_emi),
    ]
    nodes += stage(gl, eye=(0.0, 0.6, 4.0), target=(0.0, 0.6, 0.0), yfov=0.9)
    gl.scene("textured", nodes, scene_extras())
    fname = "feature-textured.gltf"
    write(out, fname, gl.gltf_embedded())
    EXPECTED[fname] = {
        "texture": "4x4 RGB PNG, sRGB: texel (row 0, col 0) = (255,0,0); (row+col) even = 255; odd = 188",
        "texel_linear": {"255": 1.0, "188": g.srgb_to_linear(188), "0": 0.0},
        "quads": {"quad-repeat": "uv 0..2, REPEAT/REPEAT, NEAREST: the 4x4 checker tiled 2x2",
                  "quad-mirror-clamp": "uv -1..2, S MIRRORED_REPEAT, T CLAMP_TO_EDGE",
                  "quad-transform-u16uv": "TEXCOORD_0 u16 normalized; KHR_texture_transform " + json.dumps(xf),
                  "quad-color0": "COLOR_0 u8 normalized RGBA (red, green, blue, white at the corners) x base 0.5",
                  "quad-emissive-texture": "emissiveTexture (LINEAR, CLAMP) x factor 1 x strength 2; base black"},
        "uv_convention": "uv (0,0) = top-left of the image; uv_lo at the quad's top edge",
    }


def feature_alpha_mask(out: str):
    gl = Gltf()
    img = gl.image_png("alpha-checker-4x4", checker_png(alpha=True))
    smp = gl.sampler("nearest-clamp", wrap_s=g.CLAMP_TO_EDGE, wrap_t=g.CLAMP_TO_EDGE)
    tex = gl.texture("alpha-checker", img, smp)
    card = gl.material("card-mask", (1, 1, 1), base_texture={"index": tex}, alphaMode="MASK",
                       alphaCutoff=0.5, doubleSided=True)
    back = gl.material("backdrop-blue", (0.1, 0.2, 0.8))
    card_node = textured_quad(gl, "card", 0.0, 0.0, 1.0, card)
    bm = TriMesh()
    bm.flat_quad((-1.0, 0.0, -0.5), (1.0, 0.0, -0.5), (1.0, 1.2, -0.5), (-1.0, 1.2, -0.5))
    back_node = gl.node("backdrop", mesh=gl.trimesh("backdrop", bm, back))
    nodes = [card_node, back_node] + stage(gl, eye=(0.0, 0.6, 3.0), target=(0.0, 0.6, 0.0), yfov=0.6)
    gl.scene("alpha-mask", nodes, scene_extras())
    fname = "feature-alpha-mask.gltf"
    write(out, fname, gl.gltf_embedded())
    EXPECTED[fname] = {
        "card": "quad x in [-0.4, 0.4], y in [0.2, 1.0], z = 0, uv 0..1 (uv (0,0) at the top-left corner)",
        "alpha": "4x4 cells; cell (row, col) opaque where (row+col) even, cut out where odd; cutoff 0.5",
        "backdrop": "blue quad at z = -0.5 seen through the cut-out cells",
        "probe": {"opaque": {"point": [-0.3, 0.9, 0.0], "cell": [0, 0]},
                  "cut_out": {"point": [-0.1, 0.9, 0.0], "cell": [0, 1],
                              "ray_from_camera_hits": "backdrop at z = -0.5"}}}


def feature_lights(out: str):
    gl = Gltf()
    down = g.quat_axis_angle((1, 0, 0), -PI / 2)  # local -Z -> world -Y
    sun_rot = g.quat_axis_angle((1, 0, 0), -PI / 3)  # local -Z -> (0, -sin 60, -cos 60)
    lights = [
        ("point-warm", "point", (1.0, 0.6, 0.3), 5.0, None, None, None, [-1.5, 1.5, 0.0], None),
        ("point-ranged", "point", (0.3, 1.0, 0.3), 5.0, 2.0, None, None, [1.5, 1.0, 1.5], None),
        ("spot-down", "spot", (1.0, 1.0, 1.0), 10.0, None, 0.2, 0.4, [1.5, 2.0, -1.5], down),
        ("sun", "directional", (0.6, 0.7, 1.0), 1.5, None, None, None, None, sun_rot),
    ]
    nodes = []
    for name, kind, col, inten, rng, inner, outer, t, r in lights:
        li = gl.light(name, kind, col, inten, rng, inner, outer)
        nodes.append(gl.node(name, light=li, translation=t, rotation=r))
    cm = gl.material("white-cube", (0.8, 0.8, 0.8))
    nodes.append(gl.node("cube", mesh=gl.trimesh("cube", g.box_mesh((0, 0.3, 0), (0.3, 0.3, 0.3)), cm)))
    nodes += stage(gl, eye=(0.0, 3.0, 5.0), target=(0.0, 0.0, 0.0), yfov=0.9, light=False)
    gl.scene("lights", nodes, scene_extras())
    fname = "feature-lights.gltf"
    write(out, fname, gl.gltf_embedded())
    sun_dir = g.quat_rotate(sun_rot, (0, 0, -1))
    EXPECTED[fname] = {
        "lights": {
            "point-warm": {"type": "point", "position": [-1.5, 1.5, 0.0], "intensity_W_sr": [5.0, 3.0, 1.5]},
            "point-ranged": {"type": "point", "position": [1.5, 1.0, 1.5], "intensity_W_sr": [1.5, 5.0, 1.5],
                             "range": 2.0},
            "spot-down": {"type": "spot", "position": [1.5, 2.0, -1.5], "direction": [0, -1, 0],
                          "intensity_W_sr": [10.0, 10.0, 10.0], "innerConeAngle": 0.2, "outerConeAngle": 0.4,
                          "floor_irradiance_below_W_m2": 10.0 / 4.0},
            "sun": {"type": "directional", "direction_of_travel": list(sun_dir), "irradiance_W_m2": [0.9, 1.05, 1.5],
                    "floor_irradiance_W_m2": [c * -sun_dir[1] for c in (0.9, 1.05, 1.5)]},
        },
        "floor_albedo": 0.5,
    }


def feature_cameras(out: str):
    gl = Gltf()
    nodes = []
    colours = [(0.8, 0.2, 0.2), (0.2, 0.8, 0.2), (0.2, 0.2, 0.8)]
    for i, col in enumerate(colours):
        m = gl.material(f"cube-{i}", col)
        nodes.append(gl.node(f"cube-{i}", mesh=gl.trimesh(f"cube-{i}", g.box_mesh((0, 0, 0), (0.25,) * 3), m),
                             translation=[-1.0 + i, 0.25, 0.0]))
    persp = gl.camera_perspective("persp", 0.7, 1.5, znear=0.1, zfar=100.0)
    ortho = gl.camera_orthographic("ortho", 1.5, 1.0, znear=0.01, zfar=50.0)
    inf = gl.camera_perspective("persp-infinite", 0.9, None, znear=0.05, zfar=None)
    eye = (0.0, 1.0, 5.0)
    nodes.append(gl.node("persp-node", camera=persp, translation=list(eye), rotation=g.look_at(eye, (0, 0.25, 0))))
    down = g.quat_axis_angle((1, 0, 0), -PI / 2)
    ortho_node = gl.node("ortho-node", camera=ortho, rotation=down)
    nodes.append(gl.node("ortho-rig", translation=[0.0, 3.0, 0.0], children=[ortho_node]))
    eye2 = (4.0, 1.0, 0.0)
    nodes.append(gl.node("persp-infinite-node", camera=inf, translation=list(eye2),
                         rotation=g.look_at(eye2, (0, 0.25, 0))))
    nodes += stage(gl, camera=False)  # floor + sun; the three cameras are above
    gl.scene("cameras", nodes, scene_extras())
    fname = "feature-cameras.gltf"
    write(out, fname, gl.gltf_embedded())
    EXPECTED[fname] = {
        "cameras": {
            "persp": {"index": 0, "type": "perspective", "yfov": 0.7, "aspectRatio": 1.5, "znear": 0.1,
                      "zfar": 100.0, "position": list(eye), "looks_at": [0, 0.25, 0]},
            "ortho": {"index": 1, "type": "orthographic", "xmag": 1.5, "ymag": 1.0, "znear": 0.01, "zfar": 50.0,
                      "position": [0, 3, 0], "direction": [0, -1, 0], "up": [0, 0, -1],
                      "note": "child of node ortho-rig (translation), rotation on the child"},
            "persp-infinite": {"index": 2, "type": "perspective", "yfov": 0.9, "aspectRatio": None,
                               "znear": 0.05, "zfar": None, "position": list(eye2), "looks_at": [0, 0.25, 0]},
        },
        "default_camera": "the first camera node in the scene: persp",
    }


def feature_points_lines(out: str):
    gl = Gltf()
    mat = gl.material("grey", (0.7, 0.7, 0.7))
    cube = g.box_mesh((0, 0.3, 0), (0.3, 0.3, 0.3))
    tri_prim = gl.primitive(cube, mat)
    pts = [(x, y, z) for x in (-0.6, 0.6) for y in (0.0, 0.6) for z in (-0.6, 0.6)]
    p_acc = gl.accessor(pts, g.FLOAT, "VEC3", minmax=True)
    l_idx = gl.accessor([0, 1, 2, 3, 4, 5, 6, 7], g.UNSIGNED_SHORT, "SCALAR", g.ELEMENT_ARRAY_BUFFER)
    mixed = gl.mesh("mixed", [tri_prim, {"attributes": {"POSITION": p_acc}, "mode": g.POINTS, "material": mat},
                              {"attributes": {"POSITION": p_acc}, "indices": l_idx, "mode": g.LINES,
                               "material": mat}])
    ring = [(1.5 + 0.4 * math.cos(k * PI / 4), 0.5, 0.4 * math.sin(k * PI / 4)) for k in range(8)]
    r_acc = gl.accessor(ring, g.FLOAT, "VEC3", minmax=True)
    wire = gl.mesh("wire", [{"attributes": {"POSITION": r_acc}, "mode": g.LINE_STRIP, "material": mat},
                            {"attributes": {"POSITION": r_acc}, "mode": g.LINE_LOOP, "material": mat}])
    nodes = [gl.node("mixed", mesh=mixed), gl.node("wire", mesh=wire)] + stage(gl)
    gl.scene("points-lines", nodes, scene_extras())
    fname = "feature-points-lines.gltf"
    write(out, fname, gl.gltf_embedded())
    EXPECTED[fname] = {"skipped_primitives": {"mixed": ["POINTS", "LINES"], "wire": ["LINE_STRIP", "LINE_LOOP"]},
                       "expected": "warnings naming meshes 'mixed' and 'wire'; the triangles still load",
                       "triangles_in_scene": 12 + 2}


def feature_multi_scene(out: str):
    gl = Gltf()
    mat = gl.material("red", (0.8, 0.1, 0.1))
    cube = gl.trimesh("cube", g.box_mesh((0, 0.25, 0), (0.25, 0.25, 0.25)), mat)
    c1 = gl.node("cube-left", mesh=cube, translation=[-0.5, 0.0, 0.0])
    c2 = gl.node("cube-right", mesh=cube, translation=[0.5, 0.0, 0.0])
    st = stage(gl)
    gl.scene("one-cube", [c1] + st, scene_extras(), default=False)
    gl.scene("two-cubes", [c1, c2] + st, scene_extras(), default=True)
    fname = "feature-multi-scene.gltf"
    write(out, fname, gl.gltf_embedded())
    EXPECTED[fname] = {"scenes": {"one-cube": {"index": 0, "triangles": 14}, "two-cubes": {"index": 1, "triangles": 26}},
                       "default_scene": 1}


def feature_binary(out: str):
    """GLB: interleaved POSITION/NORMAL (byteStride 24) and a PNG image in a bufferView."""
    gl = Gltf()
    img = gl.image_png("checker-in-glb", checker_png(), embed_in_buffer=True)
    tex = gl.texture("checker", img, gl.sampler("nearest-repeat"))
    m_tex = gl.material("checker", (1, 1, 1), base_texture={"index": tex})
    m_cube = gl.material("green", (0.2, 0.7, 0.3))
    cube = g.box_mesh((0, 0, 0), (0.3, 0.3, 0.3))
    inter = []
    for p, n in zip(cube.pos, cube.nrm):
        inter += [*p, *n]
    bv = gl.view(Gltf.pack(inter, g.FLOAT), g.ARRAY_BUFFER, stride=24)
    mn, mx = Gltf._minmax(cube.pos, g.FLOAT)
    pos = gl._list("accessors", {"bufferView": bv, "byteOffset": 0, "componentType": g.FLOAT,
                                 "count": len(cube.pos), "type": "VEC3", "min": mn, "max": mx})
    nrm = gl._list("accessors", {"bufferView": bv, "byteOffset": 12, "componentType": g.FLOAT,
                                 "count": len(cube.pos), "type": "VEC3"})
    idx = gl.indices([i for t in cube.tri for i in t])
    cube_mesh = gl.mesh("cube-interleaved", [{"attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": idx,
                                              "mode": g.TRIANGLES, "material": m_cube}])
    floor = gl.trimesh("floor-textured", g.floor_quad(4.0, 4.0), m_tex, uv=True)
    li = gl.light("lamp", "point", (1.0, 1.0, 1.0), 8.0)
    nodes = [gl.node("cube", mesh=cube_mesh, translation=[0.0, 0.3, 0.0]), gl.node("floor", mesh=floor),
             gl.node("lamp", light=li, translation=[1.0, 2.0, 1.0])]
    nodes += stage(gl, floor=False, light=False)
    gl.scene("binary", nodes, scene_extras())
    fname = "feature-binary.glb"
    write(out, fname, gl.glb())
    EXPECTED[fname] = {"triangles_in_scene": 14, "interleaved_stride": 24, "image_in_bufferView": True,
                       "lights": {"lamp": {"type": "point", "position": [1, 2, 1], "intensity_W_sr": 8.0}}}


def feature_external_bin(out: str):
    gl = Gltf()
    mat = gl.material("blue", (0.2, 0.3, 0.8))
    sph = gl.node("sphere", mesh=gl.trimesh("sphere", g.icosphere(2, 0.4), mat),
                  translation=[0.0, 0.4, 0.0])
    nodes = [sph] + stage(gl)
    gl.scene("external-bin", nodes, scene_extras())
    js, bn = gl.gltf_external("feature-external-bin.bin")
    write(out, "feature-external-bin.gltf", js)
    write(out, "feature-external-bin.bin", bn)
    EXPECTED["feature-external-bin.gltf"] = {"buffer_uri": "feature-external-bin.bin", "buffer_bytes": len(bn),
                                             "triangles_in_scene": 320 + 2}


# ============================================================================ main
def generate(out: str):
    os.makedirs(out, exist_ok=True)
    EXPECTED.clear()
    check_cornell_against_usda()
    cornell(out, "area")
    cornell(out, "point")
    furnace(out, 0.8, "furnace.gltf")
    furnace(out, 1.0, "furnace-white.gltf")
    sphere_inside(out)
    box_emissive(out)
    lecture_point(out, phong=False)
    lecture_point(out, phong=True)
    for r in (0.2, 0.05, 0.0125):
        spherical_light(out, r)
    spherical_light(out, None)
    feature_instancing(out)
    feature_negative_scale(out)
    feature_strip_fan(out)
    feature_sparse(out, no_view=False)
    feature_sparse(out, no_view=True)
    feature_textured(out)
    feature_alpha_mask(out)
    feature_lights(out)
    feature_cameras(out)
    feature_points_lines(out)
    feature_multi_scene(out)
    feature_binary(out)
    feature_external_bin(out)
    doc = {"_comment": "Known answers of the generated scenes (scenes/generate.py); see scenes/README.md.",
           **{k: EXPECTED[k] for k in sorted(EXPECTED)}}
    write(out, "expected.json", (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode("ascii"))
    return sorted(EXPECTED) + ["expected.json", "feature-external-bin.bin"]


def main() -> int:
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=here, help="output folder (default: next to this script)")
    ap.add_argument("--check", action="store_true", help="regenerate into a temp dir and compare with --out")
    args = ap.parse_args()
    if not args.check:
        files = generate(args.out)
        print(f"wrote {len(files)} files to {args.out}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        files = generate(tmp)
        bad = [f for f in files if not os.path.exists(os.path.join(args.out, f))
               or not filecmp.cmp(os.path.join(tmp, f), os.path.join(args.out, f), shallow=False)]
    if bad:
        print("out of date (run python3 scenes/generate.py): " + ", ".join(bad), file=sys.stderr)
        return 1
    print(f"{len(files)} generated files match {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
