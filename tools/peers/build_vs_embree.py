#!/usr/bin/env python3
"""BVH build time, the project against Embree, in alternating rounds.

    /work/peers-venv/bin/python tools/peers/build_vs_embree.py --render BIN \\
        [--meshes bunny,sphere-1m] [--rounds 10] [--preset medium] [--mode alternate|warm|cold]

Each round builds every mesh once with each engine, back to back: the project
(`render info --json --preset P`, its `build_seconds`: the BVH build only, after
loading) and Embree 4.4 (`../shared/peers/embree_rays.py run` on the mesh with a
handful of rays, its `build_s`: robust flag on, timed from the commit to the
first query's return; a process of its own, as Embree's TBB workers keep
spinning after a build and would slow the project's build down in the same
process).
The machine is shared: alternating the engines within a round puts both under
the same load, and the table reports the best and the median of the rounds per
engine and their ratios (project / Embree: below 1 is faster). Every row also
gives the 1-minute load average before and after.

Fresh memory costs a lot on this VM (a page the process has not touched must
be backed by the host) and how much depends on what ran just before, so
`--mode` picks the memory state each build sees:
  alternate  the engines take turns (each build follows the other's process);
  warm       each engine's builds run back to back (its own freed pages reused);
  cold       before every build a process touches and frees 1.2 GB, then 2.5 s
             pass (what a build in a fresh process meets after other work).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

PEERS_PY = "/work/peers-venv/bin/python"
EMBREE = "/work/shared/peers/embree_rays.py"

MESHES = {
    "bunny": "/work/shared/assets/gltf/stanford/bunny.glb",
    "sphere-1m": "/work/peers-out/sphere-1m.glb",
}


def load():
    with open("/proc/loadavg") as f:
        return float(f.read().split()[0])


def ours(render, path, preset):
    r = subprocess.run([render, "info", path, "--json", "--preset", preset], capture_output=True, text=True)
    if r.returncode != 0:
        sys.stderr.write(r.stderr)
        raise SystemExit(f"render info failed on {path}")
    for line in reversed(r.stdout.splitlines()):
        if line.startswith("{"):
            return json.loads(line)["build_seconds"]
    raise SystemExit("no JSON line from render info")


def embree(name, path):
    r = subprocess.run([PEERS_PY, EMBREE, "run", "--mesh", path, "--out", f"/tmp/embree-build-{name}",
                        "--random", "1024", "--width", "32", "--height", "32", "--repeat", "1"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        sys.stderr.write(r.stderr)
        raise SystemExit(f"embree_rays.py run failed on {path}")
    for line in reversed(r.stdout.splitlines()):
        if line.strip().startswith("{"):
            return json.loads(line)["build_s"]
    raise SystemExit("no JSON line from embree_rays.py")


def churn():
    subprocess.run([sys.executable, "-c", "b = bytearray(1200 << 20)\nfor i in range(0, len(b), 4096): b[i] = 1"],
                   check=True)
    time.sleep(2.5)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--render", required=True)
    ap.add_argument("--meshes", default="bunny,sphere-1m")
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--preset", default="medium")
    ap.add_argument("--mode", choices=["alternate", "warm", "cold"], default="alternate")
    a = ap.parse_args(argv)
    rows = []
    for name in a.meshes.split(","):
        path = MESHES.get(name, name)
        if not os.path.exists(path):
            print(f"skipping {name}: {path} is absent", file=sys.stderr)
            continue
        l0 = load()
        mine, theirs = [], []
        if a.mode == "warm":
            mine = [ours(a.render, path, a.preset) for _ in range(a.rounds)]
            theirs = [embree(name, path) for _ in range(a.rounds)]
        else:
            for _ in range(a.rounds):
                if a.mode == "cold":
                    churn()
                mine.append(ours(a.render, path, a.preset))
                if a.mode == "cold":
                    churn()
                theirs.append(embree(name, path))
        row = {"mesh": name, "preset": a.preset, "mode": a.mode, "rounds": a.rounds,
               "ours_best": min(mine), "ours_median": statistics.median(mine),
               "embree_best": min(theirs), "embree_median": statistics.median(theirs),
               "ratio_best": min(mine) / min(theirs),
               "ratio_median": statistics.median(mine) / statistics.median(theirs),
               "load": [l0, load()]}
        rows.append(row)
        print(json.dumps(row), flush=True)
    print()
    print("| mesh | mode | ours best / median s | Embree best / median s | ratio best | ratio median | load |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['mesh']} | {r['mode']} | {r['ours_best']:.4f} / {r['ours_median']:.4f} | "
              f"{r['embree_best']:.4f} / {r['embree_median']:.4f} | {r['ratio_best']:.2f}× | "
              f"{r['ratio_median']:.2f}× | {r['load'][0]:.1f}–{r['load'][1]:.1f} |")


if __name__ == "__main__":
    main()
