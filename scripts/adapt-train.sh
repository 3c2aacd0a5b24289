# Sourced by the adaptation scripts (scripts/arctic-adapt.sh, scripts/temporal-adapt.sh): their
# one fine-tuning schedule, resumable.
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
