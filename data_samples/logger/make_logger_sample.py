#!/usr/bin/env python3
"""Writes the foreign-logger sample of this folder: what a lab's own logger leaves behind.

log.csv            time_s, bottom_counts, scale_counts at 1 kHz: raw counts of the two load cells
bottom_points.csv  the basal cell's multi-point calibration (known masses on the plate, up and down)
scale_points.csv   the scale's multi-point calibration

The truth (data_samples/README.md, "The foreign logger"): glass beads of 2 mm (rho_p = 2500 kg/m^3,
phi = 0.6, unit mass 1.047e-5 kg) in the paper's silo (D_silo = 0.144 m) filled to h0 = 0.6 m;
Q(h) = 0.30 kg/s + 0.4167 kg/(s m) h, so <dQ/dh> D_silo = 0.06 kg/s; F_b = g M_s (1 - exp(-M/M_s))
with M_s = 4 kg. The orifice opens at t = 3 s; grains land on the scale 0.35 s later, whole, each
with its impact. Each cell: counts = value / gain + zero + drift + 50 Hz hum (20 counts) + noise
(30 counts); the logger drops six stretches of 40-150 ms, writes some lines twice, and leaves six
cells empty, NaN, NA or inf. tests/cli/foreign_logger_test.cpp builds the same kind of file itself.
Usage: python3 data_samples/logger/make_logger_sample.py [FOLDER]
"""
import math
import sys
from pathlib import Path

import numpy as np

G0, G = 9.80665, 9.81
SILO_DIAMETER, RHO_P, PHI, H0 = 0.144, 2500.0, 0.6, 0.6
AREA_DENSITY = RHO_P * PHI * math.pi * SILO_DIAMETER**2 / 4
GRAIN_MASS, Q0, NET_GRADIENT, JANSSEN_MASS = 1.047e-5, 0.30, 0.06, 4.0
DQ_DH = NET_GRADIENT / SILO_DIAMETER
T_OPEN, FALL_DELAY = 3.0, 0.35
BASAL_GAIN, BASAL_ZERO, SCALE_GAIN, SCALE_ZERO = 2.5e-4, 7000.0, 1e-5, -3000.0


def mass_in_silo(t):
    c = Q0 / DQ_DH
    h = (H0 + c) * np.exp(-DQ_DH * np.clip(t - T_OPEN, 0, None) / AREA_DENSITY) - c
    return np.clip(h, 0, None) * AREA_DENSITY


def main(folder):
    rng = np.random.default_rng(20261221)
    t_empty = T_OPEN + AREA_DENSITY / DQ_DH * math.log((H0 + Q0 / DQ_DH) / (Q0 / DQ_DH))
    t = np.arange(0, round((t_empty + FALL_DELAY + 3) * 1000)) * 1e-3
    leaving = mass_in_silo(t - FALL_DELAY - 1e-3) - mass_in_silo(t - FALL_DELAY)
    grains = rng.poisson(np.clip(leaving, 0, None) / GRAIN_MASS)
    landed = np.cumsum(grains) * GRAIN_MASS
    impact = grains * GRAIN_MASS * G * FALL_DELAY / 1e-3 / G  # apparent kg of the grains' momentum
    hum = np.sin(2 * math.pi * 50 * t)
    basal = G * JANSSEN_MASS * (1 - np.exp(-mass_in_silo(t) / JANSSEN_MASS))
    bottom = np.rint(basal / BASAL_GAIN + BASAL_ZERO + 2 * t + 20 * hum + rng.normal(0, 30, t.size)).astype(int)
    scale = np.rint((landed + impact) / SCALE_GAIN + SCALE_ZERO + t + 20 * hum + rng.normal(0, 30, t.size)).astype(int)
    keep = np.ones(t.size, bool)
    for start, length in [(5.2, 0.04), (11.7, 0.12), (17.3, 0.07), (24.9, 0.15), (31.4, 0.05), (36.0, 0.09)]:
        keep &= ~((t >= start - 1e-9) & (t < start + length - 1e-9))
    blanks = {8000: ("", None), 12001: (None, "nan"), 12002: (None, "nan"), 20500: ("NA", None),
              27333: (None, "inf"), 30000: (None, "")}
    with open(folder / "log.csv", "w") as out:
        out.write("time_s,bottom_counts,scale_counts\n")
        for i in np.flatnonzero(keep):
            b, s = str(bottom[i]), str(scale[i])
            if i in blanks:
                b = blanks[i][0] if blanks[i][0] is not None else b
                s = blanks[i][1] if blanks[i][1] is not None else s
            line = f"{t[i]:.4f},{b},{s}\n"
            out.write(line)
            if i % 1499 == 700:
                out.write(line)  # the logger wrote the line twice
    with open(folder / "bottom_points.csv", "w") as out:
        out.write("mass_kg,counts\n")
        for m in [0, 0.5, 1, 2, 3, 4, 3, 2, 1, 0.5, 0]:
            out.write(f"{m},{round(m * G0 / BASAL_GAIN + BASAL_ZERO + rng.normal(0, 3))}\n")
    with open(folder / "scale_points.csv", "w") as out:
        out.write("mass_kg,counts\n")
        for m in [0, 2, 5, 10, 15, 20, 15, 10, 5, 2, 0]:
            out.write(f"{m},{round(m / SCALE_GAIN + SCALE_ZERO + rng.normal(0, 3))}\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent)
