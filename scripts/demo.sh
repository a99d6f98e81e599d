#!/usr/bin/env bash
# The README's first command: set up a Debian 12 machine, build silo, and run the paper's workflow
# on bundled samples: calibrate, record four discharges of soft grains from the simulated rig,
# analyse them, average the repeats, simulate a small silo of the same grains with the built-in DEM,
# and draw the figures. Outputs go to out/demo/ (or $SILO_DEMO_OUT).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
bash scripts/setup.sh
cmake --preset release >/dev/null
cmake --build --preset release --target silo
silo="$root/build/release/app/silo"
samples="$root/data_samples"
out=${SILO_DEMO_OUT:-$root/out/demo}
rm -rf "$out"
mkdir -p "$out"/{calibration,raw,curves,figures}
step() { printf '\n== %s\n' "$*"; }

step "1. Calibrations: unit grain mass (3 weighings of 200 grains) and the cubic mass-height curve"
"$silo" calibrate grain-mass --grains 200 --weighing 0.0816 --weighing 0.0818 --weighing 0.0815 \
  --material hydrogel --id hydrogel-grains -o "$out/calibration/grain.toml" | tail -2
"$silo" calibrate mass-height "$samples/calibration/mass_height_pairs.csv" --cubic --total-mass 7.5 \
  --id hydrogel-mass-height -o "$out/calibration/mass_height.toml" | tail -2

step "2. Record 4 discharges of soft grains from the simulated rig (two load cells at 1 kHz)"
for k in 1 2 3 4; do
  "$silo" acquire --simulate --sim-fast --sim-duration 135 --sim-mass 7.5 --sim-flow-rate 0.08 \
    --sim-flow-rate-end 0.04 --sim-seed "$k" --material hydrogel --grain-diameter 9.2e-3 \
    --orifice-diameter 0.03 --silo-diameter 0.144 --fill-protocol fast \
    --title "demo hydrogel run $k" -o "$out/raw/hydrogel_$k.h5" -q
done
"$silo" info "$out/raw"

step "3. Analyse: 1 s Bartlett smoothing, Q in kg/s and grains/s, fill height, F_b/W(D_silo)"
for k in 1 2 3 4; do
  "$silo" analyze "$out/raw/hydrogel_$k.h5" -o "$out/curves/hydrogel_$k.h5" \
    -c "$out/calibration/grain.toml" -c "$out/calibration/mass_height.toml"
  "$silo" fit steady "$out/curves/hydrogel_$k.h5" >/dev/null
done

step "4. Average the repeats on a common grid of fill height"
"$silo" average "$out"/curves/hydrogel_*.h5 -o "$out/hydrogel_average.h5" --grid h
"$silo" fit gradient "$out/hydrogel_average.h5" | tee "$out/gradient.txt"

step "5. Simulate a small silo of soft low-friction grains with the built-in DEM (about a minute)"
"$silo" simulate "$samples/dem/demo_soft.toml" -o "$out/dem_soft.h5"

step "6. Figures (PDF, PNG and a retouchable gnuplot script each)"
"$silo" plot discharge "$out/hydrogel_average.h5" --label "experiment, mean of 4" \
  -o "$out/figures/experiment_discharge"
"$silo" plot discharge "$out/dem_soft.h5" --label "DEM, mu = 0.03" -o "$out/figures/dem_discharge"

step "Summary"
"$silo" info "$out/curves" "$out/dem_soft.h5" | sed -n '1,6p;/^$/,$p'
printf '\nFiles:\n'
printf '  calibrations  %s\n' "$out/calibration"
printf '  recordings    %s\n' "$out/raw"
printf '  curves        %s\n' "$out/curves"
printf '  average       %s\n' "$out/hydrogel_average.h5"
printf '  simulation    %s\n' "$out/dem_soft.h5"
printf '  figures       %s\n' "$out/figures"
