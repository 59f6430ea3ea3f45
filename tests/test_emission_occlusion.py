"""Emissive and occluded materials in the frame, against the glTF specification's formulas.

- Emission: radiance = emissiveFactor × emissiveStrength × the emissive texel (sRGB-decoded by the
  IEC 61966-2-1 formula, written out here), added to ``lit`` in linear light, unlit and unshadowed; the
  ``emission`` AOV holds it. The tolerance is the float16 rounding the runtime applies twice (the
  decoded texture, the G-buffer target): 2 × 2⁻¹¹ relative.
- Occlusion: occlusion = 1 + strength × (R − 1) multiplies the image-based lighting only: renders
  with and without the occlusion map, with the light on and off, separate the two parts. The
  G-buffer stores the occlusion in 8 bits: the reference rounds it to k/255 as the GL conversion does.

Textures are blocky (each logical texel a 4 × 4 block of equal texels) and only pixels whose
bilinear footprint lies inside one block are compared, so the filtering adds nothing to the
reference.
"""

from __future__ import annotations

import numpy as np
import pytest

from penumbra_core.render_settings import IBLSpecularSettings, SSRSettings
from runtime.renderer import Renderer
from runtime.scene import Light, Material, RenderMesh, Scene, View
from tests.support import pbr_env as P

BLOCK = 4  # texels per logical texel, each way
LOGICAL = 4  # logical texels per side
SIDE = BLOCK * LOGICAL
SSR_OFF = SSRSettings(enabled=False)
FLOAT16_EPS = 2.0 ** -11


def srgb_to_linear(code: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1: 8-bit sRGB code → linear, float64."""
    c = np.asarray(code, np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def blocky(logical: np.ndarray) -> np.ndarray:
    """(LOGICAL, LOGICAL, 4) uint8 → (SIDE, SIDE, 4): each texel a BLOCK × BLOCK block."""
    return np.repeat(np.repeat(logical, BLOCK, axis=0), BLOCK, axis=1)


def quad(name: str, material: str, x: float) -> RenderMesh:
    """A 2 × 2 m quad facing +Z centred at (x, 0, 0), uv (0, 0) at its lower left corner."""
    return RenderMesh(
        name, positions=np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32) + [x, 0, 0],
        normals=np.tile(np.array([0, 0, 1], np.float32), (4, 1)),
        tangents=np.tile(np.array([1, 0, 0, 1], np.float32), (4, 1)),
        uvs=np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32),
        indices=np.array([[0, 1, 2], [0, 2, 3]], np.uint32), material=material)


def texel_of(position: np.ndarray, x: float):
    """For each pixel's world position on the quad centred at x: (row, column) of its logical texel
    (row 0 = the image's top row) and whether its bilinear footprint lies inside that block."""
    u = (position[..., 0] - x + 1.0) / 2.0
    v = (position[..., 1] + 1.0) / 2.0
    tx, ty = u * SIDE, (1.0 - v) * SIDE  # texel coordinates, the image's row 0 at the top (v = 1)
    inside = np.ones(u.shape, bool)
    for t in (tx, ty):
        within = t - np.floor(t / BLOCK) * BLOCK
        inside &= (within > 0.75) & (within < BLOCK - 0.75)
    inside &= (u > 0) & (u < 1) & (v > 0) & (v < 1)
    row = np.clip((ty // BLOCK).astype(int), 0, LOGICAL - 1)
    col = np.clip((tx // BLOCK).astype(int), 0, LOGICAL - 1)
    return row, col, inside


def render(ctx, scene, size, aovs, **options):
    options.setdefault("ssr", SSR_OFF)
    renderer = Renderer(ctx, scene, size, **options)
    try:
        renderer.render(renderer.camera())
        return {name: renderer.aov(name).astype(np.float64) for name in aovs}
    finally:
        renderer.release()


# ----------------------------------------------------------------------------- emission

QUADS_X = (-2.25, 0.0, 2.25, 4.5)
WIDE_VIEW = View("front", (1.125, 0.0, 7.0), (1.125, 0.0, 0.0), fov=20.0)


def test_emissive_quads_radiance_in_lit_and_the_emission_aov(gl_context):
    """No light, no environment, no ambient: ``lit`` is the emission alone, factor × strength ×
    sRGB-decoded texel per texel (factor and map; map alone; factor alone; none)."""
    rng = np.random.default_rng(20)
    logical = rng.integers(0, 256, size=(LOGICAL, LOGICAL, 4), dtype=np.uint8)
    logical[..., 3] = 255
    factor, strength = (0.9, 0.4, 0.15), 3.5
    materials = {
        "both": Material("both", (0.5, 0.5, 0.5), emissive=factor, emissive_strength=strength, emissive_map="glow"),
        "map": Material("map", (0.5, 0.5, 0.5), emissive=(1.0, 1.0, 1.0), emissive_map="glow"),
        "factor": Material("factor", (0.5, 0.5, 0.5), emissive=factor, emissive_strength=strength),
        "none": Material("none", (0.5, 0.5, 0.5)),
    }
    scene = Scene("emissive", meshes=[quad(name, name, x) for name, x in zip(materials, QUADS_X)],
                  materials=materials, textures={"glow": blocky(logical)}, views=[WIDE_VIEW])
    out = render(gl_context, scene, (360, 80), ["lit", "emission", "beauty", "position"], ambient=(0.0, 0.0, 0.0))
    decoded = srgb_to_linear(logical[..., :3])
    expected_of = {"both": np.asarray(factor) * strength * decoded, "map": decoded,
                   "factor": np.broadcast_to(np.asarray(factor) * strength, decoded.shape),
                   "none": np.zeros_like(decoded)}
    covered = out["position"][..., 3] > 0.5
    np.testing.assert_array_equal(out["emission"][~covered], 0.0)  # (lit's background is the skybox's)
    # SSR off, no environment: the composite leaves lit as it is
    np.testing.assert_allclose(out["beauty"][..., :3], out["lit"], rtol=1e-6, atol=0.0)
    print()
    for name, x in zip(materials, QUADS_X):
        row, col, inside = texel_of(out["position"], x)
        on_quad = covered & (np.abs(out["position"][..., 0] - x) < 1.0)
        sel = on_quad & inside
        assert sel.sum() >= 16 * 9, (name, sel.sum())  # every logical texel seen by several pixels
        assert len({(r, c) for r, c in zip(row[sel], col[sel])}) == LOGICAL * LOGICAL
        expected = expected_of[name][row[sel], col[sel]]
        for aov in ("lit", "emission"):
            got = out[aov][sel]
            err = np.abs(got - expected).max()
            print(f"[emission] {name}: {aov} max |error| {err:.2e} over {sel.sum()} px "
                  f"(expected up to {expected.max():.3f})")
            np.testing.assert_allclose(got, expected, rtol=2.5 * FLOAT16_EPS, atol=1e-7)
        np.testing.assert_array_equal(out["lit"][sel], out["emission"][sel])  # nothing but emission in lit


def test_emission_is_added_to_the_lighting_not_shadowed_or_lit(gl_context):
    """With a light and an environment, lit(emissive) − lit(same material without emission) is the
    emission exactly (to float32 rounding): it is neither lit, occluded nor shadowed."""
    logical = np.full((LOGICAL, LOGICAL, 4), 255, np.uint8)
    logical[..., :3] = np.random.default_rng(7).integers(0, 256, size=(LOGICAL, LOGICAL, 3))
    light = Light("key", position=(0.0, 0.5, 3.0), intensity=20.0, shadow="none")
    occlusion = blocky(np.full((LOGICAL, LOGICAL, 4), 40, np.uint8))  # occlusion does not touch emission
    outs = []
    for emissive in ((0.0, 0.0, 0.0), (0.25, 0.5, 1.0)):
        material = Material("m", (0.6, 0.5, 0.4), metallic=0.2, roughness=0.4, emissive=emissive,
                            emissive_strength=2.0, emissive_map="glow", occlusion_map="ao")
        scene = Scene("one", meshes=[quad("q", "m", 0.0)], materials={"m": material},
                      textures={"glow": blocky(logical), "ao": occlusion}, lights=[light],
                      views=[View("front", (0.0, 0.0, 4.0), (0.0, 0.0, 0.0), fov=40.0)],
                      environment=P.constant_environment(0.5))
        outs.append(render(gl_context, scene, (64, 64), ["lit", "emission", "position"]))
    covered = outs[0]["position"][..., 3] > 0.5
    difference = outs[1]["lit"] - outs[0]["lit"]
    np.testing.assert_array_equal(outs[0]["emission"], 0.0)
    np.testing.assert_allclose(difference[covered], outs[1]["emission"][covered], rtol=1e-5, atol=1e-6)
    assert outs[1]["emission"][covered].max() > 0.5


# ----------------------------------------------------------------------------- occlusion

OCCLUSION_STRENGTH = 0.6
ENV_RADIANCE = (0.6, 0.7, 0.8)


def _occlusion_scene(with_map: bool, light_on: bool, environment: bool, ao: np.ndarray) -> Scene:
    material = Material("m", (0.7, 0.5, 0.3), metallic=0.3, roughness=0.5,
                        occlusion_strength=OCCLUSION_STRENGTH, occlusion_map="ao" if with_map else None)
    lights = [Light("key", position=(0.4, 0.6, 2.5), intensity=20.0, shadow="none")] if light_on else []
    return Scene("occluded", meshes=[quad("q", "m", 0.0)], materials={"m": material},
                 textures={"ao": blocky(ao)}, lights=lights,
                 views=[View("front", (0.0, 0.0, 3.2), (0.0, 0.0, 0.0), fov=40.0)],
                 environment=P.constant_environment(ENV_RADIANCE) if environment else None)


@pytest.mark.parametrize("ibl_specular", [IBLSpecularSettings(), IBLSpecularSettings(specular="importance",
                                                                                      samples=16)],
                         ids=lambda s: s.specular)
def test_occlusion_scales_the_image_based_light_and_not_the_point_light(gl_context, ibl_specular):
    """Per texel: the IBL part of lit (light off) is (1 + s (R − 1)) × the unoccluded one; the point
    light's part (light on − light off) is the same with and without the map; with the light alone
    (no environment, no ambient) the map changes nothing. SSR on, its rays all missing (the quad
    faces the camera): beauty is still lit, the cube fallback does not brighten occluded texels."""
    rng = np.random.default_rng(3)
    ao = np.full((LOGICAL, LOGICAL, 4), 255, np.uint8)
    ao[..., 0] = rng.integers(0, 256, size=(LOGICAL, LOGICAL))
    ao[..., 1:3] = rng.integers(0, 256, size=(LOGICAL, LOGICAL, 2))  # only R counts
    ao[0, 0, 0], ao[0, 1, 0] = 0, 255
    size = (96, 96)
    aovs = ["lit", "beauty", "env_specular", "position"]
    ssr = SSRSettings(enabled=True)
    runs = {(m, l): render(gl_context, _occlusion_scene(m, l, True, ao), size, aovs, ssr=ssr,
                           ibl_specular=ibl_specular)
            for m in (True, False) for l in (True, False)}
    direct_only = {m: render(gl_context, _occlusion_scene(m, True, False, ao), size, ["lit"],
                             ambient=(0.0, 0.0, 0.0)) for m in (True, False)}
    position = runs[(True, True)]["position"]
    row, col, inside = texel_of(position, 0.0)
    sel = (position[..., 3] > 0.5) & inside
    assert len({(r, c) for r, c in zip(row[sel], col[sel])}) == LOGICAL * LOGICAL

    occlusion = 1.0 + OCCLUSION_STRENGTH * (ao[..., 0] / 255.0 - 1.0)  # the glTF formula
    stored = np.round(occlusion * 255.0) / 255.0  # the G-buffer's 8 bits (strength 0.6: never a tie)
    expected = stored[row[sel], col[sel]][:, None]
    ibl_occluded, ibl_open = runs[(True, False)]["lit"][sel], runs[(False, False)]["lit"][sel]
    assert ibl_open.min() > 0.05
    err = np.abs(ibl_occluded - expected * ibl_open).max()
    print(f"\n[occlusion, {ibl_specular.specular}] IBL: max |occluded − occlusion × open| {err:.2e} "
          f"(occlusion {stored.min():.3f} … {stored.max():.3f}; 8-bit step {1 / 255:.4f})")
    np.testing.assert_allclose(ibl_occluded, expected * ibl_open, rtol=1e-5, atol=1e-7)
    # env_specular is occluded as lit is (the composite replaces exactly what lit holds)
    np.testing.assert_allclose(runs[(True, False)]["env_specular"][sel],
                               expected * runs[(False, False)]["env_specular"][sel], rtol=1e-5, atol=1e-7)

    light_occluded = runs[(True, True)]["lit"][sel] - ibl_occluded
    light_open = runs[(False, True)]["lit"][sel] - ibl_open
    assert light_open.min() > 0.05  # the light contributes visibly
    print(f"[occlusion, {ibl_specular.specular}] point light: max |with map − without| "
          f"{np.abs(light_occluded - light_open).max():.2e} (light part up to {light_open.max():.3f})")
    np.testing.assert_allclose(light_occluded, light_open, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(direct_only[True]["lit"], direct_only[False]["lit"])

    for key, out in runs.items():  # SSR misses everywhere: the reflection is the cube, beauty is lit
        np.testing.assert_allclose(out["beauty"][..., :3][sel], out["lit"][sel], rtol=1e-5, atol=1e-6,
                                   err_msg=str(key))


# ----------------------------------------------------------------------------- from a glTF file

def _emissive_glb(folder, emissive_pixels: np.ndarray, ao_pixels: np.ndarray):
    """A glTF quad (z = 0, facing +Z, 2 × 2 m) with emissiveFactor, KHR_materials_emissive_strength, an
    emissiveTexture and an occlusionTexture, and a camera 4 m in front of it."""
    from tests.test_gltf import Builder, png_bytes, write_glb

    b = Builder()
    positions = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    uvs = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)  # glTF: v down the image
    prim = {"attributes": {"POSITION": b.accessor(positions, "VEC3"), "TEXCOORD_0": b.accessor(uvs, "VEC2")},
            "indices": b.accessor(np.array([0, 1, 2, 0, 2, 3], np.uint16), "SCALAR"), "material": 0}
    emissive_view, ao_view = b.view(png_bytes(emissive_pixels)), b.view(png_bytes(ao_pixels))
    doc = {
        "asset": {"version": "2.0"},
        "extensionsUsed": ["KHR_materials_emissive_strength"],
        "scene": 0, "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"name": "Sign", "mesh": 0}, {"name": "Cam", "translation": [0.0, 0.0, 4.0], "camera": 0}],
        "meshes": [{"primitives": [prim]}],
        "materials": [{"name": "Neon", "emissiveFactor": [0.5, 1.0, 0.25],
                       "emissiveTexture": {"index": 0}, "occlusionTexture": {"index": 1, "strength": 0.5},
                       "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 6.0}}}],
        "textures": [{"source": 0}, {"source": 1}],
        "images": [{"bufferView": emissive_view, "mimeType": "image/png"},
                   {"bufferView": ao_view, "mimeType": "image/png"}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.7, "znear": 0.1}}],
        "accessors": b.accessors, "bufferViews": b.views, "buffers": [{"byteLength": len(b.blob)}],
    }
    return write_glb(folder / "sign.glb", doc, bytes(b.blob))


def test_gltf_emissive_sign_bakes_renders_and_bakes_byte_identically(gl_context, tmp_path):
    """glTF → pack → frame: the emission AOV is emissiveFactor × emissiveStrength × the sRGB-decoded
    texel; the occlusion map reaches the G-buffer; two bakes give the same bytes."""
    from bake.pipeline import Progress, bake
    from runtime.pack import open_pack
    from runtime.scene import load_scene

    rng = np.random.default_rng(11)
    logical = rng.integers(0, 256, size=(LOGICAL, LOGICAL, 4), dtype=np.uint8)
    logical[..., 3] = 255
    ao_logical = logical.copy()
    ao_logical[..., 0] = rng.integers(0, 256, size=(LOGICAL, LOGICAL))
    folder = tmp_path / "src"
    folder.mkdir()
    path = _emissive_glb(folder, blocky(logical), blocky(ao_logical))
    packs = [bake(path, tmp_path / f"out{k}", use_cache=False, progress=Progress(quiet=True)).pack for k in (0, 1)]
    assert packs[0].read_bytes() == packs[1].read_bytes()
    with open_pack(packs[0]) as pack:
        scene = load_scene(pack)
        material = scene.materials["Neon"]
        assert (material.emissive, material.emissive_strength, material.occlusion_strength) == \
            ((0.5, 1.0, 0.25), 6.0, 0.5)
        np.testing.assert_array_equal(scene.textures[material.emissive_map], blocky(logical))
        renderer = Renderer(gl_context, scene, (64, 64), ssr=SSR_OFF, ambient=(0.0, 0.0, 0.0))
        try:
            renderer.render(renderer.camera())
            emission = renderer.aov("emission").astype(np.float64)
            position = renderer.aov("position").astype(np.float64)
            gbuffer_material = renderer.pass_named("gbuffer").read("material")
        finally:
            renderer.release()
    row, col, inside = texel_of(position, 0.0)
    sel = (position[..., 3] > 0.5) & inside
    assert len({(r, c) for r, c in zip(row[sel], col[sel])}) == LOGICAL * LOGICAL
    expected = np.array([0.5, 1.0, 0.25]) * 6.0 * srgb_to_linear(logical[..., :3])[row[sel], col[sel]]
    np.testing.assert_allclose(emission[sel], expected, rtol=2.5 * FLOAT16_EPS, atol=1e-7)
    # strength 0.5 puts half the texels on a tie between two 8-bit codes: either is the nearest
    occlusion = (1.0 + 0.5 * (ao_logical[..., 0] / 255.0 - 1.0)) * 255.0
    stored = gbuffer_material[..., 2][sel].astype(np.float64)
    assert np.abs(stored - occlusion[row[sel], col[sel]]).max() <= 0.5 + 1e-4


# ----------------------------------------------------------------------------- the manifest

def test_manifest_emission_and_occlusion_keys(small_scene, edit_manifest, tmp_path):
    """``emissive``, ``emissive_strength``, ``emissive_map``, ``occlusion_map`` and ``occlusion_strength``
    in ``[materials.*]`` reach the pack's material record; a value out of range is one error line."""
    from bake.manifest import ManifestError, load_manifest
    from bake.pipeline import Progress, bake
    from runtime.pack import open_pack
    from runtime.scene import load_scene

    keys = ('emissive = [0.5, 0.25, 1.0]\nemissive_strength = 8.0\nemissive_map = "textures/checker.png"\n'
            'occlusion_map = "textures/checker.png"\nocclusion_strength = 0.25\n')
    edit_manifest(small_scene, ("roughness = 0.7\n", "roughness = 0.7\n" + keys))
    report = bake(small_scene, tmp_path / "out", progress=Progress(quiet=True))
    with open_pack(report.pack) as pack:
        record = pack.json("scene")["materials"]["grey"]
        assert (record["emissive"], record["emissive_strength"], record["occlusion_strength"]) == \
            ([0.5, 0.25, 1.0], 8.0, 0.25)
        assert record["emissive_map"] == "texture/grey/emissive_map"
        assert record["occlusion_map"] == "texture/grey/occlusion_map"
        assert set(pack.json("scene")["materials"]["checker"]) == {"base_color", "metallic", "roughness",
                                                                    "base_color_map"}
        grey = load_scene(pack).materials["grey"]
        assert grey.emission_scale == (4.0, 2.0, 8.0)
    for old, new, expected in (("emissive = [0.5, 0.25, 1.0]", "emissive = [1.5, 0.25, 1.0]",
                                "materials.grey.emissive: components must be in [0, 1]"),
                               ("occlusion_strength = 0.25", "occlusion_strength = 2.0",
                                "materials.grey.occlusion_strength: must be ≤ 1"),
                               ("emissive_strength = 8.0", "emissive_strength = -1.0",
                                "materials.grey.emissive_strength: must be ≥ 0")):
        edit_manifest(small_scene, (old, new))
        with pytest.raises(ManifestError) as info:
            load_manifest(small_scene)
        assert expected in str(info.value) and "\n" not in str(info.value), str(info.value)
        edit_manifest(small_scene, (new, old))
