"""Minimal, independent image writers for the tests (no Pillow): gray PNG
(8/16-bit) and single-channel uncompressed TIFF (8/16-bit unsigned,
16/32-bit float), the inputs `mapgen build` reads."""

import struct
import zlib

import numpy as np


def write_png(path, a):
    a = np.ascontiguousarray(a)
    h, w = a.shape
    if a.dtype == np.uint8:
        depth, raw = 8, a
    elif a.dtype == np.uint16:
        depth, raw = 16, a.astype(">u2")
    else:
        raise ValueError(a.dtype)
    rows = b"".join(b"\x00" + raw[j].tobytes() for j in range(h))

    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, depth, 0, 0, 0, 0)
    data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(data)


def write_tiff(path, a):
    """One strip, little-endian, gray (PhotometricInterpretation 1)."""
    a = np.ascontiguousarray(a)
    h, w = a.shape
    fmt = {np.dtype(np.uint8): (8, 1), np.dtype(np.uint16): (16, 1),
           np.dtype(np.float16): (16, 3), np.dtype(np.float32): (32, 3)}[a.dtype]
    bits, sample_format = fmt
    data = a.astype(a.dtype.newbyteorder("<")).tobytes()
    entries = [
        (256, 4, 1, w),  # ImageWidth
        (257, 4, 1, h),  # ImageLength
        (258, 3, 1, bits),  # BitsPerSample
        (259, 3, 1, 1),  # Compression: none
        (262, 3, 1, 1),  # PhotometricInterpretation: BlackIsZero
        (273, 4, 1, 0),  # StripOffsets (patched)
        (277, 3, 1, 1),  # SamplesPerPixel
        (278, 4, 1, h),  # RowsPerStrip
        (279, 4, 1, len(data)),  # StripByteCounts
        (284, 3, 1, 1),  # PlanarConfiguration: contiguous
        (339, 3, 1, sample_format),  # SampleFormat
    ]
    ifd_offset = 8
    ifd_size = 2 + 12 * len(entries) + 4
    data_offset = ifd_offset + ifd_size
    out = bytearray(b"II*\x00" + struct.pack("<I", ifd_offset))
    out += struct.pack("<H", len(entries))
    for tag, typ, count, value in entries:
        if tag == 273:
            value = data_offset
        if typ == 3:
            out += struct.pack("<HHIHH", tag, typ, count, value, 0)
        else:
            out += struct.pack("<HHII", tag, typ, count, value)
    out += struct.pack("<I", 0)
    out += data
    with open(path, "wb") as f:
        f.write(bytes(out))


def write_image(path, a):
    """PNG for integers, TIFF for floats (float64 as float32: it must be exact)."""
    if a.dtype == np.float64:
        b = a.astype(np.float32)
        assert np.array_equal(b.astype(np.float64), a, equal_nan=True), "float64 not f32-exact"
        a = b
    if a.dtype in (np.uint8, np.uint16):
        path = str(path) + ".png"
        write_png(path, a)
    else:
        path = str(path) + ".tif"
        write_tiff(path, a)
    return path
