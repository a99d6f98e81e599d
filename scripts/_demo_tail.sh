set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
if [ -n "${SILO_BIN:-}" ]; then  # developers: an already built binary, no set-up or build
  silo=$(realpath "$SILO_BIN")
else
  bash scripts/setup.sh
  cmake --preset release >/dev/null
  cmake --build --preset release --target silo
  silo="$root/build/release/app/silo"
fi
samples="$root/data_samples"
out=${SILO_DEMO_OUT:-$root/out/demo}
start=$SECONDS
step() { printf '\n== %s  (%d s)\n' "$*" $((SECONDS - start)); }
steady=(--h-min 0.07 --margin 0.2)
step "5. Simulate the same silo with the built-in DEM (2000 soft grains, Y_m = 1.25e5 Pa, e_n = 0.5, mu = 0.03)"
"$silo" simulate "$samples/dem/demo_soft.toml" -o "$out/dem_soft.h5" -q
"$silo" fit steady "$out/dem_soft.h5" "${steady[@]}" | tee "$out/dem_steady.txt"

step "6. Fit the DEM's Y_m and e_n to the average: surrogate on a 6-point Latin hypercube, 2 runs at a time"
"$silo" fit-dem --experiment "$out/soft_average.h5" --config "$samples/dem/demo_soft.toml" \
  --fit youngs_modulus=4e4:4e5,restitution=0.2:0.8 --design-points 6 -j 2 \
  --work-dir "$out/dem_fit_runs" -o "$out/dem_fit.h5" 2>"$out/dem_fit.log" | tee "$out/dem_fit.txt"

step "7. Figures: experiment and simulation together (PDF, PNG and a retouchable gnuplot script each)"
"$silo" plot discharge "$out/soft_average.h5" "$out/dem_soft.h5" "$out/dem_fit.h5" \
  --label "experiment (rig), mean of 4" --label "DEM, Y_m = 1.25e5 Pa, e_n = 0.5" --label "DEM at the fitted Y_m, e_n" \
  -o "$out/figures/discharge_experiment_vs_dem"
"$silo" plot discharge "$out/soft_average.h5" "$out/dem_soft.h5" --abscissa time \
  --label "experiment (rig), mean of 4" --label "DEM, Y_m = 1.25e5 Pa, e_n = 0.5" \
  -o "$out/figures/discharge_vs_time"
"$silo" plot fit "$out/dem_fit.h5" --fit dem -o "$out/figures/dem_fit"

step "Summary"
"$silo" info "$out/curves" "$out/dem_soft.h5" | sed -n '1,6p'
printf '\nsteady Q:    %s\n' "$(grep -m1 -i 'steady' "$out/steady.txt")"
printf '<dQ/dh>:     %s\n' "$(grep -m1 -i 'gradient\|dQ' "$out/gradient.txt")"
printf 'DEM fit:\n'; grep -i 'youngs_modulus\|restitution' "$out/dem_fit.txt" | sed 's/^/  /'
printf '\nFiles:\n'
printf '  calibrations  %s\n' "$out/calibration"
printf '  recordings    %s\n' "$out/raw"
printf '  curves        %s\n' "$out/curves"
printf '  average       %s\n' "$out/soft_average.h5"
printf '  simulation    %s\n' "$out/dem_soft.h5"
printf '  DEM fit       %s (design runs in %s)\n' "$out/dem_fit.h5" "$out/dem_fit_runs"
printf '  figures       %s\n' "$out/figures"
ls "$out"/figures/*.png | sed 's/^/    /'
printf 'demo done in %d s after the build\n' $((SECONDS - start))
