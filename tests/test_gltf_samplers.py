"""glTF sampler wrap modes (wrapS/wrapT: REPEAT, MIRRORED_REPEAT, CLAMP_TO_EDGE), from the file to the G-buffer.

A generated glTF holds three quads side by side, each with its own material and
sampler, whose uvs run from −1.25 to 2.25 on both axes; every wrap mode appears
on both axes. The file is imported, baked and rendered; each covered pixel's
G-buffer albedo is held to the glTF specification's wrap of that pixel's uv
(``c − floor(c)``, ``1 − |mod(c, 2) − 1|``, ``clamp(c, 0, 1)``), sampled
bilinearly from the sRGB-decoded image. Where a repeat or a mirror wraps
between the last and the first texel (half a texel either side of a seam)
GL filters across the seam, which a coordinate-level formula does not model:
those pixels are left out; clamped pixels are all checked.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from bake.manifest import load_manifest
from bake.pipeline import Progress, bake
from penumbra_core.errors import PenumbraError
from penumbra_core.pack import open_pack
from runtime.renderer import Renderer
from runtime.scene import View, load_scene
from tests.test_gltf import _one_line, png_bytes, write_glb

REPEAT, MIRRORED, CLAMP = 10497, 33648, 33071
#: (wrapS, wrapT) of the three quads, left to right: every mode on each axis.
SAMPLERS = [(REPEAT, MIRRORED), (MIRRORED, CLAMP), (CLAMP, REPEAT)]
SPEC = {REPEAT: lambda c: c - np.floor(c), MIRRORED: lambda c: 1.0 - np.abs(np.mod(c, 2.0) - 1.0),
        CLAMP: lambda c: np.clip(c, 0.0, 1.0)}
NAMES = {REPEAT: "repeat", MIRRORED: "mirrored_repeat", CLAMP: "clamp_to_edge"}
UV_LOW, UV_HIGH = -1.25, 2.25
CENTERS = (-1.2, 0.0, 1.2)  # quad centres along x (1 m × 1 m quads in the z = 0 plane, facing +z)
IMAGE = np.random.default_rng(11).integers(0, 256, size=(4, 4, 4), dtype=np.uint8)
IMAGE[..., 3] = 255


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    c = c / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def sampler_scene(path: Path, samplers=SAMPLERS) -> Path:
    blob = bytearray()
    views, accessors, meshes, nodes, materials, textures = [], [], [], [], [], []

    def add(array: np.ndarray, kind: str, target: int | None = None) -> int:
        while len(blob) % 4:
            blob.append(0)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": array.nbytes})
        blob.extend(array.tobytes())
        entry = {"bufferView": len(views) - 1, "componentType": 5126 if array.dtype == np.float32 else 5123,
                 "count": len(array) if kind != "SCALAR" else array.size, "type": kind}
        if kind == "VEC3":
            entry["min"], entry["max"] = array.min(0).tolist(), array.max(0).tolist()
        accessors.append(entry)
        return len(accessors) - 1

    image_view = len(views)
    views.append({"buffer": 0, "byteOffset": 0, "byteLength": 0})  # filled below
    png = png_bytes(IMAGE)
    views[image_view]["byteLength"] = len(png)
    blob += png
    # corners: bottom-left, bottom-right, top-right, top-left; glTF's v grows down the image (top = UV_LOW)
    local = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]], np.float32)
    uvs = np.array([[UV_LOW, UV_HIGH], [UV_HIGH, UV_HIGH], [UV_HIGH, UV_LOW], [UV_LOW, UV_LOW]], np.float32)
    faces = np.array([0, 1, 2, 0, 2, 3], np.uint16)
    for k, (center, _) in enumerate(zip(CENTERS, samplers)):
        primitive = {"attributes": {"POSITION": add(local + np.float32([center, 0, 0]), "VEC3"),
                                    "TEXCOORD_0": add(uvs, "VEC2")},
                     "indices": add(faces, "SCALAR"), "material": k}
        meshes.append({"primitives": [primitive]})
        nodes.append({"name": f"quad{k}", "mesh": k})
        materials.append({"name": f"wrap{k}", "pbrMetallicRoughness": {"baseColorTexture": {"index": k},
                                                                       "metallicFactor": 0.0}})
        textures.append({"source": 0, "sampler": k})
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": list(range(len(nodes)))}],
           "nodes": nodes, "meshes": meshes, "materials": materials, "textures": textures,
           "samplers": [{"wrapS": s, "wrapT": t, "magFilter": 9729} for s, t in samplers],
           "images": [{"bufferView": image_view, "mimeType": "image/png"}],
           "accessors": accessors, "bufferViews": views, "buffers": [{"byteLength": len(blob)}]}
    return write_glb(path, doc, bytes(blob))


def bilinear(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The linear image at texel coordinates (x, y) (0 = the first texel's centre), clamped to the edge texels."""
    linear = srgb_to_linear(IMAGE[..., :3].astype(np.float64))
    h, w = linear.shape[:2]
    x, y = np.clip(x, 0.0, w - 1.0), np.clip(y, 0.0, h - 1.0)
    x0, y0 = np.minimum(np.floor(x).astype(int), w - 2), np.minimum(np.floor(y).astype(int), h - 2)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    top = linear[y0, x0] * (1 - fx) + linear[y0, x0 + 1] * fx
    bottom = linear[y0 + 1, x0] * (1 - fx) + linear[y0 + 1, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


def expected_albedo(u: np.ndarray, v: np.ndarray, wrap_s: int, wrap_t: int) -> tuple[np.ndarray, np.ndarray]:
    """(albedo, checked): the spec's wrap of (u, v), then bilinear; ``checked`` leaves out the seams' half texels."""
    h, w = IMAGE.shape[:2]
    x, y = SPEC[wrap_s](u) * w - 0.5, SPEC[wrap_t](v) * h - 0.5
    checked = np.ones(len(u), bool)
    for coordinate, size, mode in ((x, w, wrap_s), (y, h, wrap_t)):
        if mode != CLAMP:
            checked &= (coordinate >= 0.02) & (coordinate <= size - 1.02)
    return bilinear(x, y), checked


def test_sampler_wraps_reach_the_gbuffer(tmp_path: Path, gl_context):
    (tmp_path / "src").mkdir()
    path = sampler_scene(tmp_path / "src" / "model.glb")
    manifest = load_manifest(path)
    for k, (s, t) in enumerate(SAMPLERS):
        material = manifest.materials[f"wrap{k}"].material
        assert material.wrap_of("base_color_map") == (NAMES[s], NAMES[t])
    report = bake(path, tmp_path / "out", progress=Progress(quiet=True))
    size = (480, 160)
    with open_pack(report.pack) as pack:
        records = pack.json("scene")["materials"]
        assert records["wrap0"]["wrap"] == {"base_color_map": ["repeat", "mirrored_repeat"]}
        scene = load_scene(pack)
        scene = dataclasses.replace(scene, views=[View("front", (0.0, 0.0, 2.6), (0.0, 0.0, 0.0), fov=38.0)])
        renderer = Renderer(gl_context, scene, size)
        try:
            renderer.render(renderer.camera())
            albedo, position = renderer.aov("albedo"), renderer.aov("position")
        finally:
            renderer.release()
    covered = position[..., 3] > 0.5
    points, colours = position[covered][:, :3].astype(np.float64), albedo[covered][:, :3].astype(np.float64)
    for k, (center, (wrap_s, wrap_t)) in enumerate(zip(CENTERS, SAMPLERS)):
        mine = np.abs(points[:, 0] - center) < 0.5
        s_local, t_local = points[mine, 0] - center + 0.5, points[mine, 1] + 0.5
        u = UV_LOW + (UV_HIGH - UV_LOW) * s_local
        v = UV_HIGH - (UV_HIGH - UV_LOW) * t_local  # glTF v: UV_LOW at the top
        want, checked = expected_albedo(u, v, wrap_s, wrap_t)
        outside = checked & ((u < 0) | (u > 1) | (v < 0) | (v > 1))
        assert checked.sum() > 1500 and outside.sum() > 1000, (k, checked.sum(), outside.sum())
        got = colours[mine]
        error = np.abs(got[checked] - want[checked]).max()
        assert error < 4e-3, (k, NAMES[wrap_s], NAMES[wrap_t], error)
        # the check tells the modes apart: any other mode on either axis misses the pixels outside [0, 1]
        for other in ((m, wrap_t) for m in SPEC if m != wrap_s), ((wrap_s, m) for m in SPEC if m != wrap_t):
            for os_, ot in other:
                wrong, _ = expected_albedo(u, v, os_, ot)
                assert np.abs(got[outside] - wrong[outside]).max() > 0.05, (k, NAMES[os_], NAMES[ot])


def test_unknown_wrap_mode_is_one_line(tmp_path: Path):
    (tmp_path / "src").mkdir()
    path = sampler_scene(tmp_path / "src" / "bad.glb", samplers=[(REPEAT, REPEAT), (REPEAT, 12345), (CLAMP, CLAMP)])
    with pytest.raises(PenumbraError) as exc:
        load_manifest(path)
    _one_line(exc, str(path), "samplers[1].wrapT", "unknown wrap mode 12345")


def test_wrap_records_are_checked(tmp_path: Path):
    from penumbra_core import schema
    from penumbra_core.records import Material

    material = Material("m", base_color_map="texture/m/base_color_map",
                        wrap=(("base_color_map", "clamp_to_edge", "mirrored_repeat"),))
    record = json.loads(json.dumps(material.record()))
    assert Material.from_record("m", record) == material
    assert "wrap" not in Material("plain").record()  # a material that repeats writes what it wrote before
    with pytest.raises(schema.SchemaError, match=r"materials\.m\.wrap: 'normal_map' is not a map"):
        schema.check({**record, "wrap": {"normal_map": ["repeat", "repeat"]}}, schema.MATERIAL, "materials.m")
    with pytest.raises(schema.SchemaError, match="must be one of repeat, mirrored_repeat, clamp_to_edge"):
        schema.check({**record, "wrap": {"base_color_map": ["repeat", "border"]}}, schema.MATERIAL, "materials.m")
