#!/usr/bin/env bash
# Fails when a C++ source of the tree differs from what clang-format makes of it with the
# repository's .clang-format (the ctest lint.format). Each differing line is reported as
# file:line by clang-format itself. To reformat: bash scripts/check_format.sh --fix
# Usage: scripts/check_format.sh [--fix] [clang-format binary]
set -euo pipefail
cd "$(dirname "$0")/.."
fix=0
if [ "${1:-}" = --fix ]; then fix=1; shift; fi
clang_format=${1:-clang-format}
command -v "$clang_format" >/dev/null || { echo "check_format: '$clang_format' not found (scripts/setup.sh --with-lint)" >&2; exit 2; }
mapfile -t files < <(find core acquisition simulation analysis calibration dem_fit live app tests bench \
  -type f \( -name '*.cpp' -o -name '*.hpp' -o -name '*.h' \) | sort)
if [ "$fix" = 1 ]; then
  "$clang_format" -i --style=file "${files[@]}"
  exit 0
fi
report=$(mktemp)
trap 'rm -f "$report"' EXIT
if ! "$clang_format" --dry-run -Werror --style=file "${files[@]}" 2>"$report"; then
  awk -F': error:' '/: error:/ { if (n++ < 20) print $1 ": not formatted as .clang-format says" }' "$report" >&2
  echo "check_format: $(grep -c ': error:' "$report") places in" \
    "$(grep ': error:' "$report" | cut -d: -f1 | sort -u | wc -l) files differ; run bash scripts/check_format.sh --fix" >&2
  exit 1
fi
echo "check_format: ${#files[@]} files formatted as .clang-format says"
