"""Manifest loading: the schema, and one clear line for every kind of mistake."""

from __future__ import annotations

import pytest

from bake.manifest import ManifestError, load_manifest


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
