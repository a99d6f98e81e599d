#!/bin/sh
# The built-in DEM benchmark (bench/README-simulation.md).
#  1. Speed at the issue's geometry (D_silo/d = 10, D/d = 4.5, soft and hard grains): particle-steps per
#     wall and per CPU second for 1 and 2 threads, where the time goes, and LIGGGHTS 3.8 on the same
#     packing in the same run (2 MPI ranks): its particle-steps per wall and CPU second, the ratio, and
#     Q of both with its standard error over the same windows.
#  2. The paper's central finding from whole discharges: Q(h) constant for hard frictional grains
#     (tall_hard: D/d = 5.5, h0 ~ 4 D_silo; at D/d = 4.5 they clog), falling with h for soft low-friction
#     ones (reduced_soft), as slope dQ/dh D_silo / <Q> with its error over a window of h/D_silo.
#  3. The paper's soft case at full size (paper_soft, ~14,000 grains, the whole discharge) with FULL_SIZE=1.
# Usage: bench/dem_bench.sh [BUILD_DIR] [WORK_DIR]     (e.g. build/release /tmp/dem_bench)
#   env: PERF_TIME (s of discharge for the speed runs, >= 0.2; default 1.0 soft, 0.3 hard),
#        LIGGGHTS=0 (skip it), NP (ranks, 2), REPEAT (rounds of silo then LIGGGHTS, 3; the best of each),
#        CENTRAL=0 (skip the whole discharges), FULL_SIZE=1 (add the full-size soft case),
#        SPEED_CASES (default "reduced_soft reduced_hard")
set -eu
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-build/release}
work=${2:-${TMPDIR:-/tmp}/silo-dem-bench}
bench="$build/bench/dem_bench"
np=${NP:-2}
repeat=${REPEAT:-3}
[ -x "$bench" ] || { echo "dem_bench not built: cmake --build $build --target dem_bench" >&2; exit 1; }
mkdir -p "$work"
# Idle OpenMP threads spin briefly (30000 spins, some 10 microseconds), then sleep: as `silo simulate`
# sets them (app/src/cmd_simulate.cpp). Sleeping at once (PASSIVE alone) cost 18 % of the 2-thread
# wall time on the quiet machine (bench/README-simulation.md); unbounded spinning costs far more
# than it saves on a shared machine.
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
export GOMP_SPINCOUNT=${GOMP_SPINCOUNT:-30000}
echo "# $(date -u '+%Y-%m-%d %H:%M UTC'), $(nproc) cores, load: $(cut -d' ' -f1-3 /proc/loadavg)"

have_liggghts=0
if [ "${LIGGGHTS:-1}" != 0 ] && command -v liggghts >/dev/null 2>&1 && command -v mpirun >/dev/null 2>&1; then
  have_liggghts=1
fi
root_flag=""
[ "$(id -u)" = 0 ] && root_flag=--allow-run-as-root

# LIGGGHTS from the same packing: deck, restart from the packing, run, import, Q over the same windows.
liggghts_case() {  # case config packing skip
  case=$1 cfg=$2 packing=$3 skip=$4
  deck="$work/liggghts_$case"
  sed "s/^max_time *=.*/max_time = $perf/" "$cfg" > "$work/liggghts_$case.toml"
  "$bench" "$work/liggghts_$case.toml" --packing "$packing" --liggghts-deck "$deck" --np "$np" > /dev/null
  times=$( (cd "$deck" && /usr/bin/time -f '%U %S %e' mpirun $root_flag --mca mpi_yield_when_idle 1 -np "$np" liggghts -in in.silo \
            -log log.liggghts -screen screen.txt) 2>&1 | tail -1)
  # particle-steps from LIGGGHTS' own loop accounting: sum of steps x atoms after the opening
  lps=$(awk '/^SILO_OPEN/ {open=1} open && /^Loop time of/ {ps+=$9*$12} END {printf "%.6g", ps}' "$deck/log.liggghts")
  lq=$("$bench" --analyze "$deck" --skip "$skip" | awk '/^RESULT Q/ {print $3, $4, $6}')
  echo "$lps $times $lq"
}

speed_case() {  # case config perf_time
  case=$1 cfg=$2 perf=$3
  shift 3
  echo "=== speed: $case $* ==="
  out="$work/$case.speed.txt"
  rounds="$work/$case.rounds.txt"
  : > "$rounds"
  # REPEAT rounds, silo then LIGGGHTS in each, so that both see the same minutes of a shared machine;
  # round 1 also runs silo on 1 thread. Each engine's best round is its least disturbed one.
  r=1
  while [ "$r" -le "$repeat" ]; do
    threads=2
    [ "$r" = 1 ] && threads=1,2
    "$bench" "$cfg" --threads "$threads" --perf-time "$perf" --skip 0.1 --packing "$work/$case.packing" "$@" > "$out.$r"
    [ "$r" = 1 ] && cat "$out.1" && cp "$out.1" "$out"
    silo=$(awk '/^RESULT perf threads 2 / {print $6, $8, $10, $12, $13}' "$out.$r")
    lig="- - - - - -"
    [ "$have_liggghts" = 1 ] && lig=$(liggghts_case "$case" "$cfg" "$work/$case.packing" 0.1)
    echo "$r $silo $lig" >> "$rounds"
    r=$((r + 1))
  done
  awk -v np="$np" -v have="$have_liggghts" '
    # round  silo: psteps wall cpu Q dQ   LIGGGHTS: psteps user sys wall Q dQ
    { r[NR] = $1; ps[NR] = $2; wall[NR] = $3; cpu[NR] = $4; q = $5; qe = $6
      lps[NR] = $7; lcpu[NR] = $8 + $9; lwall[NR] = $10; lq = $11; lqe = $12 }
    END {
      printf "\n%-6s %14s %14s %14s %14s %10s\n", "round", "silo p-steps/s", "(per cpu-s)", "LIGGGHTS p-st/s", "(per cpu-s)", "ratio"
      bs = 0; bl = 0
      for (k = 1; k <= NR; ++k) {
        s = ps[k] / wall[k]; if (s > bs) { bs = s; bsc = ps[k] / cpu[k] }
        if (have == 1) {
          l = lps[k] / lwall[k]; if (l > bl) { bl = l; blc = lps[k] / lcpu[k] }
          printf "%-6d %14.4g %14.4g %14.4g %14.4g %10.2f\n", k, s, ps[k] / cpu[k], l, lps[k] / lcpu[k], s / l
        } else printf "%-6d %14.4g %14.4g %14s %14s %10s\n", k, s, ps[k] / cpu[k], "-", "-", "-"
      }
      printf "\n%-26s %12s %12s %14s %12s %12s\n", "engine (2 cores), best", "p-steps/s", "p-steps/cpu-s", "Q [kg/s]", "+-", "p-steps"
      printf "%-26s %12.4g %12.4g %14.5f %12.5f %12.4g\n", "silo DEM, 2 threads", bs, bsc, q, qe, ps[1]
      if (have == 1) {
        printf "%-26s %12.4g %12.4g %14.5f %12.5f %12.4g\n", "LIGGGHTS 3.8, " np " ranks", bl, blc, lq, lqe, lps[1]
        printf "ratio silo/LIGGGHTS (best of %d rounds each): %.2f per wall second, %.2f per CPU second; Q difference %.5f +- %.5f kg/s\n",
               NR, bs / bl, bsc / blc, q - lq, sqrt(qe * qe + lqe * lqe)
      } else print "LIGGGHTS comparison: skipped (needs liggghts and mpirun)"
    }' "$rounds"
  echo
}

# 1. Speed at the issue's geometry (the hard grains clog D/d = 4.5 after about 0.4 s, but flow during
#    the first PERF_TIME seconds).
for case in ${SPEED_CASES:-reduced_soft reduced_hard}; do
  t=0.3
  [ "$case" = reduced_soft ] && t=1.0
  speed_case "$case" "$here/dem_configs/$case.toml" "${PERF_TIME:-$t}"
done

# 2. The central finding: whole discharges.
if [ "${CENTRAL:-1}" != 0 ]; then
  echo "=== central finding: soft, mu = 0.03 (Q falls with h) ==="
  "$bench" "$here/dem_configs/reduced_soft.toml" --threads 2 --perf-time 0.1 --full --packing "$work/reduced_soft.packing" \
    --fit 1.0,2.75 --save "$work/reduced_soft.h5"
  echo
  echo "=== central finding: hard, mu = 0.3, D/d = 5.5, h0 ~ 4 D_silo (Q constant) ==="
  "$bench" "$here/dem_configs/tall_hard.toml" --threads 2 --perf-time 0.1 --full --packing "$work/tall_hard.packing" \
    --save "$work/tall_hard.h5"
  echo
fi

# 3. The paper's soft case at full size.
if [ "${FULL_SIZE:-0}" != 0 ]; then
  echo "=== paper_soft: D_silo/d = 15.65, h0/D_silo = 4.17, D/d = 6.5, the whole discharge ==="
  /usr/bin/time -f '# whole run (filling + discharge): %U s user, %S s sys, %e s wall' \
    "$bench" "$here/dem_configs/paper_soft.toml" --threads 2 --perf-time 0.1 --full --packing "$work/paper_soft.packing" \
    --fit 1.0,3.5 --save "$work/paper_soft.h5"
fi
