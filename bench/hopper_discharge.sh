#!/bin/sh
# The conical hopper against the flat bottom, each through both engines from one TOML
# (bench/README-simulation.md, "The conical hopper"): bench/dem_configs/hopper_soft.toml and its flat
# twin, `silo simulate` (2 threads) and `silo simulate --engine liggghts --run` (2 ranks); the mean Q
# of each with its standard error, and the figure bench/figures/hopper_discharge.{png,pdf}.
# Usage: bench/hopper_discharge.sh [BUILD_DIR] [WORK_DIR]      (about 5 min on 2 cores)
set -eu
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-build/release}
work=${2:-${TMPDIR:-/tmp}/silo-hopper}
silo=${SILO:-$build/app/silo}
[ -x "$silo" ] || { echo "silo not built: cmake --build $build --target silo" >&2; exit 1; }
mkdir -p "$work"
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE} GOMP_SPINCOUNT=${GOMP_SPINCOUNT:-30000}
echo "# $(date -u '+%Y-%m-%d %H:%M UTC'), $(nproc) cores, load: $(cut -d' ' -f1-3 /proc/loadavg), commit $(git -C "$here" rev-parse --short HEAD 2>/dev/null || echo ?)"
cp "$here/dem_configs/hopper_soft.toml" "$work/cone.toml"
grep -v '^hopper_half_angle' "$here/dem_configs/hopper_soft.toml" > "$work/flat.toml"
have_liggghts=0
command -v liggghts >/dev/null 2>&1 && command -v mpirun >/dev/null 2>&1 && have_liggghts=1
for geo in cone flat; do
  "$silo" simulate "$work/$geo.toml" -o "$work/$geo.silo.h5" --threads 2 -q
  if [ "$have_liggghts" = 1 ]; then
    "$silo" simulate --engine liggghts "$work/$geo.toml" -o "$work/$geo.deck" --np 2 --run --force > "$work/$geo.liggghts.txt"
    "$silo" import liggghts "$work/$geo.deck" -o "$work/$geo.liggghts.h5" > /dev/null
  fi
done
# Mean Q over the windows after 0.3 s and before the last fifth of the grains left, with the
# standard error of the window scatter.
/usr/bin/python3 - "$work" "$have_liggghts" <<'PY'
import sys, h5py, numpy as np
work, have = sys.argv[1], sys.argv[2] == "1"
print("| bottom | engine | grains | Q [kg/s] | +- | windows |")
print("|---|---|---|---|---|---|")
rows = {}
for geo in ("cone", "flat"):
    for eng in (("silo", "liggghts") if have else ("silo",)):
        with h5py.File(f"{work}/{geo}.{eng}.h5", "r") as f:
            d = f["discharge"]
            t, q, out = d["time"][:], d["flow_rate"][:], d["grains_discharged"][:]
            total = out[-1] + 0.0
            sel = (t > 0.3) & (out < 0.8 * total)
            m, e = q[sel].mean(), q[sel].std(ddof=1) / np.sqrt(sel.sum())
            rows[(geo, eng)] = (m, e)
            print(f"| {geo} | {eng} | {total:.0f} | {m:.4f} | {e:.4f} | {sel.sum()} |")
if have:
    for geo in ("cone", "flat"):
        (a, ea), (b, eb) = rows[(geo, "silo")], rows[(geo, "liggghts")]
        print(f"{geo}: silo - LIGGGHTS = {a - b:+.4f} kg/s = {(a - b) / np.hypot(ea, eb):+.1f} combined sigma")
(c, ec), (f, ef) = rows[("cone", "silo")], rows[("flat", "silo")]
print(f"cone / flat (built-in): {c / f:.3f} +- {c / f * np.hypot(ec / c, ef / f):.3f}")
PY
if [ "$have_liggghts" = 1 ]; then
  "$silo" plot discharge "$work/cone.silo.h5" "$work/cone.liggghts.h5" "$work/flat.silo.h5" "$work/flat.liggghts.h5" \
    --abscissa time --width double --no-hydrostatic -o "$here/figures/hopper_discharge" \
    --label "cone 30 deg, built-in" --label "cone 30 deg, LIGGGHTS" --label "flat, built-in" --label "flat, LIGGGHTS" > /dev/null
else
  "$silo" plot discharge "$work/cone.silo.h5" "$work/flat.silo.h5" --abscissa time --width double --no-hydrostatic \
    -o "$here/figures/hopper_discharge" --label "cone 30 deg, built-in" --label "flat, built-in" > /dev/null
fi
echo "figure: $here/figures/hopper_discharge.png"
