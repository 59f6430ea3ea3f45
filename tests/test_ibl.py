"""The IBL bake against independent numpy references (docs/ibl.md, "How each piece is checked").

References here never call the code paths they check: brute-force sums over
every source texel for the prefilter and the irradiance, dense quadrature
for the true irradiance, closed forms (Funk–Hecke) for the SH, and a
stratified integral with the Smith Λ form of G₂ for the BRDF LUT.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from bake import ibl, steps
from bake.images import read_environment
from bake.manifest import EnvironmentSpec
from runtime.errors import PenumbraError
from runtime.ibl import face_directions, roughness_for_mip
from tests.conftest import REPO

oiio = pytest.importorskip("OpenImageIO")

Y00 = 0.282095  # Ramamoorthi & Hanrahan's rounded constants
Y1 = 0.488603
Y2_20 = 0.315392
Y2_22 = 0.546274


# --- helpers: independent references -------------------------------------------------------------


def texel_weights(n: int) -> np.ndarray:
    """(6·n·n,) texel solid angles by numerically integrating dA/|p|³ (midpoint rule, ≥ 256² points a face)."""
    sub = max(16, 256 // n)
    fine = (np.arange(n * sub) + 0.5) / (n * sub) * 2 - 1
    x, y = np.meshgrid(fine, fine, indexing="ij")
    density = (2.0 / (n * sub)) ** 2 / (x * x + y * y + 1) ** 1.5
    per_texel = density.reshape(n, sub, n, sub).sum(axis=(1, 3))
    return np.tile(per_texel.reshape(-1), 6)


def ggx(n_dot_h, alpha):
    a2 = alpha * alpha
    return a2 / (np.pi * (n_dot_h ** 2 * (a2 - 1) + 1) ** 2)


def brute_prefilter(cube: np.ndarray, roughness: float, size: int) -> np.ndarray:
    """Σ L D(h) (n·l)⁺ ω / Σ D(h) (n·l)⁺ ω over every source texel, N = V, for each output texel."""
    n = cube.shape[1]
    src = face_directions(n).reshape(-1, 3)
    w = texel_weights(n)
    radiance = cube.reshape(-1, cube.shape[-1]).astype(np.float64)
    out = face_directions(size).reshape(-1, 3)
    alpha = max(roughness ** 2, 1e-4)
    result = np.empty((len(out), radiance.shape[1]))
    for start in range(0, len(out), 64):
        o = out[start:start + 64]
        h = src[None] + o[:, None]
        h /= np.linalg.norm(h, axis=-1, keepdims=True)
        weight = ggx(np.einsum("oik,ok->oi", h, o), alpha) * np.maximum(o @ src.T, 0) * w
        result[start:start + 64] = weight @ radiance / weight.sum(axis=1, keepdims=True)
    return result.reshape(6, size, size, -1)


def sphere_quadrature(n_theta=800, n_phi=1600):
    """Midpoint quadrature of the sphere: (directions (P, 3), weights (P,))."""
    theta = (np.arange(n_theta) + 0.5) / n_theta * np.pi
    phi = (np.arange(n_phi) + 0.5) / n_phi * 2 * np.pi
    t, p = np.meshgrid(theta, phi, indexing="ij")
    d = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], -1).reshape(-1, 3)
    return d, (np.sin(t) * (np.pi / n_theta) * (2 * np.pi / n_phi)).reshape(-1)


def legendre(l, x):
    return [np.ones_like(x), x, 0.5 * (3 * x * x - 1)][l]


def cube_of(function, n: int) -> np.ndarray:
    return np.asarray(function(face_directions(n)), dtype=np.float32)


def write_exr(path: Path, pixels: np.ndarray, fmt: str = "half") -> Path:
    pixels = np.asarray(pixels, dtype=np.float32)
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], fmt)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(pixels) and out.close(), oiio.geterror()
    return path


TEST_SETTINGS = ibl.IBLSettings(lut_samples=256)


def lobe(w, k):
    w = np.asarray(w, dtype=np.float64) / np.linalg.norm(w)
    return lambda d: np.repeat(np.maximum(d @ w, 0.0)[..., None] ** k, 3, axis=-1)


# --- conventions and mappings --------------------------------------------------------------------------


def test_face_axes_and_face_lookup_reproduce_the_shared_texel_directions():
    for n in (1, 3, 8):
        d = face_directions(n)
        face, s, t = ibl.direction_to_face(d)
        centres = (np.arange(n) + 0.5) / n * 2 - 1
        assert np.array_equal(face, np.broadcast_to(np.arange(6)[:, None, None], face.shape))
        np.testing.assert_allclose(s, np.broadcast_to(centres[None, None, :], s.shape), atol=1e-12)
        np.testing.assert_allclose(t, np.broadcast_to(centres[None, :, None], t.shape), atol=1e-12)


def test_texel_solid_angles_match_numeric_integration_and_sum_to_4pi():
    for n in (1, 4, 16):
        exact = np.tile(ibl.texel_solid_angles(n).reshape(-1), 6)
        np.testing.assert_allclose(exact, texel_weights(n), rtol=2e-4)
        assert exact.sum() == pytest.approx(4 * np.pi, rel=1e-12)


def test_equirect_mapping_is_the_one_the_generator_documents():
    spec = importlib.util.spec_from_file_location("assets_generate_ibl", REPO / "assets_src" / "generate.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    write_bytecode, sys.dont_write_bytecode = sys.dont_write_bytecode, True
    try:
        spec.loader.exec_module(module)
    finally:
        sys.dont_write_bytecode = write_bytecode
        sys.modules.pop(spec.name, None)
    np.testing.assert_allclose(ibl.equirect_directions(64, 32), module.equirect_directions(64, 32), atol=1e-12)
    cases = {(0.5, 0.5): (0, 0, -1), (0.75, 0.5): (1, 0, 0), (0.25, 0.5): (-1, 0, 0), (0.0, 0.5): (0, 0, 1),
             (0.3, 0.0): (0, 1, 0), (0.3, 1.0): (0, -1, 0)}
    for (u, v), d in cases.items():
        np.testing.assert_allclose(ibl.equirect_direction(u, v), d, atol=1e-12)
    u, v = np.meshgrid(np.linspace(0.01, 0.99, 37), np.linspace(0.01, 0.99, 23))
    back_u, back_v = ibl.direction_to_equirect(ibl.equirect_direction(u, v))
    np.testing.assert_allclose(back_u, u, atol=1e-12)
    np.testing.assert_allclose(back_v, v, atol=1e-12)


def smooth(d):
    return np.stack([1.2 + d[..., 0], 1.5 + d[..., 1] * d[..., 2], 1.0 + 0.5 * d[..., 2] + 0.3 * d[..., 1]], -1)


def test_equirect_to_cube_and_back_round_trip_a_smooth_environment():
    equirect = smooth(ibl.equirect_directions(256, 128)).astype(np.float32)
    cube = ibl.equirect_to_cube(equirect, 48)
    # bilinear error of a smooth function: second order in the equirect texel (≈ 1.4°)
    np.testing.assert_allclose(cube, cube_of(smooth, 48), atol=2e-3)
    back = ibl.cube_to_equirect(cube, 128)
    np.testing.assert_allclose(back, equirect, atol=5e-3)
    # a finer equirect than the cube is supersampled rather than point-sampled
    assert ibl.equirect_supersampling(2048, 128) == 6 and ibl.equirect_supersampling(512, 256) == 1


@pytest.mark.parametrize("layout, shape, regions", [
    ("hcross", (48, 64), {"+Y": (0, 1), "-X": (1, 0), "-Z": (1, 1), "+X": (1, 2), "+Z": (1, 3), "-Y": (2, 1)}),
    ("vcross", (64, 48), {"+Y": (0, 1), "-X": (1, 0), "-Z": (1, 1), "+X": (1, 2), "-Y": (2, 1), "+Z": (3, 1)}),
])
def test_crosses_convert_straight_to_the_cube(layout, shape, regions):
    # The cross drawn independently: each region is the face seen from inside the cube, looking at −Z with +Y up.
    k = 16
    view = {"+X": ((1, 0, 0), (0, 0, 1), (0, 1, 0)), "-X": ((-1, 0, 0), (0, 0, -1), (0, 1, 0)),
            "-Z": ((0, 0, -1), (1, 0, 0), (0, 1, 0)), "+Z": ((0, 0, 1), (-1, 0, 0), (0, 1, 0)),
            "+Y": ((0, 1, 0), (1, 0, 0), (0, 0, 1)), "-Y": ((0, -1, 0), (1, 0, 0), (0, 0, -1))}
    if layout == "vcross":  # the back face hangs below −Y, upside down
        view["+Z"] = ((0, 0, 1), (1, 0, 0), (0, -1, 0))
    image = np.zeros(shape + (3,), dtype=np.float32)
    c = (np.arange(k) + 0.5) / k * 2 - 1
    for name, (row, col) in regions.items():
        forward, right, up = (np.array(v, dtype=float) for v in view[name])
        d = forward + c[None, :, None] * right - c[:, None, None] * up
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        image[row * k:(row + 1) * k, col * k:(col + 1) * k] = smooth(d)
    cube = ibl.environment_to_cube(image, k)
    np.testing.assert_allclose(cube, cube_of(smooth, k), atol=1e-5)
    coarse = ibl.environment_to_cube(image, 8)  # 2 × 2 cross texels per cube texel
    np.testing.assert_allclose(coarse, cube_of(smooth, 8), atol=2e-2)


# --- white furnace -------------------------------------------------------------------------------------


L_CONST = np.array([0.7, 1.3, 2.0], dtype=np.float32)


def test_white_furnace_every_piece_returns_the_constant():
    cube = np.broadcast_to(L_CONST, (6, 32, 32, 3)).astype(np.float32)
    mips = ibl.box_mip_chain(cube)
    clamped, bright = ibl.split_bright(cube, 16 * ibl.mean_brightness(cube))
    assert bright.count == 0
    levels = ibl.specular_levels(32)
    assert levels == 3
    for mip in ibl.prefilter_chain(cube, mips, levels):
        np.testing.assert_allclose(mip, np.broadcast_to(L_CONST, mip.shape), rtol=0.01)
    irradiance = ibl.irradiance_cube(mips, 32, 32, bright)
    np.testing.assert_allclose(irradiance, np.broadcast_to(L_CONST, irradiance.shape), rtol=0.01)
    sh = ibl.project_sh9(cube)
    np.testing.assert_allclose(sh[0], L_CONST * 4 * np.pi * Y00, rtol=1e-5)
    np.testing.assert_allclose(sh[0], 2 * np.sqrt(np.pi) * L_CONST, rtol=1e-5)
    assert np.abs(sh[1:]).max() < 1e-6 * L_CONST.max()
    # the runtime's formula E = Σ Â_l L_lm Y_lm(n) gives π·L
    np.testing.assert_allclose(ibl.sh9_irradiance(sh, face_directions(4)), np.pi * np.broadcast_to(L_CONST, (6, 4, 4, 3)),
                               rtol=1e-5)


def test_white_furnace_through_the_bake_step(tmp_path):
    path = write_exr(tmp_path / "white.exr", np.broadcast_to(L_CONST, (32, 64, 3)), "float")
    spec = EnvironmentSpec(map=path, cube_size=32)
    result = steps.bake_environment(spec, "white.exr", TEST_SETTINGS)
    arrays = result.arrays
    assert arrays["skybox"].shape == (6, 32, 32, 4) and arrays["skybox"].dtype == np.float16
    for name, array in arrays.items():
        if name == "irradiance_sh":
            continue
        rgb = array[..., :3].astype(np.float64)
        np.testing.assert_allclose(rgb, np.broadcast_to(L_CONST, rgb.shape), rtol=0.01, err_msg=name)
        assert np.all(array[..., 3] == 1.0)
    np.testing.assert_allclose(arrays["irradiance_sh"][0], 2 * np.sqrt(np.pi) * L_CONST, rtol=1e-4)


# --- SH and irradiance against analytic values -----------------------------------------------------------


def test_sh_of_a_cosine_sky_matches_its_closed_form_and_the_true_irradiance():
    sky = lambda d: np.repeat(np.maximum(d[..., 1], 0.0)[..., None], 3, axis=-1)
    cube = cube_of(sky, 64)
    sh = ibl.project_sh9(cube)[:, 0]
    # ∫ max(0,y) Y_lm: only Y00, Y1,-1 (∝ y), Y20 (∝ 3z²−1) and Y22 (∝ x²−y²) survive
    expected = np.zeros(9)
    expected[0] = Y00 * np.pi
    expected[1] = Y1 * 2 * np.pi / 3
    expected[6] = Y2_20 * (-np.pi / 4)
    expected[8] = Y2_22 * (-np.pi / 4)
    np.testing.assert_allclose(sh, expected, atol=2e-3 * expected[0])
    # true irradiance of max(0, y): E(θ) = (2/3)((π − θ) cos θ + sin θ), θ the normal's angle from +y
    theta = np.array([0.0, 0.4, 0.9, 1.3, np.pi / 2, 2.0, 2.6, np.pi])
    normals = np.stack([np.sin(theta) * 0.6, np.cos(theta), np.sin(theta) * 0.8], -1)
    truth = (2 / 3) * ((np.pi - theta) * np.cos(theta) + np.sin(theta))
    got = ibl.sh9_irradiance(ibl.project_sh9(cube), normals)[:, 0]
    # SH9 drops the l = 4 band: within 2 % of the peak everywhere, 2 % relative on the lit half
    assert np.abs(got - truth).max() < 0.02 * truth.max()
    lit = theta <= np.pi / 2
    np.testing.assert_allclose(got[lit], truth[lit], rtol=0.02)
    # the irradiance cube (direct convolution, E/π) has no truncation at all
    mips = ibl.box_mip_chain(cube)
    irradiance = ibl.irradiance_cube(mips, 16, 32)
    angle = np.arccos(np.clip(face_directions(16)[..., 1], -1, 1))
    exact = (2 / 3) * ((np.pi - angle) * np.cos(angle) + np.sin(angle)) / np.pi
    assert np.abs(irradiance[..., 0] - exact).max() < 0.01 * exact.max()


def test_sh_of_a_directional_lobe_matches_funk_hecke_and_the_cube_matches_quadrature():
    w = np.array([0.5, 0.7, -0.5])
    w /= np.linalg.norm(w)
    k = 8
    cube = cube_of(lobe(w, k), 64)
    # λ_l = 2π ∫₀¹ c^k P_l(c) dc; E_SH(n) = Σ_l Â_l λ_l (2l+1)/(4π) P_l(n·w)
    lam = [2 * np.pi / (k + 1), 2 * np.pi / (k + 2), np.pi * (3 / (k + 3) - 1 / (k + 1))]
    a_hat = [np.pi, 2 * np.pi / 3, np.pi / 4]
    normals = np.array([w, [0, 1, 0], [1, 0, 0], [0.2, 0.3, -0.93], [-0.6, 0.5, 0.62], [0.8, -0.2, -0.56]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    cos = normals @ w
    analytic = sum(a_hat[l] * lam[l] * (2 * l + 1) / (4 * np.pi) * legendre(l, cos) for l in range(3))
    got = ibl.sh9_irradiance(ibl.project_sh9(cube), normals)[:, 0]
    np.testing.assert_allclose(got, analytic, rtol=0.02, atol=0.002 * analytic.max())
    # the true irradiance by dense quadrature, against the irradiance cube (E/π)
    d, dw = sphere_quadrature()
    radiance = np.maximum(d @ w, 0) ** k
    truth = np.array([(radiance * np.maximum(d @ n, 0) * dw).sum() for n in normals]) / np.pi
    mips = ibl.box_mip_chain(cube)
    irradiance = ibl.irradiance_cube(mips, 32, 32)
    chain = ibl.CubeChain.from_mips([irradiance])
    np.testing.assert_allclose(chain.sample(normals)[:, 0], truth, rtol=0.02, atol=0.002 * truth.max())


def test_irradiance_cube_with_a_bright_split_matches_brute_force_over_all_texels():
    rng = np.random.default_rng(7)
    n = 32
    cube = (0.2 + rng.random((6, n, n, 3))).astype(np.float32)
    cube[2, 5, 9] = 3000.0  # a sun
    mips_full = ibl.box_mip_chain(cube)
    clamped, bright = ibl.split_bright(cube, 16 * ibl.mean_brightness(cube))
    assert bright.count == 1
    got = ibl.irradiance_cube(ibl.box_mip_chain(clamped), 8, 32, bright).reshape(-1, 3)
    src = face_directions(n).reshape(-1, 3)
    weights = texel_weights(n)
    out = face_directions(8).reshape(-1, 3)
    truth = (np.maximum(out @ src.T, 0) * weights) @ cube.reshape(-1, 3).astype(np.float64) / np.pi
    np.testing.assert_allclose(got, truth, rtol=0.01)
    assert mips_full[-1].shape == (6, 1, 1, 3)


# --- diffuse irradiance cubes ------------------------------------------------------------------------------


NODES = (0.0, 0.1, 0.35, 1.0)


def test_diffuse_kernels_are_the_brdfs_diffuse_weight_and_keep_energy():
    """w_r(μ) = (1 − e_d(μ))/(1 − e_d,avg) against the dense albedo integration of
    tests/support/path_tracer.py (an independent estimator of the same split-sum albedos), and
    2∫ w μ dμ = 1 (a uniform environment lights the diffuse exactly as the cosine alone)."""
    from tests.support import path_tracer as PT

    columns = 128
    kernels = ibl.diffuse_kernels(NODES, columns, 1024)
    mu = (np.arange(columns) + 0.5) / columns
    np.testing.assert_allclose(2.0 / columns * (kernels * mu).sum(axis=1), 1.0, atol=1e-12)
    for roughness, kernel in zip(NODES, kernels):
        table = PT.albedo(max(roughness, PT.MIN_PERCEPTUAL_ROUGHNESS) ** 2 if roughness else 0.0)
        e1, e_avg = table.a(mu) + table.b(mu), table.a_avg + table.b_avg
        f_avg = 0.04 + 0.96 / 21
        f_ms = f_avg * f_avg * e_avg / (1 - f_avg * (1 - e_avg))
        e_d = 0.04 * table.a(mu) + table.b(mu) + f_ms * (1 - e1)
        e_d_avg = 0.04 * table.a_avg + table.b_avg + f_ms * (1 - e_avg)
        np.testing.assert_allclose(kernel, (1 - e_d) / (1 - e_d_avg), atol=0.01, err_msg=f"roughness {roughness}")
    # a smooth dielectric's Fresnel takes most of the grazing light; a rough one's kernel is nearly flat
    assert np.interp(0.05, mu, kernels[0]) < 0.3
    assert 0.9 < np.interp(0.05, mu, kernels[-1]) < 1.0


def test_diffuse_cubes_match_brute_force_and_keep_a_uniform_environment():
    rng = np.random.default_rng(11)
    n = 32
    cube = (0.2 + rng.random((6, n, n, 3))).astype(np.float32)
    cube[2, 5, 9] = 3000.0  # a sun, split off and summed exactly
    clamped, bright = ibl.split_bright(cube, 16 * ibl.mean_brightness(cube))
    got = ibl.diffuse_cubes(ibl.box_mip_chain(clamped), NODES, 8, 32, bright, 128, 512).reshape(len(NODES), -1, 3)
    kernels = ibl.diffuse_kernels(NODES, 128, 512)
    src = face_directions(n).reshape(-1, 3)
    weights = texel_weights(n)
    out = face_directions(8).reshape(-1, 3)
    cos = np.maximum(out @ src.T, 0)
    mu = (np.arange(128) + 0.5) / 128
    for k, kernel in enumerate(kernels):
        kernel_weight = cos * np.interp(cos, mu, kernel) * weights
        truth = kernel_weight @ cube.reshape(-1, 3).astype(np.float64) / np.pi
        np.testing.assert_allclose(got[k], truth, rtol=0.01, err_msg=f"node {k}")
    # grazing light: the smooth node is darker than the rough one where the sun is low
    sun = src[np.ravel_multi_index((2, 5, 9), (6, n, n))]
    low = np.flatnonzero((out @ sun > 0.05) & (out @ sun < 0.25))
    assert low.size and np.all(got[0, low, 0] < got[-1, low, 0])
    uniform = np.full((6, 16, 16, 3), 0.7, np.float32)
    flat = ibl.diffuse_cubes(ibl.box_mip_chain(uniform), NODES, 8, 16, None, 128, 512)
    np.testing.assert_allclose(flat, 0.7, rtol=1e-5)


# --- BRDF LUT -----------------------------------------------------------------------------------------------


def reference_split_sum(n_dot_v: float, roughness: float, n_theta: int = 2048, n_phi: int = 512):
    """(A, B) by a stratified product grid in half-vector space, G₂ from Smith's Λ (height-correlated)."""
    alpha = roughness ** 2
    a2 = alpha * alpha
    u = (np.arange(n_theta) + 0.5) / n_theta
    phi = (np.arange(n_phi) + 0.5) / n_phi * 2 * np.pi
    cos_h = np.sqrt((1 - u) / (1 + (a2 - 1) * u))[:, None]
    sin_h = np.sqrt(1 - cos_h ** 2)
    h = np.stack(np.broadcast_arrays(sin_h * np.cos(phi), sin_h * np.sin(phi), cos_h), -1)
    v = np.array([math.sqrt(1 - n_dot_v ** 2), 0.0, n_dot_v])
    v_dot_h = h @ v
    l = 2 * v_dot_h[..., None] * h - v
    n_dot_l = l[..., 2]
    ok = (n_dot_l > 0) & (v_dot_h > 0)

    def smith_lambda(c):
        c = np.clip(c, 1e-12, 1.0)
        tan2 = (1 - c * c) / (c * c)
        return (-1 + np.sqrt(1 + a2 * tan2)) / 2

    g2 = 1 / (1 + smith_lambda(n_dot_v) + smith_lambda(n_dot_l))
    d = ggx(cos_h, alpha)
    pdf = d * cos_h / (4 * np.maximum(v_dot_h, 1e-12))
    f_over_f = d * g2 / (4 * n_dot_v * np.maximum(n_dot_l, 1e-12))  # the BRDF without its Fresnel
    estimate = np.where(ok, f_over_f * n_dot_l / pdf, 0.0)
    fc = (1 - np.clip(v_dot_h, 0, 1)) ** 5
    return float(((1 - fc) * estimate).mean()), float((fc * estimate).mean())


@pytest.fixture(scope="module")
def lut():
    return ibl.brdf_lut(128, 1024)


def test_brdf_lut_matches_an_independent_high_sample_integration(lut):
    assert lut.shape == (128, 128, 2) and lut.dtype == np.float32
    worst = 0.0
    for row in (12, 38, 64, 90, 127):
        for col in (3, 25, 60, 100, 127):
            a, b = reference_split_sum((col + 0.5) / 128, (row + 0.5) / 128)
            worst = max(worst, abs(lut[row, col, 0] - a), abs(lut[row, col, 1] - b))
    assert worst < 0.005, worst


def test_brdf_lut_uniform_hemisphere_monte_carlo_at_a_rough_point(lut):
    rng = np.random.default_rng(2014)
    row, col = 100, 40
    n_dot_v, roughness = (col + 0.5) / 128, (row + 0.5) / 128
    alpha = roughness ** 2
    u1, u2 = rng.random(2_000_000), rng.random(2_000_000)
    l = np.stack([np.sqrt(1 - u1 ** 2) * np.cos(2 * np.pi * u2), np.sqrt(1 - u1 ** 2) * np.sin(2 * np.pi * u2), u1], -1)
    v = np.array([math.sqrt(1 - n_dot_v ** 2), 0.0, n_dot_v])
    h = l + v
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    vis = ibl.smith_ggx_correlated_vis(n_dot_v, l[:, 2], alpha)
    f = ggx(h[:, 2], alpha) * vis * l[:, 2] * 2 * np.pi  # / pdf 1/(2π)
    fc = (1 - h @ v) ** 5
    assert abs(((1 - fc) * f).mean() - lut[row, col, 0]) < 0.01
    assert abs((fc * f).mean() - lut[row, col, 1]) < 0.01


def test_brdf_lut_tends_to_schlick_at_zero_roughness(lut):
    # Row 0 is roughness 1/256, α = 1.5e-5: every half vector lies within ~1e-5 rad of N, so
    # V·H = N·V and G = 1 to ~1e-6 relative; float32 keeps ~1e-7. 1e-4 covers both with room.
    n_dot_v = (np.arange(128) + 0.5) / 128
    np.testing.assert_allclose(lut[0, :, 0], 1 - (1 - n_dot_v) ** 5, atol=1e-4)
    np.testing.assert_allclose(lut[0, :, 1], (1 - n_dot_v) ** 5, atol=1e-4)
    # and energy: A + B (F0 = 1, the directional albedo) never exceeds 1
    assert (lut.sum(axis=-1) <= 1.0 + 1e-4).all()


# --- prefiltered specular -----------------------------------------------------------------------------------


def test_prefilter_matches_brute_force_over_all_texels_of_a_16_source():
    n = 16
    d = face_directions(n)
    patch = np.exp(-np.sum((d - np.array([0.48, 0.64, -0.6])) ** 2, -1) / 0.15)
    cube = (smooth(d) + 3.0 * patch[..., None]).astype(np.float32)
    cube[4, 3, 12] = [900.0, 800.0, 700.0]  # one texel above the firefly threshold: the split path runs too
    clamped, bright = ibl.split_bright(cube, 16 * ibl.mean_brightness(cube))
    assert bright.count == 1
    chain = ibl.CubeChain.from_mips(ibl.box_mip_chain(clamped))
    worst = {}
    for roughness in (0.4, 0.6, 0.8, 1.0):
        mip = round(roughness * 5)  # the sample count a 6-level (256²) bake uses at this roughness
        samples = ibl.specular_sample_count(mip)
        got = ibl.prefilter_specular(chain, roughness, 8, samples, bright=bright)
        ref = brute_prefilter(cube, roughness, 8)
        face_error = np.abs(got.mean(axis=(1, 2)) / ref.mean(axis=(1, 2)) - 1).max()
        texel_error = np.abs(got / ref - 1).max()
        worst[roughness] = (face_error, texel_error)
        assert face_error < 0.01 and texel_error < 0.02, (roughness, face_error, texel_error)


def test_prefilter_of_a_narrow_lobe_matches_brute_force():
    # roughness 0.2 (mip 1 of a 256² bake) needs a finer source: 32², output 16², a smooth sky
    n = 32
    cube = cube_of(lambda d: smooth(d) + 2.0 * lobe([0.3, 0.8, -0.5], 6)(d), n)
    chain = ibl.CubeChain.from_mips(ibl.box_mip_chain(cube))
    got = ibl.prefilter_specular(chain, 0.2, 16, ibl.specular_sample_count(1))
    ref = brute_prefilter(cube, 0.2, 16)
    assert np.abs(got / ref - 1).max() < 0.02


def single_bright_texel(n=64, face=4, i=22, j=40, sun=2.0e4, dark=0.05):
    cube = np.full((6, n, n, 3), dark, dtype=np.float32)
    cube[face, i, j] = sun
    return cube


def exact_single_texel(n, face, i, j, sun, dark, roughness, size):
    """Exact prefilter of a dark constant plus one bright texel: linear in the radiance."""
    l = face_directions(n)[face, i, j]
    omega = ibl.texel_solid_angles(n)[i, j]
    out = face_directions(size)
    alpha = roughness ** 2
    h = out + l
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    theta = np.linspace(0, np.pi / 4, 400001)[:-1] + np.pi / 4 / 800000
    c = np.cos(theta)
    norm = (ggx(c, alpha) * (2 * c * c - 1) * 4 * c * 2 * np.pi * np.sin(theta)).sum() * (np.pi / 4) / 400000
    return dark + (sun - dark) * ggx(h @ l, alpha) * np.maximum(out @ l, 0) * omega / norm


def total_variation(x):
    return np.abs(np.diff(x, axis=1)).sum() + np.abs(np.diff(x, axis=2)).sum()


def test_firefly_option_removes_the_speckle_of_a_tiny_bright_texel():
    n, face, i, j, sun, dark = 64, 4, 22, 40, 2.0e4, 0.05
    cube = single_bright_texel(n, face, i, j, sun, dark)
    mips = ibl.box_mip_chain(cube)
    chain_plain = ibl.CubeChain.from_mips(mips)
    clamped, bright = ibl.split_bright(cube, 16 * ibl.mean_brightness(cube))
    assert bright.count == 1 and clamped.max() <= bright.threshold * (1 + 1e-6)
    chain_split = ibl.CubeChain.from_mips(ibl.box_mip_chain(clamped))
    for roughness, size, samples in ((0.6, 16, 1024), (0.8, 16, 1024), (1.0, 8, 1024)):
        exact = exact_single_texel(n, face, i, j, sun, dark, roughness, size)[..., None]
        off = ibl.prefilter_specular(chain_plain, roughness, size, samples)[..., :1]
        on = ibl.prefilter_specular(chain_split, roughness, size, samples, bright=bright)[..., :1]
        err_off = np.abs(off - exact).max() / exact.max()
        err_on = np.abs(on - exact).max() / exact.max()
        speckle_off = total_variation(off) / total_variation(exact) - 1
        speckle_on = total_variation(on) / total_variation(exact) - 1
        # without the option: errors of 5–40 % of the peak and excess variation (speckle) of 10–30 %;
        # with it: the bright texel is integrated exactly and only the dark rest is sampled.
        assert err_off > 0.05 and err_on < 0.002, (roughness, err_off, err_on)
        assert abs(speckle_on) < 0.01 < abs(speckle_off), (roughness, speckle_off, speckle_on)


def test_split_bright_conserves_energy_and_caps_the_list():
    rng = np.random.default_rng(3)
    cube = (rng.random((6, 16, 16, 3)) ** 8 * 500).astype(np.float32)
    clamped, bright = ibl.split_bright(cube, 1.0, max_texels=40)
    assert bright.count <= 40
    total = (cube.reshape(-1, 3).astype(np.float64) * np.tile(ibl.texel_solid_angles(16).reshape(-1), 6)[:, None]).sum(0)
    kept = (clamped.reshape(-1, 3).astype(np.float64) * np.tile(ibl.texel_solid_angles(16).reshape(-1), 6)[:, None]).sum(0)
    np.testing.assert_allclose(kept + (bright.radiance * bright.solid_angle[:, None]).sum(0), total, rtol=1e-6)
    assert clamped.max() <= bright.threshold * (1 + 1e-6)


# --- seams ------------------------------------------------------------------------------------------------------


def edge_pairs(n):
    """(face, i, j) of every edge texel and of its neighbour across the cube edge, found by brute force:
    the nearest texel of another face to the point one texel beyond the edge."""
    d = face_directions(n)
    flat = d.reshape(-1, 3)
    owner = np.repeat(np.arange(6), n * n)
    pairs = []
    c = (np.arange(n) + 0.5) / n * 2 - 1
    beyond = 1 + 1 / n
    for f in range(6):
        major = np.round(d[f].mean(axis=(0, 1)) / np.abs(d[f].mean(axis=(0, 1))).max())
        right = np.round((d[f, 0, -1] - d[f, 0, 0]) / np.abs(d[f, 0, -1] - d[f, 0, 0]).max())
        down = np.round((d[f, -1, 0] - d[f, 0, 0]) / np.abs(d[f, -1, 0] - d[f, 0, 0]).max())
        for k in range(n):
            for (i, j), (s, t) in (((0, k), (c[k], -beyond)), ((n - 1, k), (c[k], beyond)),
                                   ((k, 0), (-beyond, c[k])), ((k, n - 1), (beyond, c[k]))):
                p = major + s * right + t * down
                scores = flat @ (p / np.linalg.norm(p))
                scores[owner == f] = -2
                other = int(np.argmax(scores))
                pairs.append(((f, i, j), np.unravel_index(other, (6, n, n))))
    return pairs


def test_adjacent_faces_agree_across_edges_at_the_smallest_mips():
    n = 32
    d = face_directions(n)
    cube = (smooth(d) + 4.0 * lobe([0.9, 0.3, 0.3], 30)(d) + 2.0 * lobe([-0.2, -0.4, 0.9], 12)(d)).astype(np.float32)
    levels = ibl.specular_levels(n)
    chain = ibl.prefilter_chain(cube, ibl.box_mip_chain(cube), levels)
    for m in (levels - 2, levels - 1):
        mip = chain[m]
        size = mip.shape[1]
        ref = brute_prefilter(cube, float(roughness_for_mip(m, levels)), size)
        pairs = edge_pairs(size)
        step = np.array([mip[a] - mip[b] for a, b in pairs])
        step_ref = np.array([ref[a] - ref[b] for a, b in pairs])
        # a seam is a jump across the edge that the exact integral does not have
        assert np.abs(step - step_ref).max() < 0.005 * mip.mean(), (size, np.abs(step - step_ref).max())
        within = max(np.abs(np.diff(mip, axis=1)).max(), np.abs(np.diff(mip, axis=2)).max())
        assert np.abs(step).max() <= 1.25 * within


def test_seamless_lookup_blends_across_edges_identically_from_both_faces():
    rng = np.random.default_rng(5)
    cube = rng.random((6, 8, 8, 3)).astype(np.float32)
    chain = ibl.CubeChain.from_mips([cube])
    # points on the +X / +Y edge (x = y > 0): look them up through either face explicitly
    z = np.linspace(-0.9, 0.9, 7)
    d = np.stack([np.ones_like(z), np.ones_like(z), z], -1)
    level = np.zeros(len(z), dtype=np.int64)
    via_x = chain._bilinear(level, np.zeros_like(level), -z, -np.ones_like(z))  # +X: s along −z, t along −y
    via_y = chain._bilinear(level, np.full_like(level, 2), np.ones_like(z), z)  # +Y: s along +x, t along +z
    np.testing.assert_allclose(via_x, via_y, atol=1e-6)
    np.testing.assert_allclose(chain.sample(d), via_x.T, atol=1e-6)


# --- determinism, the step and its inputs ---------------------------------------------------------------------


def test_hammersley_is_deterministic_and_stratified():
    points = ibl.hammersley(256)
    assert np.array_equal(points, ibl.hammersley(256))
    assert sorted(np.floor(points[:, 1] * 256).astype(int)) == list(range(256))


def test_two_bakes_of_the_environment_give_identical_bytes(tmp_path):
    d = ibl.equirect_directions(128, 64)
    sky = smooth(d) + 5e3 * (d @ np.array([0.6, 0.64, -0.48]) > 0.9998)[..., None]
    path = write_exr(tmp_path / "sky.exr", sky)
    spec = EnvironmentSpec(map=path, cube_size=32)
    first = steps.bake_environment(spec, "sky.exr", TEST_SETTINGS)
    second = steps.bake_environment(spec, "sky.exr", TEST_SETTINGS)
    assert first.arrays.keys() == second.arrays.keys()
    assert all(first.arrays[k].tobytes() == second.arrays[k].tobytes() for k in first.arrays)
    assert first.record["bright_texels"] > 0
    assert ibl.brdf_lut(32, 64).tobytes() == ibl.brdf_lut(32, 64).tobytes()
    # mip 0 is the mirror: an exact copy of the skybox
    assert np.array_equal(first.arrays["specular/0"], first.arrays["skybox"])
    levels = first.record["levels"]
    assert [first.arrays[f"specular/{m}"].shape for m in range(levels)] == [(6, 32 >> m, 32 >> m, 4) for m in range(levels)]
    assert first.record["roughness"] == [float(r) for r in roughness_for_mip(np.arange(levels), levels)]


def test_specular_levels_stop_at_8_texel_faces():
    assert ibl.specular_levels(256) == 6 and ibl.specular_levels(128) == 5 and ibl.specular_levels(16) == 2


def test_read_environment_accepts_hdr_and_tiny_compression_negatives(tmp_path):
    pixels = np.full((16, 32, 3), 0.5, dtype=np.float32)
    noisy = pixels.copy()
    noisy[3, 4, 1] = -1e-5  # compression noise around black: clamped to 0
    got = read_environment(write_exr(tmp_path / "ok.exr", noisy, "float"), "ok.exr")
    assert got.shape == (16, 32, 3) and got.dtype == np.float32 and got.min() == 0.0 and got[3, 4, 1] == 0.0
    hdr = tmp_path / "sky.hdr"
    out = oiio.ImageOutput.create(str(hdr))
    assert out.open(str(hdr), oiio.ImageSpec(32, 16, 3, "float")) and out.write_image(pixels) and out.close()
    np.testing.assert_allclose(read_environment(hdr, "sky.hdr"), 0.5, rtol=0.01)
    grey = read_environment(write_exr(tmp_path / "grey.exr", pixels[..., :1].clip(0), "half"), "grey.exr")
    assert grey.shape == (16, 32, 3)


@pytest.mark.parametrize("case, message", [
    ("ldr", "looks like an LDR image"),
    ("aspect", "is neither an equirect 2:1"),
    ("nan", "4 NaN or infinite values (first at row 2, column 5)"),
    ("negative", "negative values (first at row 7, column 1"),
])
def test_bad_environment_files_give_one_line_naming_the_file(tmp_path, case, message):
    pixels = np.full((16, 32, 3), 0.5, dtype=np.float32)
    if case == "ldr":
        from PIL import Image

        path = tmp_path / "sky.png"
        Image.fromarray(np.zeros((16, 32, 3), np.uint8)).save(path)
    elif case == "aspect":
        path = write_exr(tmp_path / "sky.exr", np.ones((20, 30, 3)))
    elif case == "nan":
        pixels[2, 5] = np.nan
        pixels[9, 9, 0] = np.inf
        path = write_exr(tmp_path / "sky.exr", pixels, "float")
    else:
        pixels[7, 1, 2] = -0.2
        path = write_exr(tmp_path / "sky.exr", pixels, "float")
    with pytest.raises(PenumbraError) as info:
        read_environment(path, f"scene.toml: environment.map ({path.name})")
    text = str(info.value)
    assert "\n" not in text and path.name in text and message in text, text


# --- the environment step in the pipeline ---------------------------------------------------------------------

ENV_TOML = """
[environment]
map = "env/sky.exr"
cube_size = 32
"""


def add_environment(folder: Path) -> Path:
    (folder / "env").mkdir()
    d = ibl.equirect_directions(64, 32)
    sky = smooth(d) + 2e3 * (d @ np.array([0.6, 0.64, -0.48]) > 0.998)[..., None]
    write_exr(folder / "env" / "sky.exr", sky)
    text = (folder / "scene.toml").read_text()
    (folder / "scene.toml").write_text(text.replace('name = "small"\n', 'name = "small"\n' + ENV_TOML, 1))
    return folder


@pytest.fixture
def env_scene(small_scene):
    return add_environment(small_scene)


@pytest.fixture(scope="module")
def env_bake(tmp_path_factory):
    """The small scene with a 64 × 32 sky at cube size 32, baked once: (report, progress log, source)."""
    import io

    from bake.pipeline import Progress, bake
    from tests.conftest import make_small_scene

    source = add_environment(make_small_scene(tmp_path_factory.mktemp("env_scene") / "src"))
    stream = io.StringIO()
    report = bake(source, tmp_path_factory.mktemp("env_out"), progress=Progress(stream=stream))
    return report, stream.getvalue(), source


def test_pack_holds_the_ibl_sections_and_the_runtime_loads_them(env_bake):
    from runtime.pack import open_pack
    from runtime.scene import load_scene

    report, log, _ = env_bake
    assert "environment" in report.ran and "brdf lut" in report.ran
    assert "specular mip 1/2: 16² faces, roughness 0.293" in log and "specular mip 2/2: 8² faces" in log
    assert {"ibl_cube", "ibl_sh", "ibl_irradiance", "ibl_diffuse", "ibl_specular", "ibl_lut"} <= set(report.timings)
    with open_pack(report.pack) as pack:
        shapes = {name: (pack.array(name).shape, pack.array(name).dtype.str) for name in pack.names("env/")}
        assert shapes == {
            "env/skybox": ((6, 32, 32, 4), "<f2"), "env/irradiance_sh": ((9, 3), "<f4"),
            "env/irradiance": ((6, 32, 32, 4), "<f2"), "env/specular/0": ((6, 32, 32, 4), "<f2"),
            "env/specular/1": ((6, 16, 16, 4), "<f2"), "env/specular/2": ((6, 8, 8, 4), "<f2"),
            "env/brdf_lut": ((128, 128, 2), "<f4"),
            **{f"env/diffuse/{k}": ((6, 32, 32, 4), "<f2") for k in range(len(ibl.IBLSettings().diffuse_roughness))},
        }
        environment = load_scene(pack).environment
        assert len(environment.specular) == 3 and np.array_equal(environment.specular[0], environment.skybox)
        assert environment.diffuse_roughness == ibl.IBLSettings().diffuse_roughness
        record = pack.json("scene")["environment"]
        assert record["levels"] == 3 and record["roughness"] == [0.0, 1.0 - np.sqrt(0.5), 1.0] and record["bright_texels"] > 0
        assert pack.metadata["settings"]["steps"]["environment"] == steps.ENVIRONMENT_VERSION


def test_inspect_exports_the_cube_faces_as_exr(env_bake, tmp_path):
    from runtime.pack_summary import export
    from runtime.pack import open_pack

    with open_pack(env_bake[0].pack) as pack:
        written = {p.name for p in export(pack, tmp_path / "export")}
        for stem in ("env_skybox", "env_irradiance", "env_specular_0", "env_specular_2"):
            assert {f"{stem}_{face}.exr" for face in ("px", "nx", "py", "ny", "pz", "nz")} <= written
        image = oiio.ImageInput.open(str(tmp_path / "export" / "env_specular_1_nz.exr"))
        pixels = image.read_image("float")
        image.close()
        np.testing.assert_array_equal(pixels, pack.array("env/specular/1")[5, :, :, :3].astype(np.float32))
        assert "env_brdf_lut.exr" in written


def test_changing_the_environment_reruns_only_its_step(env_bake, tmp_path):
    import shutil

    from bake.pipeline import Progress, bake

    report, _, original = env_bake
    source = shutil.copytree(original, tmp_path / "src")
    out = tmp_path / "out"
    shutil.copytree(report.pack.parent, out)  # the pack and its step cache
    assert bake(source, out, progress=Progress(quiet=True)).up_to_date
    write_exr(source / "env" / "sky.exr", np.full((32, 64, 3), 0.25))
    again = bake(source, out, progress=Progress(quiet=True))
    assert again.ran == ["environment"] and "brdf lut" in again.cached


@pytest.mark.parametrize("edit, expected", [
    (("cube_size = 32", "cube_size = 48"), "environment.cube_size: must be a power of two from 16 to 4096, got 48"),
    (('map = "env/sky.exr"', 'map = "env/bad.exr"'), "environment.map (env/bad.exr): 5 NaN or infinite values"),
])
def test_bad_environment_in_a_manifest_is_one_line(env_scene, tmp_path, edit_manifest, edit, expected):
    from bake.pipeline import Progress, bake

    pixels = np.full((32, 64, 3), 0.5, dtype=np.float32)
    pixels[4, 7:12, 0] = np.nan
    write_exr(env_scene / "env" / "bad.exr", pixels, "float")
    edit_manifest(env_scene, edit)
    with pytest.raises(PenumbraError) as info:
        bake(env_scene, tmp_path / "out", progress=Progress(quiet=True))
    assert expected in str(info.value) and "\n" not in str(info.value)


# --- compiled kernels (bake/ibl/kernels.py): same integral as the numpy reference, same bytes on any thread count


def _busy_cube(n: int, channels: int, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    cube = rng.uniform(0.05, 1.0, (6, n, n, channels)).astype(np.float32)
    cube[2, n // 3, n // 2] = 400.0  # a sun, so the bright split has texels
    return cube


@pytest.mark.parametrize("channels", [1, 3, 4])
def test_compiled_prefilter_matches_the_numpy_reference(channels):
    from bake.ibl.prefilter import prefilter_specular_numpy

    cube = _busy_cube(32, channels)
    clamped, bright = ibl.split_bright(cube, 16.0 * ibl.mean_brightness(cube))
    assert bright.count
    chain = ibl.CubeChain.from_mips(ibl.box_mip_chain(clamped))
    for roughness, size, samples in ((0.106, 16, 256), (0.5, 8, 1024), (1.0, 4, 1024)):
        got = ibl.prefilter_specular(chain, roughness, size, samples, bright=bright)
        ref = prefilter_specular_numpy(chain, roughness, size, samples, bright=bright)
        assert got.shape == ref.shape and got.dtype == np.float32
        # float64 per texel against float32 chunks: they differ by float32 rounding only
        np.testing.assert_allclose(got, ref, rtol=2e-5, atol=1e-7)


def test_compiled_kernels_give_the_same_bytes_on_one_thread_and_on_all():
    import numba

    cube = _busy_cube(32, 3)
    clamped, bright = ibl.split_bright(cube, 16.0 * ibl.mean_brightness(cube))
    mips = ibl.box_mip_chain(clamped)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        serial = [m.tobytes() for m in ibl.prefilter_chain(cube, mips, 3, bright=bright)] + [ibl.brdf_lut(32, 64).tobytes()]
        serial.append(ibl.diffuse_cubes(mips, NODES, 8, 16, bright, 32, 64).tobytes())
    finally:
        numba.set_num_threads(threads)
    parallel = [m.tobytes() for m in ibl.prefilter_chain(cube, mips, 3, bright=bright)] + [ibl.brdf_lut(32, 64).tobytes()]
    parallel.append(ibl.diffuse_cubes(mips, NODES, 8, 16, bright, 32, 64).tobytes())
    assert serial == parallel


def test_compiled_brdf_lut_has_the_numpy_reference_bytes():
    from bake.ibl.lut import brdf_lut_numpy

    for size, samples in ((32, 64), (16, 512)):
        assert ibl.brdf_lut(size, samples).tobytes() == brdf_lut_numpy(size, samples).tobytes()
