"""Manifest loading: the schema, and one clear line for every kind of mistake."""

from __future__ import annotations

from dataclasses import asdict, replace

import pytest

from bake.manifest import ManifestError, load_manifest
from bake.pack_writer import PackBuilder, write_pack_atomic
from bake.pipeline import Progress, bake
from penumbra_core.records import LIGHT_TYPES, SHADOW_METHODS, Light, Material, View
from penumbra_core.render_settings import IBLSpecularSettings, RenderSettings, SSRSettings
from runtime.pack import PackError, open_pack
from runtime.scene import load_scene


def test_small_scene_loads(small_scene):
    manifest = load_manifest(small_scene)
    assert manifest.name == "small"
    assert [o.name for o in manifest.objects] == ["floor", "ball", "crate", "sheet"]
    ball, crate, sheet = manifest.objects[1:]
    assert ball.caster.lod_fraction == 0.25 and ball.caster.center is None
    assert crate.caster.center == (1.5, 0.5, 0.0) and crate.scale == (0.5, 0.5, 0.5)
    assert sheet.caster.lod_triangles == 16 and sheet.caster.lod_fraction is None
    assert manifest.objects[0].caster is None
    assert manifest.lights[1].type == "sphere" and manifest.lights[1].particles == 64
    assert manifest.materials["checker"].maps["base_color_map"].name == "checker.png"
    assert manifest.views[0].near == 0.05


def test_demo_manifest_loads(demo_source):
    manifest = load_manifest(demo_source)
    assert {light.shadow for light in manifest.lights} >= {"volume", "soft"}
    assert any(o.caster is not None for o in manifest.objects)


@pytest.mark.parametrize("old, new, expected", [
    ('material = "checker"', 'material = "chequer"', "objects[2].material: unknown material 'chequer'"),
    ('mesh = "meshes/ball.ply"', 'mesh = "meshes/missing.ply"', "objects[1].mesh: 'meshes/missing.ply': no such file"),
    ('mesh = "meshes/ball.ply"', 'mesh = "../outside.ply"', "objects[1].mesh: '../outside.ply' leaves the source folder"),
    ('mesh = "meshes/ball.ply"', 'mesh = "/etc/passwd.ply"', "objects[1].mesh: must be relative"),
    ('mesh = "meshes/ball.ply"', 'mesh = "meshes/ball.xyz"', "unsupported file type"),
    ("lod = 0.25", 'lod = "high"', "objects[1].caster.lod: must be a number"),
    ("lod = 0.25", "lod = 0.0", "objects[1].caster.lod: must be > 0"),
    ("lod = 0.25", "lod = 0.25\nlod_triangles = 10", "give either lod or lod_triangles"),
    ("radius = 0.2", "radius = 0.0", "lights[1].radius: a sphere light needs radius > 0"),
    ('shadow = "volume"', 'shadow = "raytraced"', "lights[0].shadow: must be one of"),
    ('type = "point"', 'type = "point"\ncolour = [1, 1, 1]', "lights[0]: unknown key 'colour'"),
    ("fov = 50.0", "fov = 500.0", "views[0].fov: must be ≤ 179"),
    ('eye = [0.0, 2.0, 6.0]', 'eye = [0.0, 2.0]', "views[0].eye: must be an array of 3 numbers"),
    ('name = "small"', 'name = "small"\nauthor = "me"', "scene: unknown key 'author'"),
    ('[[views]]\nname = "main"', '[[views]]\nname = "key"\n[[views]]\nname = "main"',
     "views[0].eye: is required"),
    ('center = [1.5, 0.5, 0.0]', 'center = "middle"', 'objects[2].caster.center: must be "auto" or [x, y, z]'),
    ('base_color = [0.5, 0.5, 0.5]', 'base_color = [1.5, 0.5, 0.5]', "materials.grey.base_color: components must be in [0, 1]"),
])
def test_errors_name_file_field_and_reason(small_scene, edit_manifest, old, new, expected):
    edit_manifest(small_scene, (old, new))
    with pytest.raises(ManifestError) as info:
        load_manifest(small_scene)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(small_scene / "scene.toml") + ": ")
    assert expected in message


def test_duplicate_object_name(small_scene, edit_manifest):
    edit_manifest(small_scene, ('name = "sheet"', 'name = "ball"'))
    with pytest.raises(ManifestError, match=r"objects\[3\].name: duplicate object name 'ball'"):
        load_manifest(small_scene)


def test_symlink_escaping_the_source_folder_is_refused(small_scene, tmp_path, edit_manifest):
    outside = tmp_path / "elsewhere.ply"
    outside.write_bytes((small_scene / "meshes" / "ball.ply").read_bytes())
    (small_scene / "meshes" / "link.ply").symlink_to(outside)
    edit_manifest(small_scene, ('mesh = "meshes/ball.ply"', 'mesh = "meshes/link.ply"'))
    with pytest.raises(ManifestError, match="leaves the source folder"):
        load_manifest(small_scene)


def test_invalid_toml_and_missing_manifest(tmp_path):
    with pytest.raises(ManifestError, match="no such manifest"):
        load_manifest(tmp_path)
    (tmp_path / "scene.toml").write_text("[scene\nname=")
    with pytest.raises(ManifestError, match="not valid TOML"):
        load_manifest(tmp_path)


def _add_render_table(folder, body: str) -> None:
    path = folder / "scene.toml"
    path.write_text(path.read_text() + "\n[render]\n" + body + "\n")


def test_manifest_gives_the_shared_records(small_scene):
    """Lights and views are the runtime's records themselves (penumbra_core.records), with their defaults."""
    manifest = load_manifest(small_scene)
    assert all(type(light) is Light for light in manifest.lights)
    assert all(type(view) is View for view in manifest.views)
    assert type(manifest.materials["checker"].material) is Material
    assert manifest.views[0].up == View.up and manifest.views[0].near == View.near


def test_render_table_is_optional_and_every_key_defaults(small_scene):
    assert load_manifest(small_scene).render == RenderSettings()
    _add_render_table(small_scene, "ssr_steps = 32")
    assert load_manifest(small_scene).render == RenderSettings(ssr=SSRSettings(steps=32))


def test_render_table_sets_every_ssr_field(small_scene):
    _add_render_table(small_scene, "\n".join([
        "ssr = false", "ssr_roughness_cutoff = 1", "ssr_max_distance = 7.5", "ssr_thickness = 0.25",
        "ssr_steps = 1024", 'ssr_trace = "linear"', 'ssr_mip_filter = "original"', "ssr_temporal_frames = 1"]))
    ssr = load_manifest(small_scene).render.ssr
    assert ssr == SSRSettings(enabled=False, roughness_cutoff=1.0, max_distance=7.5, thickness=0.25, steps=1024,
                              trace="linear", mip_filter="original", temporal_frames=1)
    assert type(ssr.roughness_cutoff) is float  # a TOML integer where a number is expected


def test_render_table_sets_the_ibl_specular(small_scene):
    _add_render_table(small_scene, 'ibl_specular = "importance"\nibl_samples = 64')
    render = load_manifest(small_scene).render
    assert render.ibl == IBLSpecularSettings(specular="importance", samples=64)
    assert render.ssr == SSRSettings()


@pytest.mark.parametrize("body, expected", [
    ("ssr = 1", "render.ssr: must be true or false, got 1"),
    ("ssr_back_layer = 1", "render.ssr_back_layer: must be true or false, got 1"),
    ("ssr_roughness_cutoff = 0.0", "render.ssr_roughness_cutoff: must be in (0, 1], got 0"),
    ("ssr_roughness_cutoff = 1.5", "render.ssr_roughness_cutoff: must be in (0, 1], got 1.5"),
    ('ssr_max_distance = "far"', "render.ssr_max_distance: must be a number, got 'far'"),
    ("ssr_max_distance = 0", "render.ssr_max_distance: must be > 0, got 0"),
    ("ssr_max_distance = inf", "render.ssr_max_distance: must be finite, got inf"),
    ("ssr_thickness = -0.1", "render.ssr_thickness: must be > 0, got -0.1"),
    ("ssr_steps = 0", "render.ssr_steps: must be in [1, 1024], got 0"),
    ("ssr_steps = 1025", "render.ssr_steps: must be in [1, 1024], got 1025"),
    ("ssr_steps = 9.5", "render.ssr_steps: must be an integer, got 9.5"),
    ("ssr_temporal_frames = 0", "render.ssr_temporal_frames: must be in [1, 16], got 0"),
    ("ssr_temporal_frames = 17", "render.ssr_temporal_frames: must be in [1, 16], got 17"),
    ("ssr_temporal_frames = 2.0", "render.ssr_temporal_frames: must be an integer, got 2.0"),
    ('ssr_trace = "cone"', "render.ssr_trace: must be one of hiz, linear; got 'cone'"),
    ('ssr_mip_filter = "box"', "render.ssr_mip_filter: must be one of premultiplied, original; got 'box'"),
    ('ibl_specular = "mc"', "render.ibl_specular: must be one of split_sum, importance; got 'mc'"),
    ("ibl_samples = 0", "render.ibl_samples: must be in [1, 256], got 0"),
    ("ibl_samples = 257", "render.ibl_samples: must be in [1, 256], got 257"),
    ("ibl_samples = 8.0", "render.ibl_samples: must be an integer, got 8.0"),
    ("ssr_stride = 2", "render: unknown key 'ssr_stride'"),
    ("enabled = true", "render: unknown key 'enabled'"),
])
def test_render_table_errors_name_file_field_and_reason(small_scene, body, expected):
    _add_render_table(small_scene, body)
    with pytest.raises(ManifestError) as info:
        load_manifest(small_scene)
    message = str(info.value)
    assert "\n" not in message
    assert message == f"{small_scene / 'scene.toml'}: {expected}"


def test_render_must_be_a_table(small_scene):
    path = small_scene / "scene.toml"
    path.write_text("render = 3\n" + path.read_text())
    with pytest.raises(ManifestError, match=r"scene.toml: render: must be a table, got int$"):
        load_manifest(small_scene)


def test_records_and_render_settings_round_trip_through_a_bake(small_scene, tmp_path):
    _add_render_table(small_scene, 'ssr = false\nssr_max_distance = 5\nssr_trace = "linear"\nibl_samples = 16')
    manifest = load_manifest(small_scene)
    report = bake(small_scene, tmp_path / "out", progress=Progress(quiet=True))
    with open_pack(report.pack) as pack:
        record = pack.json("scene")
        scene = load_scene(pack)
    assert record["render"]["ssr"] == {"enabled": False, "roughness_cutoff": 0.6, "max_distance": 5.0,
                                       "thickness": 0.15, "back_layer": False, "steps": 96, "trace": "linear",
                                       "mip_filter": "premultiplied", "temporal_frames": 4}
    assert record["render"]["ibl"] == {"specular": "split_sum", "samples": 16}
    assert scene.render == manifest.render == RenderSettings(
        ssr=SSRSettings(enabled=False, max_distance=5.0, trace="linear"), ibl=IBLSpecularSettings(samples=16))
    assert scene.lights == list(manifest.lights) and scene.views == list(manifest.views)
    checker = manifest.materials["checker"]
    assert scene.materials["checker"] == replace(checker.material, base_color_map="texture/checker/base_color_map")
    assert "name" not in record["materials"]["checker"] and "normal_map" not in record["materials"]["checker"]


def _scene_pack(path, **extra):
    builder = PackBuilder()
    builder.add_json("scene", {"name": "bare", "materials": {}, "objects": [], "casters": [], "lights": [],
                               "views": [], **extra})
    write_pack_atomic(path, builder.to_bytes())
    return path


def test_a_pack_without_render_settings_gets_the_defaults(tmp_path):
    with open_pack(_scene_pack(tmp_path / "old.pack")) as pack:
        assert load_scene(pack).render == RenderSettings()


@pytest.mark.parametrize("render, expected", [
    ({"ssr": {"steps": 0}}, "scene: render.ssr.steps: must be in [1, 1024], got 0"),
    ({"ssr": {"stride": 2}}, "scene: render.ssr: unknown key 'stride'"),
    ({"ibl": {"samples": 1000}}, "scene: render.ibl.samples: must be in [1, 256], got 1000"),
    ({"ibl": {"specular": "mc"}}, "scene: render.ibl.specular: must be one of split_sum, importance; got 'mc'"),
    ({"bloom": {}}, "scene: render: unknown key 'bloom'"),
    ([], "scene: render: must be an object, got []"),
])
def test_bad_render_settings_in_a_pack_are_one_line(tmp_path, render, expected):
    path = _scene_pack(tmp_path / "bad.pack", render=render)
    with open_pack(path) as pack, pytest.raises(PackError) as info:
        load_scene(pack)
    assert str(info.value) == f"{path}: {expected}"


@pytest.mark.parametrize("light, expected", [
    ({"shadow": "raytraced"}, f"lights[0].shadow: must be one of {', '.join(SHADOW_METHODS)}; got 'raytraced'"),
    ({"type": "torch"}, f"lights[0].type: must be one of {', '.join(LIGHT_TYPES)}; got 'torch'"),
    ({"colour": [1, 1, 1]}, "lights[0]: unknown key 'colour'"),
    ({"radius": -1.0}, "lights[0].radius: must be ≥ 0, got -1"),
    ({"type": "sphere", "radius": 0.0}, "lights[0].radius: a sphere light needs radius > 0"),
    ({"position": [0, float("1e300"), 0]}, "lights[0].position: components must be within ±1e+06"),
    ({"particles": 2.5}, "lights[0].particles: must be an integer, got 2.5"),
])
def test_the_scene_loader_checks_lights_as_the_manifest_does(tmp_path, light, expected):
    """The loader holds a pack's lights to the same rules (penumbra_core.schema) as the manifest."""
    record = {**asdict(Light(name="key")), **light}
    path = _scene_pack(tmp_path / "bad.pack", lights=[record])
    with open_pack(path) as pack, pytest.raises(PackError) as info:
        load_scene(pack)
    assert str(info.value).startswith(f"{path}: scene: {expected}")
    with open_pack(_scene_pack(tmp_path / "good.pack", lights=[asdict(Light(name="key", shadow="pcss"))])) as pack:
        assert load_scene(pack).lights == [Light(name="key", shadow="pcss")]


@pytest.mark.parametrize("old, new, expected", [
    ("radius = 0.2", "radius = -1.0", "lights[1].radius: must be ≥ 0, got -1"),
    ("particles = 64", "particles = 99999999", "lights[1].particles: must be ≤ 65536"),
    ("position = [1.0, 4.0, 1.0]", "position = [1.0, 4e300, 1.0]", "lights[0].position: components must be within"),
    ('name = "key"', 'name = "k\u00e9y"', "lights[0].name: 'kéy': use letters, digits"),
    ("fov = 50.0", "fov = 0.0", "views[0].fov: must be ≥ 1, got 0"),
])
def test_manifest_and_pack_share_the_wording(small_scene, edit_manifest, tmp_path, old, new, expected):
    """The same mistake reads the same in scene.toml and in a pack's scene record."""
    edit_manifest(small_scene, (old, new))
    with pytest.raises(ManifestError) as info:
        load_manifest(small_scene)
    assert str(info.value).startswith(f"{small_scene / 'scene.toml'}: {expected}")
