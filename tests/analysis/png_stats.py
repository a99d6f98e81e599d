#!/usr/bin/python3
"""Decodes a PNG (8-bit RGB/RGBA, as pngcairo writes) with zlib alone and prints
"width height nonwhite_pixels distinct_colours pixel_sha1" for the figure tests. With a second
argument N, also the non-white pixels in the N pixel columns at the right edge and the N rows at
the top and at the bottom edge (text running off the canvas leaves ink there)."""
import hashlib
import struct
import sys
import zlib


def decode(path):
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise SystemExit(f"{path}: not a PNG")
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, ctype = struct.unpack(">IIBB", body[:10])
            if depth != 8 or ctype not in (2, 6):
                raise SystemExit(f"{path}: unsupported PNG (depth {depth}, colour type {ctype})")
            bpp = 3 if ctype == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * bpp
    rows, prev, i = [], bytearray(stride), 0
    for _ in range(h):
        f, line = raw[i], bytearray(raw[i + 1:i + 1 + stride])
        i += 1 + stride
        for x in range(stride):
            a = line[x - bpp] if x >= bpp else 0
            b = prev[x]
            c = prev[x - bpp] if x >= bpp else 0
            if f == 1:
                line[x] = (line[x] + a) & 255
            elif f == 2:
                line[x] = (line[x] + b) & 255
            elif f == 3:
                line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return w, h, bpp, rows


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
