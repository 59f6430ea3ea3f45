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
``m / (levels − 1)``; the shader samples ``lod = roughness · (levels − 1)``.
``shaders/lighting/ibl.glsl`` implements the same two lines.
"""

from __future__ import annotations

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


def roughness_for_mip(mip: int | np.ndarray, levels: int) -> np.ndarray:
    """Perceptual roughness held by ``mip`` of a ``levels``-mip prefiltered cube."""
    return np.asarray(mip, dtype=np.float64) / max(levels - 1, 1)


def mip_for_roughness(roughness: float | np.ndarray, levels: int) -> np.ndarray:
    """Fractional mip level to sample for perceptual ``roughness`` (inverse of :func:`roughness_for_mip`)."""
    return np.clip(np.asarray(roughness, dtype=np.float64), 0.0, 1.0) * (levels - 1)
