#!/usr/bin/env bash
# Self-supervised adaptation of WHVS-Net to a record from a rig that stands still, with and
# without the temporal term of `whvs train --unlabeled` (--w-temporal), judged where the truth
# is known:
#   1. the unlabeled record: a sequence of the held-out family (scripts/make-training-data.py
#      --family heldout, generator seed 10: a rig and a look no training draw has, a young sea of
#      Tp 2.85 s; 12 frames at 8 Hz, so that omega_p dt = 0.28, within the temporal term's
#      omega_p dt <~ 0.3), reconstructed with SGBM and --write-rectified as a user would, its
#      truth unused;
#   2. the synthetic training and validation data of scripts/arctic-adapt.sh (generator seeds 1
#      and 2), for the supervised part of the loss, and its held-out runs (seed 9: the same
#      family, other seas, rigs and looks);
#   3. three fine-tunings of the shipped model with the schedule of scripts/adapt-train.sh:
#      "control" (the synthetic steps alone, as arctic-adapt.sh's), "spatial" (and the record's
#      photometric, smoothness and left-right terms), "temporal" (and --w-temporal);
#   4. the Table 2 columns of the shipped model and of the three on the record itself (its
#      truth) and on the two held-out runs, and of the plane-prior SGBM on the record, by
#      scripts/whvsnet-table.sh.
# Every stage skips what is already done (a stopped run continues with the same command).
# Usage: scripts/temporal-adapt.sh [BUILD_DIR] [WORK_DIR] [STEPS] [W_TEMPORAL]
#        (defaults: build, runs/temporal, 300, 0.1). WORK_DIR/data and WORK_DIR/control may be
#        scripts/arctic-adapt.sh's (links to them): what is there is reused.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
WORK=${2:-runs/temporal}
STEPS=${3:-300}
W_TEMPORAL=${4:-0.1}
WHVS="$BUILD/apps/whvs/whvs"
mkdir -p "$WORK"
# shellcheck source=scripts/adapt-train.sh
. scripts/adapt-train.sh
adapt_data "$WHVS" "$WORK"
[ -f "$WORK/record/manifest.json" ] ||
  /usr/bin/python3 scripts/make-training-data.py --whvs "$WHVS" --out "$WORK/record" --family heldout --runs 1 --frames 12 --fps 8 --keep-raw --seed 10
RECORD="$WORK/record-seed10"  # a name of its own in the tables (the generator calls it run_000)
[ -e "$RECORD" ] || ln -s record/run_000 "$RECORD"
[ -f "$WORK/unlabeled/summary.json" ] ||
  "$WHVS" reconstruct "$RECORD" --out "$WORK/unlabeled" --overwrite --fps 8 --write-rectified --quiet

train() { adapt_train "$WHVS" "$WORK" "$STEPS" "$@"; }  # NAME [more whvs train options]
train control
train spatial --unlabeled "$WORK/unlabeled"
train temporal --unlabeled "$WORK/unlabeled" --w-temporal "$W_TEMPORAL"

for m in shipped control spatial temporal; do
  model=models/whvsnet.pt
  [ "$m" = shipped ] || model="$WORK/$m/best.pt"
  if [ ! -f "$WORK/table-$m.md" ]; then
    PRESETS="" RUNS="$RECORD $WORK/data/heldout/run_000 $WORK/data/heldout/run_001" METHODS="whvs" LABEL="$m " \
      scripts/whvsnet-table.sh "$BUILD" "$model" > "$WORK/table-$m.md.partial"
    mv "$WORK/table-$m.md.partial" "$WORK/table-$m.md"
  fi
done
if [ ! -f "$WORK/table-sgbm.md" ]; then
  PRESETS="" RUNS="$RECORD" METHODS="sgbm_plane" scripts/whvsnet-table.sh "$BUILD" > "$WORK/table-sgbm.md.partial"
  mv "$WORK/table-sgbm.md.partial" "$WORK/table-sgbm.md"
fi
echo "### Table 2 columns (record-seed10: the adapted record; run_000, run_001: other records of its family)"
cat "$WORK/table-shipped.md"
tail -n +3 "$WORK/table-control.md"
tail -n +3 "$WORK/table-spatial.md"
tail -n +3 "$WORK/table-temporal.md"
tail -n +3 "$WORK/table-sgbm.md"
echo "### the unlabeled terms at the end of training (log.csv)"
for m in spatial temporal; do echo "$m: $(head -1 "$WORK/$m/log.csv")"; echo "$m: $(tail -1 "$WORK/$m/log.csv")"; done
