#!/bin/sh
# The paper's friction sweep (its figure of Q(h) and F_b/W(h) for mu from 0.03 to 0.5, hard and soft
# grains) at a reduced size, with the built-in DEM (bench/README-simulation.md, "Friction sweep"):
# one fast filling (mu_F = 0.5) per stiffness and seed, discharged once per mu (the friction is set
# when the orifice opens, so the fillings are common to all mu), then per run the steady flow rate
# Q over D_silo < h < h0 and the net gradient <dQ/dh> D_silo (linear fit over the same range), and
# the figure with `silo plot friction`.
# Usage: bench/friction_sweep.sh [BUILD_DIR] [WORK_DIR]
#        SWEEP_MU="0.03 0.1 0.3 0.5" SWEEP_SEEDS="1 2" SWEEP_GRAINS=2000 SWEEP_D=0.05 (m)
#        SWEEP_HARD_Y=1e7 (Pa; the paper: 5e8) SWEEP_MARGIN=0.2 (s after the opening left out)
set -eu
build=${1:-build/ci}
work=${2:-${TMPDIR:-/tmp}/silo-friction-sweep}
mus=${SWEEP_MU:-0.03 0.1 0.3 0.5}
seeds=${SWEEP_SEEDS:-1 2}
grains=${SWEEP_GRAINS:-2000}
orifice=${SWEEP_D:-0.05}
hard_y=${SWEEP_HARD_Y:-1e7}
margin=${SWEEP_MARGIN:-0.2}
silo="$build/app/silo"
[ -x "$silo" ] || { echo "$silo not built: cmake --build $build --target silo" >&2; exit 1; }
mkdir -p "$work"
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}

# The paper's grains: soft Y_m = 1.25e5 Pa monodisperse, hard polydisperse +-10 %; rho_p = 1000,
# nu = 0.45; walls with the grains' parameters. D_silo = 0.1 m, D_silo/d = 10.
config() {  # config KIND MU SEED
  if [ "$1" = soft ]; then y=1.25e5; e=0.5; poly=0.0; else y=$hard_y; e=0.9; poly=0.1; fi
  cat <<EOF
[silo]
diameter = 0.1
height = 0.4
orifice_diameter = $orifice

[grains]
diameter = 0.01
polydispersity = $poly
density = 1000
youngs_modulus = $y
poisson_ratio = 0.45
restitution = $e
friction = $2

[filling]
grains = $grains
protocol = "fast"
batches = 4
seed = $3

[run]
dt_factor = 0.025
sample_interval = 0.1
max_time = 30
clog_time = 1
threads = 1
EOF
}

timed() {  # CPU (user+sys) and wall seconds of a command, appended to $work/times.txt
  label=$1; shift
  /usr/bin/time -f "$label %U %S %e" -a -o "$work/times.txt" "$@"
}

for kind in soft hard; do
  for seed in $seeds; do
    pack="$work/packing_${kind}_s$seed.h5"
    if [ ! -f "$pack" ]; then
      config "$kind" 0.3 "$seed" >"$work/fill_${kind}_s$seed.toml"
      echo "filling $kind (seed $seed) ..."
      timed "fill_${kind}_s$seed" nice -n 10 "$silo" simulate "$work/fill_${kind}_s$seed.toml" --fill-only \
        --packing-out "$pack" -q
    fi
    for mu in $mus; do
      run="$work/run_${kind}_mu${mu}_s$seed.h5"
      [ -f "$run" ] && continue
      config "$kind" "$mu" "$seed" >"$work/${kind}_mu${mu}_s$seed.toml"
      echo "discharging $kind mu = $mu (seed $seed) ..."
      timed "run_${kind}_mu${mu}_s$seed" nice -n 10 "$silo" simulate "$work/${kind}_mu${mu}_s$seed.toml" \
        --packing-in "$pack" -o "$run" -q >/dev/null
    done
  done
done

# Per run: Q (steady) and <dQ/dh> D_silo over D_silo < h < h0 after the first $margin s; then the
# mean over the seeds with its standard error (sd / sqrt(n)).
table="$work/sweep.txt"
: >"$table"
for kind in soft hard; do
  for mu in $mus; do
    for seed in $seeds; do
      run="$work/run_${kind}_mu${mu}_s$seed.h5"
      q=$("$silo" fit steady "$run" --margin "$margin" -o "$work/fit_q.h5" 2>&1 | awk '$1 == "Q" {print $3}')
      g=$("$silo" fit gradient "$run" --margin "$margin" -o "$work/fit_g.h5" 2>&1 | awk '$1 == "net_gradient" {print $3}')
      echo "$kind $mu $seed ${q:-nan} ${g:-nan}" >>"$table"
    done
  done
done
echo "  kind    mu   runs   Q[kg/s]   Q_sem   <dQ/dh>D_silo[kg/s]   sem"
awk '{ k = $1 " " $2; n[k]++; q[k] += $4; qq[k] += $4 * $4; g[k] += $5; gg[k] += $5 * $5; order[k] = NR }
     END { for (k in n) {
             mq = q[k] / n[k]; mg = g[k] / n[k];
             sq = n[k] > 1 ? sqrt((qq[k] - n[k] * mq * mq) / (n[k] - 1) / n[k]) : 0;
             sg = n[k] > 1 ? sqrt((gg[k] - n[k] * mg * mg) / (n[k] - 1) / n[k]) : 0;
             printf "%d %6s %5s %6d %9.4f %7.4f %21.4f %7.4f\n", order[k], substr(k, 1, 4), substr(k, 6), n[k], mq, sq, mg, sg } }' \
  "$table" | sort -n | cut -d' ' -f2-
# The soft/hard flow-rate ratio at the largest mu (the paper: about 1.17 at mu = 0.5).
last=$(echo "$mus" | awk '{print $NF}')
awk -v mu="$last" '$2 == mu { if ($1 == "soft") { s += $4; ns++ } else { h += $4; nh++ } }
     END { if (ns && nh) printf "soft/hard Q at mu = %s: %.3f\n", mu, (s / ns) / (h / nh) }' "$table"

"$silo" plot friction "$work"/run_*.h5 -o "$work/friction_sweep" >/dev/null
echo "figure: $work/friction_sweep.png"
echo "CPU user, sys, wall (s):"
sed 's/^/  /' "$work/times.txt"
