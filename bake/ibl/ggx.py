"""GGX sampling shared by the specular prefilter and the BRDF LUT: Hammersley points, D, frames."""

from __future__ import annotations

import numpy as np


def hammersley(count: int) -> np.ndarray:
    """(count, 2) float64 Hammersley points: ((i + 0.5)/count, radical inverse base 2 of i)."""
    i = np.arange(count, dtype=np.uint64)
    bits = np.zeros(count, dtype=np.uint64)
    for b in range(32):
        bits |= ((i >> np.uint64(b)) & np.uint64(1)) << np.uint64(31 - b)
    return np.stack([(np.arange(count) + 0.5) / count, bits.astype(np.float64) / 2.0**32], axis=1)


def ggx_half_vectors(xi: np.ndarray, alpha: float, xi_max: float = 1.0) -> np.ndarray:
    """(K, 3) tangent-space half vectors (z = normal) distributed as D_GGX(h)·(n·h).

    ξ₁ ∈ (0, 1) is scaled into (0, xi_max), which restricts θ_h to where
    cos²θ_h ≥ (1 − xi_max)/(1 + (α² − 1) xi_max) (the pdf then grows by 1/xi_max).
    """
    a2 = alpha * alpha
    u = xi[:, 0] * xi_max
    cos2 = (1.0 - u) / (1.0 + (a2 - 1.0) * u)
    cos_t = np.sqrt(cos2)
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos2))
    phi = 2.0 * np.pi * xi[:, 1]
    return np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=1)


def ggx_d(n_dot_h: np.ndarray, alpha: float) -> np.ndarray:
    """GGX (Trowbridge-Reitz) normal distribution D(h), α = perceptual roughness²."""
    a2 = alpha * alpha
    k = n_dot_h * n_dot_h * (a2 - 1.0) + 1.0
    return a2 / (np.pi * k * k)


def tangent_frames(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangent T and bitangent B (..., 3) for unit normals (..., 3).

    Duff et al. 2017 ("Building an orthonormal basis, revisited"): branch-free,
    deterministic, continuous except across the plane z = 0.
    """
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    sign = np.where(z >= 0, 1.0, -1.0).astype(n.dtype)
    a = -1.0 / (sign + z)
    b = x * y * a
    t = np.stack([1.0 + sign * x * x * a, sign * b, -sign * x], axis=-1)
    bt = np.stack([b, sign + y * y * a, -y], axis=-1)
    return t, bt
