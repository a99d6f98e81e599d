#!/bin/sh
# The built-in DEM benchmark (bench/README-simulation.md): particle-steps per second on the reduced
# silo (D_silo/d = 10, D/d = 4.5) for soft and hard grains, and the paper's central finding from full
# discharges: Q(h) constant for hard frictional grains, falling with h for soft low-friction ones.
# Usage: bench/dem_bench.sh [BUILD_DIR] [WORK_DIR]     (e.g. build/release /tmp/dem_bench)
set -eu
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-build/release}
work=${2:-${TMPDIR:-/tmp}/silo-dem-bench}
bench="$build/bench/dem_bench"
[ -x "$bench" ] || { echo "dem_bench not built: cmake --build $build --target dem_bench" >&2; exit 1; }
mkdir -p "$work"
# Idle OpenMP threads sleep instead of spinning: on a shared 2-core machine spinning barriers
# cost more than they save.
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
for case in reduced_soft reduced_hard; do
  echo "=== $case ==="
  "$bench" "$here/dem_configs/$case.toml" --threads 1,2 --perf-time 0.3 --full --packing "$work/$case.packing" \
    --save "$work/$case.h5"
  echo
done
# LIGGGHTS side by side (another issue): when `liggghts` is installed, bench/dem_liggghts.sh runs the
# same two cases and prints its particle-steps/s and Q(h) beside the figures above.
if command -v liggghts >/dev/null 2>&1 && [ -x "$here/dem_liggghts.sh" ]; then
  "$here/dem_liggghts.sh" "$work"
elif command -v liggghts >/dev/null 2>&1; then
  echo "LIGGGHTS comparison: liggghts is installed, bench/dem_liggghts.sh not written yet (separate issue)"
else
  echo "LIGGGHTS comparison: skipped (liggghts not installed; hook bench/dem_liggghts.sh)"
fi
