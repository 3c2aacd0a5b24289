#!/usr/bin/env bash
# The README's "SGBM-derived eta at the paper's resolution" spectrum line: preset A1 at the
# full 2456x2058 rig, FRAMES pairs at FPS Hz rendered without ground-truth disparity, the
# ground-truth surface rendered alone on the same 0.5 m grid, `whvs reconstruct` (SGBM,
# default plane prior) gridded like it, then `whvs spectrum --reference`.
# Usage: scripts/spectrum-sgbm-fullres.sh [BUILD_DIR] [OUT_DIR]   (env FRAMES=416 FPS=2 SEGMENT=128)
# Time here: ~3.5 s per rendered pair + ~1.2 s per reconstructed frame (2-vCPU machine).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN="${1:-build}/apps/whvs/whvs"
OUT="${2:-out/spectrum-sgbm-fullres}"
FRAMES="${FRAMES:-416}"; FPS="${FPS:-2}"; SEGMENT="${SEGMENT:-128}"
mkdir -p "$OUT"
echo '{"grid": {"dx": 0.5}}' > "$OUT/grid.json"
"$BIN" synth --preset A1 --scene "$OUT/grid.json" --no-images --no-velocity --frames "$FRAMES" --fps "$FPS" \
  --out "$OUT/gt" --overwrite --quiet
[ -d "$OUT/img" ] || "$BIN" synth --preset A1 --scene "$OUT/grid.json" --no-ground-truth --no-rectified --no-preview \
  --frames "$FRAMES" --fps "$FPS" --out "$OUT/img" --quiet
"$BIN" reconstruct "$OUT/img" --out "$OUT/rec" --fps "$FPS" --grid-like "$OUT/gt/gt/eta.nc" --overwrite --quiet
"$BIN" spectrum "$OUT/rec/eta.nc" --reference "$OUT/gt/gt/eta.nc" --out "$OUT/spec" --segment "$SEGMENT" --overwrite
