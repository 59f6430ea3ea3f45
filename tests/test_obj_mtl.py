"""OBJ with MTL: materials become Penumbra materials, one object per material used, paths stay in the source folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bake import obj_mtl
from bake.manifest import load_manifest
from bake.pipeline import Progress, bake
from penumbra_core.errors import PenumbraError
from penumbra_core.pack import open_pack

OBJ = """\
mtllib materials/scene.mtl
v -1 0 -1
v 1 0 -1
v 1 0 1
v -1 0 1
v -1 1 -1
v 1 1 -1
vt 0 0
vt 1 0
vt 1 1
vt 0 1
usemtl Tiles
f 1/1 3/3 2/2
f 1/1 4/4 3/3
usemtl Brushed
f 1/1 2/2 6/3 5/4
usemtl Bare
f 4 3 2
"""

MTL = """\
# exported by a test
newmtl Tiles
Kd 1.0 0.5 0.25
Ns 250
map_Kd ../textures/tiles.png
map_Bump -bm 1.0 ../textures/tiles_n.png
Ke 2.0 1.0 0.5
map_Ke ../textures/tiles.png

newmtl Brushed
Kd 0.9 0.9 0.9
Pr 0.3
Pm 1.0
map_Pr ../textures/rough.png
map_Pm ../textures/metal.png
norm ../textures/tiles_n.png
d 0.5
Ke 0.25 0.5 0.75

newmtl Bare
Kd 2.0 0.5 0.5
bump ../textures/height.png
Ke 0 0 0
sharpness 60
"""


def png(path: Path, pixels: np.ndarray) -> None:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(pixels).save(path)


def make_obj_scene(folder: Path) -> Path:
    (folder / "materials").mkdir(parents=True)
    rng = np.random.default_rng(7)
    png(folder / "textures" / "tiles.png", rng.integers(0, 256, (4, 4, 3), dtype=np.uint8))
    normal = np.zeros((4, 4, 3), np.uint8)
    normal[..., 0], normal[..., 1], normal[..., 2] = 128 + rng.integers(-20, 20, (4, 4)), 128, 250
    png(folder / "textures" / "tiles_n.png", normal)
    png(folder / "textures" / "rough.png", rng.integers(0, 256, (4, 4), dtype=np.uint8))
    png(folder / "textures" / "metal.png", rng.integers(0, 256, (2, 2), dtype=np.uint8))
    png(folder / "textures" / "height.png", rng.integers(0, 256, (4, 4), dtype=np.uint8))
    (folder / "materials" / "scene.mtl").write_text(MTL)
    path = folder / "room.obj"
    path.write_text(OBJ)
    return path


@pytest.fixture
def obj_scene(tmp_path: Path) -> Path:
    return make_obj_scene(tmp_path / "src")


def read(path: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path))


def test_mtl_mapping(obj_scene: Path):
    manifest = load_manifest(obj_scene)
    assert [o.name for o in manifest.objects] == ["room.Tiles", "room.Brushed", "room.Bare"]
    assert [o.material for o in manifest.objects] == ["Tiles", "Brushed", "Bare"]
    tiles, brushed, bare = (manifest.materials[n] for n in ("Tiles", "Brushed", "Bare"))
    textures = obj_scene.parent / "textures"
    assert tiles.material.base_color == (1.0, 0.5, 0.25)
    assert tiles.material.roughness == pytest.approx(1.0 - 0.5)  # Ns 250 → 1 − sqrt(0.25)
    assert tiles.material.metallic == 0.0
    assert tiles.maps["base_color_map"] == textures / "tiles.png"
    assert tiles.maps["normal_map"] == textures / "tiles_n.png"  # map_Bump that is a normal map
    assert (brushed.material.roughness, brushed.material.metallic) == (0.3, 1.0)
    assert brushed.maps["normal_map"] == textures / "tiles_n.png"
    combined = obj_mtl.bake_combined_texture(brushed.maps["metallic_roughness_map"], "t").arrays["pixels"]
    np.testing.assert_array_equal(combined[..., 1], read(textures / "rough.png"))
    metal = read(textures / "metal.png")
    np.testing.assert_array_equal(combined[..., 2], np.repeat(np.repeat(metal, 2, 0), 2, 1))
    assert np.all(combined[..., [0, 3]] == 255)
    assert bare.material.base_color == (1.0, 0.5, 0.5)  # clamped to [0, 1]
    # Ke → emissive × emissive_strength = Ke (the largest component above 1 moves into the strength);
    # map_Ke → emissive_map; Ke 0 0 0 → no emission
    assert (tiles.material.emissive, tiles.material.emissive_strength) == ((1.0, 0.5, 0.25), 2.0)
    assert tiles.maps["emissive_map"] == textures / "tiles.png"
    assert (brushed.material.emissive, brushed.material.emissive_strength) == ((0.25, 0.5, 0.75), 1.0)
    assert "emissive_map" not in brushed.maps
    assert (bare.material.emissive, bare.material.emissive_strength) == ((0.0, 0.0, 0.0), 1.0)
    assert not any("emission" in w or "Ke" in w for w in manifest.warnings)
    assert "normal_map" not in bare.maps  # a grey bump map is a height map
    warnings = manifest.warnings
    assert sum("height (bump) map" in w and "Bare" in w for w in warnings) == 1
    assert sum("transparency" in w and "Brushed" in w for w in warnings) == 1
    assert sum("sharpness" in w for w in warnings) == 1
    # geometry: the quad of Brushed is fanned into two triangles; Bare has no uvs
    brushed_mesh = manifest.objects[1].part.load()
    assert brushed_mesh.faces.shape == (2, 3) and brushed_mesh.uvs is not None
    assert manifest.objects[2].part.load().uvs is None


def test_bake_obj_pack(obj_scene: Path, tmp_path: Path):
    report = bake(obj_scene, tmp_path / "out", progress=Progress(quiet=True))
    with open_pack(report.pack) as pack:
        scene = pack.json("scene")
        assert [o["name"] for o in scene["objects"]] == ["room.Tiles", "room.Brushed", "room.Bare"]
        assert scene["objects"][0]["part"] == "usemtl Tiles"
        tiles = scene["materials"]["Tiles"]
        np.testing.assert_array_equal(pack.array(tiles["base_color_map"])[..., :3],
                                      read(obj_scene.parent / "textures" / "tiles.png"))
        assert "metallic_roughness_map" in scene["materials"]["Brushed"]
        assert pack.array("mesh/room.Tiles/indices").size == 6
    assert bake(obj_scene, tmp_path / "out", progress=Progress(quiet=True)).up_to_date
    (obj_scene.parent / "textures" / "rough.png").write_bytes((obj_scene.parent / "textures" / "metal.png").read_bytes())
    assert not bake(obj_scene, tmp_path / "out", progress=Progress(quiet=True)).up_to_date  # map_Pr is an input


def test_texture_path_must_stay_inside(tmp_path: Path):
    path = make_obj_scene(tmp_path / "src")
    mtl = path.parent / "materials" / "scene.mtl"
    mtl.write_text(MTL.replace("../textures/tiles.png", "../../outside.png"))
    (tmp_path / "outside.png").write_bytes(b"")
    with pytest.raises(PenumbraError, match=r"scene\.mtl: line 5: '\.\./\.\./outside\.png' leaves the source folder"):
        load_manifest(path)
    mtl.write_text(MTL.replace("../textures/tiles.png", "../textures/none.png"))
    with pytest.raises(PenumbraError, match="no such file"):
        load_manifest(path)


def test_obj_in_a_manifest(obj_scene: Path):
    (obj_scene.parent / "scene.toml").write_text('scene = "room.obj"\n[casters]\n"room.Tiles" = { lod = 1.0 }\n')
    manifest = load_manifest(obj_scene.parent)
    assert manifest.name == "room"
    assert manifest.objects[0].caster.lod_fraction == 1.0
