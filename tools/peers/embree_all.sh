#!/usr/bin/env bash
# Embree 4 side-by-side: generates the shared ray files and Embree's timings
# (1 thread and all threads) for the bunny, the Cornell box and a 1M-triangle mesh.
# Embree is a measuring instrument, not a dependency: it runs from its own venv
# outside the repository and is called from its own path (never copied here).
#
#   python3 -m venv /work/peers-venv
#   /work/peers-venv/bin/pip install -r ../shared/peers/requirements.txt
#   tools/peers/embree_all.sh            # from the repository root
#
# Environment: PEERS_PY (python of the venv), PEERS_DIR (embree_rays.py's folder),
# PEERS_OUT (output folder; ray/hit files land in $PEERS_OUT/rays), RENDER_ASSETS.
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
PY=${PEERS_PY:-/work/peers-venv/bin/python}
PEERS=${PEERS_DIR:-$ROOT/../shared/peers}
ASSETS=${RENDER_ASSETS:-$ROOT/../shared/assets}
OUT=${PEERS_OUT:-/work/peers-out}
mkdir -p "$OUT/rays"
LOG=$OUT/embree.jsonl
: > "$LOG"

# The >= 1M-triangle mesh (deterministic; stdlib only).
[ -f "$OUT/sphere-1m.glb" ] || python3 tools/peers/make_mesh.py --out "$OUT/sphere-1m.glb"

run() { "$PY" "$PEERS/embree_rays.py" run --out "$OUT/rays" "$@" | tee -a "$LOG"; }

# Bunny: the ray counts of the figures in ../shared/peers/README.md.
run --mesh "$ASSETS/gltf/stanford/bunny.glb" --width 512 --height 512 --random 262144
# The project's Cornell box when present, else the staged glTF one.
if [ -f scenes/cornell-box.gltf ]; then
  run --mesh scenes/cornell-box.gltf --name cornell-box
else
  run --mesh "$ASSETS/gltf/cornell/CornellBox-Original/CornellBox-Original.gltf" --name cornell-original
fi
run --mesh "$OUT/sphere-1m.glb"

# One summary line per (scene, set): Mrays/s at 1 and at all threads.
"$PY" - "$LOG" <<'EOF'
import json, sys
for line in open(sys.argv[1]):
    r = json.loads(line)
    th = r["threads"]
    print(f'{r["scene"]:>18} {r["set"]:>8} {r["rays"]:>8} rays {r["triangles"]:>8} tris  ' +
          "  ".join(f'{k} thr {v["mrays_per_s"]:7.3f} Mrays/s' for k, v in th.items()) +
          f'  build {r["build_s"]} s')
EOF
