#!/usr/bin/env bash
# Table 3 analogue: the ablations of WHVS-Net, each trained with the same budget,
# then measured like Table 2 (scripts/whvsnet-table.sh: held-out A1 and B1, seed 9001, 3 frames
# at 4 Hz, full frames, the paper's region).
#
# The budget here is a fine-tuning one, because a two-core machine cannot train four networks
# from random weights: every variant starts from the weights of INIT that fit it (`whvs train --init`
# copies the tensors whose name and shape match; the rest start fresh) and is trained STEPS
# steps with the same data, schedule, occlusion augmentation and seed. The full network is
# trained the same way ("full (control)"), so that every row has had the same extra budget.
#   full      the default network (3 scales, attention + reference encoder, 1/4 refinement)
#   scales2   multi-scale depth 2 (1/8, 1/16)
#   scales1   multi-scale depth 1 (1/8 only)
#   noattn    no attention and no reference encoder (the decoder's context is F_L)
#   "w/o temporal" is the control model run with --no-temporal (temporal fusion has no
#   trained weights in these models: sigma_d and tau are set, TemporalFusionOptions).
#
# Usage: scripts/whvsnet-ablations.sh BUILD_DIR DATA_DIR OUT_DIR INIT_MODEL [STEPS]
#   DATA_DIR holds train/ and val/ from scripts/make-training-data.py. Resumable: rerun the
#   same command after a stop (finished variants are skipped, stopped ones resume).
#   env: VARIANTS="full scales2 scales1 noattn", PARALLEL=2 (runs at a time, one thread each),
#        EVAL_ONLY=1 (skip training: evaluate what is there)
# Writes OUT_DIR/<variant>/ (the runs), OUT_DIR/table3.md.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:?BUILD_DIR}; DATA=${2:?DATA_DIR}; OUT=${3:?OUT_DIR}; INIT=${4:?INIT_MODEL}; STEPS=${5:-1000}
VARIANTS=${VARIANTS:-full scales2 scales1 noattn}
PARALLEL=${PARALLEL:-2}
mkdir -p "$OUT/bin"
# A private copy of the binary, so that rebuilding BUILD_DIR does not touch running trainings.
[ -x "$OUT/bin/whvs" ] || cp "$BUILD/apps/whvs/whvs" "$OUT/bin/whvs"
mkdir -p "$OUT/bin/apps/whvs" && ln -sf ../../whvs "$OUT/bin/apps/whvs/whvs"

flags_of() {
  case $1 in
    full) echo "";;
    scales2) echo "--scales 2";;
    scales1) echo "--scales 1";;
    noattn) echo "--no-attention";;
    *) echo "unknown variant $1" >&2; exit 1;;
  esac
}

train() {
  local v=$1 dir="$OUT/$1" resume=""
  if [ -f "$dir.done" ]; then return 0; fi
  [ -d "$dir/checkpoint" ] || [ -d "$dir/checkpoint.old" ] && resume="--resume"
  echo "== train $v ($(date -u +%H:%M:%S))"
  OMP_WAIT_POLICY=passive "$OUT/bin/whvs" train --data "$DATA/train" --val "$DATA/val" --out "$dir" $resume \
    --init "$INIT" $(flags_of "$v") --steps "$STEPS" --warmup 100 --lr 1e-4 --batch 2 --crop 256 512 \
    --residual-margin 32 --seed 7 --checkpoint-minutes 4 --val-every 250 --threads 1 --occlusion 0.5 \
    --quiet > "$dir.log" 2>&1
  touch "$dir.done"
  echo "== done $v ($(date -u +%H:%M:%S))"
}

if [ "${EVAL_ONLY:-0}" != 1 ]; then
  running=0
  for v in $VARIANTS; do
    train "$v" &
    running=$((running + 1))
    if [ "$running" -ge "$PARALLEL" ]; then wait -n; running=$((running - 1)); fi
  done
  wait
fi

{
  echo "Table 3 analogue: each variant fine-tuned $STEPS steps from $(basename "$INIT") (scripts/whvsnet-ablations.sh)"
  echo
  first=1
  for v in $VARIANTS; do
    [ -f "$OUT/$v/best.pt" ] || { echo "($v: no best.pt)"; continue; }
    methods="whvs"; [ "$v" = full ] && methods="whvs whvs_notemporal"
    label="$v"; [ "$v" = full ] && label="full (control)"
    METHODS="$methods" LABEL="$label" DATA="$OUT/eval-data" \
      scripts/whvsnet-table.sh "$OUT/bin" "$OUT/$v/best.pt" 3 4 9001 | { if [ $first = 1 ]; then cat; else tail -n +3; fi; }
    first=0
  done
  echo
  echo "Validation EPE (the 16 held-out crops, px) at the end of each run, clean / occluded:"
  for v in $VARIANTS; do
    [ -f "$OUT/$v/log.csv" ] && /usr/bin/python3 - "$OUT/$v/log.csv" "$v" <<'PY'
import csv, sys
rows = [r for r in csv.DictReader(open(sys.argv[1])) if r.get("val_epe")]
if rows:
    r = rows[-1]
    print(f"- {sys.argv[2]}: step {r['step']}, {float(r['val_epe']):.3f} / {float(r.get('val_occluded_epe') or 'nan'):.3f}")
PY
  done
} | tee "$OUT/table3.md"
