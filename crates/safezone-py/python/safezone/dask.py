"""Tiled zone maps of maps larger than memory, with ``dask.array``.

:func:`zone_maps` gives the dilation and erosion of a 2-D dask array as dask
arrays of shape (rows, cols, len(deltas)), float32, **exactly** the values
:func:`safezone.zone_maps` gives for the whole array in one piece (the same
bytes, across tile borders and under ``border="wrap"``):

1. heights: every tile is mapped and quantized as the whole map would be
   (``safezone.heights`` per tile; float inputs are normalized to the global
   finite ``[min, max]``, computed first, or to ``range``; ``fill_nonfinite``
   ``"min"``/``"max"`` become that global value);
2. per δ, the separable window filter with the whole map's radii
   ``R_s = radius(δ, cols)``, ``R_t = radius(δ, rows)``: a pass along the
   columns, then along the rows, each a ``map_overlap`` with depth ``R`` on
   that axis (``boundary="periodic"`` for wrap; for clamp the tile edge at the
   map's edge clamps as the map does), or, where the window covers the whole
   axis (``2R + 1 ≥ N`` under wrap, ``R ≥ N − 1`` under clamp), that axis's
   reduction broadcast back. Max and min commute with the monotone decoding
   of the stored heights, so filtering the decoded heights gives the decoded
   zone maps.

Works on any scheduler (threads, processes, ``dask.distributed``); every task
holds one tile plus its halo. The whole-map limits ``max_pixels`` and
``max_bytes`` are not applied (they apply per tile, at their defaults).
"""

from __future__ import annotations

from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from . import heights as _heights

try:
    import dask.array as da
except ImportError as e:  # pragma: no cover - exercised only without dask
    raise ImportError("safezone.dask needs dask[array]: pip install 'dask[array]'") from e

__all__ = ["zone_maps", "stored_heights"]

_FLOATS = (np.float16, np.float32, np.float64)


def _deltas(deltas: Union[str, float, Sequence[float], None]) -> Tuple[float, ...]:
    if deltas is None:
        return (1 / 32, 1 / 16, 1 / 8, 1 / 4)
    if isinstance(deltas, str):
        return tuple(_native.parse_deltas(deltas))
    if isinstance(deltas, (int, float)):
        deltas = [deltas]
    ds = tuple(float(d) for d in deltas)
    if not 1 <= len(ds) <= 4:
        raise ValueError(f"1 to 4 deltas required, got {len(ds)}")
    for d in ds:
        if not (np.isfinite(d) and 0 < d <= 1):
            raise ValueError(f"δ {d} must lie in (0, 1]")
    return ds


def stored_heights(
    heights: Any,
    format: str = "png16",
    range: Optional[Tuple[float, float]] = None,
    fill_nonfinite: Union[str, float, None] = None,
    invert: bool = False,
) -> "da.Array":
    """The stored heights (float32 in [0, 1]) of a 2-D dask array, tile by
    tile, exactly as the whole map is mapped and quantized."""
    h = da.asarray(heights)
    if h.ndim != 2:
        raise ValueError(f"heights must be a 2-D array (rows, columns), got shape {h.shape}")
    if 0 in h.shape:
        raise ValueError(f"array: image is empty ({h.shape[1]}x{h.shape[0]})")
    kw = dict(format=format, invert=invert)
    if h.dtype.type in _FLOATS:
        finite = da.isfinite(h)
        big = np.finfo(np.float64).max
        hf = h.astype(np.float64)
        lo, hi, nonfinite = da.compute(
            da.where(finite, hf, big).min(), da.where(finite, hf, -big).max(), (~finite).sum()
        )
        lo, hi, nonfinite = float(lo), float(hi), int(nonfinite)
        if nonfinite:
            if fill_nonfinite is None:
                raise ValueError(
                    f"array: {nonfinite} non-finite samples; use --fill-nonfinite min|max|VALUE"
                )
            if isinstance(fill_nonfinite, str):
                if fill_nonfinite not in ("min", "max"):
                    raise ValueError(
                        f"fill_nonfinite: invalid --fill-nonfinite `{fill_nonfinite}` (expected min, max or a finite number)"
                    )
                if nonfinite == h.size:
                    raise ValueError("array: no finite samples to take --fill-nonfinite min|max from")
                value = lo if fill_nonfinite == "min" else hi
            else:
                value = float(fill_nonfinite)
            lo, hi = min(lo, value), max(hi, value)
            kw["fill_nonfinite"] = value
        if range is not None:
            kw["range"] = range
        elif lo < hi:
            kw["range"] = (lo, hi)
        else:
            # A flat map: every height 0 (1 inverted), exact in every encoding.
            return da.full(h.shape, 1.0 if invert else 0.0, dtype=np.float32, chunks=h.chunks)
    elif range is not None or fill_nonfinite is not None:
        kw["range"], kw["fill_nonfinite"] = range, fill_nonfinite  # the tiles refuse them
    return h.map_blocks(lambda b: _heights(np.asarray(b), **kw), dtype=np.float32, meta=np.empty((0, 0), np.float32))


def _covers(r: int, n: int, border: str) -> bool:
    return 2 * r + 1 >= n if border == "wrap" else r >= n - 1


def _axis_filter(x: "da.Array", r: int, axis: int, border: str, which: int) -> "da.Array":
    """Window max (which=0) or min (1) of radius r along one axis."""
    n = x.shape[axis]
    if r == 0:
        return x
    if _covers(r, n, border):
        red = x.max(axis=axis, keepdims=True) if which == 0 else x.min(axis=axis, keepdims=True)
        return da.broadcast_to(red, x.shape, chunks=x.chunks)
    # Every tile needs its halo from its neighbours only: chunks at least r.
    chunks = list(x.chunks)
    if min(chunks[axis]) < r:
        size = max(r, max(chunks[axis]))
        x = x.rechunk({axis: size})
        if min(x.chunks[axis]) < r:  # a short last tile: merge it
            c = list(x.chunks[axis])
            last = c.pop()
            c[-1] += last
            x = x.rechunk({axis: tuple(c)})
    rs, rt = (r, 0) if axis == 1 else (0, r)

    def f(b):
        b = np.ascontiguousarray(b, dtype=np.float32)
        return _native.max_min(b, rs, rt, "clamp", 1)[which]

    depth = {axis: r, 1 - axis: 0}
    boundary = {axis: "periodic" if border == "wrap" else "none", 1 - axis: "none"}
    return x.map_overlap(f, depth=depth, boundary=boundary, dtype=np.float32, trim=True,
                         meta=np.empty((0, 0), np.float32))


def zone_maps(
    heights: Any,
    deltas: Union[str, float, Sequence[float], None] = None,
    border: str = "wrap",
    format: str = "png16",
    range: Optional[Tuple[float, float]] = None,
    fill_nonfinite: Union[str, float, None] = None,
    invert: bool = False,
) -> Tuple["da.Array", "da.Array"]:
    """``(dilation, erosion)`` of a 2-D (dask or numpy) array as dask arrays
    (rows, cols, len(deltas)) float32, chunked like the input, equal to
    :func:`safezone.zone_maps` of the whole array with the same options."""
    if border not in ("wrap", "clamp"):
        raise ValueError(f"border: unknown border mode `{border}` (expected wrap or clamp)")
    ds = _deltas(deltas)
    hs = stored_heights(heights, format=format, range=range, fill_nonfinite=fill_nonfinite,
                        invert=invert)
    rows, cols = hs.shape
    out = ([], [])
    for d in ds:
        rs, rt = _native.radius(d, cols), _native.radius(d, rows)
        for which in (0, 1):
            a = _axis_filter(hs, rs, 1, border, which)
            a = _axis_filter(a, rt, 0, border, which)
            out[which].append(a.rechunk(hs.chunks))
    # One chunk along the channels: a tile of the result is a tile of the map.
    return tuple(da.stack(o, axis=-1).rechunk({2: -1}) for o in out)
