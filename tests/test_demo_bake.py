"""The demo scene bakes reproducibly, and its LODs meet their targets with bounded error."""

from __future__ import annotations

import pytest

from bake import lod
from bake.manifest import load_manifest
from bake.verify import format_report, verify
from runtime.pack import open_pack
from tests.test_pipeline import penumbra


@pytest.fixture(scope="module")
def demo_bakes(tmp_path_factory, demo_source):
    """The demo baked twice, each in its own process."""
    packs = []
    for name in ("first", "second"):
        out = tmp_path_factory.mktemp(name)
        result = penumbra("bake", demo_source, "--out", out, "--quiet")
        assert result.returncode == 0, result.stderr
        packs.append(out / "demo.pack")
    return packs


def test_two_processes_bake_identical_demo_packs(demo_bakes):
    first, second = demo_bakes
    assert first.read_bytes() == second.read_bytes()


def test_verify_passes_right_after_bake(demo_bakes, demo_source):
    report = verify(demo_source, demo_bakes[0].parent)
    assert report.identical, format_report(report)


def test_demo_lods_meet_targets_and_bound_the_hausdorff_distance(demo_bakes, demo_source):
    manifest = load_manifest(demo_source)
    with open_pack(demo_bakes[0]) as pack:
        casters = {c["name"]: c for c in pack.json("scene")["casters"]}
    for obj in manifest.objects:
        if obj.caster is None:
            continue
        stats = casters[obj.name]
        full, reduced = stats["full"]["triangles"], stats["lod"]["triangles"]
        target = lod.target_count(full, obj.caster.lod_fraction, obj.caster.lod_triangles)
        assert target - 2 <= reduced <= target, (obj.name, full, reduced, target)
        assert stats["hausdorff"]["symmetric"] == max(stats["hausdorff"]["forward"], stats["hausdorff"]["backward"])
    sculpture = casters["sculpture"]
    assert sculpture["full"]["triangles"] >= 150_000
    # A 10 % LOD of a smooth sculpture should stay within 1 % of its size; a
    # larger error would be visible in its shadow outline.
    assert sculpture["hausdorff"]["relative"] < 0.01


def test_verify_reports_tool_version_changes(demo_bakes, demo_source, monkeypatch):
    from bake import pipeline, verify as verify_module

    real = pipeline.tool_versions()
    monkeypatch.setattr(verify_module, "tool_versions", lambda: {**real, "trimesh": "0.0.1"})
    report = verify(demo_source, demo_bakes[0].parent)
    assert report.tool_changes["trimesh"] == (real["trimesh"], "0.0.1")
    assert f"note: the pack was baked with trimesh {real['trimesh']}; installed is 0.0.1" in format_report(report)
