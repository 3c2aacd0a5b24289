#!/bin/sh
# Reproduces the README tables of `whvs velocity` (section "whvs velocity"):
#   1. from ground-truth eta: a synthetic sea like A1 (whvs synth --preset A1 --no-images), 1024
#      frames at 4 Hz (256 s), 0.5 m grid over 64 m x 64 m, waves up to k = 4 rad/m (what that grid
#      and frame rate resolve), compared with the exact linear velocities, per scheme and theory;
#   2. with --sgbm: A1 rendered (32 frames at 4 Hz, full-resolution images, the full spectrum: the
#      short-wave tail is the texture stereo matching needs), reconstructed by `whvs reconstruct`
#      (SGBM) on the ground-truth grid (0.25 m over the footprint), then `whvs velocity --truth`,
#      without and with --denoise auto.
# Rows with the network solver are added when the build has it (libtorch).
# Usage: scripts/velocity-table.sh [BUILD_DIR] [WORK_DIR] [--sgbm]
# (about 8 min for part 1 without the network rows, ~15 min more with them; part 2: rendering
# 23 s/pair and SGBM 4-8 s/frame under load, 17 min for the 32 frames on the 2-vCPU development machine)
set -eu
BUILD=${1:-build}
WORK=${2:-runs/velocity-table}
SGBM=${3:-}
WHVS=$BUILD/apps/whvs/whvs
PY=/usr/bin/python3
mkdir -p "$WORK"

cat > "$WORK/a1_64m.json" <<'JSON'
{"grid": {"dx": 0.5, "x_min": 10, "x_max": 74, "y_min": -32, "y_max": 32},
 "sea": {"k_cutoff": 4.0}, "velocity_depths": [0.0, -0.5, -1.0, -2.0]}
JSON
[ -f "$WORK/a1/gt/velocity.nc" ] || \
  $WHVS synth --preset A1 --scene "$WORK/a1_64m.json" --no-images --frames 1024 --fps 4 --out "$WORK/a1" --quiet --overwrite

run() {  # name, extra args...
  name=$1; shift
  # a finished run is kept (FORCE=1 reruns it)
  if [ -f "$WORK/$name/summary.json" ] && [ -z "${FORCE:-}" ]; then return 0; fi
  $WHVS velocity "$ETA" --out "$WORK/$name" --truth "$TRUTH" --depths -0.5,-1,-2 --figures 4 --overwrite --quiet "$@" \
    > "$WORK/$name.txt"
}
ETA=$WORK/a1/gt/eta.nc TRUTH=$WORK/a1
run gt_spectral_nonlinear
run gt_paper_nonlinear --scheme paper
run gt_spectral_linear --linear --fit-level mean
run gt_paper_linear --scheme paper --linear --fit-level mean
run gt_spectral_linear_blend --linear --fit-level mean --edge-mode blend
run gt_spectral_linear_denoise_on --linear --fit-level mean --denoise on  # auto leaves ground-truth eta alone
# the network solver (builds with libtorch only; ~5 and ~8 min on the 2-vCPU machine)
if $WHVS velocity --help | grep -q "this build has: direct, network"; then
  run gt_spectral_linear_net --linear --fit-level mean --solver network
  run gt_spectral_nonlinear_net --solver network
fi
mkdir -p docs/images
cp "$WORK/gt_spectral_nonlinear/figures/uz_over_eta_000341.png" docs/images/velocity_uz_A1.png  # README figure

if [ "$SGBM" = "--sgbm" ]; then
  cat > "$WORK/a1_sgbm.json" <<'JSON'
{"grid": {"dx": 0.25}, "velocity_depths": [0.0, -0.5, -1.0, -2.0]}
JSON
  [ -f "$WORK/a1_img/gt/velocity.nc" ] || \
    $WHVS synth --preset A1 --scene "$WORK/a1_sgbm.json" --frames 32 --fps 4 --out "$WORK/a1_img" --quiet --overwrite
  [ -f "$WORK/a1_sgbm/eta.nc" ] || \
    $WHVS reconstruct "$WORK/a1_img" --out "$WORK/a1_sgbm" --grid-like "$WORK/a1_img/gt/eta.nc" --quiet --overwrite
  ETA=$WORK/a1_img/gt/eta.nc TRUTH=$WORK/a1_img
  run img_gt_spectral_linear --linear --fit-level mean
  run img_gt_spectral_linear_denoise_on --linear --fit-level mean --denoise on
  ETA=$WORK/a1_sgbm/eta.nc
  run img_sgbm_spectral_linear --linear --fit-level mean --denoise off
  run img_sgbm_spectral_nonlinear --denoise off
  run img_sgbm_spectral_linear_denoise --linear --fit-level mean  # --denoise auto (the default): applied
  run img_sgbm_spectral_nonlinear_denoise
  if $WHVS velocity --help | grep -q "this build has: direct, network"; then
    run img_sgbm_spectral_linear_denoise_net --linear --fit-level mean --solver network
  fi
fi

$PY - "$WORK" <<'PYEOF'
import json, pathlib, sys
work = pathlib.Path(sys.argv[1])
rows = []
for p in sorted(work.glob("*/summary.json")):
    s = json.loads(p.read_text())
    if "metrics" not in s:
        continue
    lv = s["metrics"]["levels"]
    def cell(level, c, k):
        return f'{lv[level][c][k]:.3f}' if level in lv else "-"
    d = s.get("denoise", {})
    dn = "Wiener" if d.get("applied") else "-"  # the eta filter, when --denoise auto/on applied it
    for k in ("all", "interior"):
        r = [p.parent.name, k, s["surface"]["theory"], s["surface"]["time_derivative"] + "/" + s["surface"]["space_derivative"],
             s["subsurface"]["solver"], dn, str(s["frames"]["count"])]
        r += [cell("surface", c, k) for c in "uvw"]
        for z in ("z=-0.5", "z=-1", "z=-2"):
            r += [cell(z, c, k) for c in "uvw"]
        rows.append(r)
hdr = ["run", "cells", "theory", "d/dt / grad", "solver", "eta filter", "frames", "U_x s", "U_y s", "U_z s",
       "u -0.5", "v -0.5", "w -0.5", "u -1", "v -1", "w -1", "u -2", "v -2", "w -2"]
print("| " + " | ".join(hdr) + " |")
print("|" + "---|" * len(hdr))
for r in rows:
    print("| " + " | ".join(r) + " |")
PYEOF
