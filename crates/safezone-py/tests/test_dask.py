"""safezone.dask on a dask.distributed LocalCluster: tiled zone maps of a map
whose zone maps exceed a worker's memory limit, every tile the same bytes as
the single-machine build's window, across tile borders and under wrap."""

import numpy as np
import pytest

da = pytest.importorskip("dask.array")
distributed = pytest.importorskip("distributed")


import safezone  # noqa: E402
import safezone.dask as sd  # noqa: E402
from conftest import local_client  # noqa: E402

MEMORY_LIMIT = 160 << 20  # per worker


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with local_client(tmp_path_factory, MEMORY_LIMIT) as c:
        yield c


def check_tiles(client, tiled, whole):
    """Computes every tile on the cluster and compares it, bit for bit, with
    its window of `whole`; returns the number of tiles."""
    blocks = tiled.to_delayed().ravel()
    starts = [np.cumsum((0,) + c[:-1]) for c in tiled.chunks]
    index = list(np.ndindex(*tiled.numblocks))
    futures = client.compute(list(blocks))
    where = {f.key: i for f, i in zip(futures, index)}
    n = 0
    for f in distributed.as_completed(futures, timeout=300):
        i = where[f.key]
        got = f.result(timeout=120)
        f.release()
        sl = tuple(slice(s[k], s[k] + c[k]) for s, c, k in zip(starts, tiled.chunks, i))
        want = whole[sl]
        assert got.shape == want.shape and got.dtype == np.float32, i
        assert np.array_equal(got.view(np.uint32), want.view(np.uint32)), f"tile {i} differs"
        n += 1
    return n


def test_larger_than_worker_memory_wrap(client):
    rows, cols = 2048, 3072

    def field(y, x):  # integer arithmetic: the same on the workers and here
        return ((x * x * 7 + y * 13 + (x * y) % 977 + (x // 50) * 1000) % 65536).astype(np.uint16)

    # The input is made on the workers tile by tile: nothing whole is shipped.
    y = da.arange(rows, chunks=512, dtype=np.int64)[:, None]
    x = da.arange(cols, chunks=768, dtype=np.int64)[None, :]
    tiled = field(y, x)
    a = field(np.arange(rows, dtype=np.int64)[:, None], np.arange(cols, dtype=np.int64)[None, :])
    deltas = [1 / 256, 1 / 64, 1 / 16, 1 / 2]  # the last covers both axes: whole-row/column extremes
    dil, ero = sd.zone_maps(tiled, deltas=deltas, border="wrap")
    out_bytes = 2 * rows * cols * len(deltas) * 4
    assert out_bytes > MEMORY_LIMIT
    info = client.scheduler_info()["workers"]
    assert len(info) == 2 and all(w["memory_limit"] == MEMORY_LIMIT for w in info.values())
    wd, we = safezone.zone_maps(a, deltas=deltas, border="wrap")
    assert dil.numblocks == (4, 4, 1)
    assert check_tiles(client, dil, wd) == 16
    assert check_tiles(client, ero, we) == 16


def test_clamp_floats_small_tiles(client):
    """Float heights (global min/max, NaN fill, invert), clamp, tiles smaller
    than the windows (rechunked for the halo), odd sizes."""
    rows, cols = 301, 457
    rng = np.random.default_rng(8)
    a = rng.normal(0, 2, (rows, cols)).astype(np.float32)
    a[17, 300] = np.nan
    a[300, 0] = -np.inf
    # δ = 1/3: R = [153, 101], over the tiles' 150 x 60 (rechunked for the
    # halo); δ = 1: the whole axis on both.
    opts = dict(deltas="1/64,1/3,1", border="clamp", fill_nonfinite="max", invert=True, format="exr16")
    dil, ero = sd.zone_maps(da.from_array(a, chunks=(60, 150)), **opts)
    assert dil.chunks[:2] == ((60,) * 5 + (1,), (150,) * 3 + (7,))
    wd, we = safezone.zone_maps(a, **opts)
    assert check_tiles(client, dil, wd) == dil.npartitions
    assert check_tiles(client, ero, we) == ero.npartitions


def test_refusals():
    a = da.from_array(np.full((8, 8), np.nan, np.float32), chunks=4)
    with pytest.raises(ValueError, match="non-finite"):
        sd.zone_maps(a)
    with pytest.raises(ValueError, match="no finite samples"):
        sd.zone_maps(a, fill_nonfinite="min")
    with pytest.raises(ValueError):
        sd.zone_maps(da.zeros((8, 8), chunks=4, dtype=np.uint8), deltas=[2.0])
    with pytest.raises(ValueError):
        sd.zone_maps(da.zeros((8, 8), chunks=4, dtype=np.uint8), border="mirror")
    with pytest.raises(ValueError, match="2-D"):
        sd.zone_maps(da.zeros((8,), chunks=4, dtype=np.uint8))
