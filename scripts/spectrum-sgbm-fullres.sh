#!/usr/bin/env bash
# The README's "SGBM-derived eta at the paper's resolution" spectrum table: for each preset,
# FRAMES pairs at FPS Hz of the full 2456x2058 rig rendered without ground-truth disparity,
# the ground-truth surface rendered alone on the same 0.5 m grid, `whvs reconstruct` (SGBM,
# default plane prior) gridded like it, then `whvs spectrum --reference`.
# Usage: scripts/spectrum-sgbm-fullres.sh [BUILD_DIR] [OUT_DIR]
#   env: PRESETS="A1" FRAMES=416 FPS=2 SEGMENT=128 KEEP_IMAGES=1 (0: delete each preset's
#        rendered pairs once reconstructed, ~4 GB each), METHODS="sgbm" (also "whvs": the
#        shipped WHVS-Net on the same pairs, into rec-whvs/ and spec-whvs/; MODEL=file for
#        another model)
# Writes OUT_DIR/<preset>/{gt,rec,spec} (OUT_DIR/{gt,rec,spec} for a lone A1) and
# OUT_DIR/table.md (scripts/spectrum-sgbm-table.py).
# Time here: ~3.5 s per rendered pair + ~1.2 s per reconstructed frame (2-vCPU machine).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD="${1:-build}"
BIN="$BUILD/apps/whvs/whvs"
OUT="${2:-out/spectrum-sgbm-fullres}"
FRAMES="${FRAMES:-416}"; FPS="${FPS:-2}"; SEGMENT="${SEGMENT:-128}"
PRESETS="${PRESETS:-A1}"; KEEP_IMAGES="${KEEP_IMAGES:-1}"; METHODS="${METHODS:-sgbm}"
mkdir -p "$OUT"
echo '{"grid": {"dx": 0.5}}' > "$OUT/grid.json"
for P in $PRESETS; do
  D="$OUT/$P"; [ "$PRESETS" = A1 ] && D="$OUT"
  mkdir -p "$D"
  echo "== $P: $FRAMES frames at $FPS Hz ($(date -u +%H:%M:%S))"
  [ -f "$D/gt/gt/eta.nc" ] || "$BIN" synth --preset "$P" --scene "$OUT/grid.json" --no-images --no-velocity \
    --frames "$FRAMES" --fps "$FPS" --out "$D/gt" --overwrite --quiet
  for M in $METHODS; do
    case $M in
      sgbm) R=rec; S=spec; FLAGS="";;
      whvs) R=rec-whvs; S=spec-whvs; FLAGS="--method whvs ${MODEL:+--model $MODEL}";;
      *) echo "unknown method $M" >&2; exit 1;;
    esac
    if [ ! -f "$D/$R/eta.nc" ]; then
      [ -d "$D/img" ] || /usr/bin/time -f "$P synth %e s" "$BIN" synth --preset "$P" --scene "$OUT/grid.json" \
        --no-ground-truth --no-rectified --no-preview --frames "$FRAMES" --fps "$FPS" --out "$D/img" --quiet
      /usr/bin/time -f "$P reconstruct ($M) %e s" "$BIN" reconstruct "$D/img" --out "$D/$R" --fps "$FPS" \
        --grid-like "$D/gt/gt/eta.nc" --overwrite --quiet $FLAGS
    fi
    "$BIN" spectrum "$D/$R/eta.nc" --reference "$D/gt/gt/eta.nc" --out "$D/$S" --segment "$SEGMENT" \
      --overwrite --quiet
  done
  [ "$KEEP_IMAGES" = 1 ] || rm -rf "$D/img"
done
if [ "$PRESETS" != A1 ]; then
  PYTHONPATH="$BUILD/python" /usr/bin/python3 scripts/spectrum-sgbm-table.py "$OUT" $PRESETS | tee "$OUT/table.md"
fi
