#!/bin/sh
# The paper's orifice analysis on a reduced soft low-friction DEM silo (bench/README-cg.md):
# fill once per seed (CG_SILO_SEEDS, default "1 2 3 4", as the paper averages four), discharge each packing through 2-3 orifice sizes
# writing snapshots every 0.025 s, coarse-grain them in windows of the column height with `silo cg`
# (the runs of one orifice averaged), print per window p_m, L, p(0), dp/L, phi(0), the measured
# and the model Q, the fitted K(D), and a verdict (peak above the orifice, model vs measured). Figures
# with `silo plot` in WORK_DIR/fig.
# Usage: bench/cg_silo.sh [BUILD_DIR] [WORK_DIR] [D1 D2 ...]   (D in m; default 0.045 0.055 0.065)
#        CG_SILO_GRAINS=2500 CG_SILO_WINDOW=0.02 (m) CG_SILO_SNAPSHOT=0.025 (s) set the grains, the h window and
#        the snapshot interval; CG_SILO_REMOVAL_DEPTH (m) sets run.removal_depth (default: the engine's,
#        3 w + d_max/2 with snapshots); CG_SILO_RERUN=1 reruns the discharges (delete WORK_DIR to refill)
set -eu
build=${1:-build/ci}
work=${2:-${TMPDIR:-/tmp}/silo-cg-silo}
[ $# -ge 2 ] && shift 2 || shift $#
orifices=${*:-0.045 0.055 0.065}
grains=${CG_SILO_GRAINS:-2500}
window=${CG_SILO_WINDOW:-0.02}
snapshot=${CG_SILO_SNAPSHOT:-0.025}
seeds=${CG_SILO_SEEDS:-1 2 3 4}
silo="$build/app/silo"
report="$build/bench/cg_silo_report"
for exe in "$silo" "$report"; do
  [ -x "$exe" ] || { echo "$exe not built: cmake --build $build --target silo cg_silo_report" >&2; exit 1; }
done
mkdir -p "$work/fig"
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
timed() {  # CPU (user+sys) and wall seconds of a command, appended to $work/times.txt
  label=$1; shift
  /usr/bin/time -f "$label %U %S %e" -a -o "$work/times.txt" "$@"
}

# The reduced soft silo: D_silo/d = 10, mu = 0.03, Y_m = 1.25e5 Pa, e_n = 0.5 (the paper's hydrogel-like
# grains), monodisperse, fast filling. One packing, discharged through each orifice.
config() {  # config D seed
  cat <<EOF
[silo]
diameter = 0.1
height = 0.6
orifice_diameter = $1

[grains]
diameter = 0.01
polydispersity = 0.0
density = 1000
youngs_modulus = 1.25e5
poisson_ratio = 0.45
restitution = 0.5
friction = 0.03

[filling]
grains = $grains
protocol = "fast"
batches = 4
seed = $2

[run]
dt_factor = 0.025
sample_interval = 0.1
snapshot_interval = $snapshot
max_time = 20
clog_time = 1
EOF
  [ -n "${CG_SILO_REMOVAL_DEPTH:-}" ] && echo "removal_depth = $CG_SILO_REMOVAL_DEPTH"
  return 0
}

[ -n "${CG_SILO_RERUN:-}" ] && : >"$work/times.txt"
first=$(echo "$orifices" | awk '{print $1}')
for seed in $seeds; do
  if [ ! -f "$work/packing_s$seed.h5" ]; then
    config "$first" "$seed" >"$work/fill_s$seed.toml"
    echo "filling $grains grains (seed $seed) ..."
    timed "fill_s$seed" "$silo" simulate "$work/fill_s$seed.toml" --fill-only --packing-out "$work/packing_s$seed.h5" -q
  fi
done
cgs=""
for D in $orifices; do
  tag=$(awk -v D="$D" 'BEGIN { printf "%02.0f", D / 0.001 }')
  runs=""
  for seed in $seeds; do
    run="$work/run_D${tag}_s$seed.h5"
    config "$D" "$seed" >"$work/D${tag}_s$seed.toml"
    if [ ! -f "$run" ] || [ -n "${CG_SILO_RERUN:-}" ]; then
      echo "discharging through D = $D m (seed $seed) ..."
      timed "simulate_D${tag}_s$seed" "$silo" simulate "$work/D${tag}_s$seed.toml" --packing-in "$work/packing_s$seed.h5" \
        -o "$run" -q >/dev/null
    fi
    runs="$runs $run"
  done
  # The runs of one orifice (one per seed) averaged window by window, as the paper averages four.
  rm -f "$work/cg_D$tag.h5"
  timed "cg_D$tag" "$silo" cg $runs --window height --window-size "$window" --fit-min-height 0.1 \
    -o "$work/cg_D$tag.h5" >"$work/cg_D$tag.log"
  cgs="$cgs $work/cg_D$tag.h5"
done

# The table and the verdict.
"$report" $cgs

# Figures: colour maps and axial profiles per orifice, dp/L(h) and K(D) over the orifices, and the fit
# report (measured and model Q against h) per orifice.
for f in $cgs; do
  b=$(basename "$f" .h5)
  "$silo" plot fields "$f" --at-height 2 -o "$work/fig/${b}_fields" >/dev/null
  "$silo" plot profiles "$f" -o "$work/fig/${b}_profiles" >/dev/null
  "$silo" plot fit "$f" -o "$work/fig/${b}_flow_rate_model" >/dev/null
done
"$silo" plot pressure-gradient $cgs -o "$work/fig/pressure_gradient" >/dev/null
"$silo" plot hydraulic $cgs -o "$work/fig/hydraulic_coefficient" >/dev/null
"$silo" plot stress $cgs -o "$work/fig/flow_rate_stress" >/dev/null
echo "figures: $work/fig/*.png"
echo "CPU user, sys, wall (s):"
sed 's/^/  /' "$work/times.txt"
