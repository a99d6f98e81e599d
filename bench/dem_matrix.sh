#!/bin/sh
# Speed matrix (bench/README-simulation.md, "Speed matrix: both engines, whole jobs"; issue #21):
# every deck of bench/dem_configs/matrix/ through the built-in DEM and through LIGGGHTS 3.8, from
# the same TOML, as whole jobs (filling, discharge, writing):
#   built-in: silo simulate DECK.toml -o OUT.h5 --threads 2 -q
#   LIGGGHTS: silo simulate --engine liggghts DECK.toml -o DECKDIR --np 2 --run -q
#             then silo import liggghts DECKDIR -o OUT.h5
# In each of REPEAT interleaved rounds every deck runs through silo, then LIGGGHTS, so that both
# engines see the same minutes of a shared machine; each engine's best (smallest whole-job wall) round
# is reported. One Markdown table: whole-job wall, discharge particle-steps per second, the filling's
# share, Q with its standard error, for both engines and their ratios.
# Usage: bench/dem_matrix.sh [BUILD_DIR] [WORK_DIR]     (e.g. build/release /tmp/dem_matrix)
#   env: REPEAT (rounds, 2), DECKS (deck names, default all 8 reduced ones, e.g.
#        DECKS="soft_mu0.3_mono hard_mu0.3_poly"), FULL_SIZE=1 (add paper_soft), SILO (the binary,
#        default BUILD_DIR/app/silo), NP (LIGGGHTS ranks, 2), THREADS (silo threads, 2),
#        LIGGGHTS=0 (skip it), Q_SKIP (s after the opening before Q's windows, 0.3),
#        ROWS=FILE (no runs: the tables again from WORK_DIR/rows.txt of an earlier run),
#        QUICK=1 (every deck scaled down to test this script in a few minutes: 300 grains, one batch
#        settled for at most 0.2 s, max_time 0.3 s, Q_SKIP 0.1; the figures mean nothing).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-build/release}
work=${2:-${TMPDIR:-/tmp}/silo-dem-matrix}
silo=${SILO:-$build/app/silo}
repeat=${REPEAT:-2}
np=${NP:-2}
threads=${THREADS:-2}
quick=${QUICK:-0}
qskip=${Q_SKIP:-0.3}
[ "$quick" != 0 ] && qskip=${Q_SKIP:-0.1}
py=/usr/bin/python3  # the PATH python3 may lack numpy and h5py
stats="$here/dem_matrix_stats.py"
configs="$here/dem_configs/matrix"
decks=${DECKS:-"soft_mu0.03_mono soft_mu0.03_poly soft_mu0.3_mono soft_mu0.3_poly hard_mu0.03_mono hard_mu0.03_poly hard_mu0.3_mono hard_mu0.3_poly"}
case " $decks " in *" paper_soft "*) ;; *) [ "${FULL_SIZE:-0}" != 0 ] && decks="$decks paper_soft" ;; esac

[ -x "$silo" ] || { echo "silo not found at $silo: cmake --build $build --target silo, or SILO=path" >&2; exit 1; }
"$py" -c 'import h5py, numpy' 2>/dev/null || { echo "$py lacks h5py or numpy (apt-get install python3-h5py)" >&2; exit 1; }
for deck in $decks; do
  [ -f "$configs/$deck.toml" ] || { echo "no deck $configs/$deck.toml" >&2; exit 1; }
done
mkdir -p "$work"

# Idle OpenMP threads spin some 10 microseconds, then sleep, as `silo simulate` sets them itself
# (docs/dem-model.md, "Command line"); idle MPI ranks yield the core (mpirun --mca
# mpi_yield_when_idle 1, as bench/dem_bench.sh runs LIGGGHTS: `silo simulate --run` starts mpirun
# itself, adding --allow-run-as-root when root, and Open MPI reads the parameter from OMPI_MCA_*).
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
export GOMP_SPINCOUNT=${GOMP_SPINCOUNT:-30000}
export OMPI_MCA_mpi_yield_when_idle=${OMPI_MCA_mpi_yield_when_idle:-1}

commit=$(git -C "$here" rev-parse --short HEAD 2>/dev/null || echo unknown)
echo "# $(date -u '+%Y-%m-%d %H:%M UTC'), nproc $(nproc), load $(cut -d' ' -f1-3 /proc/loadavg), commit $commit," \
     "$("$silo" --version 2>/dev/null | head -1), REPEAT=$repeat$( [ "$quick" != 0 ] && echo ', QUICK=1 (scaled-down decks: figures meaningless)')"

have_liggghts=0
if [ "${LIGGGHTS:-1}" != 0 ] && command -v liggghts >/dev/null 2>&1 && command -v mpirun >/dev/null 2>&1; then
  have_liggghts=1
fi

# The deck a run uses: the matrix file itself, or with QUICK=1 a scaled-down copy in WORK_DIR.
deck_file() {  # deck
  if [ "$quick" = 0 ]; then echo "$configs/$1.toml"; return; fi
  # 300 grains, one batch settled for at most 0.2 s, 0.3 s of discharge (Q from 0.1 s: 2 windows)
  sed -e 's/^grains *=[^#]*/grains = 300 /' -e 's/^fill_height *=[^#]*/grains = 300 /' \
      -e 's/^batches *=[^#]*/batches = 1\nmax_settle_time = 0.2 /' -e 's/^max_time *=[^#]*/max_time = 0.3 /' \
      "$configs/$1.toml" > "$work/quick_$1.toml"
  echo "$work/quick_$1.toml"
}

# One line per run in $rows:
#   round deck engine wall cpu grains psteps discharge_wall filling_wall Q Q_err windows termination
rows="$work/rows.txt"
[ -n "${ROWS:-}" ] || : > "$rows"

run_silo() {  # round deck config
  out="$work/$2.silo.h5"
  rm -f "$out"
  if ! /usr/bin/time -f '%e %U %S' -o "$work/$2.silo.time" "$silo" simulate "$3" -o "$out" --threads "$threads" -q \
       2> "$work/$2.silo.err"; then
    echo "  silo failed on $2: $(tail -1 "$work/$2.silo.err")" >&2
    return 0
  fi
  st=$("$py" "$stats" "$out" "$qskip") || st="nan nan nan nan nan nan 0 unreadable"
  set -- "$1" "$2" $(tail -1 "$work/$2.silo.time") $st
  # $3 wall $4 user $5 sys $6 grains $7 psteps $8 discharge wall $9 engine wall ${10} Q ${11} err ${12} n ${13} term
  fill=$(awk -v e="$9" -v d="$8" 'BEGIN {printf "%.4g", e - d}')
  cpu=$(awk -v u="$4" -v s="$5" 'BEGIN {printf "%.4g", u + s}')
  echo "$1 $2 silo $3 $cpu $6 $7 $8 $fill ${10} ${11} ${12} ${13}" >> "$rows"
}

run_liggghts() {  # round deck config
  dir="$work/$2.liggghts"
  out="$work/$2.liggghts.h5"
  rm -rf "$dir" "$out"
  if ! /usr/bin/time -f '%e %U %S' -o "$work/$2.liggghts.time" "$silo" simulate --engine liggghts "$3" -o "$dir" \
       --np "$np" --run -q > "$work/$2.liggghts.err" 2>&1 ||
     ! /usr/bin/time -f '%e %U %S' -o "$work/$2.import.time" "$silo" import liggghts "$dir" -o "$out" \
       >> "$work/$2.liggghts.err" 2>&1; then
    echo "  LIGGGHTS failed on $2: $(tail -1 "$work/$2.liggghts.err")" >&2
    return 0
  fi
  # the whole job: simulate --run (deck, mpirun, LIGGGHTS) plus the import
  job=$(cat "$work/$2.liggghts.time" "$work/$2.import.time" | awk '{w += $1; c += $2 + $3} END {printf "%.4g %.4g", w, c}')
  # LIGGGHTS' own accounting: the Loop time lines before SILO_OPEN are the filling (and settling);
  # after it, the discharge's wall seconds and its steps x atoms (atoms at each run's end).
  log=$(awk '/^SILO_OPEN/ {open = 1}
             /^Loop time of/ { if (open) {dw += $4; ps += $9 * $12} else fw += $4 }
             END {printf "%.6g %.6g %.6g", ps, dw, fw}' "$dir/log.liggghts")
  st=$("$py" "$stats" "$out" "$qskip") || st="nan nan nan nan nan nan 0 unreadable"
  set -- "$1" "$2" $st
  # $3 grains $4-$6 nan $7 Q $8 err $9 n ${10} term
  echo "$1 $2 liggghts $job $3 $log $7 $8 $9 ${10}" >> "$rows"
}

# ROWS=FILE: no runs, the tables again from a rows file of an earlier run (DECKS and REPEAT as then).
if [ -n "${ROWS:-}" ]; then
  rows=$ROWS
  echo "# (no runs: the tables from $rows)"
  repeat=$(awk '$1 > m {m = $1} END {print m + 0}' "$rows")
  grep -q ' liggghts ' "$rows" && have_liggghts=1 || have_liggghts=0
  r=$((repeat + 1))
else
  r=1
fi
while [ "$r" -le "$repeat" ]; do
  for deck in $decks; do
    cfg=$(deck_file "$deck")
    echo "# round $r/$repeat: $deck (silo) $(date -u +%H:%M:%S), load $(cut -d' ' -f1 /proc/loadavg)" >&2
    run_silo "$r" "$deck" "$cfg"
    if [ "$have_liggghts" = 1 ]; then
      echo "# round $r/$repeat: $deck (LIGGGHTS) $(date -u +%H:%M:%S), load $(cut -d' ' -f1 /proc/loadavg)" >&2
      run_liggghts "$r" "$deck" "$cfg"
    fi
  done
  r=$((r + 1))
done
[ -n "${ROWS:-}" ] || cp "$rows" "$work/rows.$(date -u +%Y%m%dT%H%M%S).txt"

# The table: per deck and engine the round of the smallest whole-job wall time.
awk -v have="$have_liggghts" -v decks="$decks" -v np="$np" -v threads="$threads" -v repeat="$repeat" '
  function g(x) { return (x == "nan" || x == "" || x == "-") ? "-" : sprintf("%.3g", x) }
  function ratio(a, b) { return (a == "" || b == "" || a == "nan" || b == "nan" || b + 0 == 0) ? "-" : sprintf("%.2f", a / b) }
  function qe(q, e) { return (q == "" || q == "nan") ? "-" : (e == "nan" ? sprintf("%.4f", q) : sprintf("%.4f +- %.4f", q, e)) }
  { k = $2 SUBSEP $3
    all[k] = all[k] (all[k] == "" ? "" : ", ") sprintf("%.3g", $4)
    if (!(k in wall) || $4 + 0 < wall[k] + 0) {
      wall[k] = $4; cpu[k] = $5; n[k] = $6; ps[k] = $7; dw[k] = $8; fw[k] = $9; q[k] = $10; e[k] = $11; nw[k] = $12; term[k] = $13
    } }
  END {
    nd = split(decks, d, " ")
    printf "\n| deck | grains | silo whole-job wall [s] | LIGGGHTS whole-job wall [s] | ratio | silo discharge p-steps/s | LIGGGHTS discharge p-steps/s | ratio | silo filling share | Q silo [kg/s] | Q LIGGGHTS [kg/s] | difference [sigma] |\n"
    printf "|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    for (i = 1; i <= nd; ++i) {
      s = d[i] SUBSEP "silo"; l = d[i] SUBSEP "liggghts"
      if (!(s in wall) && !(l in wall)) continue
      sr = (s in wall) ? ps[s] / dw[s] : ""; lr = (l in wall && dw[l] > 0) ? ps[l] / dw[l] : ""
      diff = "-"
      if ((s in wall) && (l in wall) && q[s] != "nan" && q[l] != "nan" && e[s] != "nan" && e[l] != "nan" && e[s] + e[l] > 0)
        diff = sprintf("%+.2f", (q[s] - q[l]) / sqrt(e[s] * e[s] + e[l] * e[l]))
      grains = (s in wall) ? n[s] : n[l]
      if ((s in wall) && (l in wall) && n[s] != n[l]) grains = n[s] " / " n[l]
      printf "| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", d[i], grains,
             (s in wall) ? g(wall[s]) : "-", (l in wall) ? g(wall[l]) : "-", ratio(wall[l], wall[s]),
             g(sr), g(lr), ratio(sr, lr), (s in wall) ? sprintf("%.0f %%", 100 * fw[s] / wall[s]) : "-",
             (s in wall) ? qe(q[s], e[s]) : "-", (l in wall) ? qe(q[l], e[l]) : "-", diff
    }
    printf "\nBest of %d rounds per engine (smallest whole-job wall); silo %d threads, LIGGGHTS 3.8 %d MPI ranks.\n", repeat, threads, np
    printf "Ratios: LIGGGHTS wall / silo wall, and silo p-steps/s / LIGGGHTS p-steps/s (> 1: silo faster; the goal is >= 5).\n"
    printf "difference: (Q silo - Q LIGGGHTS) / sqrt(err_silo^2 + err_LIGGGHTS^2).\n"
    if (have != 1) printf "LIGGGHTS: not run (liggghts or mpirun not installed, or LIGGGHTS=0): its columns are empty.\n"
    printf "\nDetails of the best rounds (CPU = user + sys of the whole job; filling = engine time before the opening,\n"
    printf "discharge = wall time of the discharge windows; Q over the windows counted):\n\n"
    printf "| deck | engine | whole-job wall [s] (all rounds) | CPU [s] | filling [s] | discharge [s] | filling share | discharge p-steps | Q windows | termination |\n"
    printf "|---|---|---|---|---|---|---|---|---|---|\n"
    for (i = 1; i <= nd; ++i) for (j = 1; j <= 2; ++j) {
      eng = j == 1 ? "silo" : "liggghts"; k = d[i] SUBSEP eng
      if (!(k in wall)) continue
      printf "| %s | %s | %s (%s) | %s | %s | %s | %.0f %% | %s | %s | %s |\n", d[i], eng == "silo" ? "silo" : "LIGGGHTS",
             g(wall[k]), all[k], g(cpu[k]), g(fw[k]), g(dw[k]), 100 * fw[k] / wall[k], g(ps[k]), nw[k], term[k]
    }
  }' "$rows"
echo
echo "# done $(date -u '+%H:%M UTC'), load $(cut -d' ' -f1-3 /proc/loadavg); rows in $rows"
