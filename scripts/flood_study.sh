#!/bin/sh
# The flood study (docs/dds.md, "A reader's bound on keys"): `imucal run --source dds` on a
# loopback DDS domain (default 197) and build/bin/study_flood writing samples under new keys in
# MODE (ids, batch-one, batch-new, batch-turn) for SECONDS; prints the service's resident memory
# [kB] every 2 s and its summary line at the end.
# Usage: scripts/flood_study.sh [BUILD_DIR] [MODE] [SECONDS] [DOMAIN]
set -eu
build=${1:-build}
mode=${2:-ids}
secs=${3:-15}
domain=${4:-197}
unset CYCLONEDDS_URI  # the embedded loopback configuration
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$build/bin/imucal" run --source dds --domain "$domain" --duration $((secs + 8)) 2>"$dir/run.err" & run=$!
sleep 2
"$build/bin/study_flood" --domain "$domain" --mode "$mode" --seconds "$secs" & flood=$!
t=0
while kill -0 "$flood" 2>/dev/null; do
  sleep 2
  t=$((t + 2))
  echo "t = $t s: imucal run resident $(awk '/VmRSS/ {print $2}' "/proc/$run/status" 2>/dev/null || echo '?') kB"
done
wait "$flood" || true
wait "$run" || echo "imucal run exited with $?"
tail -n 1 "$dir/run.err"
