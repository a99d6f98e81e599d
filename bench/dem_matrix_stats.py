#!/usr/bin/python3
"""One results file's figures for bench/dem_matrix.sh, on one line.

Usage: dem_matrix_stats.py FILE.h5 [Q_SKIP]

Prints: grains discharge_particle_steps discharge_wall_seconds engine_wall_seconds Q Q_err windows
termination ("nan" where the file has no such figure: LIGGGHTS' imports carry no particle-steps or
wall seconds, bench/dem_matrix.sh takes those from log.liggghts).

Q (kg/s) is the mean of /discharge/flow_rate over the sample windows that start at or after Q_SKIP
(default 0.3 s after the opening) and end before the last 20 % of the grains that leave (all the
grains when the run was cut at max_time; else those out at the end, the dead zones left out); Q_err
is the standard error of that mean from the windows' scatter (sample standard deviation /
sqrt(windows)).
Run it with /usr/bin/python3: it needs numpy and h5py (Debian's python3-numpy, python3-h5py).
"""
import math
import sys

import h5py
import numpy as np


def number(group, key):
    if group is None or key not in group:
        return math.nan
    return float(np.asarray(group[key][()]).reshape(-1)[0])


def text(group, key):  # the text entries of metadata.dem are attributes of the group
    if group is None or key not in group.attrs:
        return "nan"
    v = group.attrs[key]
    return (v.decode() if isinstance(v, bytes) else str(v)).replace(" ", "_")


def main():
    path = sys.argv[1]
    skip = float(sys.argv[2]) if len(sys.argv) > 2 else 0.3
    with h5py.File(path, "r") as f:
        dem = f["metadata/dem"] if "metadata/dem" in f else None
        grains = number(dem, "grains_total")
        dt = number(dem, "sample_interval")
        d = f["discharge"]
        t = np.asarray(d["time"][()], dtype=float)  # window centres
        q = np.asarray(d["flow_rate"][()], dtype=float)
        n_mid = np.asarray(d["grains_discharged"][()], dtype=float)  # at the window centres
        rate_n = np.asarray(d["flow_rate_grains"][()], dtype=float)
        if not math.isfinite(dt):
            dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.1
        start = t - dt / 2
        n_end = n_mid + rate_n * dt / 2  # grains out at the window's end
        # "The grains": those that leave. A flat-bottomed silo keeps dead zones (a soft deck of 2700
        # grains let 2052 out, then trickled for 8 s), so a discharge that ran to its end counts
        # the grains out at the end; one cut at max_time (before the end) counts all the grains.
        term = text(dem, "termination")
        total = grains if term == "max_time" or len(n_end) == 0 else float(n_end[-1])
        keep = (start >= skip - 1e-9) & (n_end <= 0.8 * total + 1e-9)
        qs = q[keep]
        if len(qs) >= 2:
            mean, err = float(qs.mean()), float(qs.std(ddof=1) / math.sqrt(len(qs)))
        elif len(qs) == 1:
            mean, err = float(qs[0]), math.nan
        else:
            mean, err = math.nan, math.nan
        print(
            "%.0f %.6g %.6g %.6g %.6g %.3g %d %s"
            % (
                grains,
                number(dem, "discharge_particle_steps"),
                number(dem, "discharge_wall_seconds"),
                number(dem, "wall_seconds"),
                mean,
                err,
                len(qs),
                term,
            )
        )


if __name__ == "__main__":
    main()
