#!/usr/bin/python3
"""Independent reference for silo's noise spectrum: scipy.signal.welch.

usage: scipy_welch.py INPUT OUTPUT FS NPERSEG   (raw little-endian float64; OUTPUT = f then psd)
"""
import sys

import numpy as np
from scipy import signal

x = np.fromfile(sys.argv[1], dtype="<f8")
f, p = signal.welch(x, fs=float(sys.argv[3]), window="hann", nperseg=int(sys.argv[4]),
                    detrend="constant", scaling="density")
np.concatenate([f, p]).astype("<f8").tofile(sys.argv[2])
