#!/bin/sh
# Images to velocities on every scene of the paper's Table 1 (docs/results.md "From images to
# velocities, per preset"): scripts/velocity-chain.sh on A1-B3, each a record of FRAMES pairs at
# FPS (seed 9301-9306, used by no test, demo or training), images at SCALE times the full
# resolution, SGBM and WHVS-Net, Eqs. 1-3 and linear theory with the default filters; then one
# table over the presets. Resumable like the chain (rerun after an interruption).
# Usage: scripts/velocity-presets.sh [BUILD_DIR] [WORK_DIR]
#   env: PRESETS="A1 A2 A3 B1 B2 B3" FRAMES=256 FPS=2 SCALE=0.5 METHODS="sgbm whvs"
set -eu
BUILD=${1:-build}
WORK=${2:-runs/velocity-presets}
PRESETS=${PRESETS:-"A1 A2 A3 B1 B2 B3"}
export FRAMES=${FRAMES:-256} FPS=${FPS:-2} SCALE=${SCALE:-0.5} METHODS=${METHODS:-"sgbm whvs"} RUNS=core BAND=0 SECOND=0
DIR=$(dirname "$0")
for p in $PRESETS; do
  case $p in A1) seed=9301 ;; A2) seed=9302 ;; A3) seed=9303 ;; B1) seed=9304 ;; B2) seed=9305 ;; *) seed=9306 ;; esac
  PRESET=$p SEED=$seed "$DIR/velocity-chain.sh" "$BUILD" "$WORK/$p" > "$WORK/$p.tables.md" 2>&1 || {
    echo "velocity-presets: $p failed (see $WORK/$p.tables.md)" >&2; exit 1; }
done
/usr/bin/python3 - "$WORK" $PRESETS <<'PYEOF'
import json, pathlib, sys
work, presets = pathlib.Path(sys.argv[1]), sys.argv[2:]
print("Relative RMSE over the interior cells (>= 8 m from the grid edges); surface against the truth at z = eta.")
print()
print("| preset | eta from | Hm0 / truth's | fp - truth's (Hz) | theory | eta | U_x, U_y, U_z at z = eta | -0.5 m | -1 m | -2 m |")
print("|---|---|---|---|---|---|---|---|---|---|")
for p in presets:
    w = work / p
    ref = json.loads((w / "spectrum_gt" / "spectrum.json").read_text())["parameters"]
    for src in ["gt", "sgbm", "whvs"]:
        sp = w / f"spectrum_{src}" / "spectrum.json"
        if not sp.exists():
            continue
        pr = json.loads(sp.read_text())["parameters"]
        for theory in ["nonlinear", "linear"]:
            f = w / f"vel_{src}_{theory}" / "summary.json"
            if not f.exists():
                continue
            m = json.loads(f.read_text())["metrics"]
            lv = m["levels"]
            def num(v):
                return "-" if v is None else f"{v:.3f}"
            def tri(level):
                return " ".join(num(lv[level][c]["interior"]) for c in "uvw") if level in lv else "-"
            print(f"| {p} | {src} | {pr['hm0_m'] / ref['hm0_m']:.3f} | {pr['fp_hz'] - ref['fp_hz']:+.4f} | "
                  f"{'Eqs. 1-3' if theory == 'nonlinear' else 'linear'} | {num(m['eta']['interior'])} | {tri('surface')} | "
                  f"{tri('z=-0.5')} | {tri('z=-1')} | {tri('z=-2')} |")
PYEOF
