#!/usr/bin/env bash
# GNU parallel: N shards, J at a time, on this machine or several (HOSTS, parallel's --sshlogin
# list; ':' is this machine), then merged. Remote hosts need this repository and rollator at the
# same path and $OUT on a shared file system (or add --return and --cleanup for the shard files).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
N=${N:-8}
seq 0 $((N - 1)) | parallel --sshlogin "${HOSTS:-:}" --jobs "${J:-2}" --halt now,fail=1 \
  --env ROLLATOR --env TRIALS --env OUT --env THREADS \
  "$here/course-shard.sh" {} "$N"
"$here/merge.sh"
