#!/usr/bin/env bash
# Throughput of `whvs reconstruct` (frames per hour) for 1 process and for 2 MPI ranks on this
# machine, on one synthetic record, and a check that every run's eta.nc equals the serial one
# byte for byte. Prints a Markdown table (and the machine's load, which these numbers depend on).
# Usage: scripts/reconstruct-mpi-bench.sh [BUILD_DIR] [FRAMES] [SCALE]
#   FRAMES (default 36; > 12 so that the calibration pass is separate from the frame loop),
#   SCALE of the default A1 rig (default 0.5: 1228 x 1029 px, same angles and footprint).
# mpirun runs with --oversubscribe and, as root, OMPI_ALLOW_RUN_AS_ROOT(_CONFIRM)=1.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build}
FRAMES=${2:-36}
SCALE=${3:-0.5}
WHVS="$(pwd)/$BUILD/apps/whvs/whvs"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
/usr/bin/python3 - "$SCALE" > "$TMP/scene.json" <<'PY'
import json, sys
s = float(sys.argv[1])
print(json.dumps({"name": "bench", "rig": {"width": int(2456 * s), "height": int(2058 * s), "focal_px": 2460 * s,
                  "principal_offset_px": 6 * s},
                  "region": {"u0": int(412 * s), "u1": int(2044 * s), "v0": int(389 * s), "v1": int(1669 * s)},
                  "grid": {"dx": 0.1}}))
PY
"$WHVS" synth --scene "$TMP/scene.json" --frames "$FRAMES" --fps 4 --out "$TMP/run" --no-velocity --no-preview --quiet >/dev/null
echo "record: $FRAMES frames of the A1 rig at scale $SCALE ($(/usr/bin/python3 -c "print(int(2456*$SCALE), 'x', int(2058*$SCALE))") px), $(nproc) CPUs, $(date -u +%F)"
echo
echo "| run | wall s | frames/hour | load before / after | eta.nc equals serial |"
echo "|---|---|---|---|---|"
run() {  # label, out, command...
  local label=$1 out=$2; shift 2
  local load0; load0=$(cut -d' ' -f1 /proc/loadavg)
  local t0; t0=$(date +%s.%N)
  "$@" >/dev/null 2>"$TMP/$out.log"
  local t1; t1=$(date +%s.%N)
  local load1; load1=$(cut -d' ' -f1 /proc/loadavg)
  local same="(reference)"
  if [ "$out" != serial ]; then
    same=$(/usr/bin/python3 - "$TMP/serial/eta.nc" "$TMP/$out/eta.nc" <<'PY'
import sys, netCDF4, numpy as np
a, b = netCDF4.Dataset(sys.argv[1]), netCDF4.Dataset(sys.argv[2])
a.set_auto_mask(False); b.set_auto_mask(False)
same = sorted(a.variables) == sorted(b.variables) and all(
    np.asarray(a[v][...]).tobytes() == np.asarray(b[v][...]).tobytes() for v in a.variables)
print("yes (byte for byte)" if same else "NO")
PY
)
  fi
  /usr/bin/python3 -c "
w = $t1 - $t0
print(f'| $label | {w:.1f} | {3600 * $FRAMES / w:.0f} | $load0 / $load1 | $same |')"
}
REC=(reconstruct "$TMP/run" --grid-like "$TMP/run/gt/eta.nc")
run "1 process, 2 threads (default)" serial "$WHVS" "${REC[@]}" --out "$TMP/serial"
run "1 process, 1 thread" t1 "$WHVS" "${REC[@]}" --out "$TMP/t1" --threads 1
run "1 process, MPI singleton (WHVS_MPI=1)" single env WHVS_MPI=1 "$WHVS" "${REC[@]}" --out "$TMP/single"
run "mpirun -n 2, 1 thread per rank" mpi2 mpirun --oversubscribe -n 2 "$WHVS" "${REC[@]}" --out "$TMP/mpi2"
