#!/usr/bin/python3
"""Writes the synthetic calibration samples of this folder (numpy, fixed seed; README.md)."""
import numpy as np

rng = np.random.default_rng(20261213)
g = 9.80665

# Basal-force load cell: F = 2.5e-4 N/count * (counts - 7000); 12 counts of noise; unloading reads
# 6 counts high (hysteresis); two cycles with a direction column.
masses = [0, 0.5, 1, 2, 3, 4, 5]
with open("basal_points.csv", "w") as f:
    f.write("# synthetic basal-force calibration: gain 2.5e-4 N/count, zero at 7000 counts, noise 12 counts\n")
    f.write("mass_kg,counts,direction\n")
    for cycle in range(2):
        steps = [(m, "loading") for m in masses] + [(m, "unloading") for m in masses[-2::-1]]
        for m, d in steps:
            c = 7000 + m * g / 2.5e-4 + (6 if d == "unloading" and m > 0 else 0) + rng.normal(0, 12)
            f.write(f"{m},{c:.1f},{d}\n")

# Discharge scale (kg), no direction column: directions are inferred from the row order.
with open("discharge_points.csv", "w") as f:
    f.write("# synthetic discharge-scale calibration: 1.0e-5 kg/count, zero at -3000 counts, noise 20 counts\n")
    f.write("mass_kg,counts\n")
    for m in [0, 2, 4, 6, 8, 10, 8, 6, 4, 2, 0, 2, 4, 6, 8, 10, 8, 6, 4, 2, 0]:
        f.write(f"{m},{-3000 + m / 1.0e-5 + rng.normal(0, 20):.0f}\n")

# Soft grains: fill height read on the wall (mm) against the discharged mass, total 7.5 kg in the silo.
# True relation h(m_in_silo) = 0.005 + 0.105 m - 0.0012 m^2 + 4e-5 m^3 (m), reading noise 2 mm.
total = 7.5
with open("mass_height_pairs.csv", "w") as f:
    f.write("# synthetic soft-grain mass-height pairs; use --total-mass 7.5\n")
    f.write("discharged_mass_kg,fill_height_mm\n")
    for d in np.arange(0.0, 7.01, 0.5):
        m = total - d
        h = 0.005 + 0.105 * m - 0.0012 * m**2 + 4e-5 * m**3 + rng.normal(0, 0.002)
        f.write(f"{d:.2f},{1000 * h:.0f}\n")

# A sheet with the defects of real calibrations, for trying the error messages.
with open("points_with_defects.csv", "w") as f:
    f.write("mass_kg,counts,direction\n0,7003,loading\n0.5,26615,loading\n1,,loading\n2,,loading\n"
            "-1,47001,loading\n0,7010,unloading\n")
