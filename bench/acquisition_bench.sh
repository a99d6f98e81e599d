#!/bin/sh
# Acquisition benchmarks through a pty pair (bench/README-acquisition.md). Prints a markdown table.
# Usage: bench/acquisition_bench.sh [build dir, default build/ci]
set -e
build=${1:-build/ci}
cmake --build "$build" -j2 --target acquisition_pty_bench silo >/dev/null
"$build/bench/acquisition_pty_bench" all --seconds 10
