"""Test environments built directly as numpy arrays (independent of the IBL bake).

Everything follows the contracts of runtime/ibl.py (cube faces via
``face_directions``, roughness ↔ mip) and runtime.scene.Environment (what each
map holds). The BRDF LUT is a split-sum integration of height-correlated
Smith GGX with a Hammersley set, at texel centres (x = NdotV = (j + 0.5)/S,
y = roughness = (i + 0.5)/S, row 0 first), the convention the lighting shader
samples with (shaders/lighting/ibl.glsl). Also a numpy BRDF that mirrors
shaders/lighting/brdf.glsl formula by formula (LUT lookups included), and a
bilinear cube lookup for the skybox test.
"""

from __future__ import annotations

import numpy as np
import trimesh

from penumbra_core.ibl import brdf_lut_moments
from runtime.ibl import FACE_AXES, face_directions, roughness_for_mip
from runtime.scene import Environment, Material, RenderMesh

MIN_PERCEPTUAL_ROUGHNESS = 0.045  # as in shaders/lighting/brdf.glsl
MIN_N_DOT_V = 1e-4
SH_Y00 = 0.28209479177387814


# ----------------------------------------------------------------------------- BRDF (numpy reference)

def ggx_alpha(roughness):
    return np.clip(roughness, MIN_PERCEPTUAL_ROUGHNESS, 1.0) ** 2


def d_ggx(n_dot_h, alpha):
    a2 = alpha * alpha
    return a2 / (np.pi * (n_dot_h * n_dot_h * (a2 - 1.0) + 1.0) ** 2)


def v_smith_correlated(n_dot_v, n_dot_l, alpha):
    a2 = alpha * alpha
    gv = n_dot_l * np.sqrt(n_dot_v * n_dot_v * (1.0 - a2) + a2)
    gl = n_dot_v * np.sqrt(n_dot_l * n_dot_l * (1.0 - a2) + a2)
    return 0.5 / (gv + gl)


def moments_lookup(lut: np.ndarray, roughness) -> np.ndarray:
    """(..., 2) the LUT's moments (A_avg, B_avg) at ``roughness``, linear between row centres, clamped
    (what GL does with the 1 × S moments texture, shaders/lighting/ibl.glsl)."""
    moments = brdf_lut_moments(lut).astype(np.float64)
    rows = len(moments)
    y = np.clip(np.clip(np.asarray(roughness, np.float64), 0, 1) * rows - 0.5, 0, rows - 1)
    y0 = np.minimum(np.floor(y).astype(int), rows - 2)
    fy = (y - y0)[..., None]
    return (1 - fy) * moments[y0] + fy * moments[y0 + 1]


def multiscatter_fresnel(f0, e_avg):
    f_avg = f0 + (1 - f0) / 21.0
    return f_avg * f_avg * e_avg / (1 - f_avg * (1 - e_avg))


def albedos(base_color, metallic, ab_v, moments):
    """The albedos of shaders/lighting/brdf.glsl (brdf_albedos): base_color (..., 3), metallic (...)."""
    m = np.asarray(metallic, np.float64)[..., None]
    f0 = 0.04 * (1 - m) + base_color * m
    e_v = ab_v[..., 0] + ab_v[..., 1]
    e_avg = moments[..., 0] + moments[..., 1]
    f_ms_d = multiscatter_fresnel(0.04, e_avg)
    f_ms = (1 - m) * f_ms_d[..., None] + m * multiscatter_fresnel(base_color, e_avg[..., None])
    return dict(fss_ess=f0 * ab_v[..., 0:1] + ab_v[..., 1:2], e_v=e_v, e_avg=e_avg, f_ms=f_ms, f_ms_d=f_ms_d,
                e_d=0.04 * ab_v[..., 0] + ab_v[..., 1] + f_ms_d * (1 - e_v),
                e_d_avg=0.04 * moments[..., 0] + moments[..., 1] + f_ms_d * (1 - e_avg))


def cook_torrance_cos(n, v, l, base_color, metallic, roughness, lut):
    """(..., 3) BRDF × n·l (shaders/lighting/brdf.glsl): single + multiple scattering + diffuse.

    n, v, l (..., 3) unit; base_color (..., 3); metallic, roughness (...); ``lut`` the split-sum LUT
    the shader samples (its albedos at n·v and n·l and its moments).
    """
    n_dot_l = np.sum(n * l, axis=-1)
    n_dot_v = np.maximum(np.sum(n * v, axis=-1), MIN_N_DOT_V)
    h = v + l
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    n_dot_h = np.clip(np.sum(n * h, axis=-1), 0.0, 1.0)
    v_dot_h = np.clip(np.sum(v * h, axis=-1), 0.0, 1.0)
    alpha = ggx_alpha(roughness)
    m = metallic[..., None]
    f0 = 0.04 * (1.0 - m) + base_color * m
    f = f0 + (1.0 - f0) * ((1.0 - v_dot_h) ** 5)[..., None]
    spec = (d_ggx(n_dot_h, alpha) * v_smith_correlated(n_dot_v, np.maximum(n_dot_l, 0.0), alpha))[..., None] * f
    a = albedos(base_color, metallic, lut_lookup(lut, n_dot_v, roughness), moments_lookup(lut, roughness))
    ab_l = lut_lookup(lut, np.maximum(n_dot_l, 0.0), roughness)
    e_l = ab_l[..., 0] + ab_l[..., 1]
    multiple = a["f_ms"] * ((1 - a["e_v"]) * (1 - e_l) / (np.pi * np.maximum(1 - a["e_avg"], 1e-4)))[..., None]
    e_d_l = 0.04 * ab_l[..., 0] + ab_l[..., 1] + a["f_ms_d"] * (1 - e_l)
    diffuse = (1.0 - m) * base_color * ((1 - a["e_d"]) * (1 - e_d_l) / (np.pi * np.maximum(1 - a["e_d_avg"], 1e-4)))[..., None]
    return np.where((n_dot_l > 0.0)[..., None], (diffuse + multiple + spec) * np.maximum(n_dot_l, 0.0)[..., None], 0.0)


# ----------------------------------------------------------------------------- split-sum LUT

def _radical_inverse(i: np.ndarray) -> np.ndarray:
    bits = i.astype(np.uint32)
    bits = (bits << 16) | (bits >> 16)
    bits = ((bits & 0x55555555) << 1) | ((bits & 0xAAAAAAAA) >> 1)
    bits = ((bits & 0x33333333) << 2) | ((bits & 0xCCCCCCCC) >> 2)
    bits = ((bits & 0x0F0F0F0F) << 4) | ((bits & 0xF0F0F0F0) >> 4)
    bits = ((bits & 0x00FF00FF) << 8) | ((bits & 0xFF00FF00) >> 8)
    return bits.astype(np.float64) / 2.0**32


def brdf_lut(size: int = 32, samples: int = 1024) -> np.ndarray:
    """(size, size, 2) float32 split-sum (A, B): row i = roughness (i + 0.5)/size, column j = NdotV (j + 0.5)/size.

    A = ∫ (1 − Fc) f/F n·l dω, B = ∫ Fc f/F n·l dω with Fc = (1 − v·h)^5, f the
    GGX / height-correlated Smith specular BRDF (α = roughness², unclamped),
    by GGX importance sampling of h over a Hammersley set (deterministic).
    """
    centres = (np.arange(size) + 0.5) / size
    rough = centres[:, None, None]
    n_dot_v = centres[None, :, None]
    alpha = rough**2
    i = np.arange(samples)
    u1 = ((i + 0.5) / samples)[None, None, :]
    phi = 2.0 * np.pi * _radical_inverse(i)[None, None, :]
    cos_h = np.sqrt((1.0 - u1) / (1.0 + (alpha * alpha - 1.0) * u1))
    sin_h = np.sqrt(1.0 - cos_h * cos_h)
    vx, vz = np.sqrt(1.0 - n_dot_v**2), n_dot_v
    v_dot_h = vx * sin_h * np.cos(phi) + vz * cos_h
    n_dot_l = 2.0 * v_dot_h * cos_h - n_dot_v
    ok = (n_dot_l > 0.0) & (v_dot_h > 0.0)
    nl = np.where(ok, n_dot_l, 1.0)
    vis = v_smith_correlated(n_dot_v, nl, alpha)
    weight = np.where(ok, 4.0 * vis * nl * v_dot_h / cos_h, 0.0)
    fc = (1.0 - np.clip(v_dot_h, 0.0, 1.0)) ** 5
    a = np.mean((1.0 - fc) * weight, axis=-1)
    b = np.mean(fc * weight, axis=-1)
    return np.stack([a, b], axis=-1).astype(np.float32)


def lut_lookup(lut: np.ndarray, n_dot_v, roughness) -> np.ndarray:
    """(..., 2) bilinear lookup at texel centres with clamp to edge (what GL does with the LUT texture)."""
    s_rows, s_cols = lut.shape[:2]
    x = np.clip(np.asarray(n_dot_v, np.float64), 0, 1) * s_cols - 0.5
    y = np.clip(np.asarray(roughness, np.float64), 0, 1) * s_rows - 0.5
    x = np.clip(x, 0, s_cols - 1)
    y = np.clip(y, 0, s_rows - 1)
    x0 = np.minimum(np.floor(x).astype(int), s_cols - 2)
    y0 = np.minimum(np.floor(y).astype(int), s_rows - 2)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    lut = lut.astype(np.float64)
    return ((1 - fy) * ((1 - fx) * lut[y0, x0] + fx * lut[y0, x0 + 1])
            + fy * ((1 - fx) * lut[y0 + 1, x0] + fx * lut[y0 + 1, x0 + 1]))


# ----------------------------------------------------------------------------- environments

def _rgba(rgb: np.ndarray) -> np.ndarray:
    return np.concatenate([rgb, np.ones(rgb.shape[:-1] + (1,))], axis=-1).astype(np.float16)


def constant_environment(radiance=1.0, size: int = 16, levels: int = 5, lut: np.ndarray | None = None,
                         irradiance_size: int = 8, mip_values=None, diffuse_roughness=(0.0, 0.35, 1.0),
                         diffuse_values=None) -> Environment:
    """A uniform environment of ``radiance`` (scalar or RGB): skybox, every specular mip, E/π and the
    diffuse cubes (one per ``diffuse_roughness`` node; any kernel gives L here) all equal it.

    ``mip_values`` / ``diffuse_values``: optional per-mip / per-node multipliers of the specular and
    diffuse cubes (to see which are sampled).
    """
    rgb = np.broadcast_to(np.asarray(radiance, np.float64), (3,))
    sh = np.zeros((9, 3), np.float32)
    sh[0] = 2.0 * np.sqrt(np.pi) * rgb
    mip_values = np.ones(levels) if mip_values is None else np.asarray(mip_values, np.float64)
    nodes = tuple(float(r) for r in diffuse_roughness)
    diffuse_values = np.ones(len(nodes)) if diffuse_values is None else np.asarray(diffuse_values, np.float64)
    return Environment(
        skybox=_rgba(np.broadcast_to(rgb, (6, size, size, 3))),
        irradiance_sh=sh,
        irradiance=_rgba(np.broadcast_to(rgb, (6, irradiance_size, irradiance_size, 3))),
        specular=tuple(_rgba(np.broadcast_to(rgb * mip_values[m], (6, size >> m, size >> m, 3)))
                       for m in range(levels)),
        brdf_lut=brdf_lut() if lut is None else lut,
        diffuse=tuple(_rgba(np.broadcast_to(rgb * value, (6, irradiance_size, irradiance_size, 3)))
                      for value in diffuse_values),
        diffuse_roughness=nodes)


def sky_radiance(d: np.ndarray) -> np.ndarray:
    """(..., 3) an analytic sky: blue zenith, pale horizon, dark ground, a broad warm sun lobe."""
    y = d[..., 1:2]
    zenith, horizon, ground = np.array([0.25, 0.45, 0.9]), np.array([0.9, 0.85, 0.8]), np.array([0.12, 0.1, 0.08])
    up = np.clip(y, 0.0, 1.0) ** 0.5
    sky = horizon * (1 - up) + zenith * up
    below = np.clip(-y * 4.0, 0.0, 1.0)
    base = sky * (1 - below) + ground * below
    sun_dir = np.array([0.5, 0.6, 0.62])
    sun_dir /= np.linalg.norm(sun_dir)
    sun = np.clip(d @ sun_dir, 0.0, 1.0)[..., None] ** 200 * np.array([60.0, 50.0, 40.0])
    return base + sun


def _texel_solid_angles(size: int) -> np.ndarray:
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    t, s = np.meshgrid(c, c, indexing="ij")
    return np.broadcast_to((2.0 / size) ** 2 / (1.0 + s * s + t * t) ** 1.5, (6, size, size))


def sky_environment(size: int = 32, levels: int = 6, skybox_size: int = 64, irradiance_size: int = 8,
                    lut: np.ndarray | None = None) -> Environment:
    """:func:`sky_radiance` as an Environment: prefiltered mips and E/π by brute force over a ``size``² source.

    Mip m (roughness m/(levels−1)): ∫ L(l) D(h) n·l dω / ∫ D(h) n·l dω with n = v = r (split sum),
    mip 0 the source itself. Pictures only; the tests that measure use constant environments.
    """
    src_dirs = face_directions(size).reshape(-1, 3)
    src = sky_radiance(src_dirs)
    omega = _texel_solid_angles(size).reshape(-1)
    mips = [_rgba(src.reshape(6, size, size, 3))]
    for m in range(1, levels):
        n = size >> m
        alpha = max(float(roughness_for_mip(m, levels)) ** 2, 1e-3)
        out_dirs = face_directions(n).reshape(-1, 3)
        out = np.empty((len(out_dirs), 3))
        for start in range(0, len(out_dirs), 256):
            nd = out_dirs[start:start + 256]
            n_dot_l = nd @ src_dirs.T
            n_dot_h = np.sqrt(np.clip((1.0 + n_dot_l) / 2.0, 0.0, 1.0))  # h = normalize(n + l)
            w = np.where(n_dot_l > 0, d_ggx(n_dot_h, alpha) * n_dot_l, 0.0) * omega
            out[start:start + 256] = (w @ src) / w.sum(axis=1, keepdims=True)
        mips.append(_rgba(out.reshape(6, n, n, 3)))
    irr_dirs = face_directions(irradiance_size).reshape(-1, 3)
    irr = (np.clip(irr_dirs @ src_dirs.T, 0.0, None) * omega) @ src / np.pi
    sh = np.zeros((9, 3), np.float32)
    sh[0] = (SH_Y00 * omega) @ src
    return Environment(
        skybox=_rgba(sky_radiance(face_directions(skybox_size))),
        irradiance_sh=sh,
        irradiance=_rgba(irr.reshape(6, irradiance_size, irradiance_size, 3)),
        specular=tuple(mips),
        brdf_lut=brdf_lut() if lut is None else lut)


# ----------------------------------------------------------------------------- cube lookup

def sample_cube_bilinear(faces: np.ndarray, dirs: np.ndarray, margin: float = 0.02):
    """Bilinear lookup of (6, N, N, C) ``faces`` along (..., 3) ``dirs``; returns (values, valid).

    ``valid`` is False where the four texels would straddle a face edge (seamless filtering
    there mixes faces; those pixels are left out of comparisons).
    """
    major, right, down = FACE_AXES[:, 0], FACE_AXES[:, 1], FACE_AXES[:, 2]
    n = faces.shape[1]
    flat = dirs.reshape(-1, 3)
    face = np.argmax(flat @ major.T, axis=1)
    ma = np.sum(flat * major[face], axis=1)
    s = np.sum(flat * right[face], axis=1) / ma
    t = np.sum(flat * down[face], axis=1) / ma
    x = (s + 1.0) / 2.0 * n - 0.5
    y = (t + 1.0) / 2.0 * n - 0.5
    valid = (x >= margin) & (x <= n - 1 - margin) & (y >= margin) & (y <= n - 1 - margin)
    x0 = np.clip(np.floor(x).astype(int), 0, n - 2)
    y0 = np.clip(np.floor(y).astype(int), 0, n - 2)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    f = faces.astype(np.float64)
    values = ((1 - fy) * ((1 - fx) * f[face, y0, x0] + fx * f[face, y0, x0 + 1])
              + fy * ((1 - fx) * f[face, y0 + 1, x0] + fx * f[face, y0 + 1, x0 + 1]))
    return values.reshape(dirs.shape[:-1] + (faces.shape[3],)), valid.reshape(dirs.shape[:-1])


# ----------------------------------------------------------------------------- geometry

def sphere_mesh(name: str, center, radius: float, material: str, subdivisions: int = 4) -> RenderMesh:
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    pos = np.asarray(sphere.vertices, np.float64)
    normals = pos / np.linalg.norm(pos, axis=1, keepdims=True)  # exact sphere normals
    pos = pos + np.asarray(center, np.float64)
    n = len(pos)
    tangents = np.tile(np.array([1, 0, 0, 1], np.float32), (n, 1))
    return RenderMesh(name, pos.astype(np.float32), normals.astype(np.float32), tangents,
                      np.zeros((n, 2), np.float32), np.asarray(sphere.faces, np.uint32), material)


def sphere_grid(metallic=(0.0, 0.5, 1.0), roughness=(0.0, 0.35, 0.7, 1.0), base_color=(1.0, 1.0, 1.0),
                radius: float = 0.42, spacing: float = 1.0):
    """Meshes and materials of a grid: rows metallic (top = first), columns roughness (left = first), at z = 0."""
    meshes, materials = [], {}
    rows, cols = len(metallic), len(roughness)
    for i, m in enumerate(metallic):
        for j, r in enumerate(roughness):
            name = f"m{i}r{j}"
            materials[name] = Material(name, base_color=tuple(base_color), metallic=float(m), roughness=float(r))
            center = ((j - (cols - 1) / 2) * spacing, ((rows - 1) / 2 - i) * spacing, 0.0)
            meshes.append(sphere_mesh(name, center, radius, name))
    return meshes, materials
