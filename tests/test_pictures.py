"""`make pictures` (the README's pictures, runtime/plots.py) runs: tiny, into a temporary folder."""

from __future__ import annotations

import subprocess

import pytest

from tests.conftest import REPO

pytest.importorskip("matplotlib")


def test_make_pictures_runs(demo_pack, tmp_path):
    out = tmp_path / "pictures"
    # -o: take the venv as up to date (the target's recipe, not the venv bootstrap, is under test)
    done = subprocess.run(["make", "-o", ".venv/.installed", "pictures", f"PICTURES_PACK={demo_pack}",
                           f"PICTURES_OUT={out}", "PICTURES_SIZE=64x36", "BENCH_SIZE=32x18"],
                          capture_output=True, text=True, cwd=REPO, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    names = {path.name for path in out.iterdir()}
    assert {"demo_main.jpg", "demo_debug4.png", "bench.json", "bench_passes.png", "bench_lod.png",
            "soft_error.png"} <= names, names
    assert all(path.stat().st_size < 300_000 for path in out.iterdir())
