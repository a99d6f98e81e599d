#!/bin/sh
# LIGGGHTS on the reduced silos of the DEM benchmark (bench/dem_configs/*.toml: D_silo/d = 10,
# soft and hard grains), for the side-by-side table of bench/dem_bench.sh: particle-steps per second
# of the discharge and the flow rate Q. See bench/README-liggghts.md.
# Usage: bench/liggghts_compare.sh [WORK_DIR] [BUILD_DIR]
#   env: NP (MPI ranks, 2), MAX_TIME (s of discharge, default: the config's), CASES, SILO (silo binary)
set -eu
here=$(cd "$(dirname "$0")" && pwd)
work=${1:-${TMPDIR:-/tmp}/silo-dem-bench}
build=${2:-}
np=${NP:-2}
cases=${CASES:-"reduced_soft reduced_hard"}
if [ -z "${SILO:-}" ]; then
  for b in "$build" build/release build/ci build/dev; do
    if [ -n "$b" ] && [ -x "$b/app/silo" ]; then SILO="$b/app/silo"; break; fi
  done
fi
[ -n "${SILO:-}" ] && [ -x "$SILO" ] || { echo "liggghts_compare: no silo binary (build it, or set SILO=)" >&2; exit 1; }
command -v liggghts >/dev/null 2>&1 || { echo "LIGGGHTS comparison: skipped (liggghts not installed: scripts/setup.sh --with-liggghts)"; exit 0; }
mkdir -p "$work"

printf '%-13s %6s %5s %10s %14s %12s %12s %s\n' case grains ranks "wall (s)" "particle-st/s" "Q (kg/s)" "Q (grains/s)" termination
for case in $cases; do
  cfg="$work/liggghts_$case.toml"
  deck="$work/liggghts_$case"
  if [ -n "${MAX_TIME:-}" ]; then
    sed "s/^max_time *=.*/max_time = $MAX_TIME/" "$here/dem_configs/$case.toml" > "$cfg"
  else
    cp "$here/dem_configs/$case.toml" "$cfg"
  fi
  "$SILO" simulate --engine liggghts "$cfg" -o "$deck" --np "$np" --force --run -q > /dev/null
  "$SILO" import liggghts "$deck" -o "$work/liggghts_$case.h5" --no-snapshots > /dev/null
  rm -rf "$work/liggghts_$case.csv" && mkdir -p "$work/liggghts_$case.csv"
  "$SILO" export "$work/liggghts_$case.h5" --csv "$work/liggghts_$case.csv" > /dev/null
  # Discharge rate: sum of particle-steps over sum of loop time, from the opening on.
  rate=$(awk '/^SILO_OPEN/ {open=1} open && /^Loop time of/ {t+=$4; ps+=$9*$12; wall+=$4} END {if (t>0) printf "%.3g %.1f", ps/t, wall; else print "nan nan"}' "$deck/log.liggghts")
  grains=$(awk '/^SILO_OPEN/ {print $4}' "$deck/log.liggghts")
  term=$(awk '/^SILO_END/ {print $6}' "$deck/log.liggghts")
  dsilo=$(awk -F= '/^\[silo\]/ {s=1} s && $1 ~ /^diameter *$/ {print $2+0; exit}' "$cfg")
  # Q: mean over the windows with t > 0.3 s (start-up) and h >= D_silo, as the DEM benchmark bins it.
  q=$(awk -F, -v dsilo="$dsilo" 'NR==1 {for (i=1;i<=NF;i++) {split($i,a," "); c[a[1]]=i}; next}
        $c["time"] > 0.3 && $c["fill_height"] >= dsilo && $c["flow_rate"] > 0 {q+=$c["flow_rate"]; g+=$c["flow_rate_grains"]; n++}
        END {if (n) printf "%.4g %.4g", q/n, g/n; else print "nan nan"}' "$work/liggghts_$case.csv/liggghts_$case.discharge.csv")
  set -- $rate
  ps=$1; wall=$2
  set -- $q
  printf '%-13s %6s %5s %10s %14s %12s %12s %s\n' "$case" "$grains" "$np" "$wall" "$ps" "$1" "$2" "$term"
done
