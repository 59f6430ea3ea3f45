"""Irradiance as nine spherical-harmonic coefficients (l ≤ 2): projection and evaluation."""

from __future__ import annotations

import math

import numpy as np

from penumbra_core.ibl import face_directions, texel_solid_angles


# Real spherical harmonics, l ≤ 2, in the order (0,0) (1,−1) (1,0) (1,1) (2,−2) (2,−1) (2,0) (2,1) (2,2)
# (Ramamoorthi & Hanrahan 2001, eq. 3; their 0.282095, 0.488603, 1.092548, 0.315392, 0.546274
# are these constants rounded), evaluated on world-space (x, y, z) as they are.
SH_CONSTANTS = (0.5 * math.sqrt(1 / math.pi), math.sqrt(3 / (4 * math.pi)), 0.5 * math.sqrt(15 / math.pi),
                0.25 * math.sqrt(5 / math.pi), 0.25 * math.sqrt(15 / math.pi))


#: Â_l, the clamped-cosine convolution factors for l = 0, 1, 2.
SH_COSINE_LOBE = (math.pi, 2.0 * math.pi / 3.0, math.pi / 4.0)


SH_BANDS = (0, 1, 1, 1, 2, 2, 2, 2, 2)


def sh9_basis(d: np.ndarray) -> np.ndarray:
    """(..., 9) float64 real SH basis values at unit directions (..., 3) (order in SH_CONSTANTS' note)."""
    d = np.asarray(d, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    c0, c1, c2, c3, c4 = SH_CONSTANTS
    return np.stack([np.full_like(x, c0), c1 * y, c1 * z, c1 * x, c2 * x * y, c2 * y * z,
                     c3 * (3 * z * z - 1), c2 * x * z, c4 * (x * x - y * y)], axis=-1)


def project_sh9(cube: np.ndarray) -> np.ndarray:
    """Radiance SH coefficients L_lm (9, C) float64 of a (6, n, n, C) radiance cube.

    L_lm = Σ_texels L · Y_lm(d) · ω: texel-centre directions, exact texel solid angles.
    """
    n = cube.shape[1]
    d = face_directions(n).reshape(-1, 3)
    w = np.tile(texel_solid_angles(n).reshape(-1), 6)
    basis = sh9_basis(d) * w[:, None]
    radiance = np.asarray(cube, dtype=np.float64).reshape(-1, cube.shape[-1])
    return np.einsum("tk,tc->kc", basis, radiance)


def sh9_irradiance(sh: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Irradiance E(n) = Σ Â_l L_lm Y_lm(n) (..., C) of radiance SH (9, C) at unit normals (..., 3).

    What the runtime evaluates; E/π is the radiance a white Lambertian surface reflects.
    """
    factors = np.array([SH_COSINE_LOBE[band] for band in SH_BANDS])
    return np.einsum("...k,kc->...c", sh9_basis(n) * factors, np.asarray(sh, dtype=np.float64))
