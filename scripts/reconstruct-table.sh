#!/usr/bin/env bash
# The README's table of the classical pipeline against exact ground truth: presets A1 and B1
# (paper Table 1), held-out seeds (no test or demo uses them), 12 frames at 1 Hz at the full
# 2456x2058 resolution; SGBM with the plane prior (default) and the classical full-range
# search (--no-plane-prior). Prints a Markdown table; intermediate data in a temporary folder.
# The record spans 11 s (2-4 peak periods) because the mean sea plane is the average of the
# per-frame planes: over a fraction of a period of B1's 5 s, 43 m swell (longer than the
# 22 m footprint) the plane follows the swell and eta is biased by ~0.1 m (measured: 8 frames
# at 4 Hz gave R2 -0.10 for B1 seed 9002 with a disparity EPE of 0.68 px).
# Usage: scripts/reconstruct-table.sh [BUILD_DIR] [FRAMES] [FPS]   (~4 min per preset and seed here)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
FRAMES=${2:-12}
FPS=${3:-1}
WHVS="$BUILD/apps/whvs/whvs"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
echo "| preset | seed | search | EPE px | far EPE px | Bad1 % | D1 % | σ_t px | η R² | η RMSE m | NRMSE | Hs error % | disparity s/frame |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
for preset in A1 B1; do
  for seed in 9001 9002; do
    run="$TMP/${preset}_$seed"
    "$WHVS" synth --preset "$preset" --seed "$seed" --frames "$FRAMES" --fps "$FPS" --out "$run" --no-velocity --no-preview --quiet >/dev/null
    for search in plane full; do
      flag=""; [ "$search" = full ] && flag="--no-plane-prior"
      "$WHVS" reconstruct "$run" --out "$run.$search" --grid-like "$run/gt/eta.nc" --write-disparity --quiet $flag >/dev/null 2>&1
      "$WHVS" eval "$run.$search" --truth "$run" >/dev/null
      /usr/bin/python3 - "$run.$search" "$preset" "$seed" "$search" <<'PY'
import json, sys
out, preset, seed, search = sys.argv[1:]
e = json.load(open(f"{out}/eval.json")); s = json.load(open(f"{out}/summary.json"))
d, h = e["disparity"], e["eta"]
label = "plane prior" if search == "plane" else "full range"
print(f"| {preset} | {seed} | {label} | {d['epe_px']:.3f} | {d['far_epe_px']:.3f} | {d['bad1_pct']:.1f} | {d['d1_pct']:.2f} | "
      f"{d['sigma_t_px']:.2f} | {h['r2']:.3f} | {h['rmse_m']:.4f} | {h['nrmse']:.3f} | {h['hs_error_pct']:+.1f} | "
      f"{s['seconds_per_frame']['disparity']:.2f} |")
PY
    done
  done
done
