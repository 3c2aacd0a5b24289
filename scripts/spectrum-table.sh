#!/usr/bin/env bash
# The README table "Hs and fp from ground-truth eta": for each of the paper's six synthetic
# conditions (Table 1 presets), a long ground-truth record from `whvs synth --no-images`
# (FRAMES frames at FPS Hz, 0.5 m grid), analysed by `whvs spectrum` at the grid centre, and
# compared with the preset's input spectrum (gt/spectrum.json: Hs, fp) and the realized Hm0
# of the synthesized sea (4 sqrt of its discrete variance).
#
# Usage: scripts/spectrum-table.sh [OUT_DIR]   (env: WHVS_BIN, FRAMES=2400, FPS=4, SEGMENT=256,
#                                                PRESETS="A1 A2 A3 B1 B2 B3", PYTHON=/usr/bin/python3)
# Writes OUT_DIR/<preset>/ (synth), OUT_DIR/<preset>_spectrum/ and OUT_DIR/table.md.
# Time: ~0.16 s per synthesized frame on the 2-vCPU dev machine, ~6.5 min per preset at 2400.
#
#        scripts/spectrum-table.sh --sgbm PRESET FRAMES SEGMENT [OUT_DIR]
# The SGBM-derived column for one preset: renders FRAMES stereo pairs at FPS, reconstructs
# them with `whvs reconstruct` (SGBM, gridded like the ground truth) and runs `whvs spectrum`
# on the result with the ground truth as --reference. At the paper's 2456x2058 this costs
# ~2.5 s (render) + ~3 s (SGBM) per frame on a quiet machine, ~40 s under load: the script
# therefore uses the preset's rig at a quarter of its resolution (614x514 px, same angles and
# footprint; set QUARTER=0 for full resolution), which makes the stereo noise larger.
# Writes OUT_DIR/sgbm_<preset>/ (synth), OUT_DIR/sgbm_<preset>_eta/, OUT_DIR/sgbm_<preset>_spectrum/.
set -euo pipefail
if [ "${1:-}" = "--sgbm" ]; then
  ROOT="$(cd "$(dirname "$0")/.." && pwd)"
  BIN="${WHVS_BIN:-$ROOT/build/apps/whvs/whvs}"
  P="$2"; N="$3"; SEG="$4"; OUT="${5:-$ROOT/out/spectrum-table}"
  FPS="${FPS:-4}"
  mkdir -p "$OUT"
  if [ "${QUARTER:-1}" = 1 ]; then
    echo '{"rig": {"width": 614, "height": 514, "focal_px": 615, "principal_offset_px": 1.5},
           "region": {"u0": 103, "u1": 511, "v0": 97, "v1": 417}, "grid": {"dx": 0.5}}' > "$OUT/sgbm_scene.json"
  else
    echo '{"grid": {"dx": 0.5}}' > "$OUT/sgbm_scene.json"
  fi
  S="$OUT/sgbm_$P"
  [ -f "$S/gt/eta.nc" ] || "$BIN" synth --preset "$P" --scene "$OUT/sgbm_scene.json" --no-velocity --frames "$N" \
      --fps "$FPS" --out "$S" --overwrite --quiet
  [ -f "${S}_eta/eta.nc" ] || "$BIN" reconstruct "$S" --out "${S}_eta" --grid-like "$S/gt/eta.nc" --overwrite --quiet
  "$BIN" spectrum "${S}_eta/eta.nc" --reference "$S/gt/eta.nc" --out "${S}_spectrum" --segment "$SEG" --overwrite
  exit 0
fi
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BIN="${WHVS_BIN:-$ROOT/build/apps/whvs/whvs}"
OUT="${1:-$ROOT/out/spectrum-table}"
FRAMES="${FRAMES:-2400}"
FPS="${FPS:-4}"
SEGMENT="${SEGMENT:-256}"
PRESETS="${PRESETS:-A1 A2 A3 B1 B2 B3}"
PYTHON="${PYTHON:-/usr/bin/python3}"
mkdir -p "$OUT"
echo '{"grid": {"dx": 0.5}}' > "$OUT/grid.json"
for p in $PRESETS; do
  if [ ! -f "$OUT/$p/gt/eta.nc" ]; then
    "$BIN" synth --preset "$p" --scene "$OUT/grid.json" --no-images --no-velocity \
      --frames "$FRAMES" --fps "$FPS" --out "$OUT/$p" --overwrite --quiet
  fi
  "$BIN" spectrum "$OUT/$p/gt/eta.nc" --out "$OUT/${p}_spectrum" --segment "$SEGMENT" --overwrite --quiet
done
"$PYTHON" - "$OUT" $PRESETS <<'PY' | tee "$OUT/table.md"
import json, sys, pathlib
out = pathlib.Path(sys.argv[1])
print("| preset | input Hs (m) | realized Hm0 (m) | Hm0 from PSD (m) | Hs error vs input | Hs error vs realized "
      "| input fp (Hz) | fp from PSD (Hz) | fp error (Hz) | fp error | fp S^4-weighted (Hz) | PSD bin (Hz) "
      "| tail exp. eq. / sat. |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for p in sys.argv[2:]:
    gt = json.load(open(out / p / "gt" / "spectrum.json"))
    sp = json.load(open(out / f"{p}_spectrum" / "spectrum.json"))
    hs_in, hs_real, fp_in = gt["hs_m"], gt["realized_hm0_m"], gt["fp_hz"]
    pr = sp["parameters"]
    hm0, fp = pr["hm0_m"], pr["fp_hz"]
    eq, sat = pr["tail"]["equilibrium"]["exponent"], pr["tail"]["saturation"]["exponent"]
    f = lambda v: "n/a" if v is None else f"{v:.2f}"
    print(f"| {p} | {hs_in:.3f} | {hs_real:.3f} | {hm0:.3f} | {100*(hm0-hs_in)/hs_in:+.1f}% | "
          f"{100*(hm0-hs_real)/hs_real:+.1f}% | {fp_in:.3f} | {fp:.4f} | {fp-fp_in:+.4f} | "
          f"{100*(fp-fp_in)/fp_in:+.1f}% | {pr['fp_weighted_hz']:.4f} | {sp['welch']['df_hz']:.4f} | {f(eq)} / {f(sat)} |")
PY
# The spread of Hm0 over points of one record (A1 ground truth, Y = 0, X = 14..30 m): how much
# of the table's Hs error is the sampling variability of a single 10-minute point record.
if [ -f "$OUT/A1/gt/eta.nc" ]; then
  for x in 14 18 22 26 30; do
    "$BIN" spectrum "$OUT/A1/gt/eta.nc" --out "$OUT/A1_point_$x" --point "$x" 0 --segment "$SEGMENT" --no-3d \
      --no-figures --overwrite --quiet
    "$PYTHON" -c "import json,sys; j=json.load(open(sys.argv[1])); r=json.load(open(sys.argv[2]))['realized_hm0_m']; \
p=j['parameters']; print(f'A1 point X={sys.argv[3]} m: Hm0 {p[\"hm0_m\"]:.3f} m ({100*(p[\"hm0_m\"]-r)/r:+.1f}% vs realized), fp {p[\"fp_hz\"]:.4f} Hz')" \
      "$OUT/A1_point_$x/spectrum.json" "$OUT/A1/gt/spectrum.json" "$x" | tee -a "$OUT/table.md"
  done
fi
