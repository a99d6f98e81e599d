#!/bin/sh
# The statistical error of the model-vs-measured comparison of bench/cg_silo.sh (bench/README-cg.md), by a
# jackknife over the seeds: `silo cg` of every set of n-1 runs per orifice (same options as the bench,
# K refitted each time), then per h window the jackknife sd of the relative error (model - measured) /
# measured, and of the rms over the fitted frames (h >= D_silo). Run bench/cg_silo.sh first (it makes
# the runs); needs /usr/bin/python3 with h5py and numpy.
# Usage: bench/cg_silo_jackknife.sh [BUILD_DIR] [WORK_DIR] [D1 D2 ...]   (CG_SILO_SEEDS, CG_SILO_WINDOW as cg_silo.sh)
set -eu
build=${1:-build/ci}
work=${2:-${TMPDIR:-/tmp}/silo-cg-silo}
[ $# -ge 2 ] && shift 2 || shift $#
orifices=${*:-0.045 0.055 0.065}
window=${CG_SILO_WINDOW:-0.02}
seeds=${CG_SILO_SEEDS:-1 2}
silo="$build/app/silo"
[ "$(echo $seeds | wc -w)" -ge 3 ] || { echo "a jackknife needs >= 3 seeds (CG_SILO_SEEDS)" >&2; exit 1; }
mkdir -p "$work/jk"
tags=""
for D in $orifices; do
  tag=$(awk -v D="$D" 'BEGIN { printf "%02.0f", D / 0.001 }')
  tags="$tags $tag"
  for out in $seeds; do
    runs=""
    for s in $seeds; do [ "$s" = "$out" ] || runs="$runs $work/run_D${tag}_s$s.h5"; done
    rm -f "$work/jk/cg_D${tag}_no$out.h5"
    "$silo" cg $runs --window height --window-size "$window" --fit-min-height 0.1 \
      -o "$work/jk/cg_D${tag}_no$out.h5" >/dev/null
  done
done
/usr/bin/python3 - "$work" "$window" "$seeds" $tags <<'PY'
import sys, h5py, numpy as np
work, window, seeds, tags = sys.argv[1], float(sys.argv[2]), sys.argv[3].split(), sys.argv[4:]
def table(p):
    with h5py.File(p, 'r') as f:
        t = f['tables/orifice']; m = f['metadata']
        return {k: t[k][()] for k in t}, float(m['silo_diameter'][()])
def rel(t): return (t['flow_rate_model'] - t['flow_rate']) / t['flow_rate']
def keys(t): return list(np.floor(t['fill_height'] / window + 1e-9).astype(int))
n = len(seeds)
jk_sd = lambda v: np.sqrt((n - 1) / n * np.sum((np.asarray(v) - np.mean(v)) ** 2))
for tag in tags:
    full, Ds = table(f'{work}/cg_D{tag}.h5')
    subs = [table(f'{work}/jk/cg_D{tag}_no{s}.h5')[0] for s in seeds]
    kf, rf = keys(full), rel(full)
    fitted = lambda k: k * window >= Ds - 1e-9
    print(f'D = {int(tag) / 1000:g} m: h/D_silo  rel_err  jackknife sd')
    for i, k in enumerate(kf):
        v = [rel(s)[keys(s).index(k)] for s in subs if k in keys(s)]
        if len(v) == n and np.all(np.isfinite(v)) and np.isfinite(rf[i]):
            print(f'  {full["fill_height"][i] / Ds:8.3f}  {rf[i]:+.3f}  {jk_sd(v):.3f}')
    rms = lambda t: np.sqrt(np.nanmean([r ** 2 for k, r in zip(keys(t), rel(t)) if fitted(k) and np.isfinite(r)]))
    print(f'  rms over the fitted frames (h >= D_silo): {rms(full):.3f} +- {jk_sd([rms(s) for s in subs]):.3f}')
PY
