#!/usr/bin/env bash
# Regenerates the DEM runs, recordings, calibration records and filling curves of data_samples/
# (README.md says how and what the right answers are). About 6 min of CPU for the DEM runs.
#   bash data_samples/make_samples.sh [SILO_BINARY]     (default: build/release/app/silo)
# Needs Debian's /usr/bin/python3 (numpy) for the calibration inputs.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
silo=$(realpath "${1:-$here/../build/release/app/silo}")
py=/usr/bin/python3
cd "$here"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p dem/runs recordings calibration/records

# 1. DEM discharges of the demo's small silo, deposition seeds 1..4 for each kind (different random
#    fillings, so different discharges): soft grains (demo_soft.toml, about 20 s of CPU each) and hard
#    grains (demo_hard.toml, Y_m = 1e7 Pa, about 1 min of CPU each; the paper's 5e8 would take 4.8 times
#    more: the config says why 1e7 stands in). Existing runs are kept. At most $SILO_SAMPLE_JOBS
#    (default 2) single-threaded runs at a time, at nice 10; each run's CPU and wall seconds are
#    printed (and kept in dem/runs/<run>.time).
jobs_max=${SILO_SAMPLE_JOBS:-2}
dem_run() {  # dem_run CONFIG NAME
  [ -f "dem/runs/$2.h5" ] && return 0
  while [ "$(jobs -rp | wc -l)" -ge "$jobs_max" ]; do wait -n; done
  /usr/bin/time -f "$2: %U s user, %S s sys, %e s wall" -o "dem/runs/$2.time" \
    nice -n 10 "$silo" simulate "$1" -o "dem/runs/$2.h5" -q --threads 1 &
}
for kind in hard soft; do
  for k in 1 2 3 4; do
    sed "s/^seed = 1$/seed = $k/" "dem/demo_$kind.toml" >"$work/${kind}_$k.toml"
    grep -q "^seed = $k$" "$work/${kind}_$k.toml"
    dem_run "$work/${kind}_$k.toml" "${kind}_$k"
  done
done
wait
for kind in hard soft; do for k in 1 2 3 4; do
  [ -f "dem/runs/${kind}_$k.h5" ] || { echo "make_samples: DEM run ${kind}_$k failed" >&2; exit 1; }
done; done
cat dem/runs/*.time 2>/dev/null || true

# 2. Calibration records. Load cells: the multi-point calibrations of calibration/ (the simulated ADCs
#    below have their true gains and zeros). Grain mass: three weighings of 200 grains at the DEM's unit
#    mass. Mass-height: soft grains cubic, fitted to (discharged mass, fill height) read off the DEM
#    run with seed 1 every 0.05 kg with 1 mm reading noise; hard grains linear from rho_p, phi, D_silo.
"$silo" calibrate load-cell calibration/basal_points.csv --channel basal_force --id basal-cell-a \
  -o calibration/records/basal_force.toml --force >/dev/null
"$silo" calibrate load-cell calibration/discharge_points.csv --channel discharged_mass --id scale-a \
  -o calibration/records/discharged_mass.toml --force >/dev/null
for kind in soft hard; do
  "$silo" export "dem/runs/${kind}_1.h5" --csv "$work/${kind}_csv" >/dev/null
done
# The mass-height pairs use the DEM's column height of the grain centres (the paper's); a run made
# before run.column_height took the grain tops, which for the monodisperse soft grains is centres + d/2.
legacy_tops=1
"$silo" info dem/runs/soft_1.h5 | grep -q "column_height=grain_centres" && legacy_tops=0
$py - "$work" "$legacy_tops" <<'EOF'
import csv, sys, numpy as np
import h5py
work = sys.argv[1]
legacy_tops = sys.argv[2] == "1"
rng = np.random.default_rng(20261214)
out = {}
for kind in ("soft", "hard"):
    with h5py.File(f"dem/runs/{kind}_1.h5", "r") as f:
        md = f["metadata"]
        def q(name):
            return float(md[name][()])
        m_g = q("unit_grain_mass")
        out[kind] = dict(m_g=m_g, phi=q("packing_fraction"))
    # three weighings of 200 grains on a 0.1 g balance
    out[kind]["weighings"] = [round(200 * m_g + rng.normal(0, 1e-4), 4) for _ in range(3)]
    if kind == "soft":
        rows = list(csv.DictReader(open(f"{work}/{kind}_csv/{kind}_1.discharge.csv")))
        m = np.array([float(r["discharged_mass [kg]"]) for r in rows])
        h = np.array([float(r["fill_height [m]"]) for r in rows])
        if legacy_tops:
            h = h - 0.5 * q("grain_diameter")
        with open("calibration/mass_height_dem_soft.csv", "w") as w:
            w.write("# soft grains of dem/runs/soft_1.h5: fill height (of the grain centres, the paper's: the run's "
                    "grain-top h - d/2, exact for these monodisperse grains) read every 0.05 kg, 1 mm noise; "
                    "use --total-mass from README.md\n")
            w.write("discharged_mass_kg,fill_height_mm\n")
            for target in np.arange(0.0, m.max() * 0.95, 0.05):
                i = int(np.argmin(abs(m - target)))
                w.write(f"{m[i]:.3f},{1000 * h[i] + rng.normal(0, 1):.0f}\n")
with open(f"{work}/params.sh", "w") as w:
    for kind, v in out.items():
        w.write(f"{kind}_weighings='{' '.join('--weighing %s' % x for x in v['weighings'])}'\n")
        w.write(f"{kind}_phi={v['phi']:.4f}\n{kind}_grain_mass={v['m_g']:.6e}\n")
EOF
source "$work/params.sh"
soft_total=$("$py" -c "import h5py; f=h5py.File('dem/runs/soft_1.h5'); m=f['metadata']; print('%.4f' % (float(m['unit_grain_mass'][()]) * float(m['dem/grains_total'][()])))")
# shellcheck disable=SC2086
"$silo" calibrate grain-mass --grains 200 $soft_weighings --material "soft dem spheres" --id soft-grains \
  -o calibration/records/grain_soft.toml --force >/dev/null
# shellcheck disable=SC2086
"$silo" calibrate grain-mass --grains 200 $hard_weighings --material "hard dem spheres" --id hard-grains \
  -o calibration/records/grain_hard.toml --force >/dev/null
"$silo" calibrate mass-height calibration/mass_height_dem_soft.csv --cubic --total-mass "$soft_total" \
  --id soft-mass-height -o calibration/records/mass_height_soft.toml --force >/dev/null
"$silo" calibrate mass-height --linear --silo-diameter 0.1 --density 1000 --packing-fraction "$hard_phi" \
  --id hard-mass-height -o calibration/records/mass_height_hard.toml --force >/dev/null
echo "soft grains: total mass $soft_total kg, grain mass $soft_grain_mass kg; hard grains: phi $hard_phi"

# 3. Recordings: the simulated rig plays each DEM discharge (its Q(t) and F_b(t)) through two 24-bit
#    load cells at 1 kHz, ADCs as the load-cell calibrations found them, with noise, drift, 50 Hz
#    pick-up, quantisation and grain impacts; rig noise seed = k. Repeat k plays DEM run <kind>_k
#    (so the repeats differ by their random filling, as real repeats do, and by the rig's noise). The /filling
#    curve of the DEM run (F_b against h while filling) comes along as the run's filling measurement.
for kind in soft hard; do
  for k in 1 2 3 4; do
    dem="dem/runs/${kind}_$k.h5"
    "$silo" acquire --simulate --sim-fast --sim-playback "$dem" --sim-seed "$k" \
      --sim-open-time 1 --sim-tail 1 --sim-fall-speed 0.5 --sim-basal-gain 2.5e-4 --sim-basal-zero 7000 \
      --sim-scale-gain 1e-5 --sim-scale-zero -3000 --metadata "metadata/$kind.toml" \
      --calibration calibration/records/basal_force.toml --calibration calibration/records/discharged_mass.toml \
      --title "$kind grains, repeat $k (simulated rig playing $dem)" \
      -o "recordings/${kind}_$k.h5" --overwrite -q
  done
done
du -sh dem/runs recordings
