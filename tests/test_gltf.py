"""glTF 2.0 import: generated files with a hierarchy, every texture slot, a camera, lights and a two-material mesh.

The imported scene must match what was written: transforms and factors exactly,
texture pixels exactly; broken files give one error line naming the file and the glTF path.
"""

from __future__ import annotations

import base64
import io
import json
import math
import struct
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from penumbra_core.records import Light
from bake import gltf
from bake.manifest import ManifestError, load_manifest
from bake.pipeline import Progress, bake
from penumbra_core.errors import PenumbraError
from penumbra_core.pack import open_pack
from tests.support.geometry import box_faces

S = math.sqrt(0.5)


def png_bytes(pixels: np.ndarray) -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(pixels).save(out, format="PNG")
    return out.getvalue()


def pattern(seed: int, size=(8, 4)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, size=(size[1], size[0], 4), dtype=np.uint8)


def box():
    """A closed unit cube: 24 vertices (own uvs per face), 12 triangles, counter-clockwise outside."""
    corners, _, uvs, faces = box_faces()
    return (0.5 * corners).astype(np.float32), uvs.astype(np.float32), faces.astype(np.uint16)


QUAD_POSITIONS = np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], np.float32)
QUAD_UVS = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
QUAD_UVS1 = np.array([[0.5, 0.5], [1, 0.5], [1, 1], [0.5, 1]], np.float32)
QUAD_FACES = np.array([[0, 2, 1], [0, 3, 2]], np.uint16)
BASE_PIXELS, MR_PIXELS, NORMAL_PIXELS, GLASS_PIXELS = pattern(1), pattern(2, (4, 4)), pattern(3, (2, 2)), pattern(4)


class Builder:
    """Accumulates buffer views and accessors into one binary buffer."""

    def __init__(self):
        self.blob = bytearray()
        self.views, self.accessors = [], []

    def view(self, data: bytes) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        self.views.append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)})
        self.blob += data
        return len(self.views) - 1

    def accessor(self, array: np.ndarray, kind: str) -> int:
        component = {np.dtype(np.float32): 5126, np.dtype(np.uint16): 5123, np.dtype(np.uint32): 5125}[array.dtype]
        entry = {"bufferView": self.view(array.tobytes()), "componentType": component,
                 "count": len(array) if kind != "SCALAR" else array.size, "type": kind}
        if kind == "VEC3":
            entry["min"], entry["max"] = array.min(axis=0).tolist(), array.max(axis=0).tolist()
        self.accessors.append(entry)
        return len(self.accessors) - 1


def scene_document(folder: Path) -> tuple[dict, bytes]:
    """The test scene: (glTF JSON, binary buffer). Writes the metallic-roughness PNG beside it."""
    b = Builder()
    bp, buv, bf = box()
    box_prim = {"attributes": {"POSITION": b.accessor(bp, "VEC3"), "TEXCOORD_0": b.accessor(buv, "VEC2")},
                "indices": b.accessor(bf.reshape(-1), "SCALAR"), "material": 0}
    floor_prim = {"attributes": {"POSITION": b.accessor(QUAD_POSITIONS, "VEC3"), "TEXCOORD_0": b.accessor(QUAD_UVS, "VEC2")},
                  "indices": b.accessor(QUAD_FACES.reshape(-1), "SCALAR"), "material": 1}
    glass_prim = {"attributes": {"POSITION": b.accessor(QUAD_POSITIONS + np.float32([0, 1, 0]), "VEC3"),
                                 "TEXCOORD_0": b.accessor(QUAD_UVS, "VEC2"), "TEXCOORD_1": b.accessor(QUAD_UVS1, "VEC2")},
                  "indices": b.accessor(QUAD_FACES.reshape(-1), "SCALAR"), "material": 2}
    base_view = b.view(png_bytes(BASE_PIXELS))
    glass_view = b.view(png_bytes(GLASS_PIXELS))
    (folder / "textures").mkdir(parents=True, exist_ok=True)
    (folder / "textures" / "mr.png").write_bytes(png_bytes(MR_PIXELS))
    normal_uri = "data:image/png;base64," + base64.b64encode(png_bytes(NORMAL_PIXELS)).decode()
    doc = {
        "asset": {"version": "2.0", "generator": "penumbra tests"},
        "extensionsUsed": ["KHR_texture_transform", "KHR_lights_punctual", "KHR_materials_clearcoat",
                           "KHR_materials_emissive_strength"],
        "scene": 0,
        "scenes": [{"nodes": [0, 3, 4, 5, 6]}],
        "nodes": [
            {"name": "Root", "translation": [1.0, 2.0, 3.0], "scale": [2.0, 2.0, 2.0], "children": [1, 2]},
            {"name": "Box", "translation": [0.5, 0.0, 0.0], "rotation": [0.0, S, 0.0, S], "mesh": 0},
            {"name": "Floor", "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0.0, -1.0, 0.25, 1], "mesh": 1},
            {"name": "Cam", "translation": [0.0, 1.5, 6.0], "camera": 0},
            {"name": "KeyNode", "translation": [2.0, 4.0, 1.0], "extensions": {"KHR_lights_punctual": {"light": 0}}},
            {"name": "SpotNode", "translation": [-2.0, 3.0, 0.5], "rotation": [-S, 0.0, 0.0, S],
             "extensions": {"KHR_lights_punctual": {"light": 1}}},
            {"name": "SunNode", "rotation": [-0.5, 0.5, 0.0, S], "translation": [9.0, 9.0, 9.0],
             "extensions": {"KHR_lights_punctual": {"light": 2}}},
        ],
        "meshes": [{"name": "box", "primitives": [box_prim]},
                   {"name": "floor", "primitives": [floor_prim, glass_prim]}],
        "materials": [
            {"name": "Painted",
             "pbrMetallicRoughness": {
                 "baseColorFactor": [0.75, 0.5, 0.25, 1.0], "metallicFactor": 0.125, "roughnessFactor": 0.625,
                 "baseColorTexture": {"index": 0, "extensions": {"KHR_texture_transform": {
                     "offset": [0.25, 0.5], "scale": [2.0, 4.0]}}},
                 "metallicRoughnessTexture": {"index": 1, "extensions": {"KHR_texture_transform": {
                     "offset": [0.25, 0.5], "scale": [2.0, 4.0]}}}},
             "normalTexture": {"index": 2, "scale": 0.5, "extensions": {"KHR_texture_transform": {
                 "offset": [0.25, 0.5], "scale": [2.0, 4.0]}}},
             "occlusionTexture": {"index": 1, "strength": 0.75, "extensions": {"KHR_texture_transform": {
                 "offset": [0.25, 0.5], "scale": [2.0, 4.0]}}},
             "emissiveFactor": [1.0, 0.5, 0.0],
             "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4.0}}},
            {"name": "Floor", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.25, 0.125, 1.0],
                                                       "metallicFactor": 0.0, "roughnessFactor": 0.875}},
            {"name": "Glass", "alphaMode": "BLEND",
             "pbrMetallicRoughness": {"baseColorTexture": {"index": 3, "texCoord": 1}, "metallicFactor": 0.0},
             "extensions": {"KHR_materials_clearcoat": {"clearcoatFactor": 1.0}}},
        ],
        "textures": [{"source": 0}, {"source": 1}, {"source": 2}, {"source": 3}],
        "images": [{"bufferView": base_view, "mimeType": "image/png"}, {"uri": "textures/mr.png"},
                   {"uri": normal_uri}, {"bufferView": glass_view, "mimeType": "image/png"}],
        "cameras": [{"name": "Main", "type": "perspective",
                     "perspective": {"yfov": 0.75, "znear": 0.125, "aspectRatio": 1.5}}],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"name": "Key", "type": "point", "color": [1.0, 0.75, 0.5], "intensity": 40.0, "range": 12.5},
            {"name": "Spot", "type": "spot", "intensity": 10.0, "spot": {"outerConeAngle": 0.5}},
            {"name": "Sun", "type": "directional", "intensity": 3.0, "range": 5.0}]}},
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [{"byteLength": len(b.blob)}],
    }
    return doc, bytes(b.blob)


def write_glb(path: Path, doc: dict, blob: bytes) -> Path:
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    blob = blob + b"\0" * (-len(blob) % 4)
    doc_len = 12 + 8 + len(text) + 8 + len(blob)
    data = struct.pack("<III", 0x46546C67, 2, doc_len) + struct.pack("<II", len(text), 0x4E4F534A) + text
    data += struct.pack("<II", len(blob), 0x004E4942) + blob
    path.write_bytes(data)
    return path


def write_gltf(path: Path, doc: dict, blob: bytes, bin_name: str = "scene.bin") -> Path:
    doc = json.loads(json.dumps(doc))
    doc["buffers"] = [{"uri": bin_name, "byteLength": len(blob)}]
    (path.parent / bin_name).write_bytes(blob)
    path.write_text(json.dumps(doc))
    return path


@pytest.fixture
def glb(tmp_path: Path) -> Path:
    folder = tmp_path / "src"
    folder.mkdir()
    doc, blob = scene_document(folder)
    return write_glb(folder / "model.glb", doc, blob)


def trs(t=(0, 0, 0), q=(0, 0, 0, 1), s=(1, 1, 1)) -> np.ndarray:
    x, y, z, w = q
    m = np.eye(4)
    m[:3, :3] = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                          [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                          [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]) @ np.diag(s)
    m[:3, 3] = t
    return m


ROOT = trs(t=(1.0, 2.0, 3.0), s=(2.0, 2.0, 2.0))
BOX_WORLD = ROOT @ trs(t=(0.5, 0.0, 0.0), q=(0.0, S, 0.0, S))
FLOOR_WORLD = ROOT @ trs(t=(0.0, -1.0, 0.25))


def test_import_matches_what_was_written(glb: Path):
    manifest = load_manifest(glb)
    assert manifest.name == "model" and manifest.path == glb.resolve()
    objects = {obj.name: obj for obj in manifest.objects}
    assert list(objects) == ["Box", "Floor.0", "Floor.1"]  # one object per primitive; hierarchy order
    np.testing.assert_array_equal(np.reshape(objects["Box"].matrix, (4, 4)), BOX_WORLD)
    np.testing.assert_array_equal(np.reshape(objects["Floor.0"].matrix, (4, 4)), FLOOR_WORLD)
    assert objects["Floor.1"].matrix == objects["Floor.0"].matrix
    assert (objects["Box"].material, objects["Floor.0"].material, objects["Floor.1"].material) == \
        ("Painted", "Floor", "Glass")  # a mesh with two materials → two objects

    painted = manifest.materials["Painted"]
    assert painted.material.base_color == (0.75, 0.5, 0.25)
    assert (painted.material.metallic, painted.material.roughness) == (0.125, 0.625)
    assert sorted(painted.maps) == ["base_color_map", "metallic_roughness_map", "normal_map", "occlusion_map"]
    # emission and occlusion as written: factor, KHR_materials_emissive_strength, occlusionTexture.strength
    assert (painted.material.emissive, painted.material.emissive_strength) == ((1.0, 0.5, 0.0), 4.0)
    assert painted.material.occlusion_strength == 0.75 and painted.material.emissive_map is None
    assert painted.maps["normal_map"].normal_scale == 0.5
    floor = manifest.materials["Floor"].material
    assert (floor.base_color, floor.metallic, floor.roughness) == ((0.5, 0.25, 0.125), 0.0, 0.875)
    glass = manifest.materials["Glass"].material
    assert (glass.base_color, glass.metallic, glass.roughness) == ((1.0, 1.0, 1.0), 0.0, 1.0)
    assert (glass.emissive, glass.emissive_strength, glass.occlusion_strength) == ((0.0, 0.0, 0.0), 1.0, 1.0)

    (view,) = manifest.views
    assert view.name == "Main" and view.eye == (0.0, 1.5, 6.0) and view.target == (0.0, 1.5, 5.0)
    assert view.up == (0.0, 1.0, 0.0) and view.fov == math.degrees(0.75) and view.near == 0.125
    key, spot, sun = manifest.lights
    assert (key.name, key.type, key.position, key.color, key.intensity, key.shadow) == \
        ("Key", "point", (2.0, 4.0, 1.0), (1.0, 0.75, 0.5), 40.0, "volume")
    # the spot node turns -Z down: the spot points along -Y, its cone half-angles in degrees (glTF: radians)
    assert (spot.type, spot.position, spot.intensity) == ("spot", (-2.0, 3.0, 0.5), 10.0)
    assert np.allclose(spot.direction, (0.0, -1.0, 0.0), atol=1e-6)
    assert (spot.inner_cone, spot.outer_cone) == (0.0, math.degrees(0.5))
    assert (key.range, spot.range, sun.range) == (12.5, 0.0, 0.0)  # KHR range; a directional one's ignored
    # the sun: -Z through the node's rotation (the quaternion's own matrix), no position
    assert sun.type == "directional" and sun.intensity == 3.0 and sun.position == Light.position
    assert np.allclose(sun.direction, -trs(q=(-0.5, 0.5, 0.0, S))[:3, 2], atol=1e-6)

    warnings = manifest.warnings
    assert all("\n" not in w and str(glb.resolve()) in w for w in warnings)
    # BLEND is imported (approximated: dithered coverage) with one line saying so; OPAQUE materials keep no alpha
    glass, painted = manifest.materials["Glass"].material, manifest.materials["Painted"].material
    assert (glass.alpha_mode, glass.base_alpha) == ("BLEND", 1.0) and painted.alpha_mode == "OPAQUE"
    expected = ["KHR_materials_clearcoat", "alphaMode BLEND is approximated",
                "TEXCOORD_1", "has a range"]
    for needle in expected:
        assert sum(needle in w for w in warnings) == 1, (needle, warnings)
    assert len(warnings) == len(expected)
    # defaults: the closed box (1 m × scale 2) casts at full detail; the open quads do not
    assert objects["Box"].caster is not None and objects["Box"].caster.lod_fraction == 1.0
    assert objects["Floor.0"].caster is None and objects["Floor.1"].caster is None


def test_geometry_uvs_and_texture_pixels_exact(glb: Path):
    manifest = load_manifest(glb)
    objects = {obj.name: obj for obj in manifest.objects}
    box_mesh = objects["Box"].part.load()
    bp, buv, bf = box()
    np.testing.assert_array_equal(box_mesh.positions, bp.astype(np.float64))
    np.testing.assert_array_equal(box_mesh.faces, bf.astype(np.int64))
    # KHR_texture_transform (offset, then scale), then v flipped to Penumbra's v-up convention
    transformed = buv.astype(np.float64) * [2.0, 4.0] + [0.25, 0.5]
    np.testing.assert_array_equal(box_mesh.uvs, np.stack([transformed[:, 0], 1.0 - transformed[:, 1]], 1))
    glass_mesh = objects["Floor.1"].part.load()
    np.testing.assert_array_equal(glass_mesh.uvs[:, 0], QUAD_UVS1[:, 0])  # the set the texture names
    np.testing.assert_array_equal(glass_mesh.uvs[:, 1], 1.0 - QUAD_UVS1[:, 1].astype(np.float64))

    maps = manifest.materials["Painted"].maps
    pixels = {slot: gltf.bake_texture_ref(ref, "test").arrays["pixels"] for slot, ref in maps.items()}
    np.testing.assert_array_equal(pixels["base_color_map"], BASE_PIXELS)
    np.testing.assert_array_equal(pixels["metallic_roughness_map"], MR_PIXELS)
    np.testing.assert_array_equal(pixels["occlusion_map"], MR_PIXELS)  # the same image: the glTF ORM packing
    np.testing.assert_array_equal(pixels["normal_map"], gltf.scale_normal_map(NORMAL_PIXELS, 0.5))
    unscaled = replace(maps["normal_map"], normal_scale=1.0)
    np.testing.assert_array_equal(gltf.bake_texture_ref(unscaled, "test").arrays["pixels"], NORMAL_PIXELS)
    glass = gltf.bake_texture_ref(manifest.materials["Glass"].maps["base_color_map"], "t").arrays["pixels"]
    np.testing.assert_array_equal(glass, GLASS_PIXELS)


def test_bake_glb_to_pack(glb: Path, tmp_path: Path):
    report = bake(glb, tmp_path / "out", progress=Progress(quiet=True))
    with open_pack(report.pack) as pack:
        scene = pack.json("scene")
        assert [o["name"] for o in scene["objects"]] == ["Box", "Floor.0", "Floor.1"]
        box_entry = scene["objects"][0]
        assert box_entry["part"] == "meshes[0].primitives[0]" and box_entry["source"] == "model.glb"
        assert box_entry["matrix"] == BOX_WORLD.reshape(-1).tolist()
        painted = scene["materials"]["Painted"]
        assert painted["base_color"] == [0.75, 0.5, 0.25] and painted["roughness"] == 0.625
        np.testing.assert_array_equal(pack.array(painted["base_color_map"]), BASE_PIXELS)
        np.testing.assert_array_equal(pack.array(painted["metallic_roughness_map"]), MR_PIXELS)
        np.testing.assert_array_equal(pack.array(painted["occlusion_map"]), MR_PIXELS)
        assert (painted["emissive"], painted["emissive_strength"], painted["occlusion_strength"]) == \
            ([1.0, 0.5, 0.0], 4.0, 0.75)
        # a material without emission or occlusion keeps the record it had before those fields
        assert set(scene["materials"]["Floor"]) == {"base_color", "metallic", "roughness"}
        positions = pack.array("mesh/Box/positions")
        bp, _, _ = box()
        world = bp.astype(np.float64) @ BOX_WORLD[:3, :3].T + BOX_WORLD[:3, 3]
        # every source corner appears among the render vertices (the render mesh splits at creases)
        for p in world.astype(np.float32):
            assert np.any(np.all(np.abs(positions - p) < 1e-6, axis=1))
        assert [c["name"] for c in scene["casters"]] == ["Box"]
        assert scene["views"][0]["name"] == "Main" and [l["name"] for l in scene["lights"]] == ["Key", "Spot", "Sun"]
    again = bake(glb, tmp_path / "out", progress=Progress(quiet=True))
    assert again.up_to_date


def test_gltf_with_external_buffer(tmp_path: Path):
    folder = tmp_path / "src"
    folder.mkdir()
    doc, blob = scene_document(folder)
    path = write_gltf(folder / "model.gltf", doc, blob)
    manifest = load_manifest(path)
    assert [o.name for o in manifest.objects] == ["Box", "Floor.0", "Floor.1"]
    pixels = gltf.bake_texture_ref(manifest.materials["Painted"].maps["base_color_map"], "t").arrays["pixels"]
    np.testing.assert_array_equal(pixels, BASE_PIXELS)
    from bake.pipeline import input_digests
    assert "scene.bin" in input_digests(manifest) and "textures/mr.png" in input_digests(manifest)


def test_manifest_scene_with_overrides(glb: Path, tmp_path: Path):
    (glb.parent / "scene.toml").write_text("""
scene = "model.glb"
name = "imported"

[casters]
auto = false
"Floor.0" = { lod = 0.5 }

[shadows]
Key = "soft"

[[lights]]
name = "fill"
position = [0.0, 5.0, 0.0]

[[views]]
name = "top"
eye = [0.0, 10.0, 0.1]
target = [0.0, 0.0, 0.0]
""")
    manifest = load_manifest(glb.parent)
    assert manifest.name == "imported"
    casters = {o.name: o.caster for o in manifest.objects}
    assert casters["Box"] is None and casters["Floor.0"].lod_fraction == 0.5 and casters["Floor.1"] is None
    assert [(l.name, l.shadow) for l in manifest.lights] == [("Key", "soft"), ("Spot", "volume"), ("Sun", "volume"),
                                                               ("fill", "volume")]
    assert [v.name for v in manifest.views] == ["Main", "top"]
    (glb.parent / "scene.toml").write_text('scene = "model.glb"\n[shadows]\nNope = "soft"\n')
    with pytest.raises(ManifestError, match=r"shadows\.Nope: no imported light 'Nope'"):
        load_manifest(glb.parent)
    (glb.parent / "scene.toml").write_text('scene = "../model.glb"\n')
    with pytest.raises(ManifestError, match="leaves the source folder"):
        load_manifest(glb.parent)


def _one_line(exc: pytest.ExceptionInfo, *needles: str) -> None:
    message = str(exc.value)
    assert "\n" not in message
    for needle in needles:
        assert needle in message, (needle, message)


def test_missing_buffer(tmp_path: Path):
    folder = tmp_path / "src"
    folder.mkdir()
    doc, blob = scene_document(folder)
    path = write_gltf(folder / "model.gltf", doc, blob)
    (folder / "scene.bin").unlink()
    with pytest.raises(PenumbraError) as exc:
        load_manifest(path)
    _one_line(exc, str(path), "buffers[0].uri", "'scene.bin': no such file")


def test_index_out_of_range(tmp_path: Path):
    folder = tmp_path / "src"
    folder.mkdir()
    doc, blob = scene_document(folder)
    b = Builder()
    b.blob, b.views, b.accessors = bytearray(blob), doc["bufferViews"], doc["accessors"]
    bad = b.accessor(np.array([0, 1, 99], np.uint16), "SCALAR")
    doc["meshes"][1]["primitives"][1]["indices"] = bad
    path = write_glb(folder / "bad.glb", doc, bytes(b.blob))
    with pytest.raises(PenumbraError) as exc:
        load_manifest(path)
    _one_line(exc, str(path), "meshes[1].primitives[1].indices", "vertex index 99 out of range")
    doc["meshes"][0]["primitives"][0]["indices"] = 1000
    path = write_glb(folder / "bad2.glb", doc, bytes(b.blob))
    with pytest.raises(PenumbraError) as exc:
        load_manifest(path)
    _one_line(exc, str(path), "meshes[0].primitives[0].indices", "accessors index 1000 out of range")


def test_undecodable_texture(tmp_path: Path):
    folder = tmp_path / "src"
    folder.mkdir()
    doc, blob = scene_document(folder)
    (folder / "textures" / "mr.png").write_bytes(b"\x89PNG\r\n\x1a\n this is not a png")
    path = write_glb(folder / "model.glb", doc, blob)
    with pytest.raises(PenumbraError) as exc:
        bake(path, tmp_path / "out", progress=Progress(quiet=True))
    _one_line(exc, str(path), "images[1]", "metallicRoughnessTexture")


def test_required_extension_and_not_gltf(tmp_path: Path):
    folder = tmp_path / "src"
    folder.mkdir()
    doc, blob = scene_document(folder)
    doc["extensionsRequired"] = ["EXT_not_known_to_penumbra"]  # (Draco and meshopt: tests/test_gltf_compressed.py)
    path = write_glb(folder / "required.glb", doc, blob)
    with pytest.raises(PenumbraError) as exc:
        load_manifest(path)
    _one_line(exc, "extensionsRequired", "EXT_not_known_to_penumbra")
    junk = folder / "junk.glb"
    junk.write_bytes(b"not a glb at all")
    with pytest.raises(PenumbraError) as exc:
        load_manifest(junk)
    _one_line(exc, str(junk), "not a readable glTF")


def test_orthographic_camera_and_directional_light(tmp_path: Path):
    folder = tmp_path / "src"
    folder.mkdir()
    doc, blob = scene_document(folder)
    doc["cameras"][0] = {"type": "orthographic", "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.5, "zfar": 9}}
    doc["extensions"]["KHR_lights_punctual"]["lights"][1] = {"type": "directional"}
    manifest = load_manifest(write_glb(folder / "ortho.glb", doc, blob))
    (view,) = manifest.views
    assert view.fov == 50.0 and view.near == 0.5 and view.eye == (0.0, 1.5, 6.0)
    # an unnamed directional light takes its node's name; it has a direction and nothing to warn about
    assert [(l.name, l.type) for l in manifest.lights] == [("Key", "point"), ("SpotNode", "directional"),
                                                           ("Sun", "directional")]
    assert np.allclose(manifest.lights[1].direction, (0.0, -1.0, 0.0), atol=1e-6)
    assert sum("is orthographic" in w for w in manifest.warnings) == 1
    assert not any("directional" in w for w in manifest.warnings)


def test_a_light_the_pack_loader_would_refuse_is_refused_at_import(tmp_path: Path):
    """The importer holds lights and views to the loader's rules: a glTF that bakes gives a pack that loads."""
    folder = tmp_path / "src"
    folder.mkdir()
    doc, blob = scene_document(folder)
    doc["extensions"]["KHR_lights_punctual"]["lights"][0]["intensity"] = 1e12
    with pytest.raises(PenumbraError) as info:
        load_manifest(write_glb(folder / "bright.glb", doc, blob))
    message = str(info.value)
    assert "\n" not in message and "KHR_lights_punctual.lights[0]" in message and "intensity" in message, message
