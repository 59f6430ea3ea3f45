"""The irradiance cube, E/π, and its kernel-weighted kin, by direct convolution of a radiance mip."""

from __future__ import annotations

import numpy as np

from bake.ibl.bright import BrightTexels
from penumbra_core.ibl import face_directions, texel_solid_angles

#: The cosine alone: w(μ) = 1 (two samples, so the table interpolates).
COSINE_KERNEL = np.ones((1, 2))


def irradiance_cube(mips: list[np.ndarray], size: int = 32, source_size: int = 32,
                    bright: "BrightTexels | None" = None) -> np.ndarray:
    """(6, size, size, C) float32 E/π by direct cosine convolution (:func:`zonal_cubes` with w = 1).

    Uses the level of ``mips`` (a :func:`box_mip_chain`) whose face is
    ``source_size`` (or the base when smaller): E(n)/π = Σ L max(0, n·d) ω / Σ max(0, n·d) ω
    over all its texels (the normalisation puts the discrete value of π in the
    denominator, so a constant environment L gives exactly L), plus, when the
    mips were made from a :func:`split_bright` clamped cube, the exact
    Σ R max(0, n·d) ω / π of its bright excess. No SH truncation: no ringing
    and no negative lobes opposite a bright sun.
    """
    return zonal_cubes(mips, COSINE_KERNEL, size, source_size, bright)[0]


def zonal_cubes(mips: list[np.ndarray], kernels: np.ndarray, size: int = 32, source_size: int = 32,
                bright: "BrightTexels | None" = None) -> np.ndarray:
    """(K, 6, size, size, C) float32: cube k = ∫ L(l) w_k(n·l) (n·l)⁺ dl / π for each kernel row.

    ``kernels`` (K, J) float64: w_k(μ) tabulated at μ = (j + 0.5)/J, linear between the samples and
    clamped outside, with 2∫ w_k μ dμ = 1. Over the texels of the ``source_size`` mip both sums are
    weighted by w_k (Σ L w μ ω / Σ w μ ω, so a constant environment L gives exactly L), and the
    bright excess adds Σ R w_k(μ) μ ω / π exactly. All kernels in one compiled pass over the source
    (:func:`bake.ibl.kernels.zonal_convolution`: float64 sums in a fixed order per output texel).
    """
    from bake.ibl import kernels as compiled

    kernels = np.ascontiguousarray(kernels, dtype=np.float64)
    source = next((m for m in mips if m.shape[1] <= source_size), mips[-1])
    m = source.shape[1]
    normals = face_directions(size).reshape(-1, 3).astype(np.float64)
    radiance = np.ascontiguousarray(source.reshape(-1, source.shape[-1]), dtype=np.float64)
    out = np.empty((len(kernels), len(normals), radiance.shape[1]))
    compiled.zonal_convolution(normals, face_directions(m).reshape(-1, 3).astype(np.float64),
                               np.tile(texel_solid_angles(m).reshape(-1), 6).astype(np.float64), radiance,
                               kernels, out)
    if bright is not None and bright.count:
        cos = np.maximum(normals @ bright.directions.T, 0.0)
        for k, kernel in enumerate(kernels):
            weighted = cos * kernel_at(kernel, cos) * bright.solid_angle[None, :]
            out[k] += weighted @ bright.radiance / np.pi
    return out.astype(np.float32).reshape(len(kernels), 6, size, size, -1)


def kernel_at(kernel: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """w(μ) of a kernel tabulated at μ = (j + 0.5)/J: linear between the samples, clamped outside."""
    samples = (np.arange(len(kernel)) + 0.5) / len(kernel)
    return np.interp(np.clip(mu, 0.0, 1.0), samples, kernel)
