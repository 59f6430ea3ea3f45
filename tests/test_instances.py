"""Instances: objects of one mesh baked and stored once, placed per object at load (docs/bake.md, Instances)."""

from __future__ import annotations

import numpy as np
import pytest

from bake.pipeline import Progress, bake
from runtime.pack import open_pack
from runtime.scene import load_scene

#: Four more objects of the small scene's ball and crate meshes: rotated, uniformly scaled, one mirrored.
EXTRA = """
[[objects]]
name = "ball-2"
mesh = "meshes/ball.ply"
material = "checker"
position = [-1.0, 0.6, 1.2]
rotation = [10.0, 40.0, 0.0]
scale = 0.6
[objects.caster]
lod = 0.25

[[objects]]
name = "ball-3"
mesh = "meshes/ball.ply"
material = "grey"
position = [0.8, 0.4, 1.5]
scale = 0.4
[objects.caster]
lod = 0.25

[[objects]]
name = "crate-2"
mesh = "meshes/crate.obj"
material = "grey"
position = [-2.0, 0.3, -1.0]
rotation = [0.0, -20.0, 0.0]
scale = 0.3
[objects.caster]
lod = 1.0

[[objects]]
name = "crate-mirror"
mesh = "meshes/crate.obj"
material = "grey"
position = [2.0, 0.3, -1.0]
scale = [-0.3, 0.3, 0.3]
[objects.caster]
lod = 1.0
"""


@pytest.fixture(scope="module")
def packs(tmp_path_factory):
    """The instanced pack and the same scene baked without instances (every object its own world mesh)."""
    from tests.conftest import make_small_scene

    root = tmp_path_factory.mktemp("instances")
    source = make_small_scene(root / "src")
    manifest = (source / "scene.toml").read_text()
    (source / "scene.toml").write_text(manifest.replace("[[lights]]", EXTRA + "\n[[lights]]", 1))
    quiet = Progress(quiet=True)
    shared = bake(source, root / "shared", progress=quiet)
    single = bake(source, root / "single", progress=quiet, instances=False)
    return shared, single


def test_instances_bake_each_mesh_once_and_store_it_once(packs):
    shared, single = packs
    assert sorted(label for label in shared.ran if "mesh" in label or "caster" in label) == [
        "caster ball", "caster crate", "caster crate-mirror", "caster sheet",
        "render mesh ball", "render mesh crate", "render mesh crate-mirror", "render mesh floor", "render mesh sheet"]
    assert len(single.ran) == len(shared.ran) + 6
    with open_pack(shared.pack) as pack:
        record = pack.json("scene")
        objects = {o["name"]: o for o in record["objects"]}
        assert objects["ball-2"]["mesh"] == objects["ball-3"]["mesh"] == objects["ball"]["mesh"] == "mesh/ball"
        assert "transform" in objects["ball-3"] and "transform" not in objects["floor"]
        assert "transform" not in objects["crate-mirror"]  # a mirroring matrix bakes its own world mesh
        casters = {c["name"]: c for c in record["casters"]}
        assert casters["ball-3"]["geometry"] == "ball" and "caster/ball-3/positions" not in pack.sections
        assert not any(name.startswith("mesh/ball-") for name in pack.sections)


def test_instances_load_as_the_world_space_bake(packs):
    """Placed at load, render meshes and full casters hold the world-space bake's positions and adjacency
    bit for bit (the sources' coordinates are float32 already, and placing rounds once from float64, as the
    world-space bake does); normals agree to float32 rounding (rigid, uniformly scaled instances).
    The LOD casters are simplified in object space, so they are a different (equally bounded) reduction."""
    shared, single = packs
    with open_pack(shared.pack) as a, open_pack(single.pack) as b:
        ours, theirs = load_scene(a), load_scene(b)
        assert [m.name for m in ours.meshes] == [m.name for m in theirs.meshes]
        for mine, reference in zip(ours.meshes, theirs.meshes):
            np.testing.assert_array_equal(mine.positions, reference.positions)
            np.testing.assert_array_equal(mine.indices, reference.indices)
            np.testing.assert_allclose(mine.normals, reference.normals, atol=4e-7)
        for mine, reference in zip(ours.full_casters, theirs.full_casters):
            np.testing.assert_array_equal(mine.positions, reference.positions)
            np.testing.assert_array_equal(mine.adjacency, reference.adjacency)
            np.testing.assert_array_equal(mine.center, reference.center)
        assert [c.name for c in ours.casters] == [c.name for c in theirs.casters]


@pytest.mark.parametrize("method", ["volume", "map", "wedge"])
def test_instanced_frames_match_the_world_space_bake(ctx, packs, method):
    """Full casters, expanded draws (instanced=False: the world-space copies the pack's instances load as):
    shadow visibility identical bit for bit; the lit image within 1e-5 relative (the normals' last-bit
    rounding, above). Instanced draws are compared in tests/test_instanced_draw.py."""
    from penumbra_core.render_settings import SSRSettings
    from runtime.renderer import Renderer

    frames = []
    for report in packs:
        with open_pack(report.pack) as pack:
            scene = load_scene(pack)
            renderer = Renderer(ctx, scene, (160, 96), shadows={"key": method, "lamp": "none"}, casters="full",
                                ssr=SSRSettings(enabled=False), bloom=0.0, instanced=False)
            try:
                renderer.render(renderer.camera())
                frames.append({name: renderer.aov(name).copy() for name in ("visibility:key", "lit")})
            finally:
                renderer.release()
    ours, theirs = frames
    shadowed = ours["visibility:key"] < 0.5
    assert 0.02 < shadowed.mean() < 0.9  # the balls and crates do cast
    np.testing.assert_array_equal(ours["visibility:key"], theirs["visibility:key"])
    np.testing.assert_allclose(ours["lit"], theirs["lit"], rtol=1e-5, atol=1e-6)


def test_inspect_shows_instances_and_verify_is_byte_exact(packs, tmp_path):
    import subprocess
    import sys

    from runtime.pack_summary import format_summary, summarize
    from tests.conftest import REPO

    shared, _ = packs
    with open_pack(shared.pack) as pack:
        summary = summarize(pack)
    groups = {g["mesh"]: g["objects"] for g in summary["instances"]}
    assert groups == {"mesh/ball": ["ball", "ball-2", "ball-3"], "mesh/crate": ["crate", "crate-2"]}
    assert "instances: mesh/ball × 3 (ball, ball-2, ball-3)" in format_summary(summary)
    source = shared.pack.parent.parent / "src"
    result = subprocess.run([sys.executable, "-m", "bake", "verify", source, "--out", shared.pack.parent, "--quiet"],
                            capture_output=True, text=True, cwd=REPO, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
