"""A glTF that says nothing (no camera, light, environment, material) gets views, a studio, a key light and
a ground plane (bake/scene_defaults.py); open meshes cast, planar ones do not; ``penumbra view`` bakes into a
content-addressed cache once and writes the views' pictures.

References are independent of the code under test: the views' framing by a pinhole projection written
here, the key light's brightness by the bake's own SH projection of the studio cube, the open can's
shadow on the ground by Embree ray casts (tests/support/raytrace.py).
"""

from __future__ import annotations

import io
import math
import time
from pathlib import Path

import numpy as np
import pytest

from bake.manifest import ManifestError, load_manifest
from bake.pipeline import Progress, bake
from bake.scene_defaults import GROUND_NAME, KEY_LIGHT_NAME, KEY_TO_SKY, VIEW_ASPECT, clusters
from bake.scene_records import PLANAR_FRACTION, default_caster, object_shape
from penumbra_core.pack import open_pack
from tests.test_gltf import Builder, write_glb

RADIUS, HEIGHT, SEGMENTS = 0.3, 0.8, 48


def open_can(center=(0.0, 0.0, 0.0)):
    """A cylinder without caps (open at both ends): positions (2S, 3) float32, faces (2S, 3) uint16,
    counter-clockwise seen from outside; its axis is y, its bottom at center's y."""
    a = np.arange(SEGMENTS) * 2.0 * np.pi / SEGMENTS
    ring = np.stack([RADIUS * np.sin(a), np.zeros_like(a), RADIUS * np.cos(a)], axis=1)
    positions = np.concatenate([ring, ring + [0.0, HEIGHT, 0.0]]) + center
    k = np.arange(SEGMENTS)
    n = (k + 1) % SEGMENTS
    faces = np.concatenate([np.stack([k, n, n + SEGMENTS], 1), np.stack([k, n + SEGMENTS, k + SEGMENTS], 1)])
    return positions.astype(np.float32), faces.astype(np.uint16)


def bare_glb(path: Path, meshes) -> Path:
    """A GLB with one node per (positions, faces) in ``meshes``: no camera, light, material or environment."""
    b = Builder()
    doc_meshes, nodes = [], []
    for index, (positions, faces) in enumerate(meshes):
        p = b.accessor(positions, "VEC3")
        i = b.accessor(faces.reshape(-1), "SCALAR")
        doc_meshes.append({"primitives": [{"attributes": {"POSITION": p}, "indices": i}]})
        nodes.append({"mesh": index, "name": f"Part{index}"})
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": list(range(len(nodes)))}],
           "nodes": nodes, "meshes": doc_meshes, "accessors": b.accessors, "bufferViews": b.views,
           "buffers": [{"byteLength": len(b.blob)}]}
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_glb(path, doc, bytes(b.blob))


def box_mesh(size, center=(0.0, 0.0, 0.0)):
    import trimesh

    mesh = trimesh.creation.box(extents=size)
    mesh.apply_translation(center)
    return np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.uint16)


@pytest.fixture
def can_glb(tmp_path: Path) -> Path:
    return bare_glb(tmp_path / "src" / "can.glb", [open_can()])


# --- the default caster rule ---------------------------------------------------------------------------


def test_open_meshes_cast_planar_ones_do_not():
    positions, faces = open_can()
    assert default_caster(positions.astype(np.float64), faces.astype(np.int64)) is not None  # open: casts
    quad = np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], np.float64)
    assert default_caster(quad, np.array([[0, 2, 1], [0, 3, 2]])) is None  # a floor
    # a tilted card: planarity is measured along the principal axes, not the world's
    angle = math.radians(30.0)
    rotation = np.array([[1, 0, 0], [0, math.cos(angle), -math.sin(angle)], [0, math.sin(angle), math.cos(angle)]])
    assert default_caster(quad @ rotation.T, np.array([[0, 2, 1], [0, 3, 2]])) is None
    # a slab: the smallest extent of the principal-axis box against PLANAR_FRACTION of the largest
    for thickness, casts in ((0.5 * PLANAR_FRACTION, False), (2.0 * PLANAR_FRACTION, True)):
        p, f = box_mesh((1.0, thickness, 1.0))
        shape = object_shape(p)
        assert np.allclose(sorted(shape.extents), sorted((1.0, thickness, 1.0)), atol=1e-6)
        assert (default_caster(p.astype(np.float64) @ rotation.T, f.astype(np.int64)) is not None) == casts


def test_clusters_by_touching_bounds():
    near = {"a": object_shape(box_mesh((1, 1, 1))[0]), "b": object_shape(box_mesh((1, 1, 1), (1.0, 0, 0))[0])}
    assert len(clusters(near)) == 1  # the boxes share a face
    apart = {**near, "c": object_shape(box_mesh((1, 1, 1), (5.0, 0, 0))[0])}
    assert sorted(map(sorted, clusters(apart))) == [["a", "b"], ["c"]]


# --- what a bare file gets -----------------------------------------------------------------------------


def _corners(low, high) -> np.ndarray:
    return np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])])


def _project(view, points: np.ndarray, aspect: float) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection written here: (N, 2) coordinates in units of the frame's half-size ([-1, 1] is
    inside), (N,) depth along the view axis."""
    eye, target, up = (np.asarray(v, np.float64) for v in (view.eye, view.target, view.up))
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    rel = points - eye
    depth = rel @ forward
    half = math.tan(math.radians(view.fov) / 2.0)
    return np.stack([(rel @ right) / depth / (half * aspect), (rel @ true_up) / depth / half], axis=1), depth


def test_bare_file_gets_views_studio_light_and_ground(can_glb: Path):
    manifest = load_manifest(can_glb)
    assert [v.name for v in manifest.views] == ["three_quarter", "front"]
    assert manifest.environment is not None and manifest.environment.is_studio
    (light,) = manifest.lights
    assert (light.name, light.type, light.shadow) == (KEY_LIGHT_NAME, "directional", "volume")
    names = [o.name for o in manifest.objects]
    assert names == ["Part0", GROUND_NAME]
    can, ground = manifest.objects
    assert can.caster is not None and ground.caster is None  # the open can casts, the planar ground does not
    assert len(manifest.notes) == 4 and all("\n" not in n and "can.glb" in n for n in manifest.notes)

    # framing: the 8 corners of the bounds inside the frame at 16:9 (and at the default render's 640x360),
    # in front of the near plane
    low, high = np.array([-RADIUS, 0.0, -RADIUS]), np.array([RADIUS, HEIGHT, RADIUS])
    for view in manifest.views:
        xy, depth = _project(view, _corners(low, high), VIEW_ASPECT)
        assert np.all(np.abs(xy) <= 1.0) and np.all(depth > view.near), (view.name, xy, depth)
        assert np.abs(xy).max() > 0.5  # and the object fills a good part of it
        assert view.near <= 1e-3 * np.linalg.norm(np.subtract(view.eye, view.target)) + 1e-12

    # the ground: a horizontal square just below the can, reaching past its shadow
    mesh = ground.part.load()
    assert np.ptp(mesh.positions[:, 1]) == 0.0 and -0.01 < mesh.positions[0, 1] < 0.0
    normal = np.cross(*(mesh.positions[mesh.faces[0, 1:]] - mesh.positions[mesh.faces[0, 0]]))
    assert normal[1] > 0  # faces up

    # --no-ground and the manifest's [defaults] turn each off
    assert [o.name for o in load_manifest(can_glb, ground=False).objects] == ["Part0"]
    toml = can_glb.parent / "scene.toml"
    toml.write_text('scene = "can.glb"\n[defaults]\nviews = false\nenvironment = false\nlight = false\n'
                    'ground = false\n')
    off = load_manifest(toml)
    assert (off.views, off.lights, off.environment, [o.name for o in off.objects], off.notes) == \
        ((), (), None, ["Part0"], ())
    toml.write_text('scene = "can.glb"\n[environment]\nmap = "studio"\ncube_size = 32\n[[lights]]\nname = "l"\n'
                    'position = [0.0, 3.0, 0.0]\n')
    given = load_manifest(toml)
    assert given.environment.is_studio and given.environment.cube_size == 32 and [l.name for l in given.lights] == ["l"]
    assert len(given.notes) == 2  # views and ground only


def test_defaults_errors_are_one_line(can_glb: Path):
    toml = can_glb.parent / "scene.toml"
    for text, needle in (('scene = "can.glb"\n[defaults]\nground = "no"\n', "defaults.ground: must be true or false"),
                         ('scene = "can.glb"\n[defaults]\nsky = false\n', "defaults: unknown key 'sky'"),
                         ('[scene]\nname = "x"\n[defaults]\nground = false\n', "scene = \"model.glb\"")):
        toml.write_text(text)
        with pytest.raises(ManifestError) as exc:
            load_manifest(toml)
        assert "\n" not in str(exc.value) and needle in str(exc.value) and str(toml) in str(exc.value), exc.value


def test_floor_in_the_file_means_no_ground(tmp_path: Path):
    floor = (np.array([[-2, 0, -2], [2, 0, -2], [2, 0, 2], [-2, 0, 2]], np.float32),
             np.array([[0, 2, 1], [0, 3, 2]], np.uint16))
    path = bare_glb(tmp_path / "room.glb", [open_can(), floor])
    assert [o.name for o in load_manifest(path).objects] == ["Part0", "Part1"]
    apart = bare_glb(tmp_path / "two.glb", [open_can(), open_can((3.0, 0.0, 0.0))])
    assert [o.name for o in load_manifest(apart).objects] == ["Part0", "Part1"]  # two clusters: no ground


# --- through the bake to the render ----------------------------------------------------------------------


def test_open_can_shadow_on_the_ground_matches_embree(ctx, can_glb: Path, tmp_path: Path):
    """The bare can baked with its defaults: the key light's shadow volume of the open can on the ground
    against Embree rays (docs/techniques.md's hard criterion: no mismatch farther than 1 px from a
    reference boundary, at most 0.5 % of the covered pixels); the ground holds shadowed pixels; the key
    light's irradiance is KEY_TO_SKY × the studio's on a surface facing it, by the pack's SH."""
    from bake.ibl import sh9_irradiance
    from runtime.scene import load_scene
    from tests.support import raytrace
    from tests.support import sv_scenes as S

    stream = io.StringIO()
    report = bake(can_glb, tmp_path / "out", progress=Progress(stream=stream))
    infos = [line for line in stream.getvalue().splitlines() if line.startswith("info: ")]
    assert len(infos) == 4 and report.notes == [line[len("info: "):] for line in infos]
    with open_pack(report.pack) as pack:
        scene = load_scene(pack)
    light = scene.lights[0]
    facing = -np.asarray(light.direction, np.float64)
    sky = float(sh9_irradiance(np.asarray(scene.environment.irradiance_sh, np.float64), facing[None])[0, 0])
    print(f"\nkey irradiance {light.intensity:.4g}, studio on a surface facing it (pack SH) {sky:.4g}")
    assert light.intensity == pytest.approx(KEY_TO_SKY * sky, rel=0.03)

    ground_y = next(o for o in load_manifest(can_glb).objects if o.name == GROUND_NAME).part.y
    for index, view in enumerate(scene.views):
        out = S.render_hard(ctx, scene, (256, 144), view_index=index)
        pos = out["position"]
        covered = pos[..., 3] > 0.5
        # The inner wall of the open can, where it turns away from the light (the G-buffer's normal faces
        # the viewer): the wall itself shades it, but a ray that starts on it crosses the zero-thickness
        # wall at once and calls it lit. Its direct light is zero whatever the visibility (max(n·l, 0)),
        # so those pixels are left out of both comparisons (and counted).
        away = covered & (out["normal"][..., :3] @ facing <= 0.0)
        ref = raytrace.visibility(pos, scene.casters, light.homogeneous(), eps=out["bias"])
        by_bias = raytrace.compare_hard(out["visibility"], ref, covered, ignore=away)
        hit = raytrace.first_hit(pos, scene.casters, light.homogeneous(), eps=1e-5)
        physical = raytrace.compare_hard(out["visibility"], np.where(np.isfinite(hit), 0.0, 1.0), covered,
                                         ignore=away | (hit < 2.0 * out["bias"]))
        on_ground = (pos[..., 3] > 0.5) & (np.abs(pos[..., 1] - ground_y) < 1e-4)
        shadowed = on_ground & (out["visibility"] < 0.5)
        print(f"[{view.name}] covered {by_bias['covered']}, ground {on_ground.sum()}, shadowed on it "
              f"{shadowed.sum()}, mismatches {by_bias['mismatches']} (far {by_bias['mismatches_far_from_boundary']}),"
              f" physical {physical['mismatches']} (far {physical['mismatches_far_from_boundary']}); facing away "
              f"from the light, left out: {away.sum()} (of which differ {by_bias['ignored_mismatches']})")
        assert shadowed.sum() > 0.02 * on_ground.sum() > 0
        for figures in (by_bias, physical):
            assert figures["mismatches_far_from_boundary"] == 0
            assert figures["mismatch_fraction"] <= 0.005


def test_penumbra_view_headless_bakes_once(can_glb: Path, tmp_path: Path, monkeypatch, capsys):
    import penumbra_cli
    from PIL import Image

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    out = tmp_path / "pictures"
    argv = ["view", str(can_glb), "--headless", "--out", str(out), "--size", "160x90", "--frames", "1",
            "--quiet"]
    started = time.perf_counter()
    assert penumbra_cli.main(argv) == 0
    first = time.perf_counter() - started
    packs = list((tmp_path / "xdg" / "penumbra" / "view").glob("can-*.pack"))
    assert len(packs) == 1
    for name in ("three_quarter", "front"):
        image = np.asarray(Image.open(out / f"view_{name}.png"))
        assert image.shape[:2] == (90, 160) and image.std() > 1.0  # a picture, not a blank
    stamp = packs[0].stat().st_mtime_ns
    from penumbra_view import baked_pack

    again = baked_pack(can_glb, tmp_path / "xdg" / "penumbra" / "view", quiet=True)
    assert again.up_to_date and again.ran == [] and again.pack == packs[0]
    started = time.perf_counter()
    assert penumbra_cli.main(argv) == 0
    second = time.perf_counter() - started
    assert packs[0].stat().st_mtime_ns == stamp
    print(f"\nview: first run {first:.2f} s (bake + render), second {second:.2f} s (render only)")
    # a pack is viewed directly; errors are one line
    assert penumbra_cli.main(["view", str(packs[0]), "--headless", "--out", str(out), "--size", "64x36",
                              "--frames", "1"]) == 0
    capsys.readouterr()
    assert penumbra_cli.main(["view", str(tmp_path / "missing.glb"), "--headless"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "missing.glb: no such file or folder" in err


def test_manifest_objects_count_in_the_bounds(can_glb: Path):
    """A manifest's own [[objects]] join the imported ones in the bounds: a box 4 m away is a second
    cluster (no ground), and the default views frame both."""
    import trimesh

    trimesh.creation.box(extents=(0.5, 0.5, 0.5)).export(can_glb.parent / "box.obj")
    toml = can_glb.parent / "scene.toml"
    toml.write_text('scene = "can.glb"\n[materials.m]\n[[objects]]\nname = "box"\nmesh = "box.obj"\n'
                    'material = "m"\nposition = [4.0, 0.25, 0.0]\n')
    manifest = load_manifest(toml)
    assert [o.name for o in manifest.objects] == ["Part0", "box"]
    low, high = np.array([-RADIUS, 0.0, -RADIUS]), np.array([4.25, HEIGHT, RADIUS])
    for view in manifest.views:
        xy, depth = _project(view, _corners(low, high), VIEW_ASPECT)
        assert np.all(np.abs(xy) <= 1.0) and np.all(depth > view.near), (view.name, xy)
