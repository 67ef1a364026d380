"""A worker killed in the middle of safezone.dask.build_tiled (SIGKILL, as
the kernel's OOM killer or a preempted node does): the nanny restarts it,
dask reruns its tasks elsewhere, and the tiled bundle comes out
byte-identical to `mapgen build --tile-size` — no half-written tile, no
leftover temporary, nothing at the output before the end."""

import os
import signal
import threading
import time

import pytest

pytest.importorskip("dask.array")
pytest.importorskip("distributed")

import safezone  # noqa: E402
import safezone.dask as sd  # noqa: E402
from conftest import local_client  # noqa: E402
from imagefiles import write_png  # noqa: E402
from test_tiled import field, tree  # noqa: E402

MEMORY_LIMIT = 300 << 20  # per worker


def test_a_worker_killed_mid_build_changes_no_byte(tmp_path_factory, tmp_path, run_cli):
    rows, cols, tile = 256, 256, 16  # 256 tiles: long enough to kill one worker inside
    a = field(rows, cols, 3)
    png = tmp_path / "in.png"
    write_png(png, a)
    opts = dict(border="wrap", deltas="1/64,1/32")
    cli = tmp_path / "cli"
    run_cli(png, cli, dict(opts, tile_size=tile))
    want = tree(cli)
    out = tmp_path / "out"
    with local_client(tmp_path_factory, MEMORY_LIMIT) as c:
        pids = c.run(os.getpid)
        result = {}

        def build():
            try:
                result["manifest"] = sd.build_tiled(str(png), out, tile, client=c, **opts)
            except BaseException as e:  # reported by the main thread
                result["error"] = e

        t = threading.Thread(target=build)
        t.start()
        # Wait for the first finished tile in the temporary directory, then
        # kill the worker that is busiest at that moment.
        killed = None
        deadline = time.monotonic() + 120
        while t.is_alive() and time.monotonic() < deadline:
            done = list(tmp_path.glob(".out.mapgen-tmp-*/tile_*/manifest.json"))
            if done:
                busy = c.processing()
                victim = max(pids, key=lambda w: len(busy.get(w, ())))
                os.kill(pids[victim], signal.SIGKILL)
                killed = (victim, len(done))
                break
            time.sleep(0.005)
        assert killed is not None, "no tile appeared before the build ended"
        assert t.is_alive(), "the build ended before the worker was killed"
        assert not out.exists(), "nothing at the output before the end"
        t.join(timeout=600)
        assert not t.is_alive(), "the build did not finish after the kill"
    assert "error" not in result, result.get("error")
    assert killed[1] < -(-rows // tile) * -(-cols // tile), killed
    got = tree(out)
    assert set(got) == set(want)
    for k in want:
        if k != "manifest.json":  # the top manifests differ only in the source path
            assert got[k] == want[k], k
    # No temporary left beside the output; the result verifies.
    assert sorted(os.listdir(tmp_path)) == ["cli", "in.png", "out"]
    safezone._native.verify_tiled(str(out))
