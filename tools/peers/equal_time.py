#!/usr/bin/env python3
"""Path tracing the Cornell box: samples/s and error at equal time, project vs Mitsuba 3.

    cargo build --release -p render
    /work/peers-venv/bin/python tools/peers/equal_time.py --render target/release/render \\
        --reference /work/peers-out/cornell-ref.exr --budget 10

Phase 1 (speed): each engine renders scenes/cornell-box.gltf at 256x256, path
tracing with unbounded depth, --speed-spp samples per pixel, 2 threads, back to
back: the project (`render SCENE --integrator path --spp N --width 256 --height 256
--threads 2`), Mitsuba llvm_ad_rgb and Mitsuba scalar_rgb
(tools/peers/mitsuba_cornell.py, with Russian roulette from the same vertex as
the project's: `--rr-depth 4`; before 2026-12-19 Mitsuba ran its default
rr_depth 5, one guaranteed bounce more per path, ≈ 15 % slower per sample than
the estimator the project runs). samples/s = 256*256*spp / render seconds
(scene loading and, for llvm, JIT compilation excluded: the project's figure is
the library's RenderStats.seconds printed in its summary line).

Phase 2 (equal time): each engine gets spp = budget * (its phase-1 samples/s) /
(256*256), renders, and its error against the converged reference is computed
by tools/peers/exr_error.py (one reader for all files). As the actual times
differ a little from the budget, the table also gives MSE * seconds (lower is
better; for an unbiased estimator it is constant in the spp, so it compares
efficiencies independently of the exact time).
"""
import argparse
import json
import os
import re
import resource
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
PIXELS = 256 * 256


def run_project(a, spp, out):
    cmd = [a.render, a.scene, "--integrator", "path", "--spp", str(spp), "--width", "256", "--height", "256",
           "--threads", str(a.threads), "--output", out] + a.project_args
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = subprocess.run(cmd, capture_output=True, text=True)
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        sys.stderr.write(r.stderr)
        raise SystemExit(f"project render failed: {' '.join(cmd)}")
    m = re.search(r"spp in ([0-9.]+) s", r.stderr)
    if not m:
        sys.stderr.write(r.stderr)
        raise SystemExit("cannot find the render time in the project's summary line")
    s = float(m.group(1))
    # CPU time of the whole process (load, render, EXR write): an upper bound of the render's.
    cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
    return {"engine": "project path", "spp": spp, "seconds": s, "samples_per_s": PIXELS * spp / s,
            "cpu_seconds": cpu, "samples_per_cpu_s": PIXELS * spp / cpu, "out": out, "command": " ".join(cmd)}


# Engine names beyond Mitsuba's variants: llvm_ad_rgb with its JIT pointed at an
# AVX2 CPU and 8 lanes (mitsuba_cornell.py --llvm-target), the vector width of a
# host without AVX-512; by default Dr.Jit uses the host's widest (16 lanes here).
LLVM_TARGETS = {"llvm_ad_rgb_avx2": ("llvm_ad_rgb", "haswell,+avx2,+fma,+f16c,+bmi2,8")}


def run_mitsuba(a, engine, spp, out):
    variant, target = LLVM_TARGETS.get(engine, (engine, None))
    cmd = [sys.executable, os.path.join(HERE, "mitsuba_cornell.py"), "--scene", a.scene, "--variant", variant,
           "--spp", str(spp), "--threads", str(a.threads), "--rr-depth", str(a.mitsuba_rr_depth), "--out", out]
    if target:
        cmd += ["--llvm-target", target]
    if spp > 1024:
        cmd += ["--pass-spp", "1024"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.stderr.write(r.stderr)
        raise SystemExit(f"mitsuba failed: {' '.join(cmd)}")
    rec = json.loads(r.stdout.strip().splitlines()[-1])
    return {"engine": f"mitsuba {engine}", "spp": spp, "seconds": rec["seconds"],
            "samples_per_s": rec["samples_per_s"], "cpu_seconds": rec["cpu_seconds"],
            "samples_per_cpu_s": rec["samples_per_cpu_s"], "out": out, "command": " ".join(cmd)}


def errors(a, files):
    r = subprocess.run([sys.executable, os.path.join(HERE, "exr_error.py"), a.reference] + files,
                       capture_output=True, text=True, check=True)
    return {rec["file"]: rec for rec in map(json.loads, r.stdout.strip().splitlines())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--render", default=os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target")),
                                                      "release", "render"))
    ap.add_argument("--scene", default=os.path.join(ROOT, "scenes", "cornell-box.gltf"))
    ap.add_argument("--reference", default="/work/peers-out/cornell-ref.exr")
    ap.add_argument("--out-dir", default="/work/peers-out/equal-time")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--speed-spp", type=int, default=64)
    ap.add_argument("--budget", type=float, default=10.0, help="seconds per engine in phase 2 (0 = skip)")
    ap.add_argument("--mitsuba-rr-depth", type=int, default=4,
                    help="Mitsuba's rr_depth (4: the project's Russian roulette start; Mitsuba's default is 5)")
    ap.add_argument("--engines", default="project,llvm_ad_rgb,scalar_rgb",
                    help="comma-separated: project, llvm_ad_rgb, scalar_rgb, llvm_ad_rgb_avx2 (llvm at 8 AVX2 lanes)")
    ap.add_argument("--project-args", nargs=argparse.REMAINDER, default=[],
                    help="extra arguments for `render` (e.g. --sampler independent), last on the line")
    a = ap.parse_args(argv)
    os.makedirs(a.out_dir, exist_ok=True)
    engines = a.engines.split(",")

    def render(engine, spp, tag):
        out = os.path.join(a.out_dir, f"{engine}-{tag}-{spp}spp.exr")
        return run_project(a, spp, out) if engine == "project" else run_mitsuba(a, engine, spp, out)

    load0 = os.getloadavg()[0]
    speed = {e: render(e, a.speed_spp, "speed") for e in engines}
    for e, rec in speed.items():
        rec["phase"] = "speed"
        print(json.dumps(rec), flush=True)
    rows = list(speed.values())
    if a.budget > 0:
        for e in engines:
            spp = max(1, round(a.budget * speed[e]["samples_per_s"] / PIXELS))
            rec = render(e, spp, "equal")
            rec["phase"] = "equal-time"
            rows.append(rec)
    err = errors(a, [r["out"] for r in rows])
    load1 = os.getloadavg()[0]
    for r in rows:
        e = err[r["out"]]
        r.update({k: e[k] for k in ("rmse", "rel_mse", "mean_rgb", "nonfinite")})
        r["mse_x_seconds"] = e["rmse"] ** 2 * r["seconds"]
        if r["phase"] == "equal-time":
            print(json.dumps(r), flush=True)
    print()
    print(f"load average {load0:.2f} -> {load1:.2f}; reference {a.reference}")
    print("| phase | engine | spp | seconds | M samples/s | M samples/CPU-s | RMSE | relMSE | MSE×s | mean RGB |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        m = ", ".join(f"{x:.4f}" for x in r["mean_rgb"])
        print(f"| {r['phase']} | {r['engine']} | {r['spp']} | {r['seconds']:.2f} | {r['samples_per_s'] / 1e6:.3f} | "
              f"{r['samples_per_cpu_s'] / 1e6:.3f} | {r['rmse']:.5f} | {r['rel_mse']:.3e} | {r['mse_x_seconds']:.3e} | {m} |")
    if "project" in speed:
        for e in engines:
            if e != "project":
                print(f"speed ratio project / {e}: {speed['project']['samples_per_s'] / speed[e]['samples_per_s']:.2f}x"
                      f" (per CPU-second: {speed['project']['samples_per_cpu_s'] / speed[e]['samples_per_cpu_s']:.2f}x)")


if __name__ == "__main__":
    main()
