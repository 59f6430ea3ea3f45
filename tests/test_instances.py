"""Instances: objects of one mesh baked and stored once, placed per object at load (docs/bake.md, Instances)."""

from __future__ import annotations

import numpy as np
import pytest

from bake.pipeline import Progress, bake
from runtime.pack import PackError, open_pack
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


def test_instance_records_hold_only_their_own_fields(packs):
    """An instance's records are its name, material, matrix, caster flag and center; what its mesh and caster
    are (source, sizes, LOD and Hausdorff statistics) is recorded once, in ``scene.shared``, and ``inspect``
    shows it for every instance."""
    from runtime.pack_summary import summarize

    shared, single = packs
    with open_pack(shared.pack) as pack, open_pack(single.pack) as alone:
        record, world = pack.json("scene"), alone.json("scene")
        summary = summarize(pack)
    instances = [o for o in record["objects"] if "transform" in o]
    assert {o["name"] for o in instances} == {"ball", "ball-2", "ball-3", "crate", "crate-2"}
    assert all(set(o) == {"name", "material", "mesh", "transform"} for o in instances)
    casters = {c["name"]: c for c in record["casters"]}
    for obj in instances:
        assert set(casters[obj["name"]]) == {"name", "object", "geometry", "center", "center_mode"}
    assert sorted(record["shared"]["meshes"]) == ["mesh/ball", "mesh/crate"]
    assert sorted(record["shared"]["casters"]) == ["ball", "crate"]
    by_name = {o["name"]: o for o in world["objects"]}
    for prefix, mesh in record["shared"]["meshes"].items():  # the world-space bake's own record of the mesh
        first = by_name[prefix.split("/", 1)[1]]
        assert mesh == {key: first[key] for key in ("source", "triangles", "vertices")}
    world_casters = {c["name"]: c for c in world["casters"]}
    stats = {c["name"]: c for c in summary["casters"]}
    for name in ("ball", "ball-2", "ball-3"):
        assert stats[name]["triangles_full"] == world_casters["ball"]["full"]["triangles"]
        assert stats[name]["hausdorff_m"] == record["shared"]["casters"]["ball"]["hausdorff"]["symmetric"] > 0
    assert casters["crate"]["center_mode"] == "manual" and casters["crate-2"]["center_mode"] == "auto"
    triangles = {o["name"]: o["triangles"] for o in world["objects"]}
    assert {o["name"]: o["triangles"] for o in summary["objects"]} == triangles
    assert "shared" not in world  # a scene without instances has the records it had before instancing


def test_256_instances_cost_one_mesh_and_their_records(tmp_path):
    """Issue 21's pack target: 256 copies of one mesh ≤ 1.1 × the pack of one copy + 256 records, where a
    record is what the copy adds: its object and caster entries (canonical JSON, with the joining comma) and
    its row of ``shadow_centers``. Every section but the scene and the centers is as large as one copy's."""
    import penumbra_scale
    from bake.pack_writer import canonical_json

    quiet = Progress(quiet=True)
    reports = {}
    for count in (1, 256):
        folder = penumbra_scale.write_scene(tmp_path / f"src{count}", count, 0, 1, triangles=2000)
        reports[count] = bake(folder, tmp_path / f"out{count}", use_cache=False, progress=quiet)
    one, many = (reports[n].pack.stat().st_size for n in (1, 256))
    with open_pack(reports[1].pack) as a, open_pack(reports[256].pack) as b:
        record = b.json("scene")
        entries = [e for e in record["objects"] + record["casters"] if e["name"].startswith("knot_")]
        records = sum(len(canonical_json(e)) + 1 for e in entries) + 12 * 256
        arrays = {name: info.length for name, info in a.sections.items() if info.kind != "json"}
        arrays_many = {name: info.length for name, info in b.sections.items() if info.kind != "json"}
        assert len(record["casters"]) == 256 and len(b.array("shadow_centers")) == 256
        assert arrays_many.keys() == arrays.keys()  # one mesh, one caster, one floor: no section per copy
        for name, length in arrays.items():
            if name != "shadow_centers":
                assert abs(arrays_many[name] - length) <= 0.02 * length + 256, name  # object- vs world-space LOD
    assert records / 256 < 600  # a copy's own record: name, material, matrix, caster flag, center
    assert many <= 1.1 * one + records, (one, many, records)


def _rewritten(source, target, edit):
    """A copy of pack ``source`` at ``target`` whose scene record ``edit(record)`` changed (written by PackBuilder)."""
    from bake.pack_writer import PackBuilder

    builder = PackBuilder()
    with open_pack(source) as pack:
        record = pack.json("scene")
        edit(record)
        for name, info in pack.sections.items():
            if info.kind == "json":
                builder.add_json(name, record if name == "scene" else pack.json(name))
            else:
                builder.add_array(name, pack.array(name), kind=info.kind, ref=info.ref)
    target.write_bytes(builder.to_bytes())
    return target


def _caster(name):
    return lambda record: next(c for c in record["casters"] if c["name"] == name)


def _object(name):
    return lambda record: next(o for o in record["objects"] if o["name"] == name)


@pytest.mark.parametrize("edit, expected", [
    (lambda r: r["shared"]["meshes"].pop("mesh/ball"),
     "objects[1].mesh: an instance's mesh 'mesh/ball' has no record in shared.meshes"),
    (lambda r: r["shared"]["casters"].pop("crate"), "casters[1].geometry: 'crate' has no record in shared.casters"),
    (lambda r: _object("ball-3")(r).pop("transform"),
     "casters[4].geometry: an instance's caster must name its object, an instance (with a transform)"),
    (lambda r: _caster("ball-2")(r).update(transform=_object("ball-2")(r)["transform"]),
     "casters[3]: unknown key 'transform'"),  # a layout-7 instance record: the pack must be baked again
    (lambda r: r["shared"]["meshes"]["mesh/ball"].update(triangles=3),
     "shared.meshes['mesh/ball'].triangles: is 3, but the mesh has 1280"),
    (lambda r: r["shared"]["casters"]["ball"]["full"].update(triangles=3),
     "shared.casters.ball.full.triangles: is 3, but caster_full/ball has 1280"),
], ids=["mesh record", "caster record", "object not an instance", "layout 7", "mesh size", "caster size"])
def test_instance_records_are_checked_at_load(packs, tmp_path, edit, expected):
    shared, _ = packs
    path = _rewritten(shared.pack, tmp_path / "case.pack", edit)
    with open_pack(path) as pack, pytest.raises(PackError) as info:
        load_scene(pack)
    assert str(info.value) == f"{path}: scene: {expected}"


def test_placed_bounds_are_those_of_every_point_placed():
    """PlacedBounds against placing every point (float64 product, float32 rounding, min and max), for rotations
    about every axis, non-uniform and mirroring scales, far translations; a knot, a flat sheet, a line, one point."""
    import penumbra_scale
    from bake.placed_bounds import PlacedBounds
    from bake.render_mesh import object_to_world, transform_points

    rng = np.random.default_rng(21)
    grid = np.stack(np.meshgrid(np.linspace(-1, 1, 40), np.linspace(-2, 2, 30)), -1).reshape(-1, 2)
    shapes = {"knot": penumbra_scale.knot_for(6000)[0], "sheet": np.c_[grid, np.zeros(len(grid))],
              "line": np.outer(np.linspace(-1, 3, 50), [0.3, -0.2, 0.9]), "point": np.array([[0.1, -2.0, 7.0]]),
              "cloud": rng.normal(size=(777, 3)) * [5.0, 0.01, 2.0] + [100.0, 0.0, -3.0]}
    matrices = np.stack([object_to_world(rng.normal(size=3) * 10.0 ** rng.integers(0, 5), rng.uniform(-180, 180, 3),
                                         rng.uniform(0.01, 4.0, 3) * rng.choice([-1.0, 1.0], 3)) for _ in range(96)])
    for name, points in shapes.items():
        points = np.asarray(points, np.float32)
        placed = [transform_points(m, points.astype(np.float64)).astype(np.float32) for m in matrices]
        expected = np.stack([np.stack([p.min(axis=0), p.max(axis=0)]) for p in placed])
        np.testing.assert_array_equal(PlacedBounds(points).bounds(matrices), expected, err_msg=name)


def test_inspect_exports_instances_in_world_space(packs, tmp_path):
    """``inspect --export`` writes every caster, an instance's placed by its transform: the LOD caster
    the runtime draws for it."""
    from runtime.pack_summary import export

    shared, _ = packs
    with open_pack(shared.pack) as pack:
        written = export(pack, tmp_path / "export")
        scene = load_scene(pack)
    names = {path.name for path in written}
    for caster in scene.casters:
        assert f"{caster.name}.ply" in names
        np.testing.assert_array_equal(np.load(tmp_path / "export" / f"{caster.name}_adjacency.npy"), caster.adjacency)
    ply = (tmp_path / "export" / "ball-3.ply").read_bytes()
    body = ply[ply.index(b"end_header\n") + len(b"end_header\n"):]
    ball3 = next(c for c in scene.casters if c.name == "ball-3")
    np.testing.assert_array_equal(np.frombuffer(body[:ball3.positions.nbytes], "<f4").reshape(-1, 3), ball3.positions)
