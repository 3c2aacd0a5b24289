#!/bin/sh
# The chain from images to velocities, measured end to end (docs/results.md "From images to
# velocities"):
#   1. a synthetic record of the PRESET scene (A1 unless PRESET; full-resolution images unless
#      SCALE, e.g. SCALE=0.5 for half the pixels across (`whvs synth --image-scale`); seed 9201
#      unless SEED, FRAMES at FPS on a 0.5 m grid), with its exact velocity truth limited to the
#      band the grid and frame rate resolve (gt/velocity.nc, `--truth-band resolved`, the default);
#   2. `whvs reconstruct` with SGBM and WHVS-Net on the ground-truth grid (resumable; MPIRUN
#      set, e.g. "mpirun -n 2 --allow-run-as-root", spreads the frames over ranks);
#   3. `whvs spectrum` of every eta against the ground truth's (Hm0, fp);
#   4. `whvs velocity --truth` from ground-truth, SGBM and WHVS-Net eta: Eqs. 1-3 (the default)
#      and linear theory (at z = 0, and continued to z = eta with --linear-taylor), with and
#      without the anti-alias filter, the Wiener filter and the dispersion-shell filter (and with
#      cells of large eta_std made gaps);
#   5. unless BAND=0, the share of the A1 sea's eta and surface-velocity variance that a grid
#      spacing and frame rate cannot hold (the truth's unresolved fractions, one-frame runs
#      without images);
#   6. with SECOND=1 also a second-order sea (bound waves, `"sea": {"second_order": true}`)
#      without images, NL_FRAMES at NL_FPS, to judge Eqs. 1-3 against a nonlinear truth.
# RUNS=core keeps stage 4 to Eqs. 1-3 and linear theory with the default filters. Every stage
# keeps what is finished (rerun the script after an interruption); FORCE=1 redoes the velocity
# runs. Prints the tables in Markdown.
# Usage: scripts/velocity-chain.sh [BUILD_DIR] [WORK_DIR]
#   env: PRESET=A1 SCALE=1 FRAMES=300 FPS=2 SEED=9201 METHODS="sgbm whvs" RUNS=all BAND=1
#        SECOND=0 NL_FRAMES=1024 NL_FPS=4
set -eu
BUILD=${1:-build}
WORK=${2:-runs/velocity-chain}
WHVS=$BUILD/apps/whvs/whvs
PY=/usr/bin/python3
FRAMES=${FRAMES:-300}
FPS=${FPS:-2}
SEED=${SEED:-9201}
METHODS=${METHODS:-"sgbm whvs"}
MPIRUN=${MPIRUN:-}
PRESET=${PRESET:-A1}
SCALE=${SCALE:-1}
RUNS=${RUNS:-all}
mkdir -p "$WORK"
REC=$WORK/$(echo "$PRESET" | tr 'A-Z' 'a-z')

echo '{"grid": {"dx": 0.5}}' > "$WORK/scene.json"
[ -f "$REC/gt/velocity.nc" ] || \
  $WHVS synth --preset "$PRESET" --scene "$WORK/scene.json" --frames "$FRAMES" --fps "$FPS" --seed "$SEED" \
    --image-scale "$SCALE" --no-rectified --out "$REC" --quiet --overwrite
for m in $METHODS; do
  [ -f "$WORK/eta_$m/eta.nc" ] || \
    $MPIRUN $WHVS reconstruct "$REC" --out "$WORK/eta_$m" --method "$m" --grid-like "$REC/gt/eta.nc" --quiet
done

for src in gt $METHODS; do
  if [ "$src" = gt ]; then eta=$REC/gt/eta.nc; else eta=$WORK/eta_$src/eta.nc; fi
  [ -f "$WORK/spectrum_$src/spectrum.json" ] || \
    $WHVS spectrum "$eta" --out "$WORK/spectrum_$src" --reference "$REC/gt/eta.nc" --no-figures --quiet --overwrite
done

velocity() {  # name, eta, truth, extra args...
  name=$1 eta=$2 truth=$3; shift 3
  if [ -f "$WORK/vel_$name/summary.json" ] && [ -z "${FORCE:-}" ]; then return 0; fi
  $WHVS velocity "$eta" --out "$WORK/vel_$name" --truth "$truth" --depths -0.5,-1,-2 --figures 0 --overwrite --quiet "$@" \
    > "$WORK/vel_$name.txt"
}
for src in gt $METHODS; do
  if [ "$src" = gt ]; then eta=$REC/gt/eta.nc; else eta=$WORK/eta_$src/eta.nc; fi
  velocity "${src}_nonlinear" "$eta" "$REC"
  velocity "${src}_linear" "$eta" "$REC" --linear --fit-level mean
  [ "$RUNS" = core ] && continue
  velocity "${src}_linear_taylor" "$eta" "$REC" --linear --fit-level mean --linear-taylor
  velocity "${src}_nonlinear_no_anti_alias" "$eta" "$REC" --no-anti-alias
  velocity "${src}_nonlinear_dispersion" "$eta" "$REC" --denoise dispersion
  [ "$src" = gt ] && continue
  velocity "${src}_nonlinear_no_denoise" "$eta" "$REC" --denoise off
  velocity "${src}_nonlinear_wiener" "$eta" "$REC" --denoise on
  velocity "${src}_nonlinear_dispersion_std_gap" "$eta" "$REC" --denoise dispersion --eta-std-gap 3
  velocity "${src}_linear_dispersion" "$eta" "$REC" --linear --fit-level mean --denoise dispersion
  velocity "${src}_linear_taylor_dispersion" "$eta" "$REC" --linear --fit-level mean --linear-taylor --denoise dispersion
done

for fps in 1 2 4 8; do
  [ "${BAND:-1}" = 1 ] || break
  for dx in 0.25 0.5 1.0; do
    b=$WORK/band/fps${fps}_dx$dx
    [ -f "$b/gt/velocity.nc" ] && continue
    mkdir -p "$WORK/band"
    echo "{\"grid\": {\"dx\": $dx}}" > "$WORK/band/scene_$dx.json"
    $WHVS synth --preset A1 --scene "$WORK/band/scene_$dx.json" --frames 1 --fps "$fps" --seed "$SEED" --no-images \
      --out "$b" --quiet --overwrite
  done
done

if [ "${SECOND:-0}" = 1 ]; then
  NL_FRAMES=${NL_FRAMES:-1024}
  NL_FPS=${NL_FPS:-4}
  echo '{"grid": {"dx": 0.5, "x_min": 10, "x_max": 74, "y_min": -32, "y_max": 32}, "sea": {"second_order": true}}' \
    > "$WORK/scene_second_order.json"
  echo '{"grid": {"dx": 0.5, "x_min": 10, "x_max": 74, "y_min": -32, "y_max": 32}}' > "$WORK/scene_linear.json"
  for sea in second_order linear; do
    [ -f "$WORK/sea_$sea/gt/velocity.nc" ] || \
      $WHVS synth --preset A1 --scene "$WORK/scene_$sea.json" --frames "$NL_FRAMES" --fps "$NL_FPS" --seed "$SEED" \
        --no-images --out "$WORK/sea_$sea" --quiet --overwrite
    velocity "sea_${sea}_nonlinear" "$WORK/sea_$sea/gt/eta.nc" "$WORK/sea_$sea"
    velocity "sea_${sea}_linear" "$WORK/sea_$sea/gt/eta.nc" "$WORK/sea_$sea" --linear --fit-level mean
    velocity "sea_${sea}_linear_taylor" "$WORK/sea_$sea/gt/eta.nc" "$WORK/sea_$sea" --linear --fit-level mean --linear-taylor
    velocity "sea_${sea}_nonlinear_dispersion" "$WORK/sea_$sea/gt/eta.nc" "$WORK/sea_$sea" --denoise dispersion
  done
fi

$PY - "$WORK" <<'PYEOF'
import json, pathlib, sys
work = pathlib.Path(sys.argv[1])
print("| eta from | Hm0 (m) | Hm0 / truth's | fp (Hz) | fp - truth's (Hz) |")
print("|---|---|---|---|---|")
ref = None
for p in sorted(work.glob("spectrum_*/spectrum.json")):
    s = json.loads(p.read_text())
    pr = s["parameters"]
    if p.parent.name == "spectrum_gt":
        ref = pr
for p in sorted(work.glob("spectrum_*/spectrum.json")):
    pr = json.loads(p.read_text())["parameters"]
    src = p.parent.name[len("spectrum_"):]
    print(f"| {src} | {pr['hm0_m']:.4f} | {pr['hm0_m'] / ref['hm0_m']:.3f} | {pr['fp_hz']:.4f} | "
          f"{pr['fp_hz'] - ref['fp_hz']:+.4f} |")
print()
levels = ["surface", "z=0", "z=-0.5", "z=-1", "z=-2"]
print("Relative RMSE over the interior cells (>= 8 m from the grid edges); surface: against the truth at z = eta;")
print("z=0: the surface estimate against the truth at z = 0.")
print()
print("| run | eta filter | eta | " + " | ".join(f"{c} {l}" for l in levels for c in "uvw") + " |")
print("|---|---|---|" + "---|" * (3 * len(levels)))
for p in sorted(work.glob("vel_*/summary.json")):
    s = json.loads(p.read_text())
    m = s.get("metrics")
    if not m:
        continue
    lv = m["levels"]
    def cell(level, comp):
        v = lv.get(level, {}).get(comp, {}).get("interior")
        return "-" if v is None else f"{v:.3f}"
    b, d = s.get("band", {}), s.get("denoise", {})
    filt = ("band" if b.get("applied") else "no band") + ", " + (
        d.get("method", "off") + ("" if d.get("applied", d.get("method") == "off") else " (not applied)"))
    eta = m.get("eta", {}).get("interior")
    eta = "-" if eta is None else f"{eta:.3f}"
    row = [cell(l, c) for l in levels for c in "uvw"]
    print(f"| {p.parent.name[4:]} | {filt} | {eta} | " + " | ".join(row) + " |")
print()
print("| record | truth band k (rad/m) / f (Hz) | unresolved eta variance | unresolved surface-velocity variance | theory "
      "| interacting waves' variance share |")
print("|---|---|---|---|---|---|")
import xarray as xr
for p in sorted(list(work.glob("[ab][123]/gt/velocity.nc")) + list(work.glob("sea_*/gt/velocity.nc"))):
    a = xr.open_dataset(p).attrs
    print(f"| {p.parent.parent.name} | {a['band_k_max_rad_m']:.2f} / {a['band_f_max_hz']:.2f} | "
          f"{a['unresolved_eta_variance_fraction']:.4f} | {a['unresolved_velocity_variance_fraction']:.4f} | {a['theory']} "
          f"| {a.get('second_order_retained_variance_fraction', float('nan')):.3f} |")
if (work / "band").is_dir():
    print()
    print("| frame rate (Hz) | grid (m) | k_max (rad/m) | f_max (Hz) | unresolved eta variance | unresolved surface-velocity variance |")
    print("|---|---|---|---|---|---|")
    for fps in (1, 2, 4, 8):
        for dx in ("0.25", "0.5", "1.0"):
            a = xr.open_dataset(work / "band" / f"fps{fps}_dx{dx}" / "gt" / "velocity.nc").attrs
            print(f"| {fps} | {dx} | {a['band_k_max_rad_m']:.2f} | {a['band_f_max_hz']:.2f} | "
                  f"{a['unresolved_eta_variance_fraction']:.4f} | {a['unresolved_velocity_variance_fraction']:.4f} |")
PYEOF
