#!/bin/sh
# Builds and runs the calibration coverage benchmark; prints a Markdown table (bench/README-calibration.md).
set -e
cd "$(dirname "$0")/.."
cmake --build build/ci -j2 --target calibration_coverage >/dev/null
build/ci/bench/calibration_coverage "${1:-20000}"
