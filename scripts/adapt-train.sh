# Sourced by the adaptation scripts (scripts/arctic-adapt.sh, scripts/temporal-adapt.sh): their
# synthetic data and their one fine-tuning schedule, resumable.
#
# adapt_data WHVS WORK: the synthetic data (scripts/make-training-data.py), each set made unless
# its manifest is there: WORK/data/train (generator seed 1, 12 runs of 3 frames) and
# WORK/data/val (seed 2, 3 runs of 2 frames) for the supervised part of the loss and its
# validation, WORK/data/heldout (the held-out family, seed 9, 2 runs of 6 frames at 4 Hz with
# raw images) for the Table 2 columns.
adapt_data() {
  local whvs=$1 data=$2/data gen=scripts/make-training-data.py
  [ -f "$data/train/manifest.json" ] || /usr/bin/python3 $gen --whvs "$whvs" --out "$data/train" --runs 12 --frames 3 --seed 1
  [ -f "$data/val/manifest.json" ] || /usr/bin/python3 $gen --whvs "$whvs" --out "$data/val" --runs 3 --frames 2 --seed 2
  [ -f "$data/heldout/manifest.json" ] ||
    /usr/bin/python3 $gen --whvs "$whvs" --out "$data/heldout" --family heldout --runs 2 --frames 6 --fps 4 --keep-raw --seed 9
}
#
# adapt_train WHVS WORK STEPS NAME [whvs train options...]: fine-tunes the shipped model into
# WORK/NAME for STEPS steps (lr 5e-5 after a 20-step warm-up, batch 2, 256 x 512 crops,
# --occlusion 0.5, seed 21, validation every 100 steps) on the synthetic pairs of
# WORK/data/train, validated on WORK/data/val; resumes WORK/NAME's checkpoint when there is one,
# and does nothing when WORK/NAME holds a finished run of STEPS steps (best.pt, no checkpoint
# half-written, the last step in log.csv).
adapt_train() {
  local whvs=$1 work=$2 steps=$3 out=$2/$4
  shift 4
  [ -f "$out/best.pt" ] && [ ! -d "$out/checkpoint.partial" ] && grep -q "^$steps," "$out/log.csv" 2>/dev/null &&
    return 0
  local resume=()
  [ -d "$out/checkpoint" ] && resume=(--resume)
  "$whvs" train --out "$out" --steps "$steps" "${resume[@]}" --data "$work/data/train" --val "$work/data/val" \
    --init models/whvsnet.pt --warmup 20 --lr 5e-5 --batch 2 --crop 256 512 --occlusion 0.5 --seed 21 \
    --val-every 100 --checkpoint-minutes 3 --quiet "$@"
}
