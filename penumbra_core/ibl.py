"""Conventions shared by the IBL bake, the runtime and its shaders (docs/ibl.md).

``bake.ibl`` builds the maps with them, the runtime (through its re-export
:mod:`runtime.ibl`) uploads and samples them.

Cube faces are stored in GL order +X, −X, +Y, −Y, +Z, −Z, each (N, N) with
row 0 at the top as seen from the centre of the cube looking down the face's
axis, with the GL cube-map orientation (``face_directions`` gives the exact
direction of every texel centre). Radiance is linear (no 1/π folded in),
float16 in the pack.

Roughness ↔ mip: mip ``m`` of the prefiltered specular cube (``levels`` mips,
mip 0 the mirror copy at roughness 0) holds perceptual roughness
``r_m = 1 − √(1 − m / (levels − 1))``; the shader samples
``lod = r (2 − r) · (levels − 1)`` (Filament's ``perceptualRoughnessToLod``
idea: twice the mips per unit of roughness near the mirror, where the lobe
changes fastest). ``shaders/lighting/ibl.glsl: specular_lod`` implements the
same line. :data:`ROUGHNESS_MAPPING` names it (the IBL bake's cache key holds it).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

FACE_NAMES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")

#: (6, 3, 3) float64: per face (major axis, direction of increasing column s, direction of
#: increasing row t), following the OpenGL cube-map table (s right, t down in the face image).
FACE_AXES = np.array([
    [[1, 0, 0], [0, 0, -1], [0, -1, 0]],   # +X
    [[-1, 0, 0], [0, 0, 1], [0, -1, 0]],   # -X
    [[0, 1, 0], [1, 0, 0], [0, 0, 1]],     # +Y
    [[0, -1, 0], [1, 0, 0], [0, 0, -1]],   # -Y
    [[0, 0, 1], [1, 0, 0], [0, -1, 0]],    # +Z
    [[0, 0, -1], [-1, 0, 0], [0, -1, 0]],  # -Z
], dtype=np.float64)


def face_directions(size: int) -> np.ndarray:
    """(6, size, size, 3) float64 unit directions through the texel centres of each face.

    Texel (row i, column j) of face f looks along
    ``major + s·right + t·down`` with s, t ∈ (−1, 1) at the texel centre; this
    is exactly what GL samples for that texel with seamless cube maps.
    """
    coords = (np.arange(size, dtype=np.float64) + 0.5) / size * 2.0 - 1.0
    t, s = np.meshgrid(coords, coords, indexing="ij")
    major, right, down = FACE_AXES[:, 0], FACE_AXES[:, 1], FACE_AXES[:, 2]
    d = (major[:, None, None, :] + s[None, :, :, None] * right[:, None, None, :]
         + t[None, :, :, None] * down[:, None, None, :])
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


#: The roughness ↔ mip mapping in use (``r(2-r)``; before issue 10 it was ``linear``, lod = r·(levels − 1)).
ROUGHNESS_MAPPING = "r(2-r)"


def roughness_for_mip(mip: int | np.ndarray, levels: int) -> np.ndarray:
    """Perceptual roughness held by ``mip`` of a ``levels``-mip prefiltered cube: 1 − √(1 − m/(levels − 1))."""
    x = np.clip(np.asarray(mip, dtype=np.float64) / max(levels - 1, 1), 0.0, 1.0)
    return 1.0 - np.sqrt(1.0 - x)


def mip_for_roughness(roughness: float | np.ndarray, levels: int) -> np.ndarray:
    """Fractional mip level to sample for perceptual ``roughness``: r(2 − r)·(levels − 1), the inverse of
    :func:`roughness_for_mip`."""
    r = np.clip(np.asarray(roughness, dtype=np.float64), 0.0, 1.0)
    return r * (2.0 - r) * (levels - 1)


def specular_lookup_lod(roughness: float | np.ndarray, levels: int, size: int) -> np.ndarray:
    """The lod the shader samples a ``levels``-mip prefiltered cube of mip-0 face ``size`` at
    (``shaders/lighting/ibl.glsl: specular_lod``): :func:`mip_for_roughness` from mip 1's roughness
    r_1 up; below it the lobe's footprint: 0 up to r_t = min(√(1/size), 3 r_1/4) (a lobe narrower than
    a mip-0 texel, α ≤ 1/size, is exactly mip 0), then linear to 1 at r_1."""
    r = np.clip(np.asarray(roughness, dtype=np.float64), 0.0, 1.0)
    if levels < 2:
        return np.zeros_like(r)
    r_1 = float(roughness_for_mip(1, levels))
    r_t = min(np.sqrt(1.0 / size), 0.75 * r_1)
    return np.where(r >= r_1, mip_for_roughness(r, levels), np.clip((r - r_t) / (r_1 - r_t), 0.0, 1.0))


#: The most diffuse irradiance cubes an environment may carry (texture units 8–13 of the lighting
#: pass; ``MAX_DIFFUSE_CUBES`` in shaders/lighting/ibl.glsl).
MAX_DIFFUSE_CUBES = 6


def diffuse_roughness_problem(values) -> str | None:
    """Why ``values`` cannot be the roughness nodes of the diffuse cubes, or ``None`` when they can:
    1 to :data:`MAX_DIFFUSE_CUBES` numbers, strictly increasing, the first 0 and the last 1 (so every
    roughness lies between two nodes)."""
    values = list(values)
    if not 1 <= len(values) <= MAX_DIFFUSE_CUBES:
        return f"must have 1 to {MAX_DIFFUSE_CUBES} items, got {len(values)}"
    if len(values) > 1 and (values[0] != 0.0 or values[-1] != 1.0):
        return f"must start at 0 and end at 1, got {values[0]!r} … {values[-1]!r}"
    if len(values) == 1 and values[0] != 0.0:
        return f"a single node must be 0, got {values[0]!r}"
    if any(b <= a for a, b in zip(values, values[1:])):
        return f"must increase strictly, got {values!r}"
    return None


def brdf_lut_moments(lut: np.ndarray) -> np.ndarray:
    """(S, 2) float32 cosine-weighted means (A_avg, B_avg) = 2∫(A, B)(μ) μ dμ of each roughness row of a
    split-sum LUT (S, S', 2) (columns at μ = (j + 0.5)/S', midpoint rule): with them, E_avg = A_avg + B_avg
    is the hemispherical albedo that the multiple-scattering compensation and the diffuse split need
    (shaders/lighting/brdf.glsl)."""
    lut = np.asarray(lut, dtype=np.float64)
    cols = lut.shape[1]
    mu = (np.arange(cols) + 0.5) / cols
    return (2.0 / cols * np.einsum("rck,c->rk", lut, mu)).astype(np.float32)


@lru_cache(maxsize=16)
def texel_solid_angles(n: int) -> np.ndarray:
    """(n, n) float64 solid angle (sr) of each texel of an n² face; the same for all six faces.

    The standard exact formula: the solid angle of the face rectangle
    [x0, x1] × [y0, y1] at distance 1 is A(x0,y0) − A(x0,y1) − A(x1,y0) + A(x1,y1)
    with A(x, y) = atan2(xy, √(x² + y² + 1)). The six faces sum to 4π.
    """
    edges = np.arange(n + 1, dtype=np.float64) / n * 2.0 - 1.0
    x, y = np.meshgrid(edges, edges, indexing="ij")
    a = np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))
    return a[:-1, :-1] - a[:-1, 1:] - a[1:, :-1] + a[1:, 1:]


def box_mip_chain(cube: np.ndarray, smallest: int = 1) -> list[np.ndarray]:
    """Mip chain of a (6, n, n, C) cube down to ``smallest``² faces (n a power of two).

    Each level averages 2 × 2 children weighted by their solid angle, so every
    level holds the same radiant power Σ L·ω as the one above (the box filter
    that filtered importance sampling assumes). float32. The bake's prefilter reads it
    (``bake.ibl``), and the runtime builds the radiance chain of the importance-sampled
    environment specular with it (:class:`runtime.gpu_environment.GpuEnvironment`).
    """
    mips = [np.asarray(cube, dtype=np.float32)]
    while mips[-1].shape[1] > smallest:
        prev = mips[-1]
        n = prev.shape[1]
        if n % 2:
            raise ValueError(f"cube face size {cube.shape[1]} is not a power of two")
        w = texel_solid_angles(n)[None, :, :, None]
        weighted = (prev * w).reshape(6, n // 2, 2, n // 2, 2, -1).sum(axis=(2, 4))
        total = w.reshape(1, n // 2, 2, n // 2, 2, 1).sum(axis=(2, 4))
        mips.append((weighted / total).astype(np.float32))
    return mips


# ----------------------------------------------------------------------------- the firefly split
# The brightest texels of a radiance cube, taken out to be integrated exactly: the bake's irradiance
# and specular prefilter sum them exactly (bake.ibl, docs/ibl.md), and the runtime's importance-sampled
# environment specular evaluates them as small area lights (runtime.gpu_environment).

@dataclass(frozen=True)
class BrightTexels:
    """The part of a radiance cube above the firefly threshold, kept as a sparse list.

    directions (B, 3) float64 texel centres, solid_angle (B,) sr, radiance (B, C)
    float64: the excess radiance of each bright texel over its clamped value.
    """

    directions: np.ndarray
    solid_angle: np.ndarray
    radiance: np.ndarray
    threshold: float  # the brightness (largest channel) the clamped cube stays under

    @property
    def count(self) -> int:
        return len(self.solid_angle)


def mean_brightness(cube: np.ndarray) -> float:
    """Solid-angle-weighted mean over the sphere of each texel's largest channel."""
    n = cube.shape[1]
    w = texel_solid_angles(n)[None, :, :]
    return float((np.asarray(cube, dtype=np.float64).max(axis=-1) * w).sum() / (4.0 * np.pi))


def split_bright(cube: np.ndarray, threshold: float, max_texels: int = 1024) -> tuple[np.ndarray, BrightTexels]:
    """Split a radiance cube into a clamped cube and its sparse bright excess: cube = clamped + bright.

    A texel whose brightness b (largest channel) exceeds ``threshold`` is scaled
    by threshold/b (its colour is kept) and the rest goes into the
    :class:`BrightTexels` list. When more than ``max_texels`` texels exceed it,
    the threshold rises to the brightness of the (max_texels + 1)-th brightest
    texel, so the list never grows past ``max_texels``. No energy is lost.
    """
    cube = np.asarray(cube, dtype=np.float32)
    n = cube.shape[1]
    brightness = cube.max(axis=-1).reshape(-1).astype(np.float64)
    threshold = float(threshold)
    if max_texels < brightness.size and np.count_nonzero(brightness > threshold) > max_texels:
        threshold = float(np.partition(brightness, brightness.size - max_texels - 1)[brightness.size - max_texels - 1])
    index = np.flatnonzero(brightness > threshold)
    flat = cube.reshape(-1, cube.shape[-1]).astype(np.float64)
    scale = threshold / brightness[index]
    kept = flat[index] * scale[:, None]
    clamped = cube.reshape(-1, cube.shape[-1]).copy()
    clamped[index] = kept.astype(np.float32)
    excess = flat[index] - clamped[index].astype(np.float64)  # exactly what the clamp removed
    directions = face_directions(n).reshape(-1, 3)[index]
    solid = np.tile(texel_solid_angles(n).reshape(-1), 6)[index]
    return clamped.reshape(cube.shape), BrightTexels(directions, solid, excess, threshold)
