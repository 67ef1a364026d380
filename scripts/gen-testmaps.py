#!/usr/bin/env python3
"""Writes the report's synthetic height maps, deterministically (pure Python,
no dependencies; the same bytes on every run):

  testdata/noise.png    256x256 16-bit gray: tileable fBm value noise, 5 octaves
                        (periods 64, 32, 16, 8, 4 texels, gain 0.5), normalized
                        to the full range [0, 1]: dense high-frequency relief.
  testdata/plateau.png  256x256 16-bit gray: a full-height plateau (h = 1, the
                        prism's top face) covering a rounded square of half-width
                        64 texels, walls falling over 16 texels to a floor at
                        0.25, and a second plateau across the wrap-around corner.

Usage: scripts/gen-testmaps.py [OUTDIR]   (default: testdata)
"""

import math
import os
import struct
import sys
import zlib

N = 256


def hash2(ix, iy, seed):
    """32-bit integer hash of a lattice point -> [0, 1)."""
    h = (ix * 374761393 + iy * 668265263 + seed * 2246822519) & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    h ^= h >> 16
    return h / 4294967296.0


def smooth(t):
    return t * t * (3.0 - 2.0 * t)


def value_noise(x, y, period, seed):
    """Tileable value noise with lattice spacing `period` texels."""
    cells = N // period
    fx, fy = x / period, y / period
    x0, y0 = int(math.floor(fx)), int(math.floor(fy))
    tx, ty = smooth(fx - x0), smooth(fy - y0)

    def v(i, j):
        return hash2(i % cells, j % cells, seed)

    a = v(x0, y0) + (v(x0 + 1, y0) - v(x0, y0)) * tx
    b = v(x0, y0 + 1) + (v(x0 + 1, y0 + 1) - v(x0, y0 + 1)) * tx
    return a + (b - a) * ty


def noise_map():
    vals = []
    for y in range(N):
        for x in range(N):
            s, amp = 0.0, 1.0
            for octave, period in enumerate((64, 32, 16, 8, 4)):
                s += amp * value_noise(x + 0.5, y + 0.5, period, 17 + octave)
                amp *= 0.5
            vals.append(s)
    lo, hi = min(vals), max(vals)
    return [(v - lo) / (hi - lo) for v in vals]


def plateau_height(x, y, cx, cy, half, wall, floor):
    # Rounded-square distance (superellipse, p = 6) from the centre, wrapped.
    dx = min(abs(x - cx), N - abs(x - cx))
    dy = min(abs(y - cy), N - abs(y - cy))
    d = (dx ** 6 + dy ** 6) ** (1.0 / 6.0)
    if d <= half:
        return 1.0
    if d >= half + wall:
        return floor
    t = (d - half) / wall
    return 1.0 - (1.0 - floor) * t


def plateau_map():
    out = []
    for y in range(N):
        for x in range(N):
            px, py = x + 0.5, y + 0.5
            h = max(
                plateau_height(px, py, 128.0, 128.0, 64.0, 16.0, 0.25),
                plateau_height(px, py, 0.0, 0.0, 20.0, 12.0, 0.25),
            )
            out.append(h)
    return out


def write_png16(path, vals):
    raw = bytearray()
    for y in range(N):
        raw.append(0)  # filter: none
        for x in range(N):
            v = int(round(min(max(vals[y * N + x], 0.0), 1.0) * 65535.0))
            raw += struct.pack(">H", v)

    def chunk(kind, data):
        c = struct.pack(">I", len(data)) + kind + data
        return c + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n"
    png += chunk(b"IHDR", struct.pack(">IIBBBBB", N, N, 16, 0, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(bytes(raw), 9))
    png += chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "testdata"
    os.makedirs(out, exist_ok=True)
    write_png16(os.path.join(out, "noise.png"), noise_map())
    write_png16(os.path.join(out, "plateau.png"), plateau_map())
    print(f"wrote {out}/noise.png and {out}/plateau.png")


if __name__ == "__main__":
    main()
