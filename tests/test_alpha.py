"""Alpha: MASK cut-outs in the G-buffer and in the map / pcss / izb shadows, BLEND's dithered coverage.

References: the G-buffer's hole is checked against the alpha test evaluated at
each pixel's uv by intersecting the eye ray with the quad's plane (analytic),
the shadows against Embree rays that pass through the cut-out points
(tests/support/raytrace.py ``alpha_tested_visibility``), with the alpha looked
up as the runtime samples it (level 0, bilinear, repeat: ``bilinear_alpha``).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from runtime.scene import Caster, Light, Material, RenderMesh, View
from tests.support import raytrace
from tests.support import sv_scenes as S

SIZE = (192, 128)
QUAD_Y = 1.0
HALF = 0.8  # the quad spans x, z in [-HALF, HALF] at y = QUAD_Y, uv = ((x + HALF), (z + HALF)) / (2 HALF)
CUTOFF = 0.5
EYE = (1.2, 3.4, 3.0)


def checker(cells: int = 8, texels: int = 2) -> np.ndarray:
    """(H, W, 4) uint8: white, alpha 255 / 0 in a checkerboard of ``cells`` × ``cells`` (each
    ``texels`` texels wide), and a round hole (alpha 0) in the middle."""
    n = cells * texels
    j, i = np.mgrid[0:n, 0:n]
    alpha = np.where(((i // texels) + (j // texels)) % 2 == 0, 255, 0)
    r = np.hypot(i + 0.5 - n / 2, j + 0.5 - n / 2)
    alpha = np.where(r < n / 5, 0, np.where(r < n / 3.2, 255, alpha))
    image = np.full((n, n, 4), 255, np.uint8)
    image[..., 3] = alpha
    return image


def quad_mesh(material: str = "cutout") -> RenderMesh:
    """Two triangles facing +Y, split into 4 × 4 cells (uvs linear in x, z)."""
    k = 5
    s = np.linspace(-HALF, HALF, k)
    x, z = np.meshgrid(s, s)
    pos = np.stack([x.ravel(), np.full(k * k, QUAD_Y), z.ravel()], 1).astype(np.float32)
    uv = np.stack([(x.ravel() + HALF) / (2 * HALF), (z.ravel() + HALF) / (2 * HALF)], 1).astype(np.float32)
    faces = []
    for r in range(k - 1):
        for c in range(k - 1):
            a, b, d, e = r * k + c, r * k + c + 1, (r + 1) * k + c, (r + 1) * k + c + 1
            faces += [(a, d, b), (b, d, e)]  # counter-clockwise seen from +Y
    n = len(pos)
    return RenderMesh("quad", pos, np.tile([0.0, 1.0, 0.0], (n, 1)).astype(np.float32),
                      np.tile([1.0, 0.0, 0.0, 1.0], (n, 1)).astype(np.float32), uv,
                      np.asarray(faces, np.uint32), material)


def alpha_scene(material: Material, light: Light, image: np.ndarray):
    quad = quad_mesh(material.name)
    caster = S.caster_from_trimesh(trimesh.Trimesh(quad.positions, quad.indices, process=False), "quad")
    caster = Caster(caster.name, caster.positions, caster.adjacency, caster.center, caster.open_edges, object="quad")
    floor = S.render_mesh_from_trimesh(S.ground(8.0, 0.0, 4), "ground")
    scene = S.Scene(name="alpha", meshes=[floor, quad],
                    materials={"grey": Material("grey"), material.name: material},
                    textures={"checker": image}, casters=[caster], full_casters=[caster], lights=[light],
                    views=[View("main", EYE, (0.0, 0.3, 0.0), fov=55.0)])
    return scene, quad


def cut(image: np.ndarray, cutoff: float = CUTOFF, factor: float = 1.0):
    return lambda uv: factor * raytrace.bilinear_alpha(image, uv) < cutoff


def plane_uv(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """uvs (N, 2) where the eye rays to ``points`` cross the quad's plane, and (N,) whether inside the quad."""
    eye = np.asarray(EYE, np.float64)
    d = points - eye
    t = (QUAD_Y - eye[1]) / d[:, 1]
    hit = eye + t[:, None] * d
    inside = (t > 0) & (t < 1) & (np.abs(hit[:, 0]) < HALF) & (np.abs(hit[:, 2]) < HALF)
    return np.stack([(hit[:, 0] + HALF) / (2 * HALF), (hit[:, 2] + HALF) / (2 * HALF)], 1), inside


def mask_material(**fields) -> Material:
    return Material("cutout", base_color=(0.9, 0.9, 0.9), base_color_map="checker", alpha_mode="MASK",
                    alpha_cutoff=CUTOFF, **fields)


def test_mask_hole_in_gbuffer_matches_alpha_test(ctx):
    image = checker()
    scene, _ = alpha_scene(mask_material(), Light("key", position=(0.3, 3.0, 0.2), shadow="map"), image)
    out = S.render_shadows(ctx, scene, {"key": "map"}, size=SIZE)
    try:
        position = out["position"]
    finally:
        out["release"]()
    covered = position[..., 3] > 0.5
    p = position[covered][:, :3].astype(np.float64)
    on_quad = np.abs(p[:, 1] - QUAD_Y) < 1e-3
    # A pixel shows the quad only where the test keeps it; a floor pixel's eye ray crosses the quad
    # only where the test cuts it out.
    quad_uv = (p[on_quad][:, [0, 2]] + HALF) / (2 * HALF)
    alpha_quad = raytrace.bilinear_alpha(image, quad_uv)
    floor_uv, crosses = plane_uv(p[~on_quad])
    alpha_floor = raytrace.bilinear_alpha(image, floor_uv[crosses])
    assert on_quad.sum() > 500 and crosses.sum() > 300, (on_quad.sum(), crosses.sum())  # both sides of the test are exercised
    assert np.all(alpha_quad >= CUTOFF)  # no kept fragment below the cut-off
    # floor pixels seen through the quad: all cut out (1e-3: float noise of the pixel's ray at a texel edge)
    assert np.all(alpha_floor < CUTOFF + 1e-3), np.sort(alpha_floor)[-5:]


@pytest.mark.parametrize("method", ["map", "izb", "pcss"])
@pytest.mark.parametrize("light", [
    Light("key", position=(0.3, 3.0, 0.2)),
    Light("key", type="directional", direction=(-0.25, -1.0, -0.15)),
    Light("key", type="spot", position=(0.3, 3.0, 0.2), direction=(0.0, -1.0, 0.0), outer_cone=50.0),
], ids=["point", "directional", "spot"])
def test_mask_shadow_matches_embree(ctx, method, light):
    image = checker()
    scene, quad = alpha_scene(mask_material(), light, image)
    params = {"map": {"pcf_radius": 0.0, "taps": 1, "resolution": 1024},
              "pcss": {"resolution": 1024}, "izb": {}}
    out = S.render_shadows(ctx, scene, {"key": method}, size=SIZE, params=params)
    try:
        position, vis = out["position"], out["visibility:key"]
        bias = out["bias"]
    finally:
        out["release"]()
    covered = position[..., 3] > 0.5
    receiver = covered & (np.abs(position[..., 1]) < 1e-3)  # the floor (the quad shadows only it)
    ref = raytrace.alpha_tested_visibility(position, [], [(quad.positions, quad.uvs, quad.indices, cut(image))],
                                           light.homogeneous(), eps=bias)
    assert (ref[receiver] < 0.5).sum() > 300 and (ref[receiver] > 0.5).sum() > 300
    if method == "pcss":  # soft: the mask follows the reference away from the edges (a point light: thin penumbrae)
        near = raytrace.dilate(raytrace.boundary(ref, receiver), 3)
        far = receiver & ~near
        assert np.mean(np.abs(vis[far] - ref[far]) > 0.5) < 0.002
        return
    figures = raytrace.compare_hard(vis, ref, receiver)
    # measured: izb 0 mismatches; map (1 tap) about 22 (0.12 %), all within a pixel of an edge
    assert figures["mismatches_far_from_boundary"] == 0, figures
    assert figures["mismatch_fraction"] < (0.0005 if method == "izb" else 0.005), figures
    # the opaque quad's reference differs: the cut-out is really in the render, not a coincidence
    solid = raytrace.alpha_tested_visibility(position, [], [(quad.positions, quad.uvs, quad.indices,
                                                             lambda uv: np.zeros(len(uv), bool))],
                                             light.homogeneous(), eps=bias)
    assert np.sum((solid[receiver] > 0.5) != (vis[receiver] > 0.5)) > 200


# --- Import: glTF alphaMode / alphaCutoff, the manifest's keys, the default shadow method ----------------------


def _masked_glb(tmp_path, cutoff=0.25, alpha=0.75):
    from tests.test_gltf import scene_document, write_glb

    folder = tmp_path / "src"
    folder.mkdir()
    doc, blob = scene_document(folder)
    painted = doc["materials"][0]  # the box's material (the box casts by default: closed)
    painted["alphaMode"] = "MASK"
    if cutoff is not None:
        painted["alphaCutoff"] = cutoff
    painted["pbrMetallicRoughness"]["baseColorFactor"][3] = alpha
    return write_glb(folder / "model.glb", doc, blob)


def test_gltf_mask_imported_and_lights_default_to_map(tmp_path):
    from bake.manifest import load_manifest

    glb = _masked_glb(tmp_path)
    manifest = load_manifest(glb)
    painted = manifest.materials["Painted"].material
    assert (painted.alpha_mode, painted.alpha_cutoff, painted.base_alpha) == ("MASK", 0.25, 0.75)
    assert painted.record()["alpha_mode"] == "MASK" and "alpha_mode" not in manifest.materials["Floor"].material.record()
    # the box is an alpha-tested caster: every light whose method the file does not give gets `map`
    assert {o.name: o.caster is not None for o in manifest.objects}["Box"]
    assert [light.shadow for light in manifest.lights] == ["map", "map", "map"]
    assert not any("alpha-tested" in w for w in manifest.warnings)
    # a manifest that asks for a volume method: kept, with one warning line naming it
    (glb.parent / "scene.toml").write_text('scene = "model.glb"\n[shadows]\nKey = "volume"\nSpot = "izb"\n'
                                           '[[lights]]\nname = "fill"\nposition = [0.0, 5.0, 0.0]\nshadow = "soft"\n'
                                           '[[lights]]\nname = "rim"\nposition = [0.0, 5.0, 1.0]\n')
    manifest = load_manifest(glb.parent)
    assert [(l.name, l.shadow) for l in manifest.lights] == [("Key", "volume"), ("Spot", "izb"), ("Sun", "map"),
                                                               ("fill", "soft"), ("rim", "map")]
    lines = [w for w in manifest.warnings if "alpha-tested" in w]
    assert len(lines) == 1 and "Key (volume)" in lines[0] and "fill (soft)" in lines[0] and "Spot" not in lines[0]


def test_gltf_mask_default_cutoff_and_bad_cutoff(tmp_path):
    from bake.gltf import GltfError, import_gltf
    from tests.test_gltf import scene_document, write_glb

    scene = import_gltf(_masked_glb(tmp_path, cutoff=None))
    assert scene.materials["Painted"].material.alpha_cutoff == 0.5  # glTF's default
    doc, blob = scene_document(tmp_path)
    doc["materials"][0].update(alphaMode="MASK", alphaCutoff=-1.0)
    with pytest.raises(GltfError) as err:
        import_gltf(write_glb(tmp_path / "bad.glb", doc, blob))
    message = str(err.value)
    assert "\n" not in message and "bad.glb" in message and "materials[0].alphaCutoff" in message


def test_manifest_material_alpha_keys(tmp_path):
    from bake.manifest import ManifestError, load_manifest

    (tmp_path / "scene.toml").write_text('[scene]\nname = "s"\n[materials.leaf]\nalpha_mode = "MASK"\n'
                                         'alpha_cutoff = 0.3\nbase_alpha = 0.9\n')
    leaf = load_manifest(tmp_path).materials["leaf"].material
    assert (leaf.alpha_mode, leaf.alpha_cutoff, leaf.base_alpha) == ("MASK", 0.3, 0.9)
    assert Material.from_record("leaf", leaf.record()) == leaf
    (tmp_path / "scene.toml").write_text('[scene]\nname = "s"\n[materials.leaf]\nalpha_mode = "mask"\n')
    with pytest.raises(ManifestError, match=r"materials\.leaf\.alpha_mode: must be one of OPAQUE, MASK, BLEND"):
        load_manifest(tmp_path)


# --- BLEND: dithered coverage, measured against the composite of the two layers rendered alone ----------------


@pytest.mark.parametrize("alpha", [0.5, 0.3])
def test_blend_matches_alpha_composite_over_4x4_blocks(ctx, alpha):
    """Over every aligned 4×4 block inside a BLEND quad, the mean of ``lit`` is q·C_quad + (1 − q)·C_background
    (each computed from a render of that layer alone), q = the covered fraction, α rounded to sixteenths;
    and every pixel is exactly one of the two layers."""
    import dataclasses

    from penumbra_core.render_settings import SSRSettings
    from runtime.renderer import Renderer

    size = (128, 96)
    light = Light("key", position=(0.5, 3.0, 0.5), shadow="none", intensity=20.0)
    quad = Material("glass", base_color=(0.9, 0.2, 0.1), alpha_mode="BLEND", base_alpha=alpha)
    scene, _ = alpha_scene(quad, light, checker())
    scene = dataclasses.replace(scene, casters=[], full_casters=[],
                                views=[View("down", (0.0, 4.0, 0.01), (0.0, 0.0, 0.0), fov=30.0)])

    def lit(s):
        renderer = Renderer(ctx, s, size, ssr=SSRSettings(enabled=False), bloom=0.0)
        try:
            renderer.render(renderer.camera())
            return renderer.aov("lit")[..., :3].astype(np.float64), renderer.aov("position")
        finally:
            renderer.release()

    blended, position = lit(scene)
    alone, alone_position = lit(dataclasses.replace(scene, materials={
        **scene.materials, "glass": dataclasses.replace(quad, alpha_mode="OPAQUE")}))
    background, _ = lit(dataclasses.replace(scene, meshes=[m for m in scene.meshes if m.name != "quad"]))
    on_quad = np.abs(alone_position[..., 1] - QUAD_Y) < 1e-3
    h, w = size[1], size[0]
    blocks = lambda a: a.reshape(h // 4, 4, w // 4, 4, *a.shape[2:])
    inside = blocks(on_quad).all(axis=(1, 3))
    assert inside.sum() >= 20
    q = sum((k + 0.5) / 16 < alpha for k in range(16)) / 16
    kept = blocks(np.abs(position[..., 1] - QUAD_Y) < 1e-3)
    np.testing.assert_array_equal(kept.mean(axis=(1, 3))[inside], q)
    # each pixel is the quad's or the background's own value
    is_quad = np.abs(position[..., 1] - QUAD_Y) < 1e-3
    np.testing.assert_allclose(blended[is_quad], alone[is_quad], rtol=1e-3, atol=1e-5)
    np.testing.assert_allclose(blended[~is_quad], background[~is_quad], rtol=1e-3, atol=1e-5)
    # the block means are the composite
    expect = q * blocks(alone).mean(axis=(1, 3)) + (1 - q) * blocks(background).mean(axis=(1, 3))
    got = blocks(blended).mean(axis=(1, 3))
    error = np.abs(got - expect)[inside] / np.maximum(expect[inside], 1e-6)
    assert error.max() < 0.02, error.max()
    assert abs(q - alpha) <= 1 / 32


def test_a_cut_out_card_casts_by_default_where_a_plain_card_does_not():
    """The default caster rule leaves planar meshes out, except those whose material cuts out: a leaf card's
    shadow is the shape of its alpha (bake/scene_records.py default_caster)."""
    from bake.scene_records import default_caster, is_planar

    card = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    assert is_planar(card)
    assert default_caster(card, faces) is None
    cast = default_caster(card, faces, cut_out=True)
    assert cast is not None and cast.lod_fraction == 1.0
