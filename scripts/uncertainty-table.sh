#!/bin/bash
# How well eta.nc's eta_std describes the error of eta (docs/methods.md, "Uncertainty of eta"):
# renders short records (A1 and shore seed 9002 are the calibration records of the methods'
# uncertainty_scale; the others are held out: other Table-1 presets and seeds, another shore
# seed, and the rigs with hulls and piers), reconstructs them with SGBM and WHVS-Net on the truth's grid, runs `whvs eval` and
# prints a markdown table of the shares of cells within 1 and 2 sigma (plane removed).
# Usage: scripts/uncertainty-table.sh [BUILD_DIR] [WORK_DIR]     (about 15 minutes on 2 cores)
set -euo pipefail
build=${1:-build}
work=${2:-runs/uncertainty}
whvs=$(realpath "$build")/apps/whvs/whvs
mkdir -p "$work"
# name preset seed frames
records=("A1 A1 9001 3" "shore-9002 shore 9002 6" "A3 A3 9101 3" "B2 B2 9101 3" "shore-9001 shore 9001 6"
         "ship ship 9001 6" "pier pier 9001 6")
methods=${METHODS:-"sgbm whvs"}
echo "| record | role | method | cells | within 1 sigma | within 2 sigma | rms(error / sigma) | median eta_std (m) | RMSE, plane removed (m) | plane: claimed sigma / error at the grid centre (m) |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for r in "${records[@]}"; do
  read -r name preset seed frames <<<"$r"
  synth="$work/synth_$name"
  [ -d "$synth" ] || "$whvs" synth --preset "$preset" --seed "$seed" --frames "$frames" --fps 4 --out "$synth" \
    --no-velocity --no-preview --quiet >/dev/null
  role=$(case "$name" in A1 | shore-9002) echo calibration ;; *) echo held-out ;; esac)
  for m in $methods; do
    out="$work/${name}_$m"
    "$whvs" reconstruct "$synth" --out "$out" --overwrite --grid-like "$synth/gt/eta.nc" --method "$m" --quiet >/dev/null
    "$whvs" eval "$out" --truth "$synth" >/dev/null
    /usr/bin/python3 - "$out" "$name" "$role" "$m" <<'EOF'
import json, pathlib, sys
run = pathlib.Path(sys.argv[1])
eta = json.load(open(run / "eval.json"))["eta"]
u, plane = eta["uncertainty"], eta["error_plane"]
claimed = (json.load(open(run / "summary.json")).get("plane_uncertainty") or {}).get("height_at_grid_centre")
claimed = "n/a" if claimed is None else f"{claimed:.4f}"
print(f"| {sys.argv[2]} | {sys.argv[3]} | {sys.argv[4]} | {u['samples']} | {u['within_1sigma']:.3f} | "
      f"{u['within_2sigma']:.3f} | {u['rms_z']:.2f} | {u['median_eta_std_m']:.4f} | {u['rmse_plane_removed_m']:.4f} | "
      f"{claimed} / {plane['height_at_grid_centre_mean_m']:+.4f} |")
EOF
  done
done
