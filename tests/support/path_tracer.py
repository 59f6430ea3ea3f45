"""A Monte-Carlo reference of Penumbra's BRDF lit by an environment and point lights (numpy).

What the real-time lighting approximates, computed without its approximations:

    L_o(v) = ∫ L_env(l) f(v, l) (n·l)⁺ dω_l   (+ Σ_lights f(v, l) I n·l / d²)

for one convex object (a sphere never sees itself: depth-2 path tracing is
exactly this integral). ``L_env`` is the environment cube as the runtime
sees it at mip 0 (the baked skybox, bilinear and seamless across faces),
``f`` the documented BRDF evaluated exactly (docs/runtime.md, "The BRDF"):
no split sum, no prefiltered cube, no LUT — the directional albedos that the
BRDF itself contains (energy compensation, the diffuse split) come from a
dense high-sample integration (:class:`Albedo`), not from the 128² LUT.

Estimator: multiple importance sampling (balance heuristic) of two strategies,
K samples each per pixel: the BRDF (a mixture of Heitz's 2018 distribution of
visible normals for the specular lobe and the cosine for the diffuse and
multiple-scattering lobes) and the environment (texels chosen ∝ luminance ×
solid angle of the 3×3-dilated cube, uniform in face coordinates inside the
texel). Both pdfs are exact, so the estimate is unbiased whatever the
bilinear radiance does inside a texel. Per pixel it also returns the standard
error (pairs of one sample of each strategy are the i.i.d. draws).

``model`` selects the BRDF: ``"v2"`` (the current one: single-scattering
GGX + the Kulla–Conty multiple-scattering lobe + the reciprocal,
energy-conserving diffuse of the dielectric layer; metallic blends the
dielectric and the metal linearly) or ``"v1"`` (the model before issue 10:
single-scattering GGX + Lambert × (1 − F(v·h))), kept to report the
before/after figures.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from bake.ibl.cube import CubeChain
from bake.ibl.ggx import tangent_frames
from penumbra_core.ibl import FACE_AXES

MIN_PERCEPTUAL_ROUGHNESS = 0.045  # shaders/lighting/brdf.glsl


# ----------------------------------------------------------------------------- microfacet pieces

def alpha_of(roughness: float) -> float:
    return float(np.clip(roughness, MIN_PERCEPTUAL_ROUGHNESS, 1.0)) ** 2


def ggx_d(cos_h, alpha):
    a2 = alpha * alpha
    k = cos_h * cos_h * (a2 - 1.0) + 1.0
    return a2 / (np.pi * k * k)


def smith_lambda(cos_t, alpha):
    c2 = np.clip(cos_t * cos_t, 1e-30, 1.0)
    return 0.5 * (-1.0 + np.sqrt(1.0 + alpha * alpha * (1.0 - c2) / c2))


def g2_correlated(cos_v, cos_l, alpha):
    return 1.0 / (1.0 + smith_lambda(cos_v, alpha) + smith_lambda(cos_l, alpha))


def sample_vndf(v, alpha, u1, u2):
    """Half vectors (P, K, 3), tangent space, from the GGX visible normals of v (P, 3) (Heitz 2018)."""
    vh = np.stack([alpha * v[:, 0], alpha * v[:, 1], v[:, 2]], axis=-1)
    vh /= np.linalg.norm(vh, axis=-1, keepdims=True)
    lensq = vh[:, 0] ** 2 + vh[:, 1] ** 2
    inv = 1.0 / np.sqrt(np.maximum(lensq, 1e-30))
    t1 = np.where((lensq > 1e-20)[:, None], np.stack([-vh[:, 1] * inv, vh[:, 0] * inv, 0 * inv], -1),
                  np.array([1.0, 0.0, 0.0]))
    t2 = np.cross(vh, t1)
    r = np.sqrt(u1)
    phi = 2.0 * np.pi * u2
    p1 = r * np.cos(phi)
    p2 = r * np.sin(phi)
    s = 0.5 * (1.0 + vh[:, 2:3])
    p2 = (1.0 - s) * np.sqrt(np.maximum(0.0, 1.0 - p1 * p1)) + s * p2
    p3 = np.sqrt(np.maximum(0.0, 1.0 - p1 * p1 - p2 * p2))
    nh = p1[..., None] * t1[:, None] + p2[..., None] * t2[:, None] + p3[..., None] * vh[:, None]
    ne = np.stack([alpha * nh[..., 0], alpha * nh[..., 1], np.maximum(nh[..., 2], 0.0)], -1)
    return ne / np.linalg.norm(ne, axis=-1, keepdims=True)


@dataclass(frozen=True)
class Albedo:
    """Single-scattering directional albedos of one roughness, by dense integration.

    ``a(μ)``, ``b(μ)``: ∫ f_ss/F · (1 − Fc) cos and ∫ f_ss/F · Fc cos, Fc = (1 − v·h)⁵, so that
    E_ss(μ, F0) = F0·a + b; ``a_avg``, ``b_avg``: their cosine-weighted hemispherical means
    2∫ a(μ) μ dμ. 4096 VNDF samples at each of 512 μ (relative noise < 1e-3), linear in μ.
    """

    mu: np.ndarray
    a_table: np.ndarray
    b_table: np.ndarray
    a_avg: float
    b_avg: float

    def a(self, mu):
        return np.interp(mu, self.mu, self.a_table)

    def b(self, mu):
        return np.interp(mu, self.mu, self.b_table)


@lru_cache(maxsize=64)
def albedo(alpha: float, points: int = 512, samples: int = 4096) -> Albedo:
    rng = np.random.default_rng(12345)
    mu = (np.arange(points) + 0.5) / points
    a_t = np.empty(points)
    b_t = np.empty(points)
    for start in range(0, points, 32):
        m = mu[start:start + 32]
        v = np.stack([np.sqrt(1 - m * m), 0 * m, m], -1)
        u = rng.random((len(m), samples, 2))
        h = sample_vndf(v, alpha, u[..., 0], u[..., 1])
        vdh = np.maximum(np.einsum("pk,pjk->pj", v, h), 0.0)
        cos_l = 2 * vdh * h[..., 2] - m[:, None]
        lv = smith_lambda(m, alpha)[:, None]
        g = np.where(cos_l > 0, (1 + lv) / (1 + lv + smith_lambda(np.maximum(cos_l, 1e-9), alpha)), 0.0)
        fc = (1 - vdh) ** 5
        a_t[start:start + 32] = ((1 - fc) * g).mean(axis=1)
        b_t[start:start + 32] = (fc * g).mean(axis=1)
    w = 2 * mu / points
    return Albedo(mu, a_t, b_t, float((a_t * w).sum()), float((b_t * w).sum()))


# ----------------------------------------------------------------------------- the BRDF

@dataclass(frozen=True)
class Material:
    base_color: tuple
    metallic: float
    roughness: float

    @property
    def f0(self) -> np.ndarray:
        c = np.asarray(self.base_color, np.float64)
        return 0.04 * (1 - self.metallic) + c * self.metallic


def brdf_cos(model: str, mat: Material, v, l):
    """(P, K, 3) f(v, l)·(n·l)⁺ in tangent space (n = z); v (P, 3), l (P, K, 3) unit."""
    alpha = alpha_of(mat.roughness)
    c = np.asarray(mat.base_color, np.float64)
    f0 = mat.f0
    cos_v = np.maximum(v[:, 2], 1e-4)[:, None]
    cos_l = l[..., 2]
    ok = cos_l > 0
    cl = np.maximum(cos_l, 1e-9)
    h = v[:, None, :] + l
    h /= np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-12)
    cos_h = np.clip(h[..., 2], 0, 1)
    vdh = np.clip(np.sum(v[:, None, :] * h, -1), 0, 1)
    fc = ((1 - vdh) ** 5)[..., None]
    fresnel = f0 + (1 - f0) * fc
    # D G₂ F / (4 n·v n·l) × n·l
    spec = (ggx_d(cos_h, alpha) * g2_correlated(cos_v, cl, alpha) / (4 * cos_v))[..., None] * fresnel
    if model == "v1":
        diffuse = (1 - mat.metallic) * (1 - fresnel) * c / np.pi * cl[..., None]
        out = spec + diffuse
    elif model == "v2":
        alb = albedo(alpha)
        e1 = lambda mu: alb.a(mu) + alb.b(mu)  # noqa: E731  F0 = 1
        e_avg = alb.a_avg + alb.b_avg
        def fms(f):
            f_avg = f + (1 - f) / 21.0
            return f_avg * f_avg * e_avg / (1 - f_avg * (1 - e_avg))

        f_ms_d = fms(0.04)
        f_ms = (1 - mat.metallic) * f_ms_d + mat.metallic * fms(c)
        ms = f_ms * ((1 - e1(cos_v)) * (1 - e1(cl)) / (np.pi * max(1 - e_avg, 1e-6)))[..., None]
        e_d = lambda mu: 0.04 * alb.a(mu) + alb.b(mu) + f_ms_d * (1 - e1(mu))  # noqa: E731
        e_d_avg = 0.04 * alb.a_avg + alb.b_avg + f_ms_d * (1 - e_avg)
        diffuse = ((1 - mat.metallic) * c / np.pi
                   * ((1 - e_d(cos_v)) * (1 - e_d(cl)) / max(1 - e_d_avg, 1e-6))[..., None])
        out = spec + (ms + diffuse) * cl[..., None]
    else:
        raise ValueError(model)
    return np.where(ok[..., None], out, 0.0)


# ----------------------------------------------------------------------------- the environment

class Environment:
    """A cube (6, N, N, 3) of linear radiance: bilinear seamless lookups, importance sampling by texel."""

    def __init__(self, faces: np.ndarray):
        faces = np.asarray(faces, np.float64)[..., :3]
        self.faces = faces
        self.n = n = faces.shape[1]
        self.chain = CubeChain.from_mips([faces.astype(np.float32)])
        lum = faces.mean(axis=-1)
        pad = np.pad(lum, ((0, 0), (1, 1), (1, 1)), mode="edge")
        dil = np.max([pad[:, i:i + n, j:j + n] for i in range(3) for j in range(3)], axis=0)
        c = (np.arange(n) + 0.5) / n * 2 - 1
        t, s = np.meshgrid(c, c, indexing="ij")
        self.texel_area = (2.0 / n) ** 2  # in face coordinates
        omega = self.texel_area / (1 + s * s + t * t) ** 1.5
        w = (dil + 1e-3 * dil.mean()) * omega[None]
        self.p_texel = (w / w.sum()).ravel()
        self.cdf = np.cumsum(self.p_texel)
        self.cdf /= self.cdf[-1]

    def radiance(self, d: np.ndarray) -> np.ndarray:
        shape = d.shape[:-1]
        return self.chain.sample(d.reshape(-1, 3)).astype(np.float64).reshape(shape + (3,))

    def _locate(self, d):
        major = FACE_AXES[:, 0]
        face = np.argmax(d @ major.T, axis=-1)
        ma = np.sum(d * major[face], -1)
        s = np.sum(d * FACE_AXES[face, 1], -1) / ma
        t = np.sum(d * FACE_AXES[face, 2], -1) / ma
        j = np.clip(((s + 1) * 0.5 * self.n).astype(np.int64), 0, self.n - 1)
        i = np.clip(((t + 1) * 0.5 * self.n).astype(np.int64), 0, self.n - 1)
        return face, i, j, s, t

    def pdf(self, d: np.ndarray) -> np.ndarray:
        face, i, j, s, t = self._locate(d)
        p = self.p_texel[(face * self.n + i) * self.n + j]
        return p / self.texel_area * (1 + s * s + t * t) ** 1.5

    def sample(self, u: np.ndarray):
        """Directions (..., 3) and their pdf from uniform u (..., 3)."""
        k = np.minimum(np.searchsorted(self.cdf, u[..., 0], side="right"), len(self.cdf) - 1)
        face, rest = np.divmod(k, self.n * self.n)
        i, j = np.divmod(rest, self.n)
        s = (j + u[..., 1]) / self.n * 2 - 1
        t = (i + u[..., 2]) / self.n * 2 - 1
        d = FACE_AXES[face, 0] + s[..., None] * FACE_AXES[face, 1] + t[..., None] * FACE_AXES[face, 2]
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        p = self.p_texel[k] / self.texel_area * (1 + s * s + t * t) ** 1.5
        return d, p


# ----------------------------------------------------------------------------- the integrator

def lobe_probability(mat: Material) -> float:
    return 0.9 if mat.metallic >= 1.0 else 0.5 + 0.4 * mat.metallic


def render_environment(env: Environment, mat: Material, n: np.ndarray, v: np.ndarray, samples: int = 512,
                       model: str = "v2", seed: int = 0, chunk: int = 64, incoming=None):
    """Reference radiance (P, 3) and its standard error (P, 3) at pixels with normals n and view directions v.

    ``incoming``: None (the environment alone), or a callable (pixels (p,) int64 indices into n,
    dirs (p, K, 3) unit world directions, radiance (p, K, 3) the environment's along them) →
    (p, K, 3) the radiance that really arrives along them (e.g. another object's where one is in
    the way: tests/support/path_tracer_scenes.py::neighbour_aware_reference). It draws no random
    numbers, so pixels where it returns the environment's radiance unchanged get the same result
    bit for bit.
    """
    rng = np.random.default_rng(seed)
    alpha = alpha_of(mat.roughness)
    ps = lobe_probability(mat)
    out = np.zeros((len(n), 3))
    err = np.zeros((len(n), 3))
    for start in range(0, len(n), chunk):
        sl = slice(start, start + chunk)
        nn = n[sl]
        t, b = tangent_frames(nn)
        to_tangent = np.stack([t, b, nn], axis=1)  # (P, 3, 3): rows T, B, N
        vt = np.einsum("pij,pj->pi", to_tangent, v[sl])
        vt[:, 2] = np.maximum(vt[:, 2], 1e-4)
        vt /= np.linalg.norm(vt, axis=-1, keepdims=True)
        p = len(nn)
        u = rng.random((p, samples, 6))
        # strategy 1: the BRDF mixture
        h = sample_vndf(vt, alpha, u[..., 0], u[..., 1])
        l_spec = 2 * np.sum(vt[:, None] * h, -1, keepdims=True) * h - vt[:, None]
        r = np.sqrt(u[..., 0])
        phi = 2 * np.pi * u[..., 1]
        l_cos = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(0, 1 - u[..., 0]))], -1)
        pick = (u[..., 2] < ps)[..., None]
        l_b = np.where(pick, l_spec, l_cos)
        # strategy 2: the environment
        l_e_world, _ = env.sample(u[..., 3:6])
        l_e = np.einsum("pij,pkj->pki", to_tangent, l_e_world)
        total = np.zeros((p, samples, 3))
        for lt in (l_b, l_e):
            lw = np.einsum("pji,pkj->pki", to_tangent, lt)  # tangent → world
            lt = lt / np.linalg.norm(lt, axis=-1, keepdims=True)
            pdf_brdf = _pdf_brdf(vt, lt, alpha, ps)
            pdf_env = env.pdf(lw)
            f = brdf_cos(model, mat, vt, lt)
            radiance = env.radiance(lw)
            if incoming is not None:
                radiance = incoming(np.arange(start, start + p), lw, radiance)
            total += f * radiance / np.maximum(pdf_brdf + pdf_env, 1e-30)[..., None]
        out[sl] = total.mean(axis=1)
        err[sl] = total.std(axis=1) / np.sqrt(samples)
    return out, err


def _pdf_brdf(v, l, alpha, ps):
    cos_v = v[:, 2][:, None]
    cos_l = l[..., 2]
    h = v[:, None, :] + l
    h /= np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-12)
    cos_h = np.clip(h[..., 2], 0, 1)
    vdh = np.sum(v[:, None] * h, -1)
    g1 = 1.0 / (1.0 + smith_lambda(cos_v, alpha))
    p_spec = np.where((vdh > 0) & (cos_l > 0), g1 * ggx_d(cos_h, alpha) / (4 * cos_v), 0.0)
    p_cos = np.maximum(cos_l, 0.0) / np.pi
    return ps * p_spec + (1 - ps) * p_cos


def render_point_light(mat: Material, n, v, position, light_position, light_radiance, model: str = "v2"):
    """Exact radiance (P, 3) of a point light (irradiance light_radiance·n·l/d²) at pixels: no integral needed."""
    t, b = tangent_frames(n)
    to_tangent = np.stack([t, b, n], axis=1)
    to_light = np.asarray(light_position, np.float64) - position
    d2 = np.sum(to_light ** 2, -1)
    lw = to_light / np.sqrt(d2)[:, None]
    vt = np.einsum("pij,pj->pi", to_tangent, v)
    lt = np.einsum("pij,pj->pi", to_tangent, lw)
    f = brdf_cos(model, mat, vt, lt[:, None, :])[:, 0]
    return f * np.asarray(light_radiance, np.float64) / d2[:, None]


def directional_albedo(model: str, mat: Material, cos_v: float, samples: int = 200_000, seed: int = 1) -> np.ndarray:
    """∫ f(v, l) (n·l)⁺ dω_l (RGB) by cosine-weighted and VNDF-mixture sampling (the furnace of the exact BRDF)."""
    rng = np.random.default_rng(seed)
    v = np.array([[np.sqrt(1 - cos_v * cos_v), 0.0, cos_v]])
    alpha = alpha_of(mat.roughness)
    ps = 0.5
    u = rng.random((1, samples, 3))
    h = sample_vndf(v, alpha, u[..., 0], u[..., 1])
    l_spec = 2 * np.sum(v[:, None] * h, -1, keepdims=True) * h - v[:, None]
    r = np.sqrt(u[..., 0])
    phi = 2 * np.pi * u[..., 1]
    l_cos = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(0, 1 - u[..., 0]))], -1)
    l = np.where((u[..., 2] < ps)[..., None], l_spec, l_cos)
    l = l / np.linalg.norm(l, axis=-1, keepdims=True)
    f = brdf_cos(model, mat, v, l)
    return (f / np.maximum(_pdf_brdf(v, l, alpha, ps), 1e-30)[..., None]).mean(axis=1)[0]
