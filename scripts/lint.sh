#!/usr/bin/env bash
# clang-tidy with the repository's .clang-tidy (bugprone-*, performance-*) over the sources of the
# libraries and the CLI, from a configured build's compile_commands.json. About 5 s a file (10 min
# on one core for the tree), so it is not a timed ctest; run it before a large change lands.
# Usage: scripts/lint.sh [build dir, default build/ci] [files ...]
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build/ci}
shift || true
[ -f "$build/compile_commands.json" ] || { echo "lint: $build/compile_commands.json not found (cmake --preset ci)" >&2; exit 2; }
command -v clang-tidy >/dev/null || { echo "lint: clang-tidy not found (scripts/setup.sh --with-lint)" >&2; exit 2; }
if [ $# -eq 0 ]; then
  mapfile -t files < <(find core acquisition simulation analysis calibration dem_fit live app -name '*.cpp' | sort)
else
  files=("$@")
fi
findings=0
for f in "${files[@]}"; do
  out=$(clang-tidy -p "$build" --quiet "$f" 2>/dev/null || true)
  hits=$(grep -E '^/.*: (warning|error):' <<<"$out" || true)
  if [ -n "$hits" ]; then
    echo "$hits"
    findings=$((findings + $(wc -l <<<"$hits")))
  fi
done
if [ "$findings" -gt 0 ]; then
  echo "lint: $findings findings in ${#files[@]} files" >&2
  exit 1
fi
echo "lint: ${#files[@]} files clean"
