#!/usr/bin/env python3
"""Closest-hit throughput of `render rays` against Embree 4 on identical rays, back to back.

    cargo build --release -p render
    /work/peers-venv/bin/python tools/peers/rays_vs_embree.py \\
        --render target/release/render --out /work/peers-out/rays

For each mesh (bunny, the project's Cornell box, the generated 1M-triangle
sphere) it runs `../shared/peers/embree_rays.py run` (which writes the ray files
and Embree's hits and prints Embree's best-of-3 timings at 1 and all threads),
then immediately traces the same ray files with `render rays SCENE --rays
FILE.rays --hits OUT.hits --threads T` (best of --repeat), then checks the
project's hits with `embree_rays.py check`. One JSON line per (mesh, ray set)
goes to stdout (and to --log), then a markdown table with the ratios
project / Embree. Both engines run in the same minute, so the ratio is
meaningful even when the absolute figures move with the machine's load.

Embree is a measuring instrument: it is called from its own folder (never copied)
with the interpreter of its venv (--peers-python).
"""
import argparse
import json
import os
import subprocess
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))


def sh(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if r.returncode not in (0, 1) or (r.returncode == 1 and "check" not in cmd):
        sys.stderr.write(r.stderr)
        raise SystemExit(f"failed ({r.returncode}): {' '.join(cmd)}")
    return r


def json_lines(text):
    out = []
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("{"):
            out.append(json.loads(line))
    return out


def loadavg():
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--render", default=os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target")),
                                                      "release", "render"))
    ap.add_argument("--peers-python", default="/work/peers-venv/bin/python")
    ap.add_argument("--peers-dir", default=os.path.join(ROOT, "..", "shared", "peers"))
    ap.add_argument("--assets", default=os.environ.get("RENDER_ASSETS", os.path.join(ROOT, "..", "shared", "assets")))
    ap.add_argument("--out", default="/work/peers-out/rays")
    ap.add_argument("--sphere", default="/work/peers-out/sphere-1m.glb")
    ap.add_argument("--threads", default="1,2", help="thread counts for both engines")
    ap.add_argument("--repeat", type=int, default=3, help="best of N for `render rays`")
    ap.add_argument("--only", default="", help="comma list of mesh names (bunny, cornell-box, sphere-1m)")
    ap.add_argument("--log", default="/work/peers-out/rays_vs_embree.jsonl")
    ap.add_argument("--project-args", default="",
                    help="extra arguments for `render rays`, e.g. \"--walk single\" (one ray at a time)")
    a = ap.parse_args(argv)

    if not os.path.isfile(a.sphere):
        sh([sys.executable, os.path.join(ROOT, "tools", "peers", "make_mesh.py"), "--out", a.sphere])
    meshes = [
        ("bunny", os.path.join(a.assets, "gltf", "stanford", "bunny.glb"), ["--width", "512", "--height", "512",
                                                                            "--random", "262144"]),
        ("cornell-box", os.path.join(ROOT, "scenes", "cornell-box.gltf"), []),
        ("sphere-1m", a.sphere, []),
    ]
    only = {x for x in a.only.split(",") if x}
    embree = os.path.join(a.peers_dir, "embree_rays.py")
    threads = [int(t) for t in a.threads.split(",")]
    os.makedirs(a.out, exist_ok=True)
    rows = []
    log = open(a.log, "a")
    for name, mesh, extra in meshes:
        if only and name not in only:
            continue
        if not os.path.isfile(mesh):
            print(f"skipping {name}: {mesh} is absent", file=sys.stderr)
            continue
        load_before = loadavg()
        runs = json_lines(sh([a.peers_python, embree, "run", "--mesh", mesh, "--name", name, "--out", a.out,
                              "--threads", a.threads] + extra).stdout)
        for e in runs:
            ray_file = os.path.join(a.out, f"{name}.{e['set']}.rays")
            exp_hits = os.path.join(a.out, f"{name}.{e['set']}.hits")
            ours = {}
            for t in threads:
                hits = os.path.join(a.out, f"{name}.{e['set']}.project.hits")
                best = None
                for _ in range(a.repeat):
                    r = json_lines(sh([a.render, "rays", mesh, "--rays", ray_file, "--hits", hits,
                                       "--threads", str(t)] + a.project_args.split()).stdout)[-1]
                    if best is None or r["rays_per_s"] > best["rays_per_s"]:
                        best = r
                ours[str(t)] = best
            chk = sh([a.peers_python, embree, "check", exp_hits, hits, "--rays", ray_file])
            check = json_lines(chk.stdout)[-1]
            rec = {"mesh": name, "set": e["set"], "rays": e["rays"], "triangles": e["triangles"],
                   "load_before": load_before, "load_after": loadavg(),
                   "embree": {t: e["threads"][t]["rays_per_s"] for t in e["threads"]},
                   "project": {t: ours[t]["rays_per_s"] for t in ours},
                   "project_raw": ours,
                   "ratio": {t: round(ours[t]["rays_per_s"] / e["threads"][t]["rays_per_s"], 3)
                             for t in ours if t in e["threads"]},
                   "check": {k: check[k] for k in ("ok", "bad", "bad_fraction", "hit_miss_disagree",
                                                   "t_max_rel_err", "prim_equal", "both_hit")},
                   "embree_build_s": e["build_s"]}
            print(json.dumps(rec), flush=True)
            log.write(json.dumps(rec) + "\n")
            rows.append(rec)
    print()
    hdr = "| mesh | rays | " + " | ".join(f"Embree {t}T | ours {t}T | ratio {t}T" for t in map(str, threads))
    print(hdr + " | check (bad / rays) | load |")
    print("|" + "---|" * (2 + 3 * len(threads) + 2))
    for r in rows:
        cells = []
        for t in map(str, threads):
            cells += [f"{r['embree'].get(t, 0) / 1e6:.2f}", f"{r['project'].get(t, 0) / 1e6:.2f}",
                      f"{r['ratio'].get(t, 0):.2f}×"]
        ok = "ok" if r["check"]["ok"] else "FAIL"
        print(f"| {r['mesh']} | {r['set']} {r['rays']} | " + " | ".join(cells) +
              f" | {ok} {r['check']['bad']} / {r['rays']} | {r['load_before']}–{r['load_after']} |")


if __name__ == "__main__":
    main()
