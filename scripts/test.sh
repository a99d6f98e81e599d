#!/usr/bin/env bash
# Sets up a Debian 12 machine, builds silo with the CI preset (warnings are errors) and runs the
# whole test suite through ctest. This is what .ci/run calls.
#   bash scripts/test.sh                 the suite (about 11 minutes on 2 cores, set-up and build included)
#   bash scripts/test.sh --sanitizers    then the whole suite again under ASan+UBSan (preset asan) and
#                                        the acquisition threads under TSan (preset tsan): about 30 more
#                                        minutes on 2 cores, so CI does not run it (docs/testing.md)
set -euo pipefail
self="$(cd "$(dirname "$0")" && pwd)/$(basename "$0")"
cd "$(dirname "$0")/.."
sanitizers=0
for arg in "$@"; do
  case $arg in
    --sanitizers) sanitizers=1 ;;
    -h|--help) sed -n '2,7s/^# \{0,1\}//p' "$self"; exit 0 ;;
    *) echo "scripts/test.sh: unknown option '$arg' (options: --sanitizers, --help)" >&2; exit 2 ;;
  esac
done
# LIGGGHTS, chromium and clang-format too, so the comparison, browser and format tests run instead of skipping
bash scripts/setup.sh --with-liggghts --with-browser --with-lint
cmake --preset ci >/dev/null
cmake --build --preset ci
ctest --preset ci
if [ "$sanitizers" = 1 ]; then
  cmake --preset asan >/dev/null
  cmake --build --preset asan
  ctest --preset asan
  cmake --preset tsan >/dev/null
  cmake --build build/tsan -j2 --target acquisition_tests silo
  ctest --preset tsan -L acquisition
fi
