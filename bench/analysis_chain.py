#!/usr/bin/python3
"""The same processing chain as silo::analysis::analyze_discharge, in numpy/scipy, for the
benchmark (bench/README-analysis.md). Reads raw float64 files t, m, F; prints the time of the
chain (without file reading) and writes Q for the comparison.

usage: analysis_chain.py DIR TAPS
"""
import sys
import time

import numpy as np
from scipy import signal

d, taps = sys.argv[1], int(sys.argv[2])
t = np.fromfile(f"{d}/t.bin", dtype="<f8")
m = np.fromfile(f"{d}/m.bin", dtype="<f8")
F = np.fromfile(f"{d}/f.bin", dtype="<f8")

t0 = time.process_time()  # CPU time: the machine is shared
w = signal.windows.bartlett(taps)
norm = signal.convolve(np.ones_like(t), w, mode="same")      # renormalised ends


def smooth(x):
    return signal.convolve(x, w, mode="same") / norm         # scipy picks FFT for long inputs


ms = smooth(m)
ts = smooth(t)
q = smooth(np.gradient(ms, ts))                              # 2nd-order, unequal spacing
fs = smooth(F)
n0 = max(len(m) // 100, 1)
base, top = np.median(ms[:n0]), np.median(ms[-n0:])
discharged = ms - base
h = (top - base - discharged) / (1000 * 0.6 * np.pi * 0.144**2 / 4)
fn = fs / (9.80665 * 1000 * 0.6 * np.pi * 0.144**2 / 4 * 0.144)
elapsed = time.process_time() - t0
q.astype("<f8").tofile(f"{d}/q_scipy.bin")
print(f"{elapsed:.6f}")
