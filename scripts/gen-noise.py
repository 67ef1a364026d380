#!/usr/bin/env python3
"""Writes a dense, tileable fBm value-noise heightmap as a 16-bit grey PNG.

Deterministic: the lattice values come from an integer hash of (octave,
lattice point, seed), not from a library RNG, so the same arguments give the
same bytes on every machine and Python version. Pure standard library (zlib,
struct), no numpy.

    scripts/gen-noise.py OUT.png [--size 512] [--seed 1] [--octaves 8]

Octave 0 has a lattice period of size/4 texels; each further octave halves the
period (down to 2 texels: fine detail every few texels, the "dense map" of
issue 10) and multiplies the amplitude by --gain (default 0.6, so the fine
octaves matter). Lattice points wrap, so the map tiles (build it with the
default wrap border).
"""

import argparse
import struct
import zlib


def hash01(x, y, octave, seed):
    """A value in [0, 1) from four integers (splitmix-style 32-bit mixing)."""
    h = (x * 0x27D4EB2D + y * 0x165667B1 + octave * 0x9E3779B9 + seed * 0x85EBCA6B) & 0xFFFFFFFF
    h ^= h >> 15
    h = (h * 0x2C1B3C6D) & 0xFFFFFFFF
    h ^= h >> 12
    h = (h * 0x297A2D39) & 0xFFFFFFFF
    h ^= h >> 15
    return h / 4294967296.0


def smooth(f):
    return f * f * (3.0 - 2.0 * f)


def fbm(size, seed, octaves, gain):
    img = [[0.0] * size for _ in range(size)]
    amp = 1.0
    period = max(size // 4, 2)
    for o in range(octaves):
        if period < 2:
            break
        n = size // period  # lattice cells per axis (wraps)
        lat = [[hash01(i, j, o, seed) for i in range(n)] for j in range(n)]
        for y in range(size):
            fy = (y + 0.5) / period
            j0 = int(fy) % n
            j1 = (j0 + 1) % n
            ty = smooth(fy - int(fy))
            row0 = lat[j0]
            row1 = lat[j1]
            out = img[y]
            for x in range(size):
                fx = (x + 0.5) / period
                i0 = int(fx) % n
                i1 = (i0 + 1) % n
                tx = smooth(fx - int(fx))
                a = row0[i0] + (row0[i1] - row0[i0]) * tx
                b = row1[i0] + (row1[i1] - row1[i0]) * tx
                out[x] += amp * (a + (b - a) * ty)
        amp *= gain
        period //= 2
    lo = min(min(r) for r in img)
    hi = max(max(r) for r in img)
    scale = 65535.0 / (hi - lo) if hi > lo else 0.0
    return [[int(round((v - lo) * scale)) for v in r] for r in img]


def write_png16(path, rows):
    h = len(rows)
    w = len(rows[0])
    raw = bytearray()
    for r in rows:
        raw.append(0)  # filter: none
        raw.extend(struct.pack(">%dH" % w, *r))

    def chunk(kind, data):
        c = struct.pack(">I", len(data)) + kind + data
        return c + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n"
    png += chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(bytes(raw), 9))
    png += chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--octaves", type=int, default=8)
    ap.add_argument("--gain", type=float, default=1.0)
    a = ap.parse_args()
    if a.size < 4 or a.size & (a.size - 1):
        ap.error("--size must be a power of two, at least 4")
    write_png16(a.out, fbm(a.size, a.seed, a.octaves, a.gain))


if __name__ == "__main__":
    main()
