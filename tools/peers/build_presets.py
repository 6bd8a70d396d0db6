#!/usr/bin/env python3
"""BVH build time and closest-hit rays/s of `render` per preset, next to Embree's build.

    export CARGO_TARGET_DIR=/work/target-build
    cargo build --release -p render
    python3 tools/peers/build_presets.py --render $CARGO_TARGET_DIR/release/render \\
        [--presets fastest,medium] [--meshes bunny,sphere-1m] [--repeat 3] [--embree]

For every (mesh, preset): the best of --repeat `render info --json --preset P`
build_seconds, then the best of --repeat `render rays --threads 1` rays_per_s on
each ray set of `/work/peers-out/rays/<mesh>.<set>.rays` (written by
`../shared/peers/embree_rays.py run`), then `embree_rays.py check` of the last
hits. With --embree, Embree's build time (`embree_rays.py run`, best of 2) is
taken right before each mesh's rows, so both are read at the same load. Every row
carries the 1-minute load average (`/proc/loadavg`) at the time it was taken:
the machine is shared, compare rows only at similar load.
"""
import argparse
import json
import os
import subprocess
import sys

MESHES = {
    "bunny": "/work/shared/assets/gltf/stanford/bunny.glb",
    "sphere-1m": "/work/peers-out/sphere-1m.glb",
}
RAYS = "/work/peers-out/rays"
PEERS_PY = "/work/peers-venv/bin/python"
EMBREE = "/work/shared/peers/embree_rays.py"


def load():
    with open("/proc/loadavg") as f:
        return float(f.read().split()[0])


def run(cmd, env=None):
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if r.returncode != 0 and "check" not in cmd:
        sys.stderr.write(r.stderr)
        raise SystemExit(f"failed ({r.returncode}): {' '.join(cmd)}")
    return r


def last_json(text):
    for line in reversed(text.splitlines()):
        line = line.strip()
        if line.startswith("{"):
            return json.loads(line)
    raise SystemExit("no JSON line in output")


def embree_build(mesh, path):
    best = None
    for _ in range(2):
        r = run([PEERS_PY, EMBREE, "run", "--mesh", path, "--out", f"/tmp/embree-build-{mesh}",
                 "--random", "1024", "--width", "32", "--height", "32"])
        b = last_json(r.stdout)["build_s"]
        best = b if best is None else min(best, b)
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--render", required=True)
    ap.add_argument("--presets", default="fastest,very-fast,fast,medium,slow,very-slow")
    ap.add_argument("--meshes", default="bunny,sphere-1m")
    ap.add_argument("--sets", default="primary,random")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--embree", action="store_true")
    a = ap.parse_args()
    rows = []
    for mesh in a.meshes.split(","):
        path = MESHES[mesh]
        eb = None
        if a.embree:
            eb = embree_build(mesh, path)
            print(json.dumps({"mesh": mesh, "engine": "embree", "build_s": eb, "load": load()}), flush=True)
        for preset in a.presets.split(","):
            l0 = load()
            build = min(last_json(run([a.render, "info", path, "--json", "--preset", preset]).stdout)["build_seconds"]
                        for _ in range(a.repeat))
            row = {"mesh": mesh, "preset": preset, "build_s": round(build, 4), "embree_build_s": eb}
            for s in a.sets.split(","):
                rays = f"{RAYS}/{mesh}.{s}.rays"
                hits = f"/tmp/build-presets.{mesh}.{s}.hits"
                best = 0.0
                for _ in range(a.repeat):
                    j = last_json(run([a.render, "rays", path, "--rays", rays, "--hits", hits,
                                       "--threads", "1", "--preset", preset]).stdout)
                    best = max(best, j["rays_per_s"])
                chk = run([PEERS_PY, EMBREE, "check", f"{RAYS}/{mesh}.{s}.hits", hits, "--rays", rays])
                row[f"{s}_mrays"] = round(best / 1e6, 3)
                row[f"{s}_check"] = "ok" if chk.returncode == 0 else "FAIL"
            row["load"] = [l0, load()]
            rows.append(row)
            print(json.dumps(row), flush=True)
    sets = a.sets.split(",")
    print("\n| mesh | preset | build s | Embree build s | " + " | ".join(f"{s} Mrays/s 1T" for s in sets) + " | load |")
    print("|---|---|---|---|" + "---|" * len(sets) + "---|")
    for r in rows:
        cells = " | ".join(f"{r[s + '_mrays']} {'' if r[s + '_check'] == 'ok' else '(check FAIL)'}".strip() for s in sets)
        eb = "" if r["embree_build_s"] is None else f"{r['embree_build_s']:.3f}"
        print(f"| {r['mesh']} | {r['preset']} | {r['build_s']:.3f} | {eb} | {cells} | {r['load'][0]:.1f}–{r['load'][1]:.1f} |")


if __name__ == "__main__":
    main()
