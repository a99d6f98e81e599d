#!/usr/bin/env python3
"""What a levels design says of e_n (bench/README-demfit.md, "The stiff corner"): per level of Y_m its
packing fraction, the mean flow rate Q over the fit's h window at each e_n, the span and slope
dQ/de_n; between levels dQ/dlog10 Y_m and dphi/dlog10 Y_m; the run noise of mean Q about a
quadratic through the design; and what that leaves of e_n:
  from phi: sigma_phi |dQ/dlog10 Y_m| / |dphi/dlog10 Y_m| / |dQ/de_n|  (Y_m's error carried into e_n by Q)
  from Q:   noise / sqrt(repeats) / |dQ/de_n|                         (the experiment's own noise)
    demfit_levels_response.py DESIGN [DESIGN ...] [--sigma-phi 0.003 --repeats 2 --h-min 0.1 --h-max 0.45]"""
import argparse, glob, math, os
import numpy as np
import h5py

ap = argparse.ArgumentParser()
ap.add_argument("designs", nargs="+")
ap.add_argument("--sigma-phi", type=float, default=0.003)
ap.add_argument("--repeats", type=int, default=2)
ap.add_argument("--h-min", type=float, default=0.1)
ap.add_argument("--h-max", type=float, default=0.45)
a = ap.parse_args()


def point(path):
    """(log10 Y_m, e_n, phi, mean Q over the window as silo fit dem's 20 bins average it)."""
    with h5py.File(path, "r") as f:
        md, d = f["metadata"], f["discharge"]
        ly = math.log10(float(md["youngs_modulus"][()]))
        e = float(md["restitution"][()])
        phi = float(md["packing_fraction"][()])
        h, q = d["fill_height"][:], d["flow_rate"][:]
    grid = np.linspace(a.h_min, a.h_max, 20)
    ok = np.isfinite(h) & np.isfinite(q)
    order = np.argsort(h[ok])
    return ly, e, phi, float(np.interp(grid, h[ok][order], q[ok][order]).mean())


for design in a.designs:
    pts = np.array([point(p) for p in sorted(glob.glob(os.path.join(design, "point_*.h5")))])
    if len(pts) < 7:
        print(f"{design}: {len(pts)} design runs, too few")
        continue
    ly, e, phi, q = pts.T
    A = np.column_stack([np.ones_like(ly), ly, e, ly ** 2, ly * e, e ** 2])
    coef, *_ = np.linalg.lstsq(A, q, rcond=None)
    noise = math.sqrt(((q - A @ coef) ** 2).sum() / (len(q) - 6))
    levels = np.unique(np.round(ly, 6))
    print(f"\n{design}: {len(pts)} runs, {len(levels)} levels; run noise of mean Q about the quadratic {noise:.4f} kg/s")
    print("| Y_m (Pa) | phi | e_n range | mean Q at each e_n (kg/s) | span | dQ/de_n | dQ/dlog10 Y_m | dphi/dlog10 Y_m | "
          f"se(e_n) from phi (+- {a.sigma_phi}) | from Q ({a.repeats} discharges) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for lv in levels:
        m = np.isclose(ly, lv, atol=1e-6)
        o = np.argsort(e[m])
        slope_e = np.polyfit(e[m], q[m], 1)[0]
        # the quadratic's derivatives at the level's middle e_n
        em = float(np.mean(e[m]))
        dq_dly = coef[1] + 2 * coef[3] * lv + coef[4] * em
        # phi against log10 Y_m through the levels' fillings (one per level), at this level
        lphi = np.array([phi[np.isclose(ly, v, atol=1e-6)][0] for v in levels])
        k = int(np.argmin(abs(levels - lv)))
        j = [max(k - 1, 0), min(k + 1, len(levels) - 1)]
        dphi_dly = (lphi[j[1]] - lphi[j[0]]) / (levels[j[1]] - levels[j[0]])
        from_phi = a.sigma_phi * abs(dq_dly) / abs(dphi_dly) / abs(slope_e)
        from_q = noise / math.sqrt(a.repeats) / abs(slope_e)
        print(f"| {10 ** lv:.3g} | {phi[m][0]:.4f} | {e[m].min():.2f}-{e[m].max():.2f} | "
              + ", ".join(f"{v:.4f}" for v in q[m][o]) +
              f" | {q[m].max() - q[m].min():.3f} | {slope_e:+.3f} | {dq_dly:+.3f} | {dphi_dly:+.3f} | {from_phi:.3f} | {from_q:.3f} |")
