#!/bin/sh
# The twin experiment of the DEM calibration at a reduced-silo size (bench/README-demfit.md).
# Usage: bench/demfit_twin.sh [BUILD_DIR] [extra demfit_twin options]
# Default: D_silo = 0.08 m, D = 0.04 m, 1500 grains, 3 s of discharge, 12-point Latin hypercube in
# (log10 Y_m, e_n), one seed per design point, the truth Y_m = 2e5 Pa, e_n = 0.5 (filled with another
# seed), 2 jobs. Prints the recovered values, errors, pulls, the wall and CPU time of design plus
# fit, and the machine's load before and after.
set -e
build=${1:-build/release}
[ $# -gt 0 ] && shift
work=${DEMFIT_WORK:-$(mktemp -d /tmp/demfit_twin.XXXXXX)}
echo "design runs in $work"
echo "load before: $(uptime)"
for size in ${DEMFIT_SIZES:-1500}; do
  echo "== $size grains =="
  /usr/bin/time -f "time: %U s user, %S s sys, %e s wall" \
    "$build/bench/demfit_twin" --grains "$size" --orifice 0.04 --max-time "${DEMFIT_TIME:-3}" --jobs "${DEMFIT_JOBS:-2}" \
    --work "$work/n$size" "$@"
done
echo "load after: $(uptime)"
