#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/, docs/fuzzing.md) with clang, ASan and UBSan into build-fuzz/
# and runs each one for a bounded time on a copy of its seed corpus, then prints a table of
# executions and findings. Exit status 1 on any finding (its reproducer is printed), 2 on bad usage.
#   scripts/fuzz.sh                                # 30 s per target, as many at once as cores
#   scripts/fuzz.sh --seconds-per-target 12        # the smoke run of scripts/test.sh
#   scripts/fuzz.sh --targets "board_yaml gear_yaml" --seconds-per-target 600 --jobs 1
#   scripts/fuzz.sh --build-only
#   scripts/fuzz.sh --seed 1                       # the same mutations on every run (CI's smoke)
# Environment: FUZZ_BUILD_DIR (default build-fuzz), JOBS (build jobs, default nproc), FUZZ_WORK
# (where the corpora grow and findings land, default build-fuzz/run; emptied first; the seeds in
# fuzz/corpus/ are only read), FUZZ_STRICT=1 (only InputError counts as a rejection).
# Reproduce a finding: build-fuzz/fuzz/<target>_fuzzer <reproducer>  (FUZZ_VERBOSE=1 says more).
# A finding prints its reproducer's bytes (base64, up to 4 KiB) and the run's seed, so that a run on
# another machine (CI) can be replayed from its log alone.
set -euo pipefail
cd "$(dirname "$0")/.."

SECONDS_PER_TARGET=30
RUN_JOBS=$(nproc)
TARGETS=""
BUILD_ONLY=0
SEED=0  # 0: libFuzzer picks one
usage() { sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
while (($#)); do
  case "$1" in
    --seconds-per-target) SECONDS_PER_TARGET=${2:?}; shift 2 ;;
    --jobs) RUN_JOBS=${2:?}; shift 2 ;;
    --targets) TARGETS=${2:?}; shift 2 ;;
    --build-only) BUILD_ONLY=1; shift ;;
    --seed) SEED=${2:?}; shift 2 ;;
    -h|--help) usage ;;
    *) echo "fuzz: unknown argument '$1'" >&2; usage ;;
  esac
done
[[ "$SEED" =~ ^[0-9]+$ ]] || { echo "fuzz: seed '$SEED' is not a non-negative integer" >&2; exit 2; }
for v in "$SECONDS_PER_TARGET" "$RUN_JOBS"; do
  [[ "$v" =~ ^[1-9][0-9]*$ ]] || { echo "fuzz: '$v' is not a positive integer" >&2; exit 2; }
done

# The libraries' packages are scripts/setup.sh's; the fuzz build adds clang and the compiler-rt
# runtimes (libFuzzer, ASan, UBSan), which Debian's clang only recommends.
SETUP_SKIP_BUILD=1 SETUP_EXTRA_PACKAGES="clang libclang-rt-14-dev" scripts/setup.sh

BUILD_DIR=${FUZZ_BUILD_DIR:-build-fuzz}
JOBS=${JOBS:-$(nproc)}
# -O2 with line tables for the reports, and without NDEBUG: assert() and Eigen's index checks
# stay on, so an index out of range is a finding rather than a silent read.
CXX=clang++ cmake -S . -B "$BUILD_DIR" -G Ninja -DCIRCLEMETRY_FUZZ=ON \
  -DCIRCLEMETRY_BUILD_TESTS=OFF -DCIRCLEMETRY_BUILD_BENCH=OFF -DCIRCLEMETRY_BUILD_PYTHON=OFF \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -gline-tables-only" \
  >/dev/null
BUILD_DIR=$(cd "$BUILD_DIR" && pwd)
build_start=$SECONDS
cmake --build "$BUILD_DIR" --target fuzzers -j "$JOBS"
echo "fuzz: build took $((SECONDS - build_start)) s" >&2
((BUILD_ONLY)) && exit 0

if [ -z "$TARGETS" ]; then
  TARGETS=$(cd fuzz && ls ./*_fuzzer.cc | sed 's|^\./||; s|_fuzzer\.cc$||' | tr '\n' ' ')
fi
for t in $TARGETS; do
  if [ ! -x "$BUILD_DIR/fuzz/${t}_fuzzer" ]; then
    echo "fuzz: no target '$t' in $BUILD_DIR/fuzz" >&2
    exit 2
  fi
done
WORK=${FUZZ_WORK:-$BUILD_DIR/run}
rm -rf "$WORK"
mkdir -p "$WORK"
WORK=$(cd "$WORK" && pwd)

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

# One target: its seeds are copied into a scratch corpus that the run grows; the log and any
# reproducer (crash-*, leak-*, timeout-*, oom-*) stay in $WORK/<target>/. The target's stdout and
# stderr are closed (libmrcal prints every parse error); libFuzzer and the sanitizers still report
# through their own copy of stderr.
run_one() {
  local t=$1 bin="$BUILD_DIR/fuzz/${1}_fuzzer" dir="$WORK/$1" rc=0
  mkdir -p "$dir/corpus" "$dir/findings"
  if [ -d "fuzz/corpus/$t" ]; then cp -R "fuzz/corpus/$t/." "$dir/corpus/"; fi
  local dict=()
  if [ -f "fuzz/dict/$t.dict" ]; then dict=(-dict="$PWD/fuzz/dict/$t.dict"); fi
  "$bin" -max_total_time="$SECONDS_PER_TARGET" -timeout=10 -rss_limit_mb=2048 -seed="$SEED" \
    -print_final_stats=1 -close_fd_mask=3 -artifact_prefix="$dir/findings/" "${dict[@]}" \
    "$dir/corpus" >"$dir/log" 2>&1 || rc=$?
  echo "$rc" >"$dir/rc"
}

n=$(wc -w <<<"$TARGETS")
echo "fuzz: $n targets, ${SECONDS_PER_TARGET} s each, $RUN_JOBS at a time; work in $WORK" >&2
run_start=$SECONDS
running=0
for t in $TARGETS; do
  if ((running >= RUN_JOBS)); then
    wait -n || true
    running=$((running - 1))
  fi
  run_one "$t" &
  running=$((running + 1))
done
wait || true
run_time=$((SECONDS - run_start))

# The table: executions and exec/s from libFuzzer's final statistics. A finding is a reproducer
# file, a sanitizer report in the log, a non-zero exit, or a run without statistics.
printf '\n%-16s %12s %9s %8s %9s %10s\n' target executions exec/s crashes timeouts sanitizer
total=0
findings=()
for t in $TARGETS; do
  dir="$WORK/$t"
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$dir/log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$dir/log" | tail -1)
  crashes=$(find "$dir/findings" -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'oom-*' \) |
            wc -l)
  timeouts=$(find "$dir/findings" -type f -name 'timeout-*' | wc -l)
  reports=$(grep -c -E '^==[0-9]+==ERROR: (Address|Leak)Sanitizer|runtime error:' "$dir/log" ||
            true)
  rc=$(cat "$dir/rc")
  printf '%-16s %12s %9s %8s %9s %10s\n' "$t" "${execs:-?}" "${rate:-?}" "$crashes" "$timeouts" \
    "$reports"
  total=$((total + ${execs:-0}))
  if ((crashes + timeouts + reports)) || [ "$rc" != 0 ] || [ -z "$execs" ]; then
    findings+=("$t")
  fi
done
printf '%-16s %12s\n' total "$total"
echo "fuzz: $(date -u +%Y-%m-%dT%H:%M:%SZ): $n targets in ${run_time} s" >&2

if ((${#findings[@]})); then
  for t in "${findings[@]}"; do
    dir="$WORK/$t"
    echo "fuzz: FINDING in $t (exit $(cat "$dir/rc")); log $dir/log" >&2
    sed -n 's/^INFO: Seed: /fuzz:   seed: /p' "$dir/log" | head -1 >&2
    find "$dir/findings" -type f ! -name 'slow-unit-*' | while read -r f; do
      echo "fuzz:   reproducer: $f" >&2
      if (($(stat -c %s "$f") <= 4096)); then
        echo "fuzz:   its bytes (base64; base64 -d > file): $(base64 -w0 "$f")" >&2
      fi
    done
    grep -m 5 -E 'ERROR: |runtime error:|==fuzz== FINDING|deadly signal' "$dir/log" |
      sed 's/^/fuzz:   /' >&2 || true
    echo "fuzz:   reproduce: $BUILD_DIR/fuzz/${t}_fuzzer <reproducer>" >&2
  done
  exit 1
fi
echo "fuzz: no findings" >&2
