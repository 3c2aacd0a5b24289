#!/usr/bin/env bash
# Self-supervised adaptation of WHVS-Net to a real sequence (`whvs train --unlabeled`), shown on
# the shared arctic ship frames, with its two checks:
#   1. the unlabeled pairs: arctic frames 0-3 reconstructed with SGBM and --write-rectified
#      (self-calibrated from those four frames only); frames 4 and 5 are never trained on;
#   2. synthetic training and validation data (scripts/make-training-data.py, generator seeds 1
#      and 2; 12 and 3 runs), for the supervised part of the loss;
#   3. two fine-tunings of the shipped model with the same schedule and seed: "adapted" with
#      --unlabeled (each step a synthetic and an arctic batch), "control" without (the same
#      synthetic steps alone), so that what the real pairs add is told from more training;
#   4. scripts/arctic-whvs-compare.py with the shipped, control and adapted models (per frame;
#      frames 4-5 are the held-out ones);
#   5. the Table 2 columns of the three models on A1 (seed 9001) and the held-out family
#      (make-training-data.py --family heldout --seed 9), by scripts/whvsnet-table.sh.
# Every stage skips what is already done (a stopped run continues with the same command).
# Usage: scripts/arctic-adapt.sh [BUILD_DIR] [WORK_DIR] [STEPS]   (defaults: build, runs/adapt, 300)
# ADAPT_OPTIONS: more `whvs train` options of the adapted run (e.g. "--w-left-right 0": without the
# left-right term).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
WORK=${2:-runs/adapt}
STEPS=${3:-300}
WHVS="$BUILD/apps/whvs/whvs"
mkdir -p "$WORK"
ARCTIC=../shared/data/arctic
MASKS="--mask0 data/arctic/mask_cam0.png --mask1 data/arctic/mask_cam1.png"

[ -f "$WORK/arctic-0-3/summary.json" ] ||
  "$WHVS" reconstruct "$ARCTIC" --out "$WORK/arctic-0-3" --overwrite --plane frame --fps 2 $MASKS --write-rectified \
    --count 4 --quiet
# shellcheck source=scripts/adapt-train.sh
. scripts/adapt-train.sh
adapt_data "$WHVS" "$WORK"

train() { adapt_train "$WHVS" "$WORK" "$STEPS" "$@"; }  # NAME [more whvs train options]
# shellcheck disable=SC2086
train adapted --unlabeled "$WORK/arctic-0-3" ${ADAPT_OPTIONS:-}
train control

for m in shipped control adapted; do
  model=models/whvsnet.pt
  [ "$m" = shipped ] || model="$WORK/$m/best.pt"
  [ -f "$WORK/compare-$m/compare.md" ] || /usr/bin/python3 scripts/arctic-whvs-compare.py "$BUILD" "$WORK/compare-$m" "$model" \
    > /dev/null
  echo "### arctic, $m model"
  cat "$WORK/compare-$m/compare.md"
  echo
done
for m in shipped control adapted; do
  model=models/whvsnet.pt
  [ "$m" = shipped ] || model="$WORK/$m/best.pt"
  [ -f "$WORK/table-$m.md" ] ||
    PRESETS="A1" RUNS="$WORK/data/heldout/run_000 $WORK/data/heldout/run_001" METHODS="whvs" LABEL="$m " \
      DATA="$WORK/table-data" scripts/whvsnet-table.sh "$BUILD" "$model" > "$WORK/table-$m.md"
done
echo "### Table 2 columns"
cat "$WORK/table-shipped.md"
tail -n +3 "$WORK/table-control.md"
tail -n +3 "$WORK/table-adapted.md"
