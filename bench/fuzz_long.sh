#!/usr/bin/env bash
# The long fuzzing run (docs/fuzzing.md): every libFuzzer target for SECONDS (default 300) on its
# seeds, as many at once as cores, then the table of executions and findings from scripts/fuzz.sh
# and whether the run reached MIN_EXECS executions in total (default 10 million, the bar of
# docs/fuzzing.md). Exit 1 on any finding or when the total falls short.
#   bench/fuzz_long.sh                          # about 25 min on 2 cores
#   bench/fuzz_long.sh --seconds-per-target 60 --min-execs 0
set -euo pipefail
cd "$(dirname "$0")/.."

SECONDS_PER_TARGET=300
MIN_EXECS=10000000
RUN_JOBS=$(nproc)
while (($#)); do
  case "$1" in
    --seconds-per-target) SECONDS_PER_TARGET=${2:?}; shift 2 ;;
    --min-execs) MIN_EXECS=${2:?}; shift 2 ;;
    --jobs) RUN_JOBS=${2:?}; shift 2 ;;
    *) sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2 ;;
  esac
done

table=$(mktemp)
trap 'rm -f "$table"' EXIT
rc=0
scripts/fuzz.sh --seconds-per-target "$SECONDS_PER_TARGET" --jobs "$RUN_JOBS" | tee "$table" ||
  rc=$?
total=$(awk '$1 == "total" { print $2 }' "$table")
if ((rc == 0)) && ((${total:-0} < MIN_EXECS)); then
  echo "fuzz_long: ${total:-0} executions in total, fewer than $MIN_EXECS: run longer" >&2
  rc=1
elif ((rc == 0)); then
  echo "fuzz_long: ${total} executions in total (at least $MIN_EXECS), no findings" >&2
fi
exit "$rc"
