#!/usr/bin/env bash
# Table 2 analogue: WHVS-Net against SGBM (WASS defaults, full-range search), SGBM with the
# plane prior, and BM, on held-out synthetic sequences (presets A1, B1 by default, or the six of
# PRESETS: sea states and seeds never used in training, see scripts/make-training-data.py) at
# the full 2456x2058 resolution, metrics over the paper's 1632x1280 region; and on the
# sequences of RUNS (whvs synth runs with raw images, e.g. the held-out family of
# make-training-data.py --family heldout --keep-raw), each labelled by its folder name.
# eta RMSE is given as is and with each frame's error plane removed (the stereo error alone). WHVS-Net with and without
# temporal fusion (sigma_t). Runtime: disparity seconds per frame (summary.json) and the
# peak resident memory of the whole reconstruct process (/usr/bin/time). Prints Markdown.
# Usage: scripts/whvsnet-table.sh [BUILD_DIR] [MODEL] [FRAMES] [FPS] [SEEDS]
#        (defaults: build, models/whvsnet.pt, 6 frames at 4 Hz, seed 9001)
#   env: PRESETS="A1 B1" (or "A1 A2 A3 B1 B2 B3", or "" for RUNS alone), RUNS="" (extra synth runs),
#        METHODS="whvs whvs_notemporal sgbm_full sgbm_plane bm" (the rows to run; also
#        whvs_fp32, whvs_bf16: WHVS-Net with --precision fp32 / bf16), LABEL (a
#        prefix of the WHVS-Net rows' method names, e.g. an ablation's), DATA (a directory
#        to keep the rendered sequences in and reuse; default: a temporary one), WHVS_FLAGS
#        (extra whvs reconstruct options for the WHVS-Net rows, e.g. "--strip-rows 320")
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
MODEL=${2:-models/whvsnet.pt}
FRAMES=${3:-6}
FPS=${4:-4}
SEEDS=${5:-9001}
WHVS="$BUILD/apps/whvs/whvs"
METHODS=${METHODS:-whvs whvs_notemporal sgbm_full sgbm_plane bm}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
DATA=${DATA:-$TMP}
mkdir -p "$DATA"
echo "| preset | seed | method | EPE px | far EPE px | Bad1 % | D1 % | σ_t px | η R² | η RMSE m | η RMSE, plane removed, m | Hs error % | disparity s/frame | peak memory GB |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
jobs=()
for preset in ${PRESETS-A1 B1}; do
  for seed in $SEEDS; do
    run="$DATA/${preset}_$seed"
    [ -f "$run/gt/eta.nc" ] || "$WHVS" synth --preset "$preset" --seed "$seed" --frames "$FRAMES" --fps "$FPS" --out "$run" --no-velocity --no-preview --quiet >/dev/null
    jobs+=("$preset|$seed|$run")
  done
done
for run in ${RUNS:-}; do jobs+=("$(basename "$run")|-|$run"); done
for job in "${jobs[@]}"; do
  IFS='|' read -r preset seed run <<< "$job"
    for method in $METHODS; do
      case $method in
        whvs) flags="${WHVS_FLAGS:-} --method whvs --model $MODEL";;
        whvs_notemporal) flags="${WHVS_FLAGS:-} --method whvs --model $MODEL --no-temporal";;
        whvs_fp32) flags="${WHVS_FLAGS:-} --method whvs --model $MODEL --precision fp32";;
        whvs_bf16) flags="${WHVS_FLAGS:-} --method whvs --model $MODEL --precision bf16";;
        sgbm_full) flags="--method sgbm --no-plane-prior";;
        sgbm_plane) flags="--method sgbm";;
        bm) flags="--method bm --no-plane-prior";;
      esac
      /usr/bin/time -f "%M" -o "$TMP/mem" "$WHVS" reconstruct "$run" --out "$TMP/rec.$method" --overwrite --grid-like "$run/gt/eta.nc" \
        --write-disparity --quiet $flags >/dev/null 2>"$TMP/err" || { echo "| $preset | $seed | $method | failed: $(tail -1 "$TMP/err") |"; continue; }
      "$WHVS" eval "$TMP/rec.$method" --truth "$run" >/dev/null
      /usr/bin/python3 - "$TMP/rec.$method" "$preset" "$seed" "$method" "$(tail -1 "$TMP/mem")" "${LABEL:-}" <<'PY'
import json, sys
out, preset, seed, method, mem_kb, prefix = sys.argv[1:]
e = json.load(open(f"{out}/eval.json")); s = json.load(open(f"{out}/summary.json"))
d, h = e["disparity"], e["eta"]
label = {"whvs": "WHVS-Net", "whvs_notemporal": "WHVS-Net w/o temporal", "whvs_fp32": "WHVS-Net fp32",
         "whvs_bf16": "WHVS-Net bf16", "sgbm_full": "SGBM (WASS defaults, full range)",
         "sgbm_plane": "SGBM + plane prior", "bm": "BM"}[method]
if prefix and method.startswith("whvs"):
    label = prefix + label[len("WHVS-Net"):]
print(f"| {preset} | {seed} | {label} | {d['epe_px']:.3f} | {d['far_epe_px']:.3f} | {d['bad1_pct']:.1f} | {d['d1_pct']:.2f} | "
      f"{d['sigma_t_px']:.2f} | {h['r2']:.3f} | {h['rmse_m']:.4f} | {h['rmse_plane_removed_m']:.4f} | {h['hs_error_pct']:+.1f} | "
      f"{s['seconds_per_frame']['disparity']:.2f} | {int(mem_kb) / 1048576:.2f} |")
PY
    done
done
