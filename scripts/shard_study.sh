#!/bin/sh
# The shard study (docs/standby.md): `imucal simulate --publish --sensors N --rate R` and two
# `imucal run --source dds --shard 0/2 | 1/2` on a loopback DDS domain (default 179), with
# `imucal echo status --json` and `imucal echo params --json` as the subscribers; after S
# seconds it stops them all and counts per sensor which shards' status and params arrived, and
# what each process says it did (samples, sensors, ignored, DDS write errors).
# Usage: scripts/shard_study.sh [BUILD_DIR] [SENSORS] [RATE_HZ] [SECONDS] [DOMAIN]
set -eu
build=${1:-build}
n=${2:-500}
rate=${3:-100}
secs=${4:-60}
domain=${5:-179}
imucal=$build/bin/imucal
unset CYCLONEDDS_URI  # the embedded loopback configuration
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$imucal" run --source dds --domain "$domain" --shard 0/2 2>"$dir/s0.err" & s0=$!
"$imucal" run --source dds --domain "$domain" --shard 1/2 2>"$dir/s1.err" & s1=$!
"$imucal" echo status --json --domain "$domain" >"$dir/status.jsonl" 2>"$dir/es.err" & es=$!
"$imucal" echo params --json --domain "$domain" >"$dir/params.jsonl" 2>"$dir/ep.err" & ep=$!
sleep 2
"$imucal" simulate --publish --sensors "$n" --rate "$rate" --domain "$domain" --duration "$secs" --wait-for-reader \
  2>"$dir/pub.err" || true
sleep 2
kill -TERM "$s0" "$s1" "$es" "$ep"
wait "$s0" "$s1" "$es" "$ep" || true
python3 - "$dir" "$n" <<'PY'
import json, sys, collections
d, n = sys.argv[1], int(sys.argv[2])
def fnv(s):
    h = 0xcbf29ce484222325
    for b in s.encode():
        h = ((h ^ b) * 0x100000001b3) % 2**64
    return h
shards = collections.defaultdict(set)
status_n = collections.Counter()
for line in open(d + "/status.jsonl"):
    j = json.loads(line)
    shards[j["sensor_id"]].add(j["shard"])
    status_n[j["shard"]] += 1
params = collections.defaultdict(set)
for line in open(d + "/params.jsonl"):
    j = json.loads(line)
    params[j["sensor_id"]].add(j["kind"])
ids = ["sim%d" % i for i in range(n)]
one = sum(1 for i in ids if len(shards[i]) == 1)
right = sum(1 for i in ids if shards[i] == {"%d/2" % (fnv(i) % 2)})
two = sum(1 for i in ids if len(shards[i]) > 1)
none = sum(1 for i in ids if not shards[i])
with_params = sum(1 for i in ids if params[i])
in0 = sum(1 for i in ids if fnv(i) % 2 == 0)
print("sensors %d (shard 0 by the hash: %d, shard 1: %d)" % (n, in0, n - in0))
print("status from exactly one shard: %d; the hash's shard: %d; from both: %d; no status: %d" % (one, right, two, none))
print("status messages per shard: %s" % dict(status_n))
print("sensors with params: %d (accel %d, mag %d, gyro %d)" % (with_params,
      sum(1 for i in ids if "accel" in params[i]), sum(1 for i in ids if "mag" in params[i]),
      sum(1 for i in ids if "gyro" in params[i])))
PY
for f in pub s0 s1; do echo "--- $f"; grep -v '^sim[0-9]*:' "$dir/$f.err" | tail -n 3; done
