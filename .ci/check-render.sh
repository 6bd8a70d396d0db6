#!/usr/bin/env bash
# Runs the README's render command exactly as written and checks the EXR with
# OpenEXR's own tool, as a user would: channels, attributes, status.
set -euo pipefail
cd "$(dirname "$0")/.."
cmd=$(grep -m1 -oE 'cargo run --release -- [^`]*' README.md)
echo "+ $cmd"
out=$(echo "$cmd" | grep -oE '\-o [^ ]+' | cut -d' ' -f2)
rm -f "$out"
eval "$cmd"
test -s "$out" || { echo "no output file $out"; exit 1; }
if command -v exrheader >/dev/null 2>&1; then
  hdr=$(exrheader "$out")
  echo "$hdr" | head -n 40
  for want in 'compression (type compression): zip' 'chromaticities' 'renderStatus' 'integrator' 'software' \
              ' R, 32-bit floating-point' ' G, 32-bit floating-point' ' B, 32-bit floating-point' ' A, 32-bit floating-point'; do
    echo "$hdr" | grep -qiF -- "$want" || { echo "exrheader: missing '$want'"; exit 1; }
  done
  echo "$hdr" | grep -i 'renderStatus' | grep -qi '"complete"' || { echo "renderStatus is not complete"; exit 1; }
  echo "exrheader checks passed"
else
  echo "exrheader not installed: skipped the OpenEXR-tool check"
fi
rm -f "$out"
