"""The lighting held against a Monte-Carlo reference of its own BRDF (tests/support/path_tracer.py).

The reference integrates the documented BRDF exactly over the environment (no split sum, no
prefiltered cube, no LUT); so what differs is only the real-time approximations. This is the
small configuration (2 metallic × 4 roughness, a 64² probe, 512 samples per pixel on every
other pixel); ``python -m scripts.pbr_reference`` runs the full one whose tables are in
docs/runtime.md ("Against a path-traced reference"). Run with ``-s`` to see the tables.
Bounds: what the small configuration measures, plus a margin of about a third (the reference
is seeded, so the figures move only when the lighting does).
"""

from __future__ import annotations

import numpy as np
import pytest

from bake import ibl
from penumbra_core.ibl import texel_solid_angles
from penumbra_core.render_settings import IBLSpecularSettings
from runtime.scene import Light
from tests.support import path_tracer as PT
from tests.support import path_tracer_scenes as S
from tests.support import pbr_env as P
from tests.support import ssr_measure as M

METALLIC = (0.0, 1.0)
ROUGHNESS = (0.05, 0.2, 0.5, 1.0)
LIGHT = Light("key", position=(3.0, 4.0, 8.0), color=(1.0, 0.95, 0.9), intensity=150.0, shadow="none")


# ----------------------------------------------------------------------------- the reference itself

@pytest.mark.parametrize("metallic", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("roughness", [0.05, 0.5, 1.0])
def test_reference_brdf_is_white_in_the_furnace(metallic, roughness):
    """The exact BRDF (not the LUT): a white sphere reflects all it receives at every n·v."""
    mat = PT.Material((1.0, 1.0, 1.0), metallic, roughness)
    for mu in (0.05, 0.3, 1.0):
        albedo = PT.directional_albedo("v2", mat, mu, samples=100_000)
        assert np.all(np.abs(albedo - 1.0) < 0.01), (mu, albedo)


def test_reference_reproduces_the_old_models_excess_energy():
    """The model before issue 10 (diffuse × (1 − F(v·h))) reflected 1.55 at n·v = 0.1, roughness 0.05."""
    albedo = PT.directional_albedo("v1", PT.Material((1.0, 1.0, 1.0), 0.0, 0.05), 0.1, samples=100_000)
    assert 1.50 < albedo[0] < 1.60


def test_reference_integrator_in_a_constant_environment_gives_the_albedo():
    """MIS over a constant cube: the estimate is the directional albedo × L, within its own error bars."""
    env = PT.Environment(np.full((6, 8, 8, 3), 2.0))
    mat = PT.Material((0.9, 0.6, 0.3), 1.0, 0.5)
    mu = np.array([0.2, 0.6, 0.95])
    n = np.tile([0.0, 0.0, 1.0], (3, 1))
    v = np.stack([np.sqrt(1 - mu * mu), np.zeros(3), mu], axis=1)
    got, err = PT.render_environment(env, mat, n, v, samples=4096)
    for k in range(3):
        expected = 2.0 * PT.directional_albedo("v2", mat, mu[k], samples=200_000)
        assert np.all(np.abs(got[k] - expected) < 4 * err[k] + 0.005), (mu[k], got[k], expected, err[k])


# ----------------------------------------------------------------------------- one BRDF, energy conserving

def _importance_directions(fixed, roughness, count=200_000, seed=3):
    """Directions (K, 3) around the reflection of unit ``fixed`` (n = +Z) and their pdf (K,): the
    reference's mixture of GGX visible normals and the cosine (tests/support/path_tracer.py)."""
    rng = np.random.default_rng(seed)
    alpha = PT.alpha_of(roughness)
    u = rng.random((1, count, 3))
    v = fixed[None]
    h = PT.sample_vndf(v, alpha, u[..., 0], u[..., 1])
    spec = 2 * np.sum(v[:, None] * h, -1, keepdims=True) * h - v[:, None]
    r = np.sqrt(u[..., 0])
    phi = 2 * np.pi * u[..., 1]
    cos = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(0, 1 - u[..., 0]))], -1)
    d = np.where((u[..., 2] < 0.5)[..., None], spec, cos)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    pdf = PT._pdf_brdf(v, d, alpha, 0.5)
    return d[0], pdf[0]


@pytest.mark.parametrize("roughness", [0.05, 0.2, 0.5, 1.0])
def test_white_dielectric_never_reflects_more_than_it_receives(roughness):
    """The shader's BRDF (its numpy mirror, LUT lookups included), integrated by importance sampling:
    for a light from any direction the power reflected into all view directions, and for any view
    direction the albedo over all light directions, are ≤ 1 (and ≈ 1: nothing is lost either)."""
    lut = ibl.brdf_lut(64, 512)
    n = np.array([0.0, 0.0, 1.0])
    white = np.ones(3)
    most, least = 0.0, 2.0
    for mu in (0.02, 0.1, 0.3, 0.6, 0.9, 1.0):
        fixed = np.array([np.sqrt(1 - mu * mu), 0.0, mu])
        d, pdf = _importance_directions(fixed, roughness)
        k = len(d)
        ok = (d[:, 2] > 0) & (pdf > 0)
        d, pdf = d[ok], pdf[ok]
        k = len(d)
        common = (np.broadcast_to(n, (k, 3)), np.broadcast_to(white, (k, 3)), np.zeros(k), np.full(k, roughness), lut)
        fixed_k = np.broadcast_to(fixed, (k, 3))
        # light fixed: ∫ f(v, l) n·v dω_v per unit irradiance (cook_torrance_cos gives f·n·l)
        f_l = P.cook_torrance_cos(common[0], d, fixed_k, *common[1:])[:, 0] / mu
        out_power = (f_l * d[:, 2] / pdf).sum() / len(ok)
        # view fixed: the directional albedo ∫ f(v, l) n·l dω_l
        f_v = P.cook_torrance_cos(common[0], fixed_k, d, *common[1:])[:, 0]
        albedo = (f_v / pdf).sum() / len(ok)
        most, least = max(most, out_power, albedo), min(least, out_power, albedo)
    print(f"\n[energy] white dielectric, roughness {roughness}: reflected energy from {least:.4f} to {most:.4f} "
          f"(light or view direction n·l, n·v = 0.02 … 1)")
    # 2·10⁵ samples: ±0.5 %; the old model's diffuse × (1 − F(v·h)) gave 1.55 at n·v = 0.1, roughness 0.05
    assert most <= 1.01
    assert least >= 0.98


# ----------------------------------------------------------------------------- the lighting vs the reference

@pytest.fixture(scope="module")
def room():
    environment = S.bake_room(64, ibl.IBLSettings(lut_size=64, lut_samples=512))
    return environment, PT.Environment(environment.skybox[..., :3])


#: (metallic, roughness) → bounds on the mean and 95th-percentile relative error of the sphere in the small
#: configuration; measured 3.9 / 9.2 %, 3.4 / 8.6 %, 4.5 / 9.9 %, 4.2 / 11.4 % (dielectric, with the diffuse
#: cubes; 8.3 / 25.9 %, 7.7 / 23.3 %, 5.1 / 14.7 %, 4.6 / 11.5 % with the plain irradiance) and
#: 2.3 / 5.0 % (16.7 / 64.8 % before the footprint lookup below mip 1), 12.2 / 36.8 %, 20.0 / 59.5 %,
#: 5.7 / 16.0 % (metal) for roughness 0.05, 0.2, 0.5, 1.
#: The metals are the split sum's limit under windows and a sun (docs/runtime.md).
MEAN_BOUNDS = {(0.0, 0.05): 0.052, (0.0, 0.2): 0.046, (0.0, 0.5): 0.06, (0.0, 1.0): 0.056,
               (1.0, 0.05): 0.031, (1.0, 0.2): 0.16, (1.0, 0.5): 0.27, (1.0, 1.0): 0.076}
P95_BOUNDS = {(0.0, 0.05): 0.123, (0.0, 0.2): 0.115, (0.0, 0.5): 0.132, (0.0, 1.0): 0.152,
              (1.0, 0.05): 0.067, (1.0, 0.2): 0.49, (1.0, 0.5): 0.79, (1.0, 1.0): 0.21}


def test_environment_lighting_against_the_reference(gl_context, room):
    environment, env = room
    frame = S.sphere_grid_frame(gl_context, environment, METALLIC, ROUGHNESS, pixels_per_sphere=32, stride=2)
    # with SSR off the composite leaves the lighting alone (mirror direction in both)
    np.testing.assert_allclose(frame.beauty, frame.radiance, rtol=1e-5, atol=1e-6)
    ref, err = S.reference(frame, env, samples=512)
    rows = S.compare(frame, ref, err)
    print("\n" + S.table(rows, "[reference] room probe with windows and sun, lit vs reference"))
    for r in rows:
        key = (round(r.material.metallic, 2), round(r.material.roughness, 2))
        assert r.pixels > 100
        assert r.noise < 0.06
        assert r.mean <= MEAN_BOUNDS.get(key, 1.0), key
        assert r.p95 <= P95_BOUNDS.get(key, 10.0), key
        if key[0] == 0.0:  # the dielectrics are at the reference's own noise
            assert r.mean < 1.1 * r.noise, (key, r.mean, r.noise)


def test_point_light_against_the_reference(gl_context):
    """A point light needs no integral: the exact BRDF (albedos from dense integration) against the
    shader's (albedos from the LUT): what is left is the LUT's interpolation."""
    frame = S.sphere_grid_frame(gl_context, None, METALLIC, ROUGHNESS, pixels_per_sphere=32, stride=2, lights=[LIGHT])
    ref, err = S.reference(frame, None, samples=0, lights=[LIGHT])
    rows = S.compare(frame, ref, err)
    print("\n" + S.table(rows, "[reference] point light, lit vs exact BRDF"))
    # the largest, a smooth metal (roughness 0.2) away from its highlight, where only the multiple-scattering
    # lobe is left: three small (1 − E) from a LUT (or, in the reference, a 4096-sample table) multiplied
    for r in rows:
        assert r.mean < (0.06 if r.material.metallic else 0.01), (r.material, r.mean)
        assert r.p95 < (0.25 if r.material.metallic else 0.01), (r.material, r.p95)


def test_dominant_direction_against_the_mirror_direction(gl_context, room, monkeypatch):
    """The specular dominant direction (Lagarde & de Rousiers 2014) against the mirror direction, on the
    rough metals where the split sum's n = v = r hurts most (measured: roughness 1, 22 % → 5 %)."""
    from runtime.passes import lighting

    environment, env = room
    errors = {}
    for dominant in (False, True):
        monkeypatch.setattr(lighting, "DOMINANT_DIRECTION", dominant)
        frame = S.sphere_grid_frame(gl_context, environment, (1.0,), (0.5, 1.0), pixels_per_sphere=32, stride=2)
        ref, err = S.reference(frame, env, samples=512)
        errors[dominant] = S.compare(frame, ref, err)
    print()
    for mirror, dominant in zip(errors[False], errors[True]):
        print(f"[dominant direction] metal roughness {mirror.material.roughness:.2f}: mean {100 * mirror.mean:.1f} % → "
              f"{100 * dominant.mean:.1f} %, N·V < 0.3 {100 * mirror.bands[S.NV_BANDS[0]]:.1f} % → "
              f"{100 * dominant.bands[S.NV_BANDS[0]]:.1f} %")
    rough_mirror, rough_dominant = errors[False][1], errors[True][1]
    assert rough_dominant.mean < 0.5 * rough_mirror.mean
    assert errors[True][0].mean <= errors[False][0].mean + 0.01


#: Filtered importance sampling (``ibl_specular = "importance"``) is held on issue 18's spheres (white metal,
#: F0 = 1, and grey dielectric rows: tests/support/ssr_measure.py) at these roughnesses, 0.2 added (the
#: windows' list is 1.3 of its texels across that lobe, the case that needed the list's weight moved).
IMPORTANCE_ROUGHNESS = (0.05, 0.2, 0.25, 0.5, 0.75, 1.0)
#: The target on every sphere: mean relative error against the path tracer, 64 samples. Measured here (64² probe,
#: 1024 reference samples, noise 1.1–3.7 %): white metal 1.1 / 3.0 / 3.1 / 3.6 / 3.6 / 4.0 %, grey dielectric
#: 2.5 / 2.6 / 2.6 / 3.1 / 2.8 / 2.6 % at roughness 0.05 / 0.2 / 0.25 / 0.5 / 0.75 / 1 (split sum: metal 1.1 /
#: 12.0 / 21.9 / 19.4 / 12.9 / 5.5 %; multiple scattering from the irradiance cube: metal 0.75 / 1 5.4 / 8.0 %).
IMPORTANCE_TARGET = 0.05
#: (metallic, roughness) → bounds on p95 / N·V < 0.3 at 64 samples, about a quarter above what the small
#: configuration measures (docs/runtime.md, "Filtered importance sampling").
IMPORTANCE_BOUNDS = {(1.0, 0.05): (0.03, 0.014), (1.0, 0.2): (0.114, 0.03), (1.0, 0.25): (0.125, 0.059),
                     (1.0, 0.5): (0.11, 0.051), (1.0, 0.75): (0.128, 0.063), (1.0, 1.0): (0.144, 0.044),
                     (0.0, 0.05): (0.071, 0.03), (0.0, 0.2): (0.075, 0.039), (0.0, 0.25): (0.08, 0.04),
                     (0.0, 0.5): (0.088, 0.05), (0.0, 0.75): (0.085, 0.035), (0.0, 1.0): (0.078, 0.045)}


def test_importance_sampled_specular_against_the_reference(gl_context, room, monkeypatch):
    """Filtered importance sampling (64 samples: the bright tiers as lists, the multiple-scattering lobe sampled
    through its own kernel) against the path tracer, one reference for it, the split sum (dominant direction)
    and the sampler with the multiple-scattering lobe from the irradiance cube (as before): ≤ 5 % on every
    sphere; the middling metals far better than the split sum, the dielectrics as good; the roughest metals'
    bias (the irradiance cube's, +2.4 % on the 0.8 metal at roughness 1 before) is gone."""
    from runtime.passes import lighting

    environment, env = room
    rows_of = tuple(m for _, m, _ in M.SPHERE_ROWS)
    colours = tuple(c for _, _, c in M.SPHERE_ROWS)
    frames = {}
    for name, settings, divisor in (("split_sum", IBLSpecularSettings(), lighting.IMPORTANCE_MULTIPLE_DIVISOR),
                                    ("importance", IBLSpecularSettings(specular="importance", samples=64),
                                     lighting.IMPORTANCE_MULTIPLE_DIVISOR),
                                    ("irradiance cube", IBLSpecularSettings(specular="importance", samples=64), 0)):
        monkeypatch.setattr(lighting, "IMPORTANCE_MULTIPLE_DIVISOR", divisor)
        frame = S.sphere_grid_frame(gl_context, environment, rows_of, IMPORTANCE_ROUGHNESS, base_color=colours,
                                    pixels_per_sphere=32, stride=2, ibl_specular=settings)
        # SSR off: the composite's cube fallback is the lighting's own term, so beauty is lit in every mode
        np.testing.assert_allclose(frame.beauty, frame.radiance, rtol=1e-5, atol=1e-6)
        frames[name] = frame
    ref, err = S.reference(frames["split_sum"], env, samples=1024)
    rows = {name: S.compare(frame, ref, err) for name, frame in frames.items()}
    print("\n" + S.table(rows["importance"], "[reference] room probe, importance-sampled specular (64) vs reference"))
    low = S.NV_BANDS[0]
    for split, fis, cube in zip(rows["split_sum"], rows["importance"], rows["irradiance cube"]):
        key = (round(fis.material.metallic, 2), round(fis.material.roughness, 2))
        print(f"[importance] metallic {key[0]} roughness {key[1]}: mean {100 * split.mean:.1f} % (split sum) → "
              f"{100 * cube.mean:.1f} % (multiple scattering from the irradiance cube, bias {100 * cube.bias:+.1f} %) → "
              f"{100 * fis.mean:.1f} % (bias {100 * fis.bias:+.1f} %), N·V < 0.3 {100 * split.bands[low]:.1f} % → "
              f"{100 * fis.bands[low]:.1f} %")
        assert fis.pixels > 100 and fis.noise < 0.04, key  # the reference can hold a 5 % target
        assert fis.mean <= IMPORTANCE_TARGET, key
        p95, grazing = IMPORTANCE_BOUNDS[key]
        assert fis.p95 <= p95 and fis.bands[low] <= grazing, key
        if key[0] == 1.0 and 0.1 < key[1] < 0.9:  # the middling metals: far better than the split sum
            assert fis.mean < 0.5 * split.mean and fis.bands[low] < split.bands[low], key
        if key[0] == 0.0:  # dielectrics: as good, to the reference's noise
            assert fis.mean <= split.mean + 0.005, key
        if key[0] == 1.0 and key[1] >= 0.75:  # the multiple-scattering lobe through its own kernel: no bias
            assert abs(fis.bias) < 0.01 and abs(fis.bias) < 0.5 * abs(cube.bias), (key, fis.bias, cube.bias)


def test_bright_tiers_keep_the_skybox_power(gl_context, room):
    """The importance-sampled specular's split of the skybox (runtime.gpu_environment.BRIGHT_TIERS): the sun
    alone in tier 0, listed at mip 0; the windows in tier 1, listed at a coarser mip within the cap; the two
    lists hold, per channel, the power (Σ L ω) of everything above tier 1's threshold, at unit directions."""
    from runtime import gpu_environment as G

    environment, _ = room
    gpu = G.GpuEnvironment(gl_context, environment)
    try:
        gpu.radiance_cube()
        skybox = environment.skybox[..., :3].astype(np.float64)
        size = skybox.shape[1]
        brightness = skybox.max(axis=-1, keepdims=True)
        listed = np.zeros(3)
        for k, tier in enumerate(gpu.bright):
            data = np.frombuffer(tier.texels.read(), np.float32).reshape(2, -1, 4)[:, :tier.count]
            assert 0 < tier.count <= G.MAX_BRIGHT_TEXELS, k
            np.testing.assert_allclose(np.linalg.norm(data[0, :, :3], axis=1), 1.0, atol=1e-5)
            listed += (data[1, :, :3].astype(np.float64) * data[0, :, 3:4]).sum(axis=0)
        sun = np.count_nonzero(brightness > G.BRIGHT_TIERS[0] * ibl.mean_brightness(skybox))
        assert (gpu.bright[0].width, gpu.bright[0].count) == (size, sun)
        assert gpu.bright[1].width < size
        # split_bright scales a texel of brightness b above the threshold t by t / b: the rest is listed
        excess = skybox * np.clip(1.0 - gpu.bright[1].threshold / np.maximum(brightness, 1e-12), 0.0, None)
        omega = texel_solid_angles(size)[None, :, :, None]
        np.testing.assert_allclose(listed, (excess * omega).sum(axis=(0, 1, 2)), rtol=1e-3)
    finally:
        gpu.release()


@pytest.mark.parametrize("metallic, roughness, view", [(1.0, 0.5, (-0.6, 0.5, 0.3)), (0.0, 0.3, (0.3, 0.2, 0.9))])
def test_mitsuba_path_tracer_checks_the_numpy_integrator(metallic, roughness, view):
    """Mitsuba 3 (``path``, depth 2, its own emitter sampling) with Penumbra's BRDF as a Python plugin
    against the numpy integrator, same (n, v), the room probe with windows and sun: the integrators agree
    (measured 0.1–0.6 % at 16 k samples each; tests/support/path_tracer_mitsuba.py)."""
    pytest.importorskip("mitsuba")
    from tests.support import path_tracer_mitsuba as M

    mat = PT.Material((0.8, 0.8, 0.8), metallic, roughness)
    v = np.asarray(view, np.float64) / np.linalg.norm(view)
    mitsuba = M.render(S.room_radiance, mat, v, spp=128, size=8, width=512)
    env = PT.Environment(S.room_cube(128))
    ours, err = PT.render_environment(env, mat, np.array([[0.0, 0.0, 1.0]]), v[None], samples=16384)
    relative = np.abs(mitsuba - ours[0]) / ours[0]
    print(f"\n[mitsuba] metallic {metallic} roughness {roughness}: Mitsuba {np.round(mitsuba, 4)}, numpy "
          f"{np.round(ours[0], 4)} ± {np.round(err[0], 4)}: {100 * relative.max():.2f} %")
    assert relative.max() < 0.03
