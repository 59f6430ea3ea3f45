"""A cluster bake (``penumbra bake A B C --workers 2``, its own LocalCluster, started and shut down by the CLI)
run in a subprocess under glibc's checking allocator: no worker aborts, and the test sees the workers' stderr."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support.worker_probe import PROBE
from tests.test_cluster import scenes

pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[1]
#: What glibc, the kernel's shell report or CPython's debug allocator print when a heap is corrupted.
ABORT_MARKERS = ("malloc", "free(): ", "double free", "corrupted", "Aborted", "core dumped", "Fatal Python error",
                 "fastbin", "KilledWorker")
#: glibc >= 2.34 honours MALLOC_CHECK_ only with its debugging allocator preloaded.
MALLOC_DEBUG = Path("/lib/x86_64-linux-gnu/libc_malloc_debug.so.0")


def test_cluster_bake_no_worker_abort(tmp_path: Path):
    sources = scenes(tmp_path / "src", 3)
    env = dict(os.environ, MALLOC_CHECK_="3", MALLOC_PERTURB_="165",
               DASK_DISTRIBUTED__WORKER__PRELOAD='["tests.support.worker_probe"]',
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    if MALLOC_DEBUG.exists():
        env["LD_PRELOAD"] = " ".join(filter(None, [os.environ.get("LD_PRELOAD"), str(MALLOC_DEBUG)]))
    done = subprocess.run([sys.executable, str(ROOT / "penumbra_cli.py"), "bake", *map(str, sources), "--out",
                           str(tmp_path / "out"), "--workers", "2"], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=300)
    output = done.stdout + done.stderr
    assert done.returncode == 0, output[-4000:]
    assert "3 of 3 scenes baked on 2 workers" in done.stdout
    # both workers' stderr reached the captured output (the probe line each prints at start)
    assert len({line.split()[-1] for line in done.stderr.splitlines() if line.startswith(PROBE)}) == 2, output
    found = [line for line in output.splitlines() if any(marker in line for marker in ABORT_MARKERS)]
    assert not found, "\n".join(found)
