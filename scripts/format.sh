#!/usr/bin/env bash
# Formats circlemetry's C++ sources with clang-format (Debian's, .clang-format at the root).
#   scripts/format.sh           # rewrite the files in place
#   scripts/format.sh --check   # change nothing; list what is not formatted, exit 1 if any
#                               # (ctest build/sources_are_clang_formatted; exit 77 = skipped
#                               # when clang-format is not installed)
set -euo pipefail
cd "$(dirname "$0")/.."
CLANG_FORMAT=${CLANG_FORMAT:-clang-format}
if ! command -v "$CLANG_FORMAT" >/dev/null; then
  echo "format: $CLANG_FORMAT not found (Debian package clang-format; scripts/setup.sh installs it)" >&2
  exit 77
fi
# Every C++ source of the project; a checkout's files, or the tree's when it is not a git clone.
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  mapfile -t files < <(git ls-files --cached --others --exclude-standard -- '*.cc' '*.h')
else
  mapfile -t files < <(find core calib metrology synth tools pybind tests fuzz bench examples \
                         -name '*.cc' -o -name '*.h' 2>/dev/null | sort)
fi
if [ "${1:-}" = --check ]; then
  bad=()
  for f in "${files[@]}"; do
    [ -f "$f" ] || continue
    "$CLANG_FORMAT" --dry-run --Werror "$f" >/dev/null 2>&1 || bad+=("$f")
  done
  if ((${#bad[@]})); then
    echo "format: ${#bad[@]} file(s) not clang-formatted (run scripts/format.sh):" >&2
    printf '  %s\n' "${bad[@]}" >&2
    exit 1
  fi
  echo "format: ${#files[@]} files clang-formatted"
  exit 0
fi
for f in "${files[@]}"; do
  [ -f "$f" ] && "$CLANG_FORMAT" -i "$f"
done
