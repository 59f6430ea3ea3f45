"""PBR lighting, IBL lookups, skybox, bloom and tonemap against numpy references.

Environments are numpy arrays built in tests/support/pbr_env.py (no bake). Figures are
printed (run with ``-s`` to see them). Pictures of the sphere grid go to
``$PENUMBRA_PICTURES`` when that variable names a folder (docs/runtime.md).
"""

from __future__ import annotations

import os
from pathlib import Path

import moderngl
import numpy as np
import pytest

from runtime.camera import Camera
from penumbra_core.render_settings import IBLSpecularSettings, SSRSettings
from runtime.passes.bloom import BloomPass, chain_sizes
from runtime.render import write_aov
from runtime.renderer import Renderer
from runtime.scene import Light, Material, RenderMesh, Scene, View
from tests.support import pbr_env as P

GRID_METALLIC = (0.0, 0.5, 1.0)
GRID_ROUGHNESS = (0.0, 0.35, 0.7, 1.0)
SSR_OFF = SSRSettings(enabled=False)
GRID_VIEW = View("grid", (0.0, 0.0, 9.0), (0.0, 0.0, 0.0), fov=26.0)
#: The environment specular both ways: the split sum, and filtered importance sampling (whose ratio
#: estimator gives exactly L in a uniform environment, so the furnace is as exact).
IBL_SPECULAR = [IBLSpecularSettings(), IBLSpecularSettings(specular="importance", samples=16)]


@pytest.fixture(scope="module")
def lut():
    return P.brdf_lut()


def _render(ctx, scene, size, *, shadows=None, aovs=None, camera=None, ssr=SSR_OFF, **options):
    """Render and read AOVs. Reflections are off: these tests hold the lighting against its own
    formulas, in which no sphere sees another (tests/test_ssr.py covers reflections)."""
    renderer = Renderer(ctx, scene, size, shadows=shadows, ssr=ssr, **options)
    try:
        camera = camera or renderer.camera()
        renderer.render(camera)
        out = {name: renderer.aov(name) for name in (aovs or renderer.aov_names())}
        out["camera"] = camera
        return out
    finally:
        renderer.release()


def _grid_scene(environment, lights=(), base_color=(1.0, 1.0, 1.0), roughness=GRID_ROUGHNESS,
                metallic=GRID_METALLIC) -> Scene:
    meshes, materials = P.sphere_grid(metallic, roughness, base_color)
    return Scene("grid", meshes=meshes, materials=materials, lights=list(lights), views=[GRID_VIEW],
                 environment=environment)


def _shading_inputs(out):
    """Per covered pixel: n (unit), v (unit, to the eye), base colour, metallic, roughness, world position."""
    covered = out["position"][..., 3] > 0.5
    position = out["position"][..., :3].astype(np.float64)[covered]
    n = out["normal"][..., :3].astype(np.float64)[covered]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    v = out["camera"].eye[None, :] - position
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    material = out["material"].astype(np.float64)[covered]
    return covered, dict(position=position, n=n, v=v, base=out["albedo"].astype(np.float64)[covered],
                         metallic=material[:, 0], roughness=material[:, 1])


def _sphere_of(position, meshes):
    centres = np.array([m.positions.astype(np.float64).mean(axis=0) for m in meshes])
    return np.argmin(np.linalg.norm(position[:, None, :] - centres[None], axis=2), axis=1)


# ----------------------------------------------------------------------------- energy conservation

@pytest.mark.parametrize("ibl_specular", IBL_SPECULAR, ids=lambda s: s.specular)
def test_sphere_grid_in_a_white_furnace_conserves_energy(gl_context, lut, ibl_specular):
    """Uniform environment L = 1, no lights: every white sphere, dielectric, metal or in between, at
    every roughness, reflects exactly what it receives: the multiple-scattering lobe returns the energy
    single-scattering GGX loses (F_ms (1 − E) for F0 = 1), the diffuse layer takes the 1 − e the
    specular layers leave. Also against the numpy mirror of the shader, pixel by pixel; the same with
    the importance-sampled specular."""
    roughness = (0.0, 0.2, 0.35, 0.65, 1.0)
    scene = _grid_scene(P.constant_environment(1.0, lut=lut), roughness=roughness)
    out = _render(gl_context, scene, (160, 96), aovs=["beauty", "lit", "position", "normal", "albedo", "material"],
                  ibl_specular=ibl_specular)
    # SSR off: the composite leaves lit alone (to float rounding)
    np.testing.assert_allclose(out["beauty"][..., :3], out["lit"], rtol=1e-5, atol=1e-6)
    covered, s = _shading_inputs(out)
    beauty = out["beauty"][..., :3].astype(np.float64)[covered]
    n_dot_v = np.maximum(np.sum(s["n"] * s["v"], axis=1), P.MIN_N_DOT_V)
    m = s["metallic"]
    a = P.albedos(s["base"], m, P.lut_lookup(lut, n_dot_v, s["roughness"]), P.moments_lookup(lut, s["roughness"]))
    expected = a["fss_ess"] + a["f_ms"] * (1 - a["e_v"])[:, None] + ((1 - m) * (1 - a["e_d"]))[:, None] * s["base"]
    sphere = _sphere_of(s["position"], scene.meshes)
    print()
    for k, mesh in enumerate(scene.meshes):
        sel = sphere == k
        mat = scene.materials[mesh.material]
        assert sel.sum() > 100, mesh.name
        lum = beauty[sel].mean(axis=1)
        err = np.abs(beauty[sel] - expected[sel]).max()
        print(f"[furnace, {ibl_specular.specular}] metallic {mat.metallic:.2f} roughness {mat.roughness:.2f}: reflected mean {lum.mean():.4f} "
              f"min {lum.min():.4f} max {lum.max():.4f}; max |error| vs numpy {err:.5f} ({sel.sum()} px)")
        assert err < 2e-3
        assert 0.999 <= lum.min() and lum.max() <= 1.001  # the 0.98–1.02, met with room to spare


@pytest.mark.parametrize("ibl_specular", IBL_SPECULAR, ids=lambda s: s.specular)
def test_coloured_metals_saturate_in_the_furnace(gl_context, lut, ibl_specular):
    """Gold (F0 = (1, 0.78, 0.34)) in the white furnace: the multiply scattered light is F_avg² E_avg /
    (1 − F_avg (1 − E_avg)) coloured, so at roughness 1 the compensation adds more to red than to blue,
    relatively: the reflected colour is more saturated than the single-scattering (F0 A + B)."""
    gold = (1.0, 0.78, 0.34)
    scene = _grid_scene(P.constant_environment(1.0, lut=lut), base_color=gold, metallic=(1.0,), roughness=(0.2, 1.0))
    scene.views = [View("row", (0.0, 0.0, 9.0), (0.0, 0.0, 0.0), fov=12.0)]
    out = _render(gl_context, scene, (96, 48), aovs=["beauty", "position", "normal", "albedo", "material"],
                  ibl_specular=ibl_specular)
    covered, s = _shading_inputs(out)
    beauty = out["beauty"][..., :3].astype(np.float64)[covered]
    n_dot_v = np.maximum(np.sum(s["n"] * s["v"], axis=1), P.MIN_N_DOT_V)
    ab = P.lut_lookup(lut, n_dot_v, s["roughness"])
    single = np.asarray(gold)[None] * ab[:, :1] + ab[:, 1:]
    rough = s["roughness"] > 0.9
    gain = beauty[rough].mean(axis=0) / single[rough].mean(axis=0)
    sat_single = single[rough].mean(axis=0)[2] / single[rough].mean(axis=0)[0]
    sat = beauty[rough].mean(axis=0)[2] / beauty[rough].mean(axis=0)[0]
    print(f"\n[gold furnace] roughness 1: reflected {np.round(beauty[rough].mean(axis=0), 4)}, single scattering "
          f"{np.round(single[rough].mean(axis=0), 4)}, gain {np.round(gain, 3)}; blue/red {sat_single:.3f} → {sat:.3f}")
    assert gain[0] > gain[1] > gain[2] > 1.0
    assert sat < sat_single
    assert np.all(beauty[rough].mean(axis=0) <= 1.0 + 1e-4)  # the red channel has F0 = 1: exactly 1


def test_specular_mip_follows_the_shared_roughness_mapping(gl_context, lut):
    """Mip m of the specular cube filled with m + 1: a metal (F0 = 1) of roughness r shows
    (1 + lod) (A + B) + F_ms (1 − E) (the compensation reads the irradiance cube, 1 here), the trilinear
    lookup at lod = specular_lookup_lod(r): r (2 − r)(levels − 1) from mip 1's roughness up, the lobe's
    footprint below it (roughness 0.1 sits there)."""
    from penumbra_core.ibl import mip_for_roughness, roughness_for_mip, specular_lookup_lod

    levels = 5
    env = P.constant_environment(1.0, size=16, levels=levels, lut=lut, mip_values=np.arange(1, levels + 1))
    roughness = (0.1, 0.25, 0.5, 0.8)
    scene = _grid_scene(env, metallic=(1.0,), roughness=roughness)
    view = View("row", (0.0, 0.0, 9.0), (0.0, 0.0, 0.0), fov=16.0)
    scene.views = [view]
    out = _render(gl_context, scene, (128, 48), aovs=["beauty", "position", "normal", "albedo", "material"])
    covered, s = _shading_inputs(out)
    beauty = out["beauty"][..., 0].astype(np.float64)[covered]
    n_dot_v = np.maximum(np.sum(s["n"] * s["v"], axis=1), P.MIN_N_DOT_V)
    ab = P.lut_lookup(lut, n_dot_v, s["roughness"])
    e = ab.sum(axis=1)
    moments = P.moments_lookup(lut, s["roughness"])
    a = P.albedos(s["base"], s["metallic"], ab, moments)
    lod = specular_lookup_lod(s["roughness"], levels, 16)
    assert np.any(s["roughness"] < roughness_for_mip(1, levels))
    expected = (1.0 + lod) * e + a["f_ms"][:, 0] * (1 - e)
    relative = np.abs(beauty - expected) / expected
    print(f"\n[specular lod] max relative error {relative.max():.5f} over {covered.sum()} px")
    assert relative.max() < 0.01
    np.testing.assert_allclose(roughness_for_mip(mip_for_roughness(np.linspace(0, 1, 11), levels), levels),
                               np.linspace(0, 1, 11), atol=1e-12)


def test_diffuse_cubes_are_interpolated_linearly_in_roughness(gl_context, lut):
    """Diffuse cube k filled with k + 1 (nodes 0, 0.35, 1), everything else 1: a white dielectric of
    roughness r shows the specular and multiple-scattering terms of a uniform environment plus
    (1 − e_d) × D(r), D the hat-weighted mix of the two nodes around r."""
    nodes = (0.0, 0.35, 1.0)
    env = P.constant_environment(1.0, lut=lut, diffuse_roughness=nodes, diffuse_values=(1.0, 2.0, 3.0))
    roughness = (0.1, 0.35, 0.6, 0.9)
    scene = _grid_scene(env, metallic=(0.0,), roughness=roughness)
    scene.views = [View("row", (0.0, 0.0, 9.0), (0.0, 0.0, 0.0), fov=16.0)]
    out = _render(gl_context, scene, (128, 48), aovs=["beauty", "position", "normal", "albedo", "material"])
    covered, s = _shading_inputs(out)
    beauty = out["beauty"][..., 0].astype(np.float64)[covered]
    n_dot_v = np.maximum(np.sum(s["n"] * s["v"], axis=1), P.MIN_N_DOT_V)
    a = P.albedos(s["base"], s["metallic"], P.lut_lookup(lut, n_dot_v, s["roughness"]),
                  P.moments_lookup(lut, s["roughness"]))
    d = np.interp(s["roughness"], nodes, (1.0, 2.0, 3.0))
    expected = a["fss_ess"][:, 0] + a["f_ms"][:, 0] * (1 - a["e_v"]) + (1 - a["e_d"]) * s["base"][:, 0] * d
    relative = np.abs(beauty - expected) / expected
    print(f"\n[diffuse nodes] max relative error {relative.max():.5f} over {covered.sum()} px")
    assert relative.max() < 0.01
    assert np.ptp(d) > 1.0  # the spheres really sit between different nodes


# ----------------------------------------------------------------------------- point light vs numpy

#: The lights the direct lighting is held to numpy for: a point light; a directional light (irradiance
#: color·intensity, no distance); a spot whose cone's edge (inner 8°, outer 30°) crosses the spheres.
DIRECT_LIGHTS = {
    "point": Light("key", position=(1.5, 2.5, 3.0), color=(1.0, 0.95, 0.9), intensity=20.0, shadow="none"),
    "directional": Light("key", type="directional", direction=(-0.4, -0.6, -0.7), color=(1.0, 0.95, 0.9),
                         intensity=1.5, shadow="none").normalized(),
    "spot": Light("key", type="spot", position=(0.0, 3.0, 1.2), direction=(0.0, -3.0, -1.2), inner_cone=8.0,
                  outer_cone=30.0, color=(1.0, 0.95, 0.9), intensity=20.0, shadow="none").normalized(),
}


@pytest.mark.parametrize("kind", list(DIRECT_LIGHTS))
def test_direct_light_matches_numpy_brdf(gl_context, kind):
    """Each light type's irradiance through the BRDF, pixel by pixel, against numpy: color · intensity ·
    n·l / d² (point), color · intensity · n·l (directional), the point's times glTF's cone falloff (spot)."""
    from penumbra_core.records import spot_falloff

    materials = {
        "plastic": Material("plastic", (0.9, 0.9, 0.9), metallic=0.0, roughness=0.3),
        "gold": Material("gold", (1.0, 0.78, 0.34), metallic=1.0, roughness=0.5),
        "mixed": Material("mixed", (0.8, 0.2, 0.2), metallic=0.5, roughness=0.8),
        "glossy": Material("glossy", (0.2, 0.4, 0.9), metallic=0.0, roughness=0.15),
    }
    meshes = [P.sphere_mesh(name, ((k - 1.5) * 1.1, 0.0, 0.0), 0.5, name) for k, name in enumerate(materials)]
    light = DIRECT_LIGHTS[kind]
    scene = Scene("point", meshes=meshes, materials=materials, lights=[light],
                  views=[View("main", (0.0, 0.6, 6.0), (0.0, 0.0, 0.0), fov=45.0)], environment=None)
    out = _render(gl_context, scene, (160, 96), ambient=(0.0, 0.0, 0.0),
                  aovs=["beauty", "position", "normal", "albedo", "material", "visibility:key"])
    assert np.all(out["visibility:key"] == 1.0)
    covered, s = _shading_inputs(out)
    if light.is_directional:
        l = np.broadcast_to(-np.asarray(light.direction, np.float64), s["position"].shape)
        attenuation = np.ones(len(l))
    else:
        to_light = np.asarray(light.position, np.float64) - s["position"]
        d2 = np.sum(to_light**2, axis=1)
        l = to_light / np.sqrt(d2)[:, None]
        attenuation = 1.0 / d2
        if light.is_spot:
            attenuation = attenuation * spot_falloff(-l @ np.asarray(light.direction), light.inner_cone,
                                                     light.outer_cone)
    from runtime.passes.lighting import fallback_lut

    brdf_cos = P.cook_torrance_cos(s["n"], s["v"], l, s["base"], s["metallic"], s["roughness"], fallback_lut())
    expected = brdf_cos * (np.asarray(light.color) * light.intensity)[None, :] * attenuation[:, None]
    beauty = out["beauty"][..., :3].astype(np.float64)[covered]
    lit = expected.max(axis=1) > 1e-3 * expected.max()
    relative = np.abs(beauty[lit] - expected[lit]) / np.maximum(expected[lit], 1e-3 * expected.max())
    dark = np.abs(beauty[~lit]).max() if (~lit).any() else 0.0
    print(f"\n[{kind} light] {lit.sum()} lit px: relative error median {np.median(relative):.2e}, "
          f"99.9% {np.percentile(relative, 99.9):.2e}, max {relative.max():.2e}; unlit max {dark:.2e}; "
          f"peak radiance {expected.max():.3f}")
    assert lit.sum() > (500 if light.is_spot else 1000)
    assert relative.max() < 0.02
    assert dark <= 2e-3 * expected.max()
    if light.is_spot:  # the cone's edge is in the picture: fully lit, falloff and dark pixels
        cos_angle = -l @ np.asarray(light.direction)
        inner, outer = np.cos(np.radians([light.inner_cone, light.outer_cone]))
        counts = [(cos_angle > inner).sum(), ((cos_angle < inner) & (cos_angle > outer)).sum(), (cos_angle < outer).sum()]
        print(f"    inside the inner cone {counts[0]} px, in the falloff {counts[1]}, outside {counts[2]}")
        assert min(counts) > 100
    # The background has no environment and ambient 0 leaves covered pixels to the light alone:
    assert out["beauty"][..., 3][covered].min() == 1.0


# ----------------------------------------------------------------------------- skybox

def _skybox_faces(n: int) -> np.ndarray:
    rows, cols = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    faces = np.empty((6, n, n, 4))
    for f in range(6):
        faces[f, ..., 0] = f + 1.0
        faces[f, ..., 1] = 0.5 + rows / n
        faces[f, ..., 2] = 0.5 + cols / n
        faces[f, ..., 3] = 1.0
    return faces.astype(np.float16)


def test_skybox_shows_the_environment_in_the_view_direction(gl_context, lut):
    n = 16
    env = P.constant_environment(0.0, size=8, levels=4, lut=lut)
    env = type(env)(skybox=_skybox_faces(n), irradiance_sh=env.irradiance_sh, irradiance=env.irradiance,
                    specular=env.specular, brdf_lut=env.brdf_lut)
    sphere = P.sphere_mesh("ball", (2.0, 2.0, 2.0), 0.6, "grey")
    scene = Scene("sky", meshes=[sphere], materials={"grey": Material("grey")}, environment=env,
                  views=[View("a", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), fov=110.0),
                         View("b", (0.0, 0.0, 0.0), (-1.0, -1.0, -1.0), fov=110.0)])
    seen = set()
    errors = []
    for view in scene.views:
        camera = Camera.from_view(view, (96, 96))
        out = _render(gl_context, scene, camera.size, camera=camera, aovs=["beauty", "position"])
        background = out["position"][..., 3] == 0.0
        expected, valid = P.sample_cube_bilinear(env.skybox[..., :3], camera.pixel_rays())
        use = background & valid
        got = out["beauty"][..., :3].astype(np.float64)
        err = np.abs(got[use] - expected[use]) / np.maximum(np.abs(expected[use]), 1.0)
        errors.append(err.max())
        seen |= set(np.unique(np.round(got[use][:, 0])).astype(int).tolist())
        assert np.all(out["beauty"][..., 3][background] == 0.0)
        if view.name == "a":
            assert (~background).sum() > 50  # the sphere is not painted over by the sky
            assert np.all(out["beauty"][..., 0][~background] < 1e-6)  # black env, no lights: black sphere
    print(f"\n[skybox] faces seen {sorted(seen)}; max relative error {max(errors):.2e} (float16 ulp at 1..6: ≤ 1e-3)")
    assert seen == {1, 2, 3, 4, 5, 6}
    assert max(errors) < 2e-3


# ----------------------------------------------------------------------------- bloom

def _bloom_of(ctx, image: np.ndarray, levels: int = 6) -> np.ndarray:
    """Run the bloom pass on (H, W, 3) linear radiance; returns (H, W, 3) float32."""
    h, w = image.shape[:2]
    rgba = np.concatenate([image, np.ones((h, w, 1))], axis=2).astype(np.float32)
    source = ctx.texture((w, h), 4, np.ascontiguousarray(rgba[::-1]).tobytes(), dtype="f4")
    source.filter = (moderngl.NEAREST, moderngl.NEAREST)
    bloom = BloomPass(ctx, {"beauty": source}, levels=levels)
    try:
        bloom.run()
        assert source.filter == (moderngl.NEAREST, moderngl.NEAREST)  # sampled through its own sampler
        return bloom.read()
    finally:
        bloom.release()
        source.release()


def test_bloom_is_an_energy_preserving_symmetric_blur(gl_context):
    size = 128
    image = np.zeros((size, size, 3))
    image[63:65, 63:65] = (100.0, 50.0, 25.0)  # 2x2 spot on the image's centre of symmetry
    bloom = _bloom_of(gl_context, image).astype(np.float64)
    ratio = bloom.sum(axis=(0, 1)) / image.sum(axis=(0, 1))
    asym = max(np.abs(bloom - bloom[::-1]).max(), np.abs(bloom - bloom[:, ::-1]).max(),
               np.abs(bloom - bloom.transpose(1, 0, 2)).max()) / bloom.max()
    r = bloom[64, 64:, 0]  # profile from the centre to the right edge
    print(f"\n[bloom] total bloom / total input per channel {np.round(ratio, 4)}; asymmetry {asym:.2e}; "
          f"peak {bloom.max():.3f} of input 100; profile {np.round(r[[0, 2, 4, 8, 16, 32, 63]], 4)}")
    np.testing.assert_allclose(ratio, 1.0, atol=0.01)
    assert asym < 2e-3
    assert np.all(np.diff(r[1:]) <= 1e-6)  # decreases away from the spot
    assert bloom.max() < 0.25 * 100.0 and r[48] > 0.0  # spread wide, nothing lost to a threshold
    np.testing.assert_allclose(bloom[..., 1] * 2.0, bloom[..., 0], rtol=2e-3, atol=1e-4)  # linear per channel


def test_bloom_of_a_single_pixel_spreads_smoothly_around_it(gl_context):
    size = 128
    image = np.zeros((size, size, 3))
    image[64, 64] = 1000.0
    bloom = _bloom_of(gl_context, image).astype(np.float64)[..., 0]
    ys, xs = np.indices(bloom.shape)
    total = bloom.sum()
    cy, cx = float((ys * bloom).sum() / total), float((xs * bloom).sum() / total)
    sy = float(np.sqrt(((ys - cy) ** 2 * bloom).sum() / total))
    sx = float(np.sqrt(((xs - cx) ** 2 * bloom).sum() / total))
    row, col = bloom[64], bloom[:, 64]
    print(f"\n[bloom single pixel] total ratio {total / 1000.0:.4f}; centroid ({cy:.3f}, {cx:.3f}) for pixel (64, 64); "
          f"spread sigma_y {sy:.2f} px, sigma_x {sx:.2f} px; peak {bloom.max():.2f} of 1000")
    assert abs(total / 1000.0 - 1.0) < 0.005
    np.testing.assert_array_equal(bloom, bloom.T)  # the chain treats x and y alike
    # The mirrored borders pull the widest levels toward the image centre (63.5): at most half a pixel.
    assert 63.5 <= cy <= 64.0 + 1e-3 and 63.5 <= cx <= 64.0 + 1e-3
    assert abs(sx - sy) < 1e-3 * sx and sx > 10.0
    for profile in (row, col):  # smooth: falls off monotonically on both sides of the pixel
        assert np.all(np.diff(profile[64:]) <= 1e-6) and np.all(np.diff(profile[:65]) >= -1e-6)
        # near-symmetric about the pixel (the chain's grid is aligned to even pixels)
        near = np.abs(profile[64 + 1:64 + 33] - profile[64 - 1:64 - 33:-1]) / profile[64]
        assert near.max() < 0.15


def test_bloom_keeps_the_total_at_odd_sizes(gl_context):
    image = np.zeros((96, 160, 3))
    image[40, 70] = 1000.0
    bloom = _bloom_of(gl_context, image).astype(np.float64)[..., 0]
    print(f"\n[bloom 160x96, chain {chain_sizes((160, 96), 6)}] total ratio {bloom.sum() / 1000.0:.4f}")
    assert abs(bloom.sum() / 1000.0 - 1.0) < 0.02


def test_bloom_chain_sizes_stop_at_one_pixel():
    assert chain_sizes((128, 96), 6) == [(64, 48), (32, 24), (16, 12), (8, 6), (4, 3), (2, 1)]
    assert chain_sizes((8, 3), 6) == [(4, 1)]
    assert chain_sizes((1, 1), 6) == []


def test_bloom_leaves_beauty_alone_and_feeds_the_tonemap(gl_context, lut):
    key = Light("key", position=(2.0, 3.0, 4.0), intensity=60.0, shadow="none")
    scene = _grid_scene(P.constant_environment(0.2, lut=lut), lights=[key])
    with_bloom = _render(gl_context, scene, (96, 72), bloom=0.04, aovs=["beauty", "bloom", "ldr"])
    without = _render(gl_context, scene, (96, 72), bloom=0.0, aovs=["beauty", "bloom", "ldr"])
    np.testing.assert_array_equal(with_bloom["beauty"], without["beauty"])
    np.testing.assert_array_equal(with_bloom["bloom"], without["bloom"])
    assert with_bloom["bloom"].shape == (72, 96, 3)
    beauty, bloom = with_bloom["beauty"][..., :3].astype(np.float64), with_bloom["bloom"].astype(np.float64)
    for strength, out in ((0.04, with_bloom), (0.0, without)):
        x = beauty + strength * (bloom - beauty)
        aces = np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)
        srgb = np.where(aces <= 0.0031308, aces * 12.92, 1.055 * aces ** (1 / 2.4) - 0.055)
        diff = np.abs(np.round(srgb * 255.0) - out["ldr"].astype(np.float64))
        assert diff.max() <= 1.0, strength
    assert np.abs(with_bloom["ldr"].astype(int) - without["ldr"].astype(int)).max() >= 2


# ----------------------------------------------------------------------------- G-buffer material maps

def test_gbuffer_decodes_material_maps(gl_context):
    """Base colour sRGB-decoded, metallic-roughness glTF packing (G rough, B metal), tangent-space normal map."""
    quad = RenderMesh(
        "quad", positions=np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32),
        normals=np.tile(np.array([0, 0, 1], np.float32), (4, 1)),
        tangents=np.tile(np.array([1, 0, 0, -1], np.float32), (4, 1)),
        uvs=np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32),
        indices=np.array([[0, 1, 2], [0, 2, 3]], np.uint32), material="mapped")
    flat = lambda rgba: np.tile(np.array(rgba, np.uint8), (4, 4, 1))  # noqa: E731
    m = np.array([0.6, 0.0, 0.8])  # tangent-space normal tilted along the tangent
    normal_texel = np.round((m * 0.5 + 0.5) * 255).astype(int)
    tilted_up = np.round((np.array([0.0, 0.8, 0.6]) * 0.5 + 0.5) * 255).astype(int)
    textures = {"bc": flat([188, 64, 255, 255]), "mr": flat([0, 128, 200, 255]),
                "n": flat([*normal_texel, 255]), "n2": flat([*tilted_up, 255])}
    materials = {"mapped": Material("mapped", (1.0, 0.5, 1.0), metallic=1.0, roughness=0.8, base_color_map="bc",
                                    metallic_roughness_map="mr", normal_map="n")}
    scene = Scene("maps", meshes=[quad], materials=materials, textures=textures,
                  views=[View("front", (0.0, 0.0, 3.0), (0.0, 0.0, 0.0), fov=30.0)])
    out = _render(gl_context, scene, (32, 32), aovs=["albedo", "material", "normal", "position"])
    covered = out["position"][..., 3] > 0.5
    assert covered.all()

    def srgb(c):
        c = c / 255.0
        return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)

    np.testing.assert_allclose(out["albedo"][covered], np.broadcast_to(
        np.array([1.0, 0.5, 1.0]) * srgb(np.array([188, 64, 255])), (covered.sum(), 3)), rtol=2e-3)
    np.testing.assert_allclose(out["material"][covered][:, 0], 200 / 255, atol=1 / 255)   # metallic = 1 × B
    np.testing.assert_allclose(out["material"][covered][:, 1], 0.8 * 128 / 255, atol=1 / 255)  # roughness = 0.8 × G
    decoded = normal_texel / 255.0 * 2 - 1
    decoded[1] = -decoded[1]  # tangent w = −1: the bitangent is −Y
    decoded /= np.linalg.norm(decoded)
    np.testing.assert_allclose(out["normal"][covered][:, :3], np.broadcast_to(decoded, (covered.sum(), 3)), atol=2e-3)
    # Bitangent = cross(n, t) × w: with w = −1 a +Y tangent-space tilt points down (−Y) in the world.
    scene.materials["mapped"] = Material("mapped", normal_map="n2")
    out = _render(gl_context, scene, (32, 32), aovs=["normal"])
    n = out["normal"][16, 16, :3]
    assert n[1] < -0.7 and n[2] > 0.5 and abs(n[0]) < 0.02


# ----------------------------------------------------------------------------- pictures

def test_sphere_grid_pictures(gl_context, lut, tmp_path):
    """The grid in the white furnace and under an analytic sky with a key light: ldr, beauty, bloom."""
    folders = [tmp_path]
    if os.environ.get("PENUMBRA_PICTURES"):
        folders.append(Path(os.environ["PENUMBRA_PICTURES"]))
    key = Light("key", position=(3.0, 4.0, 6.0), color=(1.0, 0.95, 0.85), intensity=80.0, shadow="none")
    shots = {
        "furnace": _grid_scene(P.constant_environment(1.0, lut=lut)),
        "sky": _grid_scene(P.sky_environment(lut=lut), lights=[key], base_color=(0.95, 0.64, 0.54)),
    }
    for label, scene in shots.items():
        out = _render(gl_context, scene, (256, 192), aovs=["beauty", "bloom", "ldr"])
        assert np.isfinite(out["beauty"]).all() and np.isfinite(out["bloom"]).all()
        for folder in folders:
            folder.mkdir(parents=True, exist_ok=True)
            for name in ("ldr", "beauty", "bloom"):
                write_aov(folder, name, out[name], stem=f"grid_{label}_{name}")
    assert (tmp_path / "grid_sky_ldr.png").stat().st_size > 1000
    print(f"\n[pictures] {', '.join(str(f) for f in folders)}")


def test_environment_intensity_scales_ibl_and_skybox_linearly(gl_context, lut):
    import dataclasses

    env = P.constant_environment(1.0, lut=lut)
    frames = {}
    for intensity in (1.0, 0.25):
        scene = _grid_scene(dataclasses.replace(env, intensity=intensity))
        frames[intensity] = _render(gl_context, scene, (96, 72), aovs=["beauty", "position"])
    full, quarter = frames[1.0]["beauty"][..., :3], frames[0.25]["beauty"][..., :3]
    covered = frames[1.0]["position"][..., 3] > 0.5
    assert covered.any() and (~covered).any()  # spheres and sky both in view
    np.testing.assert_allclose(quarter, 0.25 * full, rtol=2e-3, atol=1e-6)


def test_base_colour_maps_filter_in_linear_space(gl_context):
    """A black/white checker seen from far away averages to linear 0.5 (sRGB-space averaging would give 0.21)."""
    repeats = 64.0
    quad = RenderMesh(
        "quad", positions=np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32),
        normals=np.tile(np.array([0, 0, 1], np.float32), (4, 1)),
        tangents=np.tile(np.array([1, 0, 0, 1], np.float32), (4, 1)),
        uvs=np.array([[0, 0], [repeats, 0], [repeats, repeats], [0, repeats]], np.float32),
        indices=np.array([[0, 1, 2], [0, 2, 3]], np.uint32), material="checker")
    checker = (np.indices((8, 8)).sum(axis=0) % 2 * 255).astype(np.uint8)
    texture = np.dstack([checker, checker, checker, np.full_like(checker, 255)])
    scene = Scene("checker", meshes=[quad], textures={"c": texture},
                  materials={"checker": Material("checker", (1.0, 1.0, 1.0), base_color_map="c")},
                  views=[View("front", (0.0, 0.0, 3.0), (0.0, 0.0, 0.0), fov=30.0)])
    out = _render(gl_context, scene, (32, 32), aovs=["albedo", "position"])
    covered = out["position"][..., 3] > 0.5
    assert covered.all()
    np.testing.assert_allclose(out["albedo"][covered].mean(), 0.5, atol=0.02)


def test_the_shipped_fallback_lut_is_the_bakes():
    """runtime/data/brdf_lut_32.npy (the LUT of scenes without an environment) is bake.ibl.brdf_lut(32, 512)."""
    from bake.ibl.lut import brdf_lut
    from runtime.passes.lighting import fallback_lut

    np.testing.assert_array_equal(fallback_lut(), brdf_lut(32, 512))
