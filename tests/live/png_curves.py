#!/usr/bin/python3
"""Where a curve of one colour lies in a screenshot of the live view. For a PNG (8-bit RGB/RGBA, as
Chromium writes) and a box x,y,w,h (the chart's plot area, CSS px = pixels at scale 1) prints
    nonwhite=<pixels of the whole image not white> inside=<pixels near COLOUR in the box>
    outside=<pixels near COLOUR elsewhere> (near: the colour or its antialiased blend with white) left=<mean row in the box's left fifth> right=<... right fifth>
    columns=<box columns that hold the colour>
Usage: png_curves.py PNG X,Y,W,H COLOUR [CHARTS_TOP]
(rows grow downwards: a rising curve has right < left; -1 when the fifth has none)."""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "support"))
from png_decode import decode  # noqa: E402

path, box, colour = sys.argv[1], [int(v) for v in sys.argv[2].split(",")], sys.argv[3].lstrip("#")
charts_top = int(sys.argv[4]) if len(sys.argv) > 4 else 0  # "outside" counts from this row down (below the header)
bx, by, bw, bh = box[:4]
target = tuple(int(colour[k:k + 2], 16) for k in (0, 2, 4))
w, h, bpp, rows = decode(path)


def near(r, g, b):
    # The colour, or its antialiased blend with the white background: 255 - p = a (255 - target) with
    # one a for all three channels (a grey grid line or another colour gives three different a).
    a = [(255 - p) / (255 - t) for p, t in zip((r, g, b), target)]
    mean_a = sum(a) / 3
    return mean_a >= 0.3 and max(a) - min(a) <= 0.15


nonwhite = inside = outside = 0
left, right, cols = [], [], set()
for y, line in enumerate(rows):
    for x in range(w):
        r, g, b = line[x * bpp], line[x * bpp + 1], line[x * bpp + 2]
        if (r, g, b) != (255, 255, 255):
            nonwhite += 1
        if not near(r, g, b):
            continue
        if bx <= x < bx + bw and by <= y < by + bh:
            inside += 1
            cols.add(x)
            if x < bx + bw / 5:
                left.append(y)
            elif x >= bx + 4 * bw / 5:
                right.append(y)
        elif y >= charts_top:
            outside += 1
mean = lambda v: sum(v) / len(v) if v else -1
print(f"nonwhite={nonwhite} inside={inside} outside={outside} left={mean(left):.1f} right={mean(right):.1f} columns={len(cols)}")
