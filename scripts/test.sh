#!/usr/bin/env bash
# Sets up a Debian 12 machine, builds silo with the CI preset (warnings are errors) and runs the
# whole test suite through ctest. This is what .ci/run calls.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --with-liggghts  # LIGGGHTS too, so its comparison tests run instead of skipping
cmake --preset ci >/dev/null
cmake --build --preset ci
ctest --preset ci
