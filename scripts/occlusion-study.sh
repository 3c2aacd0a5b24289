#!/usr/bin/env bash
# The README's occlusion study (paper Fig. 5): `whvs study occlusion` on the held-out preset A1
# (sea seed 9001) at the full 2456x2058 resolution and the paper's 1632x1280 region, SV
# (SGBM, plane prior) and NN (WHVS-Net MODEL) at occlusion ratios 0-30% in 5% steps, both
# patterns, plus the non-overlapping field of view. Writes OUTDIR (study.json, table.csv,
# figures; see src/whvs/pipeline/occlusion_study.h), prints the README's Markdown tables
# (also OUTDIR/readme-tables.md) and copies the two figures to docs/images/ (JPEG).
# Usage: scripts/occlusion-study.sh MODEL OUTDIR [BUILD_DIR] [extra whvs study occlusion options]
#        e.g. scripts/occlusion-study.sh models/whvsnet.pt runs/occlusion
set -euo pipefail
cd "$(dirname "$0")/.."
MODEL=${1:?usage: scripts/occlusion-study.sh MODEL OUTDIR [BUILD_DIR] [options]}
OUT=${2:?usage: scripts/occlusion-study.sh MODEL OUTDIR [BUILD_DIR] [options]}
BUILD=${3:-build}
shift $(( $# < 3 ? $# : 3 ))
WHVS="$BUILD/apps/whvs/whvs"
FRAMES=${FRAMES:-6}
FPS=${FPS:-1}
start=$(date +%s)
"$WHVS" study occlusion --out "$OUT" --overwrite --model "$MODEL" --preset A1 --seed 9001 \
  --frames "$FRAMES" --fps "$FPS" --ratios 0,0.05,0.1,0.15,0.2,0.25,0.3 --map-ratio 0.15 "$@" >&2
echo "study wall time: $(( $(date +%s) - start )) s ($(date -u +%Y-%m-%d), $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg))" >&2
mkdir -p docs/images
/usr/bin/python3 - "$OUT" <<'PY'
import sys
from PIL import Image  # python3-pil (a dependency of python3-matplotlib)
for src, dst in (("fig5c_error_vs_ratio.png", "occlusion_fig5c.jpg"), ("fig5d_error_maps.png", "occlusion_fig5d.jpg")):
    Image.open(f"{sys.argv[1]}/{src}").convert("RGB").save(f"docs/images/{dst}", quality=88)
PY
/usr/bin/python3 - "$OUT" <<'PY' | tee "$OUT/readme-tables.md"
import json, sys
r = json.load(open(f"{sys.argv[1]}/study.json"))
mm = lambda v: "–" if v is None else f"{1000 * v:.1f}"
pc = lambda v: "–" if v is None else f"{100 * v:.0f}%"
o = r["options"]
print(f"Model: `{o['model']}`; {o['preset']} seed {o['sea_seed']}, {o['frames']} frames at {o['fps']:g} Hz, "
      f"region {r['region_px'][2]}×{r['region_px'][3]} px of {r['image_size'][0]}×{r['image_size'][1]}, "
      f"grid {r['grid']['nx']}×{r['grid']['ny']} at {r['grid']['dx_m']:.2f} m, sea plane: {o['plane']}.\n")
print("| pattern | ratio | method | mean abs Δη vs SV₀ mm: all | occluded | visible | mean abs η − η_true mm: all | occluded | visible | coverage occluded |")
print("|---|---|---|---|---|---|---|---|---|---|")
for row in r["rows"]:
    a, t = row["vs_sv0"], row["vs_truth"]
    err = " (failed)" if "error" in row else ""
    print(f"| {row['pattern']} | {100 * row['ratio']:.0f}% | {row['method']}{err} | {mm(a['all']['mean_abs_m'])} | "
          f"{mm(a['occluded']['mean_abs_m'])} | {mm(a['visible']['mean_abs_m'])} | {mm(t['all']['mean_abs_m'])} | "
          f"{mm(t['occluded']['mean_abs_m'])} | {mm(t['visible']['mean_abs_m'])} | {pc(row['coverage']['occluded'])} |")
n = r.get("non_overlap")
if n:
    print(f"\nNon-overlapping field of view (band = {100 * n['band_node_fraction']:.1f}% of the footprint nodes, "
          f"centre = {100 * n['centre_node_fraction']:.1f}%):\n")
    print("| method | RMSE vs truth in the band mm | in the centre mm | band / centre | coverage in the band (before filling) | mean abs Δη vs SV₀ in the band mm |")
    print("|---|---|---|---|---|---|")
    for m in ("SV", "NN"):
        if m not in n:
            continue
        x = n[m]
        q = x["band_to_centre_rmse"]
        print(f"| {m} | {mm(x['band_vs_truth']['rmse_m'])} | {mm(x['centre_vs_truth']['rmse_m'])} | "
              f"{'–' if q is None else f'{q:.2f}'} | {pc(x['coverage']['occluded'])} | {mm(x['vs_sv0']['occluded']['mean_abs_m'])} |")
g = r["goals"]
print("\nGoals:")
for p, v in g.get("nn_below_sv_vs_truth", {}).items():
    print(f"- NN below SV (mean abs η − η_true) at every ratio ≤ {100 * v['up_to_ratio']:.0f}%, {p}: **{'met' if v['met'] else 'not met'}**")
if "nn_band_rmse_within_2x_centre" in g:
    v = g["nn_band_rmse_within_2x_centre"]
    print(f"- NN band RMSE ≤ 2 × centre RMSE: **{'met' if v['met'] else 'not met'}** (ratio {v['band_to_centre_rmse']:.2f})")
print(f"\nStudy time: {r['seconds']:.0f} s.")
PY
