#!/bin/sh
# Remakes the screenshots of the browser view (docs/live-view.md, docs/gallery.md): the page of
# `silo acquire --simulate --serve` before the opening, mid-flow and after the end, and `silo view`
# of two analysed repeats overlaid. Needs chromium (scripts/setup.sh --with-browser) and python3.
# Usage: docs/gallery/make_live.sh [BUILD_DIR]   (default build/ci)
set -eu
build=$(cd "${1:-build/ci}" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
silo="$build/app/silo"
cdp="/usr/bin/python3 $root/tests/live/cdp.py /usr/bin/chromium"
data=$(mktemp -d)
trap 'rm -rf "$data"' EXIT
cd "$data"
port=18931
"$silo" acquire --simulate --sim-duration 14 --sim-open-time 3 -o live.h5 -q --serve "$port" --serve-linger 6 \
  2>acquire.err &
pid=$!
sleep 0.5
# cdp.py times count from the page load, about half a second after the recording started.
$cdp "http://127.0.0.1:$port/" "$data/live" 1200 900 2.0 8.0 15.5
wait "$pid"
cp live-0.png "$here/live_opening.png"
cp live-1.png "$here/live_flowing.png"
cp live-2.png "$here/live_ended.png"
for r in 1 2; do "$silo" analyze "$root/data_samples/recordings/hard_$r.h5" -o "hard_$r.h5" -q; done
"$silo" view hard_1.h5 hard_2.h5 --serve "$((port + 1))" --duration 14 2>view.err &
pid=$!
sleep 1.5
$cdp "http://127.0.0.1:$((port + 1))/" "$data/view" 1200 1300 6.0 10.0
cat view.err
wait "$pid"
cp view-1.png "$here/live_view.png"
/usr/bin/python3 "$here/shrink_png.py" "$here"/live_*.png
