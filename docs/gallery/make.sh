#!/bin/sh
# Remakes the figure gallery (docs/gallery.md) from synthetic results files.
# Usage: docs/gallery/make.sh [BUILD_DIR]   (default build/ci; needs silo and plot_gallery_data built)
set -eu
build=$(cd "${1:-build/ci}" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
data=$(mktemp -d)
trap 'rm -rf "$data"' EXIT
"$build/tests/analysis/plot_gallery_data" "$data"
silo="$build/app/silo"
cd "$data"
run() { echo "+ $*"; "$@"; }
run "$silo" plot discharge peas_D20.h5 peas_D16.h5 -o discharge_hard
run "$silo" plot discharge hydrogel_D28.h5 --abscissa time -o discharge_soft_time
run "$silo" plot discharge peas_D20.h5 hydrogel_D28.h5 --width double \
  --label "experiment (simulated rig, 2 runs averaged), peas, D = 20 mm, fast filling" \
  --label "experiment, hydrogel spheres, D = 28 mm, slow filling from a hopper" -o discharge_long_labels
run "$silo" plot filling filling.h5 -o filling
run "$silo" plot friction sweep_hard_mu*.h5 sweep_soft_mu*.h5 -o friction
run "$silo" plot fields fields_soft.h5 --at-height 3 -o fields_soft
run "$silo" plot fields fields_hard.h5 --at-height 3 -o fields_hard
run "$silo" plot profiles fields_soft.h5 -o profiles
run "$silo" plot stress soft_D*.h5 -o stress
run "$silo" plot pressure-gradient soft_D3.04d.h5 soft_D6.50d.h5 -o pressure_gradient
run "$silo" plot hydraulic soft_D*.h5 -o hydraulic
run "$silo" plot fit beverloo.h5 -o fit_beverloo
cp ./*.png "$here/"
# Palette PNGs (<= 256 colours): a third of the size, the same look (friction.png 137 KB -> 46 KB).
/usr/bin/python3 "$here/shrink_png.py" "$here"/*.png
