#!/usr/bin/env bash
# Sets up (scripts/setup.sh), then runs the whole test suite: GoogleTest through ctest, then pytest
# with Debian's python3 against the module in build/python, then the fuzzing smoke run
# (scripts/fuzz.sh: every libFuzzer target briefly on its seeds, in build-fuzz/; docs/fuzzing.md).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
BUILD_DIR=${BUILD_DIR:-build}
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "${JOBS:-$(nproc)}"
if [ -d tests/python ] && ls tests/python/test_*.py >/dev/null 2>&1; then
  PYTHONPATH="$PWD/$BUILD_DIR/python${PYTHONPATH:+:$PYTHONPATH}" CIRCLEMETRY_BUILD_DIR="$PWD/$BUILD_DIR" \
    /usr/bin/python3 -m pytest -q tests/python
fi
# FUZZ_SECONDS per target; 10 targets at 12 s stay under 3 minutes even on one core. A fixed seed
# (FUZZ_SEED) makes the smoke a gate that gives the same verdict on the same code; finding new
# bugs is the long runs' job (bench/fuzz_long.sh, a new seed each time).
scripts/fuzz.sh --seconds-per-target "${FUZZ_SECONDS:-12}" --seed "${FUZZ_SEED:-1}"
