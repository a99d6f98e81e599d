#!/usr/bin/env bash
# The full-size twin benchmark of the DEM fit (bench/README-demfit.md, "The paper at full size"): the
# paper's soft silo (data_samples/paper/dem/soft.toml, 17,500 grains), the design of scripts/paper.sh
# (the same fit_soft.toml and fit_dem.args: with --locate-by-packing each experiment's phi places its
# own design of 15 discharges from 3 fillings in TWIN_DESIGN/located_<lo>_<hi>Pa, and the 2 locating
# fillings in TWIN_DESIGN/locate are shared; without it, one design for all), and
# twin experiments at several true (Y_m, e_n), each the average of TWIN_REPEATS full-size DEM
# discharges with their own fillings (seeds 200 + 10 i + r; the paper's truth uses the bundled
# data_samples/paper/dem/runs/soft_r.h5, seeds 1..4). Each is fitted as scripts/paper.sh fits
# the recordings (--run-noise 1/repeats; no confirming run: the design's surrogate is what is measured); then bench/demfit_paper_twin.py prints the pulls, the
# coverage, the wall times and the sensitivities of the features against the run noise.
#   bench/demfit_paper_twin.sh [SILO]        (default build/release/app/silo)
# TWIN_WORK   work folder (default /tmp/demfit_paper_twin; runs and fits there are reused)
# TWIN_DESIGN a dem_fit_runs folder of scripts/paper.sh to reuse (default: made in TWIN_WORK/design)
# TWIN_TRUTHS "Y_m:e_n ..." (default "1.25e5:0.5 6e4:0.7 2.5e5:0.35 8e4:0.3 3.5e5:0.75")
# TWIN_REPEATS discharges per experiment (default 2)
# TWIN_ORIFICE2 a second orifice diameter in m (e.g. 0.046, D = 5 d): every twin experiment is also
#             discharged through it (TWIN_REPEATS more runs with their own fillings, seeds 300 + 10 i + r,
#             in TWIN_WORK/orifice_<D>mm), the design's points too (from the same level packings, in
#             TWIN_DESIGN/orifice_<D>mm, made by the fit), and each truth is fitted to both experiments
#             at once (TWIN_WORK/joint_<D>mm); the tables of the one-orifice and of the joint fits follow.
# TWIN_FIT_DROP  a grep -E pattern of fit_dem.args lines to leave out (e.g. packing-fraction: the
#             curves alone); TWIN_FIT_EXTRA words added to the fit's options. A fit made with other
#             options than these is made again (its options are kept in fit.args beside it).
# TWIN_DROP_SIGMA a drop and bouncing test of e_n beside each experiment, as the paper measured e_n:
#             its result drawn as the truth + this * N(0, 1) (seed 700 + i, kept in drop.txt) and fitted
#             with --prior restitution=<drop>:<this>. The flow alone hardly sees e_n for stiff grains.
# Cost on 2 cores: about 4.5 min per experiment discharge (2 threads), and for each design not on disk
# about 20 min (located, 3 x 5) or 31 min (the whole decade, 4 x 5); the fillings that locate Y_m take
# 5 min once. A fit without its confirming run takes a second.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
silo=$(realpath "${1:-$root/build/release/app/silo}")
paper="$root/data_samples/paper/dem"
work=${TWIN_WORK:-/tmp/demfit_paper_twin}
design=${TWIN_DESIGN:-$work/design}
truths=${TWIN_TRUTHS:-"1.25e5:0.5 6e4:0.7 2.5e5:0.35 8e4:0.3 3.5e5:0.75"}
repeats=${TWIN_REPEATS:-2}
mkdir -p "$work" "$design"
# twin_config Y_m e_n SEED [D]: soft.toml with the truth, the seed and (given) another orifice
twin_config() {
  local orifice=()
  [ -n "${4:-}" ] && orifice=(-e "s/^orifice_diameter = .*/orifice_diameter = $4  # the second orifice/")
  sed -e "s/^youngs_modulus = [^ ]*/youngs_modulus = $1/" -e "s/^restitution = [^ ]*/restitution = $2/" \
    -e "s/^seed = 1$/seed = $3/" "${orifice[@]}" "$paper/soft.toml"
}
# twin_run TOML OUT LABEL: one full-size discharge unless OUT exists (2 threads, timed)
twin_run() {
  [ -f "$2" ] && return
  /usr/bin/time -f "$3: %e s wall" -o "${2%.h5}.time" "$silo" simulate "$1" -o "$2" -q --threads 2
  cat "${2%.h5}.time"
}
mapfile -t fit_options < <(grep -v '^#' "$paper/fit_dem.args" | grep -Ev "${TWIN_FIT_DROP:-^$}")
# shellcheck disable=SC2206  # TWIN_FIT_EXTRA: words added to the fit's options
fit_options+=(${TWIN_FIT_EXTRA:-})
# fit_is_current DIR WORDS...: the fit in DIR was made with these options (else it is made again: 1 s)
fit_is_current() {
  local dir=$1
  shift
  [ -f "$dir/fit.h5" ] && [ "$(cat "$dir/fit.args" 2>/dev/null)" = "$*" ]
}
# drop_test I E_N: truth I's drop test of e_n (TWIN_DROP_SIGMA), as --prior words; none without it
drop_test() {
  [ -n "${TWIN_DROP_SIGMA:-}" ] || return 0
  /usr/bin/python3 -c "
import numpy as np
e = $2 + $TWIN_DROP_SIGMA * np.random.default_rng(700 + $1).standard_normal()
print(f'--prior=restitution={min(max(e, 0.05), 0.95):.4f}:$TWIN_DROP_SIGMA')"
}
echo "design runs in $design; experiments in $work; load before: $(uptime)"
i=0
for truth in $truths; do
  youngs=${truth%%:*} restitution=${truth##*:}
  dir="$work/truth_$i"
  mkdir -p "$dir"
  runs=()
  for r in $(seq 1 "$repeats"); do
    if [ "$truth" = "1.25e5:0.5" ] && [ "$r" -le 4 ] && [ ! -e "$dir/run_$r.h5" ]; then
      ln -s "$paper/runs/soft_$r.h5" "$dir/run_$r.h5"  # the paper's truth: the bundled DEM runs (seeds 1..4)
    fi
    seed=$((200 + 10 * i + r))
    twin_config "$youngs" "$restitution" "$seed" >"$dir/run_$r.toml"
    grep -q "^seed = $seed$" "$dir/run_$r.toml"
    twin_run "$dir/run_$r.toml" "$dir/run_$r.h5" "truth $i run $r"
    runs+=("$dir/run_$r.h5")
  done
  "$silo" average "${runs[@]}" -o "$dir/average.h5" --grid h >/dev/null
  opts=("${fit_options[@]}")
  drop=$(drop_test "$i" "$restitution")
  [ -n "$drop" ] && opts+=("$drop")
  echo "${drop#--prior=restitution=}" >"$dir/drop.txt"
  if ! fit_is_current "$dir" "${opts[@]}"; then
    noise=$(/usr/bin/python3 -c "print(1 / $repeats)")
    /usr/bin/time -f "%e" -o "$dir/fit.time" \
      "$silo" fit dem --experiment "$dir/average.h5" --config "$paper/fit_soft.toml" "${opts[@]}" -j 2 \
      --run-noise "$noise" --no-confirm --work-dir "$design" -o "$dir/fit.h5" \
      >"$dir/fit.txt" 2>"$dir/fit.log"
    echo "${opts[*]}" >"$dir/fit.args"
  fi
  echo "$youngs $restitution" >"$dir/truth.txt"
  i=$((i + 1))
done
basis=$(sed -n 's/^--youngs-basis=//p' "$paper/fit_dem.args")
if [ -n "${TWIN_ORIFICE2:-}" ]; then
  tag=$(/usr/bin/python3 -c "print(f'orifice_{$TWIN_ORIFICE2 * 1e3:.1f}mm')")
  i=0
  for truth in $truths; do
    youngs=${truth%%:*} restitution=${truth##*:}
    dir="$work/$tag/truth_$i" joint="$work/joint_${tag#orifice_}/truth_$i"
    mkdir -p "$dir" "$joint"
    runs=()
    for r in $(seq 1 "$repeats"); do
      seed=$((300 + 10 * i + r))
      twin_config "$youngs" "$restitution" "$seed" "$TWIN_ORIFICE2" >"$dir/run_$r.toml"
      grep -q "^orifice_diameter = $TWIN_ORIFICE2 " "$dir/run_$r.toml"
      twin_run "$dir/run_$r.toml" "$dir/run_$r.h5" "truth $i run $r through D = $TWIN_ORIFICE2 m"
      runs+=("$dir/run_$r.h5")
      ln -sf "$(realpath "$work/truth_$i/run_$r.h5")" "$joint/run_$r.h5"  # the diagnosis of the first orifice
    done
    echo "$youngs $restitution" >"$dir/truth.txt"
    cp "$dir/truth.txt" "$joint/truth.txt"
    "$silo" average "${runs[@]}" -o "$dir/average.h5" --grid h >/dev/null
    opts=("${fit_options[@]}")
    drop=$(drop_test "$i" "$restitution")
    [ -n "$drop" ] && opts+=("$drop")
    if ! fit_is_current "$joint" "${opts[@]}"; then
      noise=$(/usr/bin/python3 -c "print(1 / $repeats)")
      /usr/bin/time -f "%e" -o "$joint/fit.time" \
        "$silo" fit dem --experiment "$work/truth_$i/average.h5" --experiment "$dir/average.h5" \
        --config "$paper/fit_soft.toml" "${opts[@]}" -j 2 --run-noise "$noise" --no-confirm \
        --work-dir "$design" -o "$joint/fit.h5" >"$joint/fit.txt" 2>"$joint/fit.log"
      echo "${opts[*]}" >"$joint/fit.args"
    fi
    i=$((i + 1))
  done
fi
echo "load after: $(uptime)"
echo; echo "== through one orifice (D = 6.5 d)"
/usr/bin/python3 "$here/demfit_paper_twin.py" "$work" "$design" --basis "${basis:-log10}"
if [ -n "${TWIN_ORIFICE2:-}" ]; then
  echo; echo "== both orifices at once (D = 6.5 d and $TWIN_ORIFICE2 m)"
  /usr/bin/python3 "$here/demfit_paper_twin.py" "$work/joint_${tag#orifice_}" "$design" --basis "${basis:-log10}" \
    --second "$work/$tag" "$design/$tag"
fi
