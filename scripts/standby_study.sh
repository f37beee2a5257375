#!/bin/sh
# The hot-standby study (docs/standby.md): the cross-process test of tests/transport/
# test_standby_dds.cpp (three `imucal run --source dds`, strengths 10, 5, 1, --lease 0.5, on
# `imucal simulate --publish --sensors 10`; the owner killed with SIGKILL twice per run at seeded
# random times) for seeds 1..RUNS (default 5: 10 switches), each on its own DDS domain
# (166..170, loopback). Prints one line per switch: the kill time, the largest gap between
# corrected samples of any sensor, the keys whose params were compared, versions that went
# back, and the largest move of a bias at the switch in standard deviations.
# Usage: scripts/standby_study.sh [BUILD_DIR] [RUNS]
set -eu
build=${1:-build}
runs=${2:-5}
unset CYCLONEDDS_URI  # the test's processes use the embedded loopback configuration
test -x "$build/tests/transport_standby_tests" || { echo "build transport_standby_tests first" >&2; exit 2; }
fail=0
i=1
while [ "$i" -le "$runs" ]; do
  out=$(IMUCAL_STANDBY_SEED=$i IMUCAL_STANDBY_DOMAIN=$((165 + i)) \
        "$build/tests/transport_standby_tests" --gtest_filter='*KillingThePrimary*' 2>&1) || fail=1
  printf '%s\n' "$out" | grep -E '^seed |  moved:|Failure' || true
  i=$((i + 1))
done
exit $fail
