"""The firefly split: the brightest texels of a radiance cube, taken out to be integrated exactly.

Sampling a cube that holds a small, very bright source (a sun) gives
fireflies; :func:`split_bright` clamps it and keeps the excess as a sparse
list that the irradiance and the specular prefilter sum exactly (docs/ibl.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from penumbra_core.ibl import face_directions, texel_solid_angles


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
