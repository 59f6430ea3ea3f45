"""The bake as a user runs it: packs, incremental rebakes, verify, inspect, and errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bake.pipeline import Progress, bake
from runtime.pack import open_pack
from runtime.scene import load_scene
from tests.conftest import REPO


def penumbra(*args, cwd=None) -> subprocess.CompletedProcess:
    """Run the real command line in a fresh process."""
    return subprocess.run([sys.executable, "-m", "bake", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd or REPO, timeout=600)


def quiet_bake(source, out, **kwargs):
    return bake(source, out, progress=Progress(quiet=True), **kwargs)


def test_pack_holds_render_meshes_casters_and_scene(small_scene, tmp_path):
    report = quiet_bake(small_scene, tmp_path / "out")
    assert report.pack == tmp_path / "out" / "small.pack" and not report.up_to_date
    with open_pack(report.pack) as pack:
        scene = load_scene(pack)
        record = pack.json("scene")
        assert [m.name for m in scene.meshes] == ["floor", "ball", "crate", "sheet"]
        assert [c.name for c in scene.casters] == ["ball", "crate", "sheet"]
        stats = {c["name"]: c for c in record["casters"]}
        # The crate's 24 split vertices weld into a closed cube; the sheet is open.
        assert stats["crate"]["full"]["vertices"] == 8 and stats["crate"]["full"]["open_edges"] == 0
        assert stats["sheet"]["full"]["open_edges"] == 12
        assert abs(stats["ball"]["lod"]["triangles"] - 0.25 * 1280) <= 0.02 * 1280
        assert stats["sheet"]["lod"]["triangles"] <= 18
        for caster in scene.casters + scene.full_casters:
            assert caster.adjacency.dtype == np.uint32 and caster.adjacency.shape[1] == 6
            assert caster.adjacency.max() < len(caster.positions)
        np.testing.assert_allclose(stats["crate"]["center"], [1.5, 0.5, 0.0])
        ball = scene.full_casters[0]
        np.testing.assert_allclose(ball.center, (ball.positions.min(0) + ball.positions.max(0)) / 2, atol=1e-6)
        np.testing.assert_allclose(pack.array("shadow_centers")[1], [1.5, 0.5, 0.0])
        assert scene.textures["texture/checker/base_color_map"].shape == (32, 32, 4)
        assert set(pack.metadata["inputs"]) == {"scene.toml", "meshes/floor.obj", "meshes/ball.ply",
                                                "meshes/crate.obj", "meshes/sheet.stl", "textures/checker.png"}
        assert pack.metadata["tools"]["trimesh"] not in ("", "missing")
        assert pack.metadata["tools"]["numba"] not in ("", "missing")  # it shapes the prefilter's bytes
        assert str(small_scene) not in json.dumps(pack.json("scene")) + json.dumps(pack.metadata)


def test_rebake_without_change_does_nothing_and_one_mesh_change_rebuilds_only_it(small_scene, tmp_path):
    import trimesh

    out = tmp_path / "out"
    first = quiet_bake(small_scene, out)
    assert len(first.ran) == 8 and not first.cached
    again = quiet_bake(small_scene, out)
    assert again.up_to_date and not again.ran
    trimesh.creation.icosphere(subdivisions=3, radius=0.6).export(small_scene / "meshes" / "ball.ply")
    changed = quiet_bake(small_scene, out)
    assert sorted(changed.ran) == ["caster ball", "render mesh ball"]
    assert len(changed.cached) == 6


def test_cli_says_up_to_date(small_scene, tmp_path):
    out = tmp_path / "out"
    first = penumbra("bake", small_scene, "--out", out)
    assert first.returncode == 0, first.stderr
    assert "[1/8]" in first.stderr and "caster ball" in first.stderr
    second = penumbra("bake", small_scene, "--out", out)
    assert second.returncode == 0 and "up to date, nothing to do" in second.stdout


def test_two_processes_and_parallel_jobs_bake_identical_bytes(small_scene, tmp_path):
    for name, extra in (("a", []), ("b", ["--jobs", "2"])):
        result = penumbra("bake", small_scene, "--out", tmp_path / name, "--quiet", *extra)
        assert result.returncode == 0, result.stderr
    assert (tmp_path / "a" / "small.pack").read_bytes() == (tmp_path / "b" / "small.pack").read_bytes()


def test_verify_passes_then_names_the_sections_a_mesh_change_touches(small_scene, tmp_path):
    import trimesh

    out = tmp_path / "out"
    quiet_bake(small_scene, out)
    ok = penumbra("verify", small_scene, "--out", out, "--quiet")
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "identical to a clean rebake" in ok.stdout
    trimesh.creation.icosphere(subdivisions=2, radius=0.5).export(small_scene / "meshes" / "ball.ply")
    bad = penumbra("verify", small_scene, "--out", out, "--quiet")
    assert bad.returncode == 1
    assert "DIFFERS" in bad.stdout
    assert "section differs: caster/ball/adjacency" in bad.stdout
    assert "section differs: mesh/ball/positions" in bad.stdout
    assert "mesh/crate" not in bad.stdout


def _nan_mesh(folder: Path) -> None:
    (folder / "meshes" / "ball.ply").unlink()
    (folder / "meshes" / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")


@pytest.mark.parametrize("case, expected", [
    ("missing file", "objects[1].mesh: 'meshes/ball.ply': no such file"),
    ("unknown material", "objects[2].material: unknown material 'gold'"),
    ("bad type", "objects[1].caster.lod: must be a number"),
    ("escape", "objects[1].mesh: '../../secret.ply' leaves the source folder"),
    ("nan", "vertex coordinates are NaN or infinite"),
])
def test_bad_input_gives_one_line_and_leaves_the_previous_pack(small_scene, tmp_path, edit_manifest, case, expected):
    out = tmp_path / "out"
    quiet_bake(small_scene, out)
    before = (out / "small.pack").read_bytes()
    if case == "missing file":
        (small_scene / "meshes" / "ball.ply").unlink()
    elif case == "unknown material":
        edit_manifest(small_scene, ('material = "checker"', 'material = "gold"'))
    elif case == "bad type":
        edit_manifest(small_scene, ("lod = 0.25", "lod = [0.25]"))
    elif case == "escape":
        edit_manifest(small_scene, ('mesh = "meshes/ball.ply"', 'mesh = "../../secret.ply"'))
    elif case == "nan":
        _nan_mesh(small_scene)
        edit_manifest(small_scene, ('mesh = "meshes/ball.ply"', 'mesh = "meshes/bad.obj"'))
    result = penumbra("bake", small_scene, "--out", out)
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if line.startswith("penumbra: error: ")]
    # Progress lines may precede it; the error itself is one line, and the last.
    assert len(errors) == 1 and result.stderr.strip().splitlines()[-1] == errors[0]
    assert expected in errors[0] and "Traceback" not in result.stderr
    assert (out / "small.pack").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == [".cache", "small.pack"]


def test_inspect_summary_json_and_export(small_scene, tmp_path):
    import trimesh

    out = tmp_path / "out"
    quiet_bake(small_scene, out)
    pack_path = out / "small.pack"
    text = penumbra("inspect", pack_path)
    assert text.returncode == 0 and "ball" in text.stdout and "Hausdorff" in text.stdout
    summary = json.loads(penumbra("inspect", pack_path, "--json").stdout)
    assert {c["name"] for c in summary["casters"]} == {"ball", "crate", "sheet"}
    export = tmp_path / "export"
    assert penumbra("inspect", pack_path, "--export", export).returncode == 0
    with open_pack(pack_path) as pack:
        for name in ("ball", "crate", "sheet"):
            adjacency = np.load(export / f"{name}_adjacency.npy", allow_pickle=False)
            assert adjacency.dtype == np.uint32 and adjacency.ndim == 2 and adjacency.shape[1] == 6
            np.testing.assert_array_equal(adjacency, pack.array(f"caster/{name}/adjacency"))
            mesh = trimesh.load(export / f"{name}.ply", process=False)
            np.testing.assert_array_equal(mesh.vertices, pack.array(f"caster/{name}/positions"))
            np.testing.assert_array_equal(mesh.faces, adjacency[:, 0::2])
    centers = json.loads((export / "shadow_centers.json").read_text())
    assert centers["crate"] == {"center": [1.5, 0.5, 0.0], "mode": "manual"}


def test_inspect_of_a_corrupt_pack_is_one_line(tmp_path):
    bad = tmp_path / "bad.pack"
    bad.write_bytes(b"not a pack at all")
    result = penumbra("inspect", bad)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert str(bad) in result.stderr


def test_verify_reports_a_numba_change(small_scene, tmp_path, monkeypatch):
    import bake.verify as verify_module
    from bake.pipeline import tool_versions

    out = tmp_path / "out"
    quiet_bake(small_scene, out)
    installed = tool_versions()
    monkeypatch.setattr(verify_module, "tool_versions", lambda: {**installed, "numba": "0.0.1"})
    report = verify_module.verify(small_scene, out, progress=Progress(quiet=True))
    assert report.identical
    assert report.tool_changes == {"numba": (installed["numba"], "0.0.1")}
    assert "note: the pack was baked with numba " in verify_module.format_report(report)
