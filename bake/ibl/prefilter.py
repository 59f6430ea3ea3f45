"""The GGX-prefiltered specular mip chain (filtered importance sampling plus the exact bright part).

Mip m of the chain holds perceptual roughness m / (levels − 1)
(:func:`penumbra_core.ibl.roughness_for_mip`), GGX α = roughness²; every
sample set is deterministic (Hammersley), so two bakes give the same bytes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from bake.ibl import kernels
from bake.ibl.bright import BrightTexels
from bake.ibl.cube import CubeChain, _face_components, direction_to_face
from bake.ibl.ggx import ggx_d, ggx_half_vectors, hammersley, tangent_frames
from penumbra_core.ibl import face_directions, roughness_for_mip


#: Křivánek & Colbert add 1 to the footprint lod (each sample reads a texel twice as wide as its
#: footprint) to hide fireflies; with the bright texels taken out (split_bright) a smaller offset is
#: both sharper and closer to the brute-force integral (docs/ibl.md, "Sample counts").
DEFAULT_LOD_OFFSET = 0.25


@dataclass(frozen=True)
class SpecularSamples:
    """The per-sample constants of one prefiltered mip: reflection coefficients, weights and lods.

    With N = V = R, the reflected direction of half vector h = (hx, hy, hz) is
    L = 2hz·hx·T + 2hz·hy·B + (2hz² − 1)·N: its coefficients ``coef`` (K, 3)
    and N·L do not depend on the texel, nor does the filtered lod.
    """

    coef: np.ndarray  # (K, 3)
    weight: np.ndarray  # (K,) N·L, normalised to sum to 1
    lod: np.ndarray  # (K,) source mip level to read


def specular_samples(roughness: float, count: int, source_size: int,
                     lod_offset: float = DEFAULT_LOD_OFFSET) -> SpecularSamples:
    """GGX samples for perceptual ``roughness`` with Křivánek & Colbert's filtered lods.

    Only half vectors with N·L > 0 are generated (ξ₁ restricted, pdf rescaled).
    Each sample's pdf in light directions is p(l) = D(h)/4 / xi_max (N = V); its
    footprint Ωs = 1/(K p(l)) against the base texel Ωp = 4π/(6 n²) gives
    lod = max(0, ½ log₂(Ωs/Ωp) + ``lod_offset``).
    """
    alpha = max(float(roughness) ** 2, 1e-4)
    xi_max = 1.0 / (1.0 + alpha * alpha)  # cos²θ_h > ½ ⇔ N·L > 0
    h = ggx_half_vectors(hammersley(count), alpha, xi_max)
    hz = h[:, 2]
    coef = np.stack([2 * hz * h[:, 0], 2 * hz * h[:, 1], 2 * hz * hz - 1], axis=1)
    n_dot_l = coef[:, 2]
    pdf = ggx_d(hz, alpha) / 4.0 / xi_max
    omega_s = 1.0 / (count * pdf)
    omega_p = 4.0 * np.pi / (6.0 * source_size * source_size)
    lod = 0.5 * np.log2(omega_s / omega_p) + lod_offset
    return SpecularSamples(coef=coef, weight=n_dot_l / n_dot_l.sum(), lod=np.maximum(lod, 0.0))


@lru_cache(maxsize=64)
def ggx_lobe_norm(alpha: float, steps: int = 200_000) -> float:
    """W(α) = ∫ D(h) max(0, N·l) dω_l with N = V: the denominator the prefilter normalises by.

    With N = V, l = 2(N·h)h − N and dω_l = 4(N·h) dω_h, so
    W = ∫₀^{π/4} D(θ)(2cos²θ − 1)·4cos θ·2π sin θ dθ (midpoint rule).
    """
    theta = (np.arange(steps) + 0.5) / steps * (np.pi / 4)
    c = np.cos(theta)
    integrand = ggx_d(c, alpha) * (2 * c * c - 1) * 4 * c * 2 * np.pi * np.sin(theta)
    return float(integrand.sum() * (np.pi / 4) / steps)


def bright_specular(bright: BrightTexels, roughness: float, normals: np.ndarray) -> np.ndarray:
    """(T, C) exact GGX prefilter of the sparse bright excess at unit directions (T, 3).

    Σ_i R_i D(N·h_i) max(0, N·l_i) ω_i / W(α), h_i = normalize(N + l_i): the
    same integral the sampled part estimates, summed over every bright texel
    (compiled, :func:`bake.ibl.kernels.bright_texels`; float64 throughout).
    """
    alpha = max(float(roughness) ** 2, 1e-4)
    out = np.zeros((len(normals), bright.radiance.shape[1]), dtype=np.float64)
    if bright.count == 0:
        return out
    kernels.bright_texels(np.ascontiguousarray(normals, dtype=np.float64),
                          np.ascontiguousarray(bright.directions, dtype=np.float64),
                          np.ascontiguousarray(bright.solid_angle, dtype=np.float64),
                          np.ascontiguousarray(bright.radiance, dtype=np.float64),
                          alpha, 1.0 / ggx_lobe_norm(alpha), out)
    return out


def bright_specular_numpy(bright: BrightTexels, roughness: float, normals: np.ndarray,
                          chunk: int = 1 << 20) -> np.ndarray:
    """:func:`bright_specular` in chunked numpy (environment step version 1): the reference it is tested against."""
    alpha = max(float(roughness) ** 2, 1e-4)
    out = np.zeros((len(normals), bright.radiance.shape[1]), dtype=np.float64)
    if bright.count == 0:
        return out
    step = max(1, chunk // bright.count)
    l = bright.directions
    for start in range(0, len(normals), step):
        n = normals[start:start + step].astype(np.float64)
        n_dot_l = np.einsum("tk,bk->tb", n, l)
        # |N + l|² = 2 + 2 N·l, and N·h = (1 + N·l)/|N + l|
        n_dot_h = np.sqrt(np.maximum(0.5 * (1.0 + n_dot_l), 0.0))
        weight = ggx_d(n_dot_h, alpha) * np.maximum(n_dot_l, 0.0) * bright.solid_angle[None, :]
        out[start:start + step] = np.einsum("tb,bc->tc", weight, bright.radiance)
    return out / ggx_lobe_norm(alpha)


def _level_weights(plan: SpecularSamples, levels: int) -> tuple[np.ndarray, ...]:
    """Per sample: the two chain levels it reads (lo, hi) and their weights (1 − frac)·w and frac·w."""
    lod = np.clip(plan.lod, 0.0, levels - 1)
    lo = np.floor(lod).astype(np.int64)
    frac = lod - lo
    hi = np.minimum(lo + 1, levels - 1)
    return lo, hi, (1.0 - frac) * plan.weight, np.where(hi > lo, frac, 0.0) * plan.weight


def prefilter_specular(chain: CubeChain, roughness: float, size: int, samples: int,
                       lod_offset: float = DEFAULT_LOD_OFFSET, bright: BrightTexels | None = None) -> np.ndarray:
    """(6, size, size, C) float32 GGX-prefiltered radiance at perceptual ``roughness``.

    For each texel direction N (= V = R): Σ_k L(l_k) N·l_k / Σ_k N·l_k over
    ``samples`` Hammersley GGX half vectors, each radiance read from ``chain``
    (the box mip chain of the source cube) at its filtered lod, trilinear and
    seamless; plus, when given, the exact prefilter of the ``bright`` excess
    that :func:`split_bright` took out of the chain's source.

    The per-mip sample set (directions' coefficients, levels, weights) is built
    once; the texel loop is compiled (:func:`bake.ibl.kernels.prefilter_texels`),
    float64 per texel, parallel over texels and independent of the thread count.
    Same integral as :func:`prefilter_specular_numpy` (the version-1 code), to float32 rounding.
    """
    plan = specular_samples(roughness, samples, int(chain.sizes[0]), lod_offset)
    normals = face_directions(size).reshape(-1, 3).astype(np.float64)
    tangents, bitangents = tangent_frames(normals)
    lo, hi, w_lo, w_hi = _level_weights(plan, chain.levels)
    s_axis, s_sign, t_axis, t_sign = _face_components()
    channels = chain.texels.shape[0]
    out = np.empty((len(normals), channels), dtype=np.float64)
    tables = (s_axis.astype(np.int64), s_sign.astype(np.float64), t_axis.astype(np.int64), t_sign.astype(np.float64))
    group = np.empty((len(normals), 3), dtype=np.float64)
    for first in range(0, channels, 3):  # the kernel does three channels; each channel's sum is on its own
        kernels.prefilter_texels(_texel_major(chain, first), chain.offsets.astype(np.int64),
                                 chain.sizes.astype(np.int64), normals, np.ascontiguousarray(tangents),
                                 np.ascontiguousarray(bitangents), np.ascontiguousarray(plan.coef, dtype=np.float64),
                                 lo, hi, w_lo, w_hi, *tables, group)
        out[:, first:first + 3] = group[:, :channels - first]
    if bright is not None and bright.count:
        out += bright_specular(bright, roughness, normals)
    return out.astype(np.float32).reshape(6, size, size, -1)


def _texel_major(chain: CubeChain, first: int = 0) -> np.ndarray:
    """(P·3,) float32: channels first … first + 2 of the chain's texels (zeros past the last), texel-major.

    One texel's three channels are adjacent, which is what the kernel's gathers want; the
    last one built is kept (prefilter_chain reads one chain for every mip).
    """
    key = (id(chain), first)
    cached = _TEXEL_MAJOR.get(key)
    if cached is None or cached[0] is not chain:
        part = np.zeros((chain.texels.shape[1], 3), dtype=np.float32)
        rows = chain.texels[first:first + 3]
        part[:, :len(rows)] = rows.T
        cached = (chain, part.ravel())
        if len(_TEXEL_MAJOR) > 4:
            _TEXEL_MAJOR.clear()
        _TEXEL_MAJOR[key] = cached
    return cached[1]


_TEXEL_MAJOR: dict[tuple[int, int], tuple[CubeChain, np.ndarray]] = {}


def prefilter_specular_numpy(chain: CubeChain, roughness: float, size: int, samples: int,
                             lod_offset: float = DEFAULT_LOD_OFFSET, bright: BrightTexels | None = None,
                             budget: int = 1 << 19) -> np.ndarray:
    """:func:`prefilter_specular` in chunked numpy, float32: the code of environment step version 1.

    Kept as the reference the compiled kernel is tested against (tests/test_ibl.py) and
    measured against (docs/bake.md); 3–4× slower.

    For each texel direction N (= V = R): Σ_k L(l_k) N·l_k / Σ_k N·l_k over
    ``samples`` Hammersley GGX half vectors, each radiance read from ``chain``
    (the box mip chain of the source cube) at its filtered lod, trilinear and
    seamless; plus, when given, the exact prefilter of the ``bright`` excess
    that :func:`split_bright` took out of the chain's source. Work is chunked
    to about ``budget`` texel-samples at a time.
    """
    plan = specular_samples(roughness, samples, int(chain.sizes[0]), lod_offset)
    normals = face_directions(size).reshape(-1, 3).astype(np.float32)
    tangents, bitangents = tangent_frames(normals)
    coef = plan.coef.astype(np.float32)
    out = np.empty((len(normals), chain.texels.shape[0]), dtype=np.float32)
    lod = np.clip(plan.lod, 0.0, chain.levels - 1)
    lo = np.floor(lod).astype(np.int64)
    frac = lod - lo
    hi = np.minimum(lo + 1, chain.levels - 1)
    groups = []
    for level in range(chain.levels):
        share = np.where(lo == level, 1.0 - frac, 0.0) + np.where(hi == level, frac, 0.0)
        columns = np.flatnonzero(share > 0)
        if len(columns):
            groups.append((level, columns, (share[columns] * plan.weight[columns]).astype(np.float32)))
    step = max(1, budget // samples)
    for start in range(0, len(normals), step):
        sl = slice(start, start + step)
        d = (coef[None, :, 0:1] * tangents[sl, None, :] + coef[None, :, 1:2] * bitangents[sl, None, :]
             + coef[None, :, 2:3] * normals[sl, None, :])
        face, s, t = direction_to_face(d)
        accum = np.zeros((chain.texels.shape[0], len(d)), dtype=np.float32)
        for level, columns, level_weight in groups:  # every sample reads two levels, (1 − frac) and frac
            accum += np.einsum("ctk,k->ct", chain.bilinear_level(level, face[:, columns], s[:, columns],
                                                                 t[:, columns]), level_weight)
        out[sl] = accum.T
    if bright is not None and bright.count:
        out += bright_specular_numpy(bright, roughness, face_directions(size).reshape(-1, 3)).astype(np.float32)
    return out.reshape(6, size, size, -1)


def specular_levels(size: int, smallest: int = 8) -> int:
    """Mips of the prefiltered cube: faces size, size/2, … down to ``smallest`` (at least 2 levels)."""
    levels = 1
    while (size >> levels) >= smallest:
        levels += 1
    return max(levels, 2)


def specular_sample_count(mip: int, base: int = 256, maximum: int = 1024) -> int:
    """Samples per texel of prefiltered mip ``mip`` ≥ 1: ``base``·2^(mip−1), at most ``maximum``.

    The bias of filtered importance sampling (its footprint blur) shrinks as 1/samples,
    whatever the roughness; faces shrink 4× per mip, so the wider lobes get more samples
    for less work.
    """
    return int(min(maximum, base << (mip - 1)))


def prefilter_chain(cube: np.ndarray, source_mips: list[np.ndarray], levels: int, *, base_samples: int = 256,
                    max_samples: int = 1024, lod_offset: float = DEFAULT_LOD_OFFSET,
                    bright: BrightTexels | None = None, progress=None) -> list[np.ndarray]:
    """The prefiltered specular chain: ``levels`` cubes (6, n>>m, n>>m, C) float32.

    Mip 0 is ``cube`` itself (roughness 0, the mirror); mip m ≥ 1 is
    :func:`prefilter_specular` at roughness m/(levels − 1) (penumbra_core.ibl) with
    :func:`specular_sample_count` samples, reading ``source_mips`` (the box
    chain of ``cube``, or of its clamped part when ``bright`` holds the rest).
    ``progress(message)`` is called after each mip.
    """
    chain = CubeChain.from_mips(source_mips)
    n = cube.shape[1]
    out = [np.asarray(cube, dtype=np.float32)]
    for m in range(1, levels):
        started = time.perf_counter()
        roughness = float(roughness_for_mip(m, levels))
        count = specular_sample_count(m, base_samples, max_samples)
        out.append(prefilter_specular(chain, roughness, n >> m, count, lod_offset, bright))
        if progress is not None:
            progress(f"specular mip {m}/{levels - 1}: {n >> m}² faces, roughness {roughness:.3f}, "
                     f"{count} samples ({time.perf_counter() - started:.2f} s)")
    return out
