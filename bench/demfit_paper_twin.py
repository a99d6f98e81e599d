#!/usr/bin/env python3
"""Table of the full-size twin benchmark (bench/demfit_paper_twin.sh): per twin experiment the true and
fitted (Y_m, e_n), their errors and pulls, chi2 and wall time; the coverage; and the diagnosis: the
summary features of the design runs and of the experiments' single discharges (Q and F_b/W over the
fit's h window: mean and rise), their derivatives on a quadratic through the design, the run noise of
the design (about the quadratic) and of the experiments (independent fillings), and the response to
0.1 in log10 Y_m and in e_n in units of one discharge's noise.
With --second WORK2 DESIGN2 (the experiments' and the design's runs through a second orifice), the
diagnosis of that orifice too, and what each orifice and both together pin down on the experiments'
own noise: the degeneracy of Y_m and e_n through one orifice, and how a second one breaks it.
    demfit_paper_twin.py WORK DESIGN [--h-min 0.1 --h-max 0.45 --bins 20 --basis log10|overlap]
                         [--second WORK2 DESIGN2]"""
import argparse, glob, math, os
import numpy as np
import h5py

ap = argparse.ArgumentParser()
ap.add_argument("work")
ap.add_argument("design")
ap.add_argument("--h-min", type=float, default=0.1)
ap.add_argument("--h-max", type=float, default=0.45)
ap.add_argument("--bins", type=int, default=20)
ap.add_argument("--basis", choices=("log10", "overlap"), default="log10", help="the fit's --youngs-basis")
ap.add_argument("--second", nargs=2, metavar=("WORK2", "DESIGN2"), help="runs through a second orifice")
a = ap.parse_args()


def features(path):
    """Mean and rise of Q (kg/s) and F_b/W over the h window, binned as silo fit dem bins them."""
    with h5py.File(path, "r") as f:
        d = f["discharge"]
        h, q, fb = d["fill_height"][:], d["flow_rate"][:], d["basal_force_normalized"][:]
    last = np.nonzero(q > 0.05 * np.nanmax(q))[0][-1]  # rows after the flow ends are left out
    h, q, fb = h[: last + 1], q[: last + 1], fb[: last + 1]
    edges = np.linspace(a.h_min, a.h_max, a.bins + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    order = np.argsort(h, kind="stable")
    out = []
    for y in (q, fb):
        hs, ys = h[order], y[order]
        ok = np.isfinite(ys) & np.isfinite(hs)
        hs, ys = hs[ok], ys[ok]
        b = []
        # as silo fit dem bins (dem_fit.cpp, bin_means): a line through 3 or more samples spread over
        # the bin, else their mean; an empty bin: the interpolation at its centre
        for lo, hi, c in zip(edges[:-1], edges[1:], centres):
            m = (hs >= lo) & (hs < hi)
            w = hi - lo
            if m.sum() >= 3 and np.var(hs[m]) > 1e-4 * w * w:
                b.append(np.polyval(np.polyfit(hs[m] - c, ys[m], 1), 0.0))
            elif m.any():
                b.append(np.mean(ys[m]))
            else:
                b.append(np.interp(c, hs, ys))
        b = np.array(b)
        ok = np.isfinite(b)
        slope = np.polyfit(centres[ok], b[ok], 1)[0]
        out += [np.nanmean(b), slope * (centres[-1] - centres[0])]
    return np.array(out)


names = ["mean Q (kg/s)", "rise Q (kg/s)", "mean F_b/W", "rise F_b/W"]

# ---- the fits
rows = []
for dirname in sorted(glob.glob(os.path.join(a.work, "truth_*")), key=lambda s: int(s.rsplit("_", 1)[1])):
    if not os.path.exists(os.path.join(dirname, "fit.h5")):
        continue
    ty, te = map(float, open(os.path.join(dirname, "truth.txt")).read().split())
    with h5py.File(os.path.join(dirname, "fit.h5"), "r") as f:
        g = f["fits/dem"]
        p = g["parameters"]
        def q(name):  # a fit's quantities are scalar datasets of its group
            return float(g[name][()]) if name in g else float("nan")
        ly, sly = q("log10_youngs_modulus"), q("log10_youngs_modulus_std_error")
        e, se = float(p["restitution"][()]), float(p["restitution"].attrs["std_error"])
        corr = g["correlation"][:] if "correlation" in g else np.eye(2)
        chi2, cchi2 = q("surrogate_chi2"), q("confirm_chi2")
        outputs = int(g.attrs.get("num_residuals", 0))
        phi, phi_surface = q("packing_fraction_measured"), q("packing_fraction_surface")
        drop, drop_sigma = q("prior_restitution"), q("prior_restitution_sigma")
    wall = float(open(os.path.join(dirname, "fit.time")).read().split()[-1]) if os.path.exists(os.path.join(dirname, "fit.time")) else float("nan")
    runs = sorted(glob.glob(os.path.join(dirname, "run_*.h5")))
    rows.append(dict(ty=ty, te=te, ly=ly, sly=sly, e=e, se=se, rho=corr[0, 1], chi2=chi2, cchi2=cchi2, wall=wall,
                     outputs=outputs, phi=phi, phi_surface=phi_surface, drop=drop, drop_sigma=drop_sigma,
                     runs=runs, py=(ly - math.log10(ty)) / sly, pe=(e - te) / se))

with_phi = any(math.isfinite(r["phi"]) for r in rows)
with_drop = any(math.isfinite(r["drop"]) for r in rows)
print("\n| truth Y_m (Pa) | truth e_n | fitted Y_m (Pa) | log10 Y_m +- se | pull log10 Y_m | fitted e_n +- se | pull e_n | corr | chi2 (surrogate) / outputs | "
      + ("phi measured, surface | " if with_phi else "") + ("drop test e_n | " if with_drop else "")
      + "confirm chi2 | fit wall (s) |")
print("|---|---|---|---|---|---|---|---|---|" + ("---|" if with_phi else "") + ("---|" if with_drop else "") + "---|---|")
for r in rows:
    phi = f" {r['phi']:.4f}, {r['phi_surface']:.4f} |" if with_phi else ""
    phi += f" {r['drop']:.3f} +- {r['drop_sigma']:.2f} |" if with_drop else ""
    print(f"| {r['ty']:.3g} | {r['te']:.2f} | {10 ** r['ly']:.3g} | {r['ly']:.3f} +- {r['sly']:.3f} | {r['py']:+.2f} | "
          f"{r['e']:.3f} +- {r['se']:.3f} | {r['pe']:+.2f} | {r['rho']:+.2f} | {r['chi2']:.2f} / {r['outputs']} |{phi} "
          f"{r['cchi2']:.1f} | {r['wall']:.0f} |")
if rows:
    n = len(rows)
    for key, label in (("py", "log10 Y_m"), ("pe", "e_n")):
        p = np.array([r[key] for r in rows])
        print(f"{label}: within 1 sigma {np.sum(abs(p) <= 1)}/{n}, within 2 sigma {np.sum(abs(p) <= 2)}/{n}, "
              f"mean pull {p.mean():+.2f}, rms pull {math.sqrt(np.mean(p ** 2)):.2f}")
    print(f"se(log10 Y_m): {min(r['sly'] for r in rows):.3f} .. {max(r['sly'] for r in rows):.3f} (goal <= 0.1); "
          f"se(e_n): {min(r['se'] for r in rows):.3f} .. {max(r['se'] for r in rows):.3f} (goal <= 0.1)")

# ---- the diagnosis
def experiments(work):
    """(true log10 Y_m, e_n, run files) of every twin experiment in work."""
    out = []
    for dirname in sorted(glob.glob(os.path.join(work, "truth_*")), key=lambda s: int(s.rsplit("_", 1)[1])):
        if os.path.exists(os.path.join(dirname, "truth.txt")):
            ty, te = map(float, open(os.path.join(dirname, "truth.txt")).read().split())
            out.append((ty, te, sorted(glob.glob(os.path.join(dirname, "run_*.h5")))))
    return out


def diagnose(work, design, label):
    """The features' response and noise through one orifice; returns (gradients at the paper's truth
    [feature][log10 Y_m, e_n], one discharge's sd per feature) or None."""
    pts = sorted(glob.glob(os.path.join(design, "point_*.h5")))
    x, y = [], []
    for pth in pts:
        with h5py.File(pth, "r") as f:
            md = f["metadata"]
            x.append([math.log10(float(md["youngs_modulus"][()])), float(md["restitution"][()])])
        y.append(features(pth))
    x, y = np.array(x), np.array(y)
    if len(x) < 7:
        return None
    centre = 0.5 * (x[:, 0].min() + x[:, 0].max())  # silo fit dem centres the overlap scale in its box
    bases = {"log10": (lambda ly: ly, lambda ly: 1.0),
             "overlap": (lambda ly: 10 ** (-2 / 3 * (ly - centre)), lambda ly: -2 / 3 * math.log(10) * 10 ** (-2 / 3 * (ly - centre)))}

    def surface(basis):
        u_of, du = bases[basis]
        def phi(v):
            u = u_of(v[0])
            return np.array([1, u, v[1], u ** 2, u * v[1], v[1] ** 2])
        A = np.array([phi(v) for v in x])
        coef, *_ = np.linalg.lstsq(A, y, rcond=None)
        resid = y - A @ coef
        sd = np.sqrt((resid ** 2).sum(axis=0) / (len(x) - 6))
        loo = []  # leave-one-out prediction errors
        for i in range(len(x)):
            keep = np.arange(len(x)) != i
            c, *_ = np.linalg.lstsq(A[keep], y[keep], rcond=None)
            loo.append(y[i] - A[i] @ c)
        def grad(v):
            u = u_of(v[0])
            dx = np.array([0, 1, 0, 2 * u, v[1], 0]) * du(v[0])
            de = np.array([0, 0, 1, 0, u, 2 * v[1]])
            return dx @ coef, de @ coef
        return phi, coef, resid, sd, np.sqrt(np.mean(np.array(loo) ** 2, axis=0)), grad
    phi, coef, resid, design_sd, loo_sd, grad = surface(a.basis)
    # the experiments' single discharges: noise from the spread of each experiment's repeats
    exps = experiments(work)
    diffs, bias = [], []
    for ty, te, runs in exps:
        f = np.array([features(p) for p in runs])
        if len(f) >= 2:
            diffs.append(f - f.mean(axis=0))
        v = np.array([math.log10(ty), te])
        bias.append((f.mean(axis=0) - phi(v) @ coef))
    dof = sum(len(d) - 1 for d in diffs)
    exp_sd = np.sqrt(sum((d ** 2).sum(axis=0) for d in diffs) / dof) if dof > 0 else np.full(4, np.nan)
    v0 = np.array([math.log10(1.25e5), 0.5])
    gy, ge = grad(v0)
    print(f"\nDiagnosis {label} at the paper's (1.25e5 Pa, 0.5): {len(x)} design runs, "
          f"{sum(len(d) for d in diffs)} experiment discharges (own fillings, {dof} dof)")
    print("| feature | surface | d/dlog10 Y_m | d/de_n | design sd | experiment sd (one discharge) | 0.1 in log10 Y_m / exp sd | 0.1 in e_n / exp sd |")
    print("|---|---|---|---|---|---|---|---|")
    for k, nm in enumerate(names):
        print(f"| {nm} | {phi(v0) @ coef[:, k]:.4g} | {gy[k]:+.4g} | {ge[k]:+.4g} | {design_sd[k]:.3g} | {exp_sd[k]:.3g} | "
              f"{0.1 * abs(gy[k]) / exp_sd[k]:.2f} | {0.1 * abs(ge[k]) / exp_sd[k]:.2f} |")
    print(f"the surface's basis for Y_m, by its fit to the design (in units of one discharge's sd): "
          "scatter about it (n - 6 dof) and leave-one-out prediction error")
    for basis in bases:
        _, _, _, sd_b, loo_b, _ = surface(basis)
        print(f"  {basis:8s} scatter " + ", ".join(f"{v:.1f}" for v in sd_b / exp_sd) +
              "; leave-one-out " + ", ".join(f"{v:.1f}" for v in loo_b / exp_sd))
    levels = np.unique(np.round(x[:, 0], 9))
    if len(levels) < len(x):
        # A levels design: points of a level share their packing. Their mean residual scatters by
        # sd / sqrt(m) if the packing adds nothing to the noise; the ratio says how much more it does.
        m = len(x) / len(levels)
        means = np.array([resid[np.isclose(x[:, 0], lv)].mean(axis=0) for lv in levels])
        ratio = np.sqrt((means ** 2).mean(axis=0) * m) / design_sd
        print(f"shared packings: {len(levels)} levels of {m:.0f} points; rms of the level means of the residuals "
              f"over sd / sqrt({m:.0f}) (1: the packing adds no noise of its own): " + ", ".join(f"{v:.2f}" for v in ratio))
    if bias:
        b = np.array(bias)
        rep = max(1, len(exps[0][2]))
        print("experiment means about the design's surface at their truths (in units of one discharge's sd / sqrt(repeats)):")
        for k, nm in enumerate(names):
            print(f"  {nm}: " + ", ".join(f"{v / (exp_sd[k] / math.sqrt(rep)):+.1f}" for v in b[:, k]))
    return np.column_stack([gy, ge]), exp_sd


def pinned(blocks):
    """se(log10 Y_m), se(e_n) and their correlation from the features' responses over one
    discharge's noise (independent features, no surface error): what the physics allows."""
    J = np.vstack([g / sd[:, None] for g, sd in blocks])
    cov = np.linalg.inv(J.T @ J)
    se = np.sqrt(np.diag(cov))
    return se[0], se[1], cov[0, 1] / (se[0] * se[1])


first = diagnose(a.work, a.design, "through the first orifice")
if a.second and first:
    second = diagnose(a.second[0], a.second[1], "through the second orifice")
    if second:
        print("\nwhat one discharge per orifice pins down on the experiments' own noise (the 4 features each, taken as"
              " independent; no surface error): se(log10 Y_m), se(e_n), their correlation")
        for label, blocks in (("first orifice", [first]), ("second orifice", [second]), ("both", [first, second])):
            sy, se, rho = pinned(blocks)
            print(f"  {label:15s} {sy:.4f}  {se:.4f}  {rho:+.2f}")
        print("  the ratio of the mean flow rate's responses, d/dlog10 Y_m over d/de_n (one orifice's direction of"
              f" degeneracy): first {first[0][0, 0] / first[0][0, 1]:+.2f}, second {second[0][0, 0] / second[0][0, 1]:+.2f}")
