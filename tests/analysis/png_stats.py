#!/usr/bin/python3
"""Decodes a PNG (8-bit RGB/RGBA, as pngcairo writes) with zlib alone and prints
"width height nonwhite_pixels distinct_colours pixel_sha1" for the figure tests. With a second
argument N, also the non-white pixels in the N pixel columns at the right edge and the N rows at
the top and at the bottom edge (text running off the canvas leaves ink there)."""
import hashlib
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "support"))
from png_decode import decode  # noqa: E402


w, h, bpp, rows = decode(sys.argv[1])
colours, nonwhite = set(), 0
for line in rows:
    for x in range(0, len(line), bpp):
        px = line[x:x + 3]
        colours.add(px)
        if px != b"\xff\xff\xff":
            nonwhite += 1
extra = []
if len(sys.argv) > 2:
    n = int(sys.argv[2])
    right = sum(1 for line in rows for x in range((w - n) * bpp, w * bpp, bpp) if line[x:x + 3] != b"\xff\xff\xff")
    top = sum(1 for line in rows[:n] for x in range(0, w * bpp, bpp) if line[x:x + 3] != b"\xff\xff\xff")
    bottom = sum(1 for line in rows[-n:] for x in range(0, w * bpp, bpp) if line[x:x + 3] != b"\xff\xff\xff")
    extra = [right, top, bottom]
print(w, h, nonwhite, len(colours), hashlib.sha1(b"".join(rows)).hexdigest(), *extra)
