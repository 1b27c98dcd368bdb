#!/usr/bin/env bash
# The report of the shards in $OUT/shards (every one of them, checked), into $OUT/report.
set -euo pipefail
"${ROLLATOR:-rollator}" experiment merge "${OUT:-sharded}/shards" --out "${OUT:-sharded}/report"
