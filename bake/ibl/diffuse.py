"""The diffuse irradiance cubes: the environment convolved with the BRDF's own diffuse kernel.

Penumbra's diffuse lobe is reciprocal (docs/runtime.md, "The BRDF"):

    f_d(v, l) = (1 − metallic) c/π · (1 − e_d(n·v)) (1 − e_d(n·l)) / (1 − e_d,avg),

e_d(μ) the dielectric layer's whole specular albedo at roughness r. Lit by an
environment, its l-half is a convolution of the radiance with the zonal
kernel w_r(μ) μ, w_r = (1 − e_d(μ)) / (1 − e_d,avg):

    L_d(v) = (1 − metallic) c (1 − e_d(n·v)) · D_r(n),   D_r(n) = ∫ L(l) w_r(n·l) (n·l)⁺ dl / π.

The plain irradiance cube is D with w = 1. For a rough surface w_r is nearly
flat, but a smooth dielectric reflects most of what arrives at grazing
incidence, so w_0(μ) falls to 0.24 at μ = 0.05: light from low over the
horizon (a sun, a window seen edge-on) lights its diffuse far less than the
cosine alone says. The bake convolves one cube per roughness node
(``IBLSettings.diffuse_roughness``); the shader interpolates D linearly in
roughness between the two nodes around the pixel's. Since 2∫ w_r μ dμ = 1, a
uniform environment still gives D = L at every roughness.

e_d comes from the split-sum formulas of the LUT (:func:`bake.ibl.lut.split_sum_row`,
evaluated at the node's roughness with the LUT's columns and sample count) and
the shader's multiple-scattering Fresnel, so the kernel is the one the shader's
``e_d`` describes.
"""

from __future__ import annotations

import numpy as np

from bake.ibl.bright import BrightTexels
from bake.ibl.irradiance import zonal_cubes
from bake.ibl.lut import split_sum_row

DIELECTRIC_F0 = 0.04  # shaders/lighting/brdf.glsl: specular_f0 at metallic 0


def multiscatter_fresnel(f0: float, e_avg: float) -> float:
    """Kulla & Conty's F_ms = F_avg² E_avg / (1 − F_avg (1 − E_avg)), F_avg = F0 + (1 − F0)/21 (Schlick)."""
    f_avg = f0 + (1.0 - f0) / 21.0
    return f_avg * f_avg * e_avg / (1.0 - f_avg * (1.0 - e_avg))


def diffuse_kernels(roughness: tuple[float, ...], columns: int = 128, samples: int = 1024) -> np.ndarray:
    """(K, columns) float64 w_r(μ) at μ = (j + 0.5)/columns for each perceptual roughness node.

    With (A, B) of the split sum at (μ, r) and their midpoint moments (A_avg, B_avg) = 2/J Σ (A, B) μ
    (as ``penumbra_core.ibl.brdf_lut_moments``): E = A + B, E_avg = A_avg + B_avg,
    e_d = 0.04 A + B + F_ms(0.04) (1 − E), e_d,avg likewise, w = (1 − e_d)/(1 − e_d,avg);
    2/J Σ w μ = 1 exactly.
    """
    mu = (np.arange(columns) + 0.5) / columns
    out = np.empty((len(roughness), columns))
    for k, r in enumerate(roughness):
        ab = split_sum_row(float(r), columns, samples)
        a_avg, b_avg = 2.0 / columns * (ab * mu[:, None]).sum(axis=0)
        f_ms = multiscatter_fresnel(DIELECTRIC_F0, a_avg + b_avg)
        e_d = DIELECTRIC_F0 * ab[:, 0] + ab[:, 1] + f_ms * (1.0 - ab.sum(axis=1))
        e_d_avg = DIELECTRIC_F0 * a_avg + b_avg + f_ms * (1.0 - a_avg - b_avg)
        out[k] = (1.0 - e_d) / (1.0 - e_d_avg)
    return out


def diffuse_cubes(mips: list[np.ndarray], roughness: tuple[float, ...], size: int = 32, source_size: int = 32,
                  bright: BrightTexels | None = None, columns: int = 128, samples: int = 1024) -> np.ndarray:
    """(K, 6, size, size, C) float32 D_r for each roughness node: :func:`~bake.ibl.irradiance.zonal_cubes`
    with the nodes' :func:`diffuse_kernels` (same source mip and bright-texel sum as the irradiance cube)."""
    return zonal_cubes(mips, diffuse_kernels(roughness, columns, samples), size, source_size, bright)
