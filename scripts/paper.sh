#!/usr/bin/env bash
# The README's third command: the paper's soft workflow at full size (Pongo et al. 2021: D_silo = 144 mm,
# d = 9.2 mm, D = 6.5 d, h0 = 4.17 D_silo, 17,500 soft grains) on the bundled samples of
# data_samples/paper/: set up and build, calibrate, analyse the four recordings with the paper's 1 s
# Bartlett window, average them, fit the filling curve (Janssen), fit the DEM's Y_m and e_n to the
# average with full-size DEM runs in the design, confirm at the optimum, draw the paper's hydrogel figure,
# the soft-against-hard contrast and the fit report, and print the fitted values beside the right answers.
# Outputs go to out/paper/ (or $SILO_PAPER_OUT); the DEM runs of the fit are kept in out/paper/dem_fit_runs
# and a rerun with the same folder reuses them. Cost: README.md ("The paper at full size").
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
source scripts/release_silo.sh  # sets $silo: the set-up and release build, or $SILO_BIN
paper="$root/data_samples/paper"
cal="$root/data_samples/calibration"
out=${SILO_PAPER_OUT:-$root/out/paper}
mkdir -p "$out"/{calibration,curves,figures}
rm -f "$out"/figures/* "$out"/curves/* "$out"/dem_fit.h5
start=$SECONDS
step() { printf '\n== %s  (%d s)\n' "$*" $((SECONDS - start)); }

# The right answers (data_samples/README.md): the recordings play DEM discharges at these parameters.
true_youngs=1.25e5 true_restitution=0.5
total_mass=$(sed -n 's/.*--total-mass \([0-9.]*\).*/\1/p' "$paper/calibration/mass_height_soft.csv")

step "1. Calibrations: both load cells (multi-point), the unit grain mass, the cubic mass-height curve"
"$silo" calibrate load-cell "$cal/basal_points.csv" --channel basal_force --id basal-cell-a \
  -o "$out/calibration/basal_force.toml" --force | tail -1
"$silo" calibrate load-cell "$cal/discharge_points.csv" --channel discharged_mass --id scale-a \
  -o "$out/calibration/discharged_mass.toml" --force | tail -1
# shellcheck disable=SC2046
"$silo" calibrate grain-mass --grains 200 $(cat "$paper/calibration/weighings.txt") \
  --material "soft dem spheres" --id soft-grains -o "$out/calibration/grain.toml" --force | tail -1
"$silo" calibrate mass-height "$paper/calibration/mass_height_soft.csv" --cubic --total-mass "$total_mass" \
  --id soft-mass-height -o "$out/calibration/mass_height.toml" --force | tail -1

step "2. The four recordings (two load cells at 1 kHz, the whole discharge of 17,500 soft grains)"
"$silo" info "$paper/recordings"

step "3. Analyse: the paper's 1 s Bartlett window, Q in kg/s and grains/s, h from the cubic, F_b/W(D_silo)"
for k in 1 2 3 4; do
  "$silo" analyze "$paper/recordings/soft_$k.h5" -o "$out/curves/soft_$k.h5" -q -w 1 --initial-mass "$total_mass" \
    -c "$out/calibration/basal_force.toml" -c "$out/calibration/discharged_mass.toml" \
    -c "$out/calibration/grain.toml" -c "$out/calibration/mass_height.toml"
done

# The steady range as the paper's: h > D_silo, a 1 s margin after the opening.
steady=(--h-min 0.144 --margin 1)
step "4. Average the four repeats on a common grid of h; steady Q, <dQ/dh> D_silo; the filling curve"
"$silo" average "$out"/curves/soft_*.h5 -o "$out/soft_average.h5" --grid h
"$silo" fit steady "$out/soft_average.h5" "${steady[@]}" | tee "$out/steady.txt"
"$silo" fit gradient "$out/soft_average.h5" "${steady[@]}" | tee "$out/gradient.txt"
"$silo" fit janssen "$out/curves/soft_1.h5" -o "$out/filling_janssen.h5" | tee "$out/janssen.txt"

# Full-size DEM runs in the design (dem/fit_dem.args): the box's two ends of Y_m filled once each to
# read the recordings' packing fraction off between them, then 3 levels of Y_m about where it falls,
# each filled once in 16 batches and discharged at 5 values of e_n, two runs at a time, then one run
# at the optimum with its own filling. The average of 4 discharges carries a quarter of one run's
# noise (--run-noise 0.25).
step "5. Fit the DEM's Y_m and e_n: 2 + 3 full-size fillings (17,500 grains each) and 15 discharges, 2 at a time, then the confirming run"
mapfile -t fit_options < <(grep -v '^#' "$paper/dem/fit_dem.args")  # shared with bench/demfit_paper_twin.sh
"$silo" fit dem --experiment "$out/soft_average.h5" --config "$paper/dem/fit_soft.toml" "${fit_options[@]}" \
  -j 2 --run-noise 0.25 --work-dir "$out/dem_fit_runs" -o "$out/dem_fit.h5" | tee "$out/dem_fit.txt"

step "6. Figures (PDF, PNG and a retouchable gnuplot script each)"
"$silo" plot discharge "$out/soft_average.h5" "$out/dem_fit.h5" --band sem \
  --label "rig, mean of 4 (band: sem)" --label "DEM at the fitted Y_m, e_n" -o "$out/figures/hydrogel"
if [ -f "$paper/dem/runs/hard_1.h5" ]; then
  "$silo" plot discharge "$out/soft_average.h5" "$paper/dem/runs/hard_1.h5" --band sem \
    --label "soft, mu = 0.03 (rig, 4 runs)" --label "hard, mu = 0.3 (DEM)" \
    -o "$out/figures/soft_vs_hard"
else
  echo "no bundled hard run ($paper/dem/runs/hard_1.h5): the soft-against-hard figure is left out"
fi
"$silo" plot fit "$out/dem_fit.h5" --truth "youngs_modulus=$true_youngs" --truth "restitution=$true_restitution" \
  -o "$out/figures/dem_fit_report"
"$silo" plot filling "$out/filling_janssen.h5" -o "$out/figures/filling"

step "Summary"
squeeze() { sed 's/^ *//; s/  */ /g' | paste -sd ';' | sed 's/;/; /g'; }
printf 'steady Q (rig, mean of 4):  %s\n' "$(grep -E '^ +Q(_grains)? ' "$out/steady.txt" | squeeze)"
printf '<dQ/dh> D_silo (rig):       %s\n' "$(grep -E '^ +net_gradient ' "$out/gradient.txt" | squeeze)"
/usr/bin/python3 - "$out/dem_fit.h5" "$true_youngs" "$true_restitution" <<'PY' || true
import sys, math, h5py
f, ty, te = h5py.File(sys.argv[1], "r"), float(sys.argv[2]), float(sys.argv[3])
p = f["fits/dem/parameters"]
y, sy = float(p["youngs_modulus"][()]), float(p["youngs_modulus"].attrs["std_error"])
e, se = float(p["restitution"][()]), float(p["restitution"].attrs["std_error"])
ly, sly = math.log10(y), sy / (y * math.log(10))
print("DEM fit against the right answers:")
print(f"  Y_m = {y:.3g} +- {sy:.2g} Pa  (log10 {ly:.3f} +- {sly:.3f}; truth {ty:.3g}: pull {(ly - math.log10(ty)) / sly:+.2f})")
print(f"  e_n = {e:.3f} +- {se:.3f}     (truth {te}: pull {(e - te) / se:+.2f})")
PY
printf '\nFiles:\n'
printf '  curves        %s\n' "$out/curves"
printf '  average       %s\n' "$out/soft_average.h5"
printf '  DEM fit       %s (design runs in %s)\n' "$out/dem_fit.h5" "$out/dem_fit_runs"
ls "$out"/figures/*.png | sed 's/^/  /'
printf 'paper done in %d s after the build\n' $((SECONDS - start))
