#!/usr/bin/env bash
# Installs everything circlemetry needs (Debian 12 packages) and builds it into build/.
# Idempotent: when every package is present it skips apt entirely, and the build is incremental.
#   scripts/setup.sh            # install + build (Release)
#   BUILD_DIR=build-asan CMAKE_ARGS=-DCIRCLEMETRY_SANITIZE=ON scripts/setup.sh
#   SETUP_SKIP_BUILD=1 SETUP_EXTRA_PACKAGES="clang" scripts/setup.sh   # packages only, plus these
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libopencv-dev libceres-dev libyaml-cpp-dev nlohmann-json3-dev
  libmrcal-dev mrcal python3-mrcal
  libpng-dev libtiff-dev  # core/src/direct_image_readers.cc (OpenCV links them too)
  libgtest-dev googletest pybind11-dev python3-dev
  python3-numpy python3-opencv python3-pytest python3-yaml python3-venv python3-pip mypy chromium
  clang-format  # scripts/format.sh --check, the ctest build/sources_are_clang_formatted
  python3-distributed  # Dask (pulls python3-dask): examples/measure_gear_dask.py, docs/scaling.md
)
read -r -a extra <<<"${SETUP_EXTRA_PACKAGES:-}"
PACKAGES+=("${extra[@]}")

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq -o DPkg::Lock::Timeout=600 "${missing[@]}" >/dev/null
fi
# pycolmap from PyPI: COLMAP's own reader of our cameras.txt in tests/python/test_camera_exports.py
# (which skips without it). Debian's Python is externally managed, hence --break-system-packages;
# --no-deps keeps Debian's numpy, which python3-mrcal and python3-opencv are built against.
if ! /usr/bin/python3 -c "import pycolmap" 2>/dev/null; then
  /usr/bin/python3 -m pip install -q --break-system-packages --no-deps --root-user-action=ignore \
    --retries 2 --timeout 30 "pycolmap==4.2.1" ||
    echo "setup: pycolmap not installed; the COLMAP reader test will skip" >&2
fi
[ "${SETUP_SKIP_BUILD:-0}" = 1 ] && exit 0

BUILD_DIR=${BUILD_DIR:-build}
JOBS=${JOBS:-$(nproc)}
# The Python module is built for Debian's interpreter: it is the one where python3-mrcal and
# numpy 1.x live (the python3 first on PATH may be a different build without them).
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DPython_EXECUTABLE=/usr/bin/python3 ${CMAKE_ARGS:-} >/dev/null
cmake --build "$BUILD_DIR" -j "$JOBS"
