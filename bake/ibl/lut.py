"""The split-sum BRDF LUT (scale A, bias B), sampled from GGX's distribution of visible normals."""

from __future__ import annotations

import numpy as np

from bake.ibl.ggx import hammersley


def smith_ggx_correlated_vis(n_dot_v: np.ndarray, n_dot_l: np.ndarray, alpha: float) -> np.ndarray:
    """Height-correlated Smith visibility V = G₂/(4 N·L N·V) for GGX (Heitz 2014)."""
    a2 = alpha * alpha
    gv = n_dot_l * np.sqrt(n_dot_v * n_dot_v * (1.0 - a2) + a2)
    gl = n_dot_v * np.sqrt(n_dot_l * n_dot_l * (1.0 - a2) + a2)
    return 0.5 / (gv + gl)


def smith_lambda(cos_theta: np.ndarray, alpha: float) -> np.ndarray:
    """Smith's Λ for GGX: (−1 + √(1 + α² tan²θ))/2; G₁ = 1/(1 + Λ), height-correlated G₂ = 1/(1 + Λ(v) + Λ(l))."""
    c2 = np.clip(cos_theta * cos_theta, 1e-30, 1.0)
    return 0.5 * (-1.0 + np.sqrt(1.0 + alpha * alpha * (1.0 - c2) / c2))


def ggx_visible_normals(v: np.ndarray, xi: np.ndarray, alpha: float) -> np.ndarray:
    """Half vectors (..., K, 3) sampled from the GGX distribution of visible normals seen from ``v`` (..., 3).

    Heitz 2018, "Sampling the GGX distribution of visible normals" (tangent space, z = normal);
    ξ (K, 2) from :func:`hammersley`. The pdf of the reflected l is D_v(h)/(4 v·h), which makes
    f·(n·l)/pdf = F · G₂/G₁(v): far less variance at grazing angles than sampling D(h)(n·h).
    """
    vh = np.stack([alpha * v[..., 0], alpha * v[..., 1], v[..., 2]], axis=-1)
    vh /= np.linalg.norm(vh, axis=-1, keepdims=True)
    lensq = vh[..., 0] ** 2 + vh[..., 1] ** 2
    inv = np.where(lensq > 0, 1.0 / np.sqrt(np.maximum(lensq, 1e-300)), 0.0)
    t1 = np.stack([np.where(lensq > 0, -vh[..., 1] * inv, 1.0), np.where(lensq > 0, vh[..., 0] * inv, 0.0),
                   np.zeros_like(lensq)], axis=-1)
    t2 = np.cross(vh, t1)
    r = np.sqrt(xi[:, 0])
    phi = 2.0 * np.pi * xi[:, 1]
    p1 = r * np.cos(phi)
    p2 = r * np.sin(phi)
    s = 0.5 * (1.0 + vh[..., 2])[..., None]
    p2 = (1.0 - s) * np.sqrt(1.0 - p1 * p1) + s * p2
    p3 = np.sqrt(np.maximum(0.0, 1.0 - p1 * p1 - p2 * p2))
    nh = p1[..., None] * t1[..., None, :] + p2[..., None] * t2[..., None, :] + p3[..., None] * vh[..., None, :]
    ne = nh * np.array([alpha, alpha, 1.0])
    np.maximum(ne[..., 2], 0.0, out=ne[..., 2])
    ne /= np.sqrt(np.einsum("...k,...k->...", ne, ne))[..., None]
    return ne


def brdf_lut(size: int = 128, samples: int = 1024) -> np.ndarray:
    """(size, size, 2) float32 split-sum scale A and bias B: ∫ f·cos = F0·A + B.

    The integral of :func:`brdf_lut_numpy` (same samples, same formulas), compiled
    (:func:`bake.ibl.kernels.brdf_lut_cells`): one cell per loop, its samples summed in order
    in float64, rows split across threads; the bytes do not depend on the thread count.
    Layout as :func:`brdf_lut_numpy` (what runtime/gpu_environment.py and
    penumbra_core.ibl.brdf_lut_moments read), and the same float32 bytes at the sizes
    tests/test_ibl.py checks and at the bake's 128²/1024, so brdf_lut step version 1 holds.
    """
    from bake.ibl import kernels

    xi = hammersley(samples)
    phi = 2.0 * np.pi * xi[:, 1]
    out = np.empty((size, size, 2), dtype=np.float64)
    kernels.brdf_lut_cells(np.sqrt(xi[:, 0]), np.cos(phi), np.sin(phi), out)
    return out.astype(np.float32)


def brdf_lut_numpy(size: int = 128, samples: int = 1024) -> np.ndarray:
    """(size, size, 2) float32 split-sum scale A and bias B in numpy (brdf_lut step version 1; the reference).

    Row r ↔ perceptual roughness (r + 0.5)/size (α = roughness²), column c ↔
    N·V = (c + 0.5)/size. GGX NDF, height-correlated Smith G₂ (Heitz 2014),
    Schlick F = F0 + (1 − F0)(1 − V·H)⁵. ``samples`` Hammersley half vectors per
    cell from the distribution of visible normals (:func:`ggx_visible_normals`),
    so each sample weighs G = G₂/G₁(v) where N·L > 0: A = mean[(1 − Fc) G],
    B = mean[Fc G], Fc = (1 − V·H)⁵.
    """
    cells = (np.arange(size, dtype=np.float64) + 0.5) / size
    lut = np.empty((size, size, 2), dtype=np.float32)
    for row, roughness in enumerate(cells):
        lut[row] = split_sum_row(roughness, size, samples)
    return lut


def split_sum_row(roughness: float, columns: int, samples: int) -> np.ndarray:
    """(columns, 2) float64 (A, B) of :func:`brdf_lut_numpy` for one perceptual ``roughness``, at
    N·V = (c + 0.5)/columns; ``samples`` Hammersley visible normals per cell (the LUT's own formulas,
    for roughness values between its rows)."""
    n_dot_v = ((np.arange(columns, dtype=np.float64) + 0.5) / columns)[:, None]  # broadcast against samples
    v = np.concatenate([np.sqrt(1.0 - n_dot_v * n_dot_v), np.zeros_like(n_dot_v), n_dot_v], axis=1)
    alpha = roughness * roughness
    h = ggx_visible_normals(v, hammersley(samples), alpha)  # (S, K, 3)
    v_dot_h = np.maximum(np.einsum("sk,sjk->sj", v, h), 0.0)
    n_dot_l = 2.0 * v_dot_h * h[..., 2] - n_dot_v
    lambda_v = smith_lambda(n_dot_v, alpha)
    g = np.where(n_dot_l > 0.0, (1.0 + lambda_v) / (1.0 + lambda_v + smith_lambda(n_dot_l, alpha)), 0.0)
    fc = (1.0 - v_dot_h) ** 5
    return np.stack([((1.0 - fc) * g).mean(axis=1), (fc * g).mean(axis=1)], axis=-1)
