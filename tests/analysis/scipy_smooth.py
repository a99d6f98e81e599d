#!/usr/bin/python3
"""Independent reference for silo's smoothing: scipy.signal's Bartlett window and a direct
convolution, renormalised at the ends by the in-range weight (docs/analysis.md).

usage: scipy_smooth.py INPUT OUTPUT TAPS   (INPUT/OUTPUT: raw little-endian float64)
"""
import sys

import numpy as np
from scipy import signal

x = np.fromfile(sys.argv[1], dtype="<f8")
taps = int(sys.argv[3])
w = signal.windows.bartlett(taps)
num = signal.convolve(x, w, mode="same", method="direct")
den = signal.convolve(np.ones_like(x), w, mode="same", method="direct")
(num / den).astype("<f8").tofile(sys.argv[2])
