#!/bin/sh
# Prints the coarse-graining timing table (bench/README-cg.md). Usage: bench/cg_bench.sh [build dir]
set -e
build=${1:-build/ci}
cmake --build "$build" --target cg_bench -j2 >/dev/null
taskset -c 0 "$build/bench/cg_bench" 2>/dev/null || "$build/bench/cg_bench"
