#!/usr/bin/env bash
# One shard of the powered course (the high compliance class, predictive against manual):
#   course-shard.sh K N     runs shard K (from 0) of N into $OUT/shards.
# Every scheduler recipe beside this file runs it once per index; `merge.sh` makes the report.
# Settings from the environment: TRIALS (per mode, 100), OUT (sharded), ROLLATOR (rollator),
# THREADS (1: one core per shard; the scheduler runs the shards side by side).
set -euo pipefail
k=${1:?usage: course-shard.sh K N}
n=${2:?usage: course-shard.sh K N}
"${ROLLATOR:-rollator}" experiment course --trials "${TRIALS:-100}" --world thesis-course \
  --population high --modes predictive --label powered-high \
  --threads "${THREADS:-1}" --shard "$k/$n" --out "${OUT:-sharded}/shards"
