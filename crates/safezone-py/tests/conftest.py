import contextlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(__file__))

ROOT = Path(__file__).resolve().parents[3]


def _find_mapgen():
    env = os.environ.get("MAPGEN_BIN")
    if env:
        if not os.access(env, os.X_OK):
            raise RuntimeError(f"MAPGEN_BIN={env} is not an executable")
        return env
    targets = [os.environ.get("CARGO_TARGET_DIR"), str(ROOT / "target")]
    for t in filter(None, targets):
        for prof in ("release", "debug"):
            p = Path(t) / prof / "mapgen"
            if os.access(p, os.X_OK):
                return str(p)
    return shutil.which("mapgen")


@pytest.fixture(scope="session")
def mapgen_bin():
    """The `mapgen` CLI (MAPGEN_BIN, or target/{release,debug}/mapgen);
    scripts/test-python builds it and sets MAPGEN_BIN."""
    p = _find_mapgen()
    if p is None:
        pytest.skip("no mapgen binary (build it: cargo build --release -p mapgen-cli, or set MAPGEN_BIN)")
    return p


def cli_args(options):
    """mapgen build flags of a build_bundle-style options dict."""
    out = []
    for k, v in options.items():
        flag = "--" + k.replace("_", "-")
        if v is True:
            out.append(flag)
        elif v is False and k == "mips":
            out.append("--no-mips")
        elif v is False or v is None:
            continue
        elif k == "range":
            out += [flag, f"{v[0]!r}:{v[1]!r}"]
        elif k == "deltas" and not isinstance(v, str):
            out += [flag, ",".join(repr(float(d)) for d in v)]
        elif k == "maps" and not isinstance(v, str):
            out += [flag, ",".join(v)]
        else:
            out += [flag, str(v)]
    return out


@pytest.fixture(scope="session")
def run_cli(mapgen_bin):
    def run(inp, out, options):
        cmd = [mapgen_bin, "build", str(inp), "-o", str(out), "-q"] + cli_args(options)
        r = subprocess.run(cmd, capture_output=True, text=True)
        assert r.returncode == 0, f"{cmd}: {r.stderr}"
        return out

    return run


@contextlib.contextmanager
def local_client(tmp_path_factory, memory_limit):
    """A dask.distributed LocalCluster of 2 single-threaded worker processes
    on loopback, each limited to `memory_limit` bytes, and its Client. No
    pausing (a paused worker would stall a test rather than fail it);
    spilling to disk and termination at 95 % stay on."""
    import dask
    import distributed

    with dask.config.set({"distributed.worker.memory.pause": False}):
        cluster = distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None, memory_limit=memory_limit,
            local_directory=str(tmp_path_factory.mktemp("dask-workers")),
        )
        c = distributed.Client(cluster)
        try:
            yield c
        finally:
            c.close()
            cluster.close()
