#!/usr/bin/env bash
# Frame-level speed of WHVS-Net against the plane-prior SGBM, measured in the same run:
# `whvs reconstruct` on one sequence, each configuration in turn, REPEATS rounds; disparity
# seconds per frame from summary.json, and their ratio to the SGBM rows' median. Prints the
# machine (CPU model, SIMD of the CPU and what the run let libtorch/oneDNN use) and a Markdown
# table.
# Usage: bench/whvsnet-speed.sh [BUILD_DIR]   (default build)
#   env: RUN      a whvs synth run to reconstruct (default: preset A1, seed 9001, 4 frames at
#                 4 Hz, rendered into a temporary folder)
#        REPEATS  rounds (default 2)
#        ISA      native (default) | avx2: libtorch and oneDNN limited to AVX2
#                 (ATEN_CPU_CAPABILITY=avx2, DNNL_MAX_CPU_ISA=AVX2; Debian's OpenCV has no AVX-512 paths),
#                 the kernels an AVX2-only CPU runs; precision auto is then fp32
#        HOG      1: a busy loop on one core during every run (another process on the CPU)
#        CONFIGS  rows, ';'-separated "label|whvs reconstruct flags" (default: the plane-prior
#                 SGBM, then WHVS-Net without temporal fusion with --parallel auto, strips, ops)
#        THREADS  --threads of every row (default 0: all cores)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
WHVS="$BUILD/apps/whvs/whvs"
REPEATS=${REPEATS:-2}
ISA=${ISA:-native}
THREADS=${THREADS:-0}
CONFIGS=${CONFIGS:-"SGBM + plane prior|--method sgbm;WHVS-Net, --parallel auto (default)|--method whvs --no-temporal;WHVS-Net, --parallel strips|--method whvs --no-temporal --parallel strips;WHVS-Net, --parallel ops|--method whvs --no-temporal --parallel ops"}
case $ISA in
  native) ;;
  avx2) export ATEN_CPU_CAPABILITY=avx2 DNNL_MAX_CPU_ISA=AVX2 ;;
  *) echo "ISA: expected native or avx2, got '$ISA'" >&2; exit 1 ;;
esac
TMP=$(mktemp -d)
HOG_PID=
cleanup() { [ -n "$HOG_PID" ] && kill "$HOG_PID" 2>/dev/null; rm -rf "$TMP"; }
trap cleanup EXIT
RUN=${RUN:-}
if [ -z "$RUN" ]; then
  RUN="$TMP/A1"
  "$WHVS" synth --preset A1 --seed 9001 --frames 4 --fps 4 --out "$RUN" --no-velocity --no-preview --quiet >/dev/null
fi
flags=$(grep -m1 '^flags' /proc/cpuinfo || true)
has() { case " $flags " in *" $1 "*) echo yes;; *) echo no;; esac; }
echo "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | xargs), $(nproc) cores;" \
  "avx2 $(has avx2), avx512f $(has avx512f), avx512_bf16 $(has avx512_bf16); run ISA: $ISA; hog: ${HOG:-0};" \
  "$(date -u +%Y-%m-%d) commit $(git rev-parse --short HEAD 2>/dev/null || echo unknown)$(git diff --quiet HEAD -- src apps 2>/dev/null || echo +modified)"
if [ "${HOG:-0}" = 1 ]; then
  sh -c 'while :; do :; done' &
  HOG_PID=$!
fi
IFS=';' read -r -a rows <<< "$CONFIGS"
declare -A times
for ((r = 0; r < REPEATS; r++)); do
  for i in "${!rows[@]}"; do
    IFS='|' read -r label rflags <<< "${rows[$i]}"
    # shellcheck disable=SC2086
    "$WHVS" reconstruct "$RUN" --out "$TMP/rec" --overwrite --quiet --threads "$THREADS" $rflags >/dev/null
    t=$(/usr/bin/python3 -c "import json,sys; print('%.3f' % json.load(open(sys.argv[1]))['seconds_per_frame']['disparity'])" "$TMP/rec/summary.json")
    times[$i]="${times[$i]:-} $t"
  done
done
median() { printf '%s\n' $1 | sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
base=$(median "${times[0]}")
echo
echo "| row | disparity s/frame, each round | median | ratio to ${rows[0]%%|*} |"
echo "|---|---|---|---|"
for i in "${!rows[@]}"; do
  m=$(median "${times[$i]}")
  echo "| ${rows[$i]%%|*} | $(echo ${times[$i]} | sed 's/ / \/ /g') | $m | $(awk -v a="$m" -v b="$base" 'BEGIN {printf "%.2f", a / b}') |"
done
