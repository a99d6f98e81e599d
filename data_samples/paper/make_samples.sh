#!/usr/bin/env bash
# Regenerates data_samples/paper/: the paper's soft case at full size (D_silo = 144 mm, d = 9.2 mm,
# 17,500 grains), four DEM discharges played by the simulated rig as 1 kHz recordings, the cubic
# mass-height record, and the hard contrast (README.md, "The paper at full size", says how and what
# the right answers are).
#   bash data_samples/paper/make_samples.sh [SILO_BINARY]     (default: build/release/app/silo)
# The soft DEM runs take 3.6 min each on 2 threads; the hard run (dem/hard.toml) 85 min of one core
# (25 min filling, 60 min discharge; 2026-12-23), so it is made only when SILO_PAPER_HARD=1
# (resumable: its discharge checkpoints to $work_hard/hard_1.ckpt; SILO_PAPER_HARD_THREADS sets its
# threads). Existing runs are kept. Needs /usr/bin/python3 (numpy, h5py).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
silo=$(realpath "${1:-$here/../../build/release/app/silo}")
py=/usr/bin/python3
cd "$here"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p dem/runs recordings calibration

# 1. Four soft discharges, deposition seeds 1..4 (their own random fillings in 16 batches).
for k in 1 2 3 4; do
  [ -f "dem/runs/soft_$k.h5" ] && continue
  sed "s/^seed = 1$/seed = $k/" dem/soft.toml >"$work/soft_$k.toml"
  grep -q "^seed = $k$" "$work/soft_$k.toml"
  /usr/bin/time -f "soft_$k: %U s user, %S s sys, %e s wall" -o "dem/runs/soft_$k.time" \
    "$silo" simulate "$work/soft_$k.toml" -o "dem/runs/soft_$k.h5" -q --threads 2
  cat "dem/runs/soft_$k.time"
done

# 2. The hard contrast: filled once (--fill-only), then discharged with checkpoints.
if [ "${SILO_PAPER_HARD:-0}" = 1 ] && [ ! -f dem/runs/hard_1.h5 ]; then
  work_hard=${SILO_PAPER_HARD_WORK:-$here/.hard_work}
  mkdir -p "$work_hard"
  [ -f "$work_hard/packing.h5" ] || "$silo" simulate dem/hard.toml --fill-only \
    --packing-out "$work_hard/packing.h5" -o "$work_hard/fill.h5" -q --threads 1
  # A checkpoint holds the packing too: resume from it, else start from the packing.
  start=(--packing-in "$work_hard/packing.h5"); [ -f "$work_hard/hard_1.ckpt" ] && start=(--resume)
  "$silo" simulate dem/hard.toml "${start[@]}" -o dem/runs/hard_1.h5 \
    --checkpoint "$work_hard/hard_1.ckpt" -q --threads "${SILO_PAPER_HARD_THREADS:-1}"
fi

# 3. Calibrations: the rig's load cells are the demo's (data_samples/calibration/*_points.csv, the
#    same true gains and zeros in the simulated ADCs); the unit grain mass from three weighings of 200
#    grains on a 0.1 g balance; the cubic mass-height curve fitted to (discharged mass, fill height)
#    read off soft_1 every 0.1 kg with 1 mm reading noise.
"$silo" export dem/runs/soft_1.h5 --csv "$work/csv" >/dev/null
$py - "$work" <<'PY'
import csv, sys, numpy as np, h5py
work = sys.argv[1]
rng = np.random.default_rng(20261221)
with h5py.File("dem/runs/soft_1.h5", "r") as f:
    md = f["metadata"]
    m_g = float(md["unit_grain_mass"][()])
    total = m_g * float(md["dem/grains_total"][()])
rows = list(csv.DictReader(open(f"{work}/csv/soft_1.discharge.csv")))
m = np.array([float(r["discharged_mass [kg]"]) for r in rows])
h = np.array([float(r["fill_height [m]"]) for r in rows])
with open("calibration/mass_height_soft.csv", "w") as w:
    w.write("# soft grains of dem/runs/soft_1.h5: fill height (of the grain centres) read every 0.1 kg "
            "with 1 mm noise; use --total-mass %.4f\n" % total)
    w.write("discharged_mass_kg,fill_height_mm\n")
    taken = set()
    for target in np.arange(0.0, m.max() * 0.97, 0.1):
        i = int(np.argmin(abs(m - target)))
        if i in taken:  # the DEM samples every 0.1 s: one reading per row
            continue
        taken.add(i)
        w.write(f"{m[i]:.3f},{1000 * h[i] + rng.normal(0, 1):.0f}\n")
with open(f"{work}/params.sh", "w") as w:
    w.write("total=%.4f\n" % total)
with open("calibration/weighings.txt", "w") as w:  # scripts/paper.sh passes these to silo calibrate grain-mass
    w.write(" ".join("--weighing %.4f" % (200 * m_g + rng.normal(0, 1e-4)) for _ in range(3)) + "\n")
PY
source "$work/params.sh"
echo "soft grains: total mass $total kg; $(cat calibration/weighings.txt)"

# 4. Recordings: the simulated rig plays each soft DEM discharge through the two 24-bit cells at
#    1 kHz (noise, drift, 50 Hz pick-up, grain impacts; rig seed k); the run's 16-step filling curve
#    comes along as /filling. Deflated, as every results file.
cal=../calibration/records
for k in 1 2 3 4; do
  "$silo" acquire --simulate --sim-fast --sim-playback "dem/runs/soft_$k.h5" --sim-seed "$k" \
    --sim-open-time 1 --sim-tail 1 --sim-fall-speed 0.5 --sim-basal-gain 2.5e-4 --sim-basal-zero 7000 \
    --sim-scale-gain 1e-5 --sim-scale-zero -3000 --metadata metadata_soft.toml \
    --calibration "$cal/basal_force.toml" --calibration "$cal/discharged_mass.toml" \
    --title "paper-size soft grains, repeat $k (simulated rig playing dem/runs/soft_$k.h5)" \
    -o "recordings/soft_$k.h5" --overwrite -q
done
du -sh dem/runs recordings
