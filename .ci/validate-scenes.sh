#!/usr/bin/env bash
# Validates every scene in scenes/ with the Khronos glTF-Validator (npm gltf-validator,
# pinned), checks that the committed scenes are what scenes/generate.py produces, and
# runs scenes/check_scenes.py (winding, watertightness, counts, probes).
# Needs node + npm (and python3 >= 3.11 for the reproducibility check, skipped without it).
# Exit status: 0 when every file has zero validator errors and the scenes are up to date.
set -euo pipefail
cd "$(dirname "$0")/.."

VALIDATOR_VERSION="2.0.0-dev.3.10"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
    echo "validate-scenes: node and npm are required (Debian: apt-get install nodejs npm)" >&2
    exit 1
fi
npm install --no-save --no-audit --no-fund --silent --prefix "$tmp" "gltf-validator@${VALIDATOR_VERSION}"
node scenes/validate.mjs --validator-dir "$tmp"

if command -v python3 >/dev/null && python3 -c 'import sys; sys.exit(sys.version_info < (3, 11))'; then
    python3 scenes/generate.py --check
    python3 scenes/check_scenes.py
else
    echo "validate-scenes: python3 >= 3.11 not found; skipped the generator reproducibility check" >&2
fi
