"""A Dask worker preload (``distributed.worker.preload``) that writes one line to the worker's stderr (fd 2).

tests/test_cluster_heap.py names it through ``DASK_DISTRIBUTED__WORKER__PRELOAD`` so that the test can see
that the workers' own stderr reaches the output it scans for heap-corruption aborts.
"""

from __future__ import annotations

import os

PROBE = "penumbra-worker-stderr-probe"


def dask_setup(worker) -> None:
    os.write(2, f"{PROBE} pid {os.getpid()}\n".encode())
