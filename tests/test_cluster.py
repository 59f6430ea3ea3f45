"""Bakes on a real Dask LocalCluster with 2 worker processes: same bytes as serial, a failing scene, a killed worker."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from bake.pipeline import Progress, bake
from tests.conftest import make_small_scene

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                       silence_logs=40)
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


def scenes(folder: Path, count: int) -> list[Path]:
    out = []
    for k in range(count):
        src = make_small_scene(folder / f"s{k}")
        toml = src / "scene.toml"
        text = toml.read_text().replace('name = "small"', f'name = "small{k}"', 1)
        toml.write_text(text.replace("lod = 0.25", f"lod = {0.25 + 0.25 * k}", 1))  # a different caster each
        out.append(src)
    return out


def test_cluster_packs_equal_serial(client, tmp_path: Path):
    from bake.cluster import bake_many
    from bake.verify import verify

    sources = scenes(tmp_path / "src", 3)
    stream = io.StringIO()
    report = bake_many(sources, tmp_path / "cluster", client=client, stream=stream)
    assert not report.failed and report.steps_run > 0
    for src, scene in zip(sources, report.scenes):
        serial = bake(src, tmp_path / "serial", progress=Progress(quiet=True), use_cache=False)
        assert scene.pack.read_bytes() == serial.pack.read_bytes()
        assert verify(src, tmp_path / "cluster", progress=Progress(quiet=True)).identical
    text = stream.getvalue()
    assert "[scenes 3/3]" in text and f"[steps {report.steps_run}/{report.steps_run}]" in text
    # shared steps ran once: three scenes share the floor/sheet/crate steps
    assert report.steps_run < sum(s.steps for s in report.scenes)
    again = bake_many(sources, tmp_path / "cluster", client=client, quiet=True)
    assert again.steps_run == 0 and not again.failed  # up to date


def test_failing_scene_among_good_ones(client, tmp_path: Path):
    from bake.cluster import bake_many

    good = scenes(tmp_path / "src", 2)
    broken_mesh = make_small_scene(tmp_path / "src" / "bad_mesh")
    (broken_mesh / "scene.toml").write_text((broken_mesh / "scene.toml").read_text().replace(
        'name = "small"', 'name = "badmesh"', 1))
    (broken_mesh / "meshes" / "ball.ply").write_bytes(b"ply\nformat nonsense\n")
    bad_manifest = tmp_path / "src" / "bad_manifest"
    bad_manifest.mkdir()
    (bad_manifest / "scene.toml").write_text("[scene]\nname = 'x'\n[[objects]]\nname = 'a'\n")
    report = bake_many([good[0], broken_mesh, bad_manifest, good[1]], tmp_path / "out", client=client, quiet=True)
    errors = {Path(s.source).name: s.error for s in report.scenes}
    assert errors["s0"] is None and errors["s1"] is None
    assert (tmp_path / "out" / "small0.pack").is_file() and (tmp_path / "out" / "small1.pack").is_file()
    assert "ball.ply" in errors["bad_mesh"] and "\n" not in errors["bad_mesh"]
    assert "objects[0]" in errors["bad_manifest"] and "\n" not in errors["bad_manifest"]
    assert not (tmp_path / "out" / "badmesh.pack").exists()


def test_worker_killed_mid_bake(client, tmp_path: Path, monkeypatch):
    from bake.cluster import FAULT_ENV, bake_many

    sources = scenes(tmp_path / "src", 2)
    marker = tmp_path / "killed"
    # The workers read the variable when the step runs: set it in their processes too.
    client.run(lambda: __import__("os").environ.__setitem__(FAULT_ENV, f"caster ball|{marker}"))
    try:
        report = bake_many(sources, tmp_path / "out", client=client, quiet=True)
    finally:
        client.run(lambda: __import__("os").environ.pop(FAULT_ENV, None))
    assert marker.exists(), "the fault was not injected"
    assert not report.failed, report.failed
    for src, scene in zip(sources, report.scenes):
        serial = bake(src, tmp_path / "serial", progress=Progress(quiet=True), use_cache=False)
        assert scene.pack.read_bytes() == serial.pack.read_bytes()
    client.wait_for_workers(2, timeout=60)


def test_cli_single_scene_in_process_and_many(tmp_path: Path, capsys):
    import penumbra_cli

    sources = scenes(tmp_path / "src", 2)
    assert penumbra_cli.main(["bake", str(sources[0]), "--out", str(tmp_path / "one"), "--quiet"]) == 0
    assert "small0.pack: wrote" in capsys.readouterr().out
