#!/bin/sh
# The flood study (docs/dds.md, "A reader's bound on keys"): on a loopback DDS domain (default
# 197), build/bin/study_flood writes samples under new keys in MODE (ids, batch-one, batch-new,
# batch-turn) for SECONDS next to a well-behaved source (study_flood --mode good: sensors
# g0..g2, 1000 samples a second), against
#   service  `imucal run --source dds`: its resident memory [kB] every 2 s, its summary line at
#            the end (the good sensors' lines among them)
#   plain    a plain Cyclone reader of imucal/raw without any bound (study_flood --mode reader)
#   limits   the same reader with RESOURCE_LIMITS.max_instances 100
# (the readers print their own memory and what they took every 2 s).
# Usage: scripts/flood_study.sh [BUILD_DIR] [MODE] [SECONDS] [DOMAIN] [AGAINST]
set -eu
build=${1:-build}
mode=${2:-ids}
secs=${3:-15}
domain=${4:-197}
against=${5:-service}
flood="$build/bin/study_flood"
unset CYCLONEDDS_URI  # the embedded loopback configuration
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
case "$against" in
  service) "$build/bin/imucal" run --source dds --domain "$domain" --duration $((secs + 8)) 2>"$dir/run.err" & ;;
  plain) "$flood" --domain "$domain" --mode reader --seconds $((secs + 6)) & ;;
  limits) "$flood" --domain "$domain" --mode reader --max-instances 100 --seconds $((secs + 6)) & ;;
  *) echo "AGAINST is service, plain or limits" >&2; exit 2 ;;
esac
target=$!
sleep 2
"$flood" --domain "$domain" --mode good --seconds "$secs" & good=$!
sleep 1
"$flood" --domain "$domain" --mode "$mode" --seconds "$secs" & fl=$!
if [ "$against" = service ]; then
  t=0
  while kill -0 "$fl" 2>/dev/null; do
    sleep 2
    t=$((t + 2))
    echo "t = $t s: imucal run resident $(awk '/VmRSS/ {print $2}' "/proc/$target/status" 2>/dev/null || echo '?') kB"
  done
fi
wait "$fl" "$good" || true
wait "$target" || echo "$against exited with $?"
if [ "$against" = service ]; then
  grep -E '^g[0-2]: ' "$dir/run.err" || true
  tail -n 1 "$dir/run.err"
fi
