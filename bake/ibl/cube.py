"""Cube geometry for the IBL bake: faces, texel solid angles, seamless padded lookups.

Cubes are (6, n, n, C) arrays in face order +X −X +Y −Y +Z −Z, texel (i, j) of
face f looking along ``face_directions(n)[f, i, j]`` (:mod:`penumbra_core.ibl`,
whose face table this module reads). :class:`CubeChain` samples a mip chain
of cubes trilinearly across face edges, as GL's seamless cube maps do.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from penumbra_core.ibl import FACE_AXES


def face_axes() -> np.ndarray:
    """(6, 3, 3) float64 per face (major axis, +column direction, +row direction): :data:`penumbra_core.ibl.FACE_AXES`."""
    return FACE_AXES


def _face_grid(n: int, pad: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(t, s) face coordinates of texel centres of an n² face, with ``pad`` extra texels each side."""
    coords = (np.arange(-pad, n + pad, dtype=np.float64) + 0.5) / n * 2.0 - 1.0
    t, s = np.meshgrid(coords, coords, indexing="ij")
    return t, s


@lru_cache(maxsize=1)
def _face_components() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per face: which component of a direction is s (and its sign), which is t (and its sign)."""
    axes = face_axes()
    s_axis, t_axis = np.argmax(np.abs(axes[:, 1]), axis=1), np.argmax(np.abs(axes[:, 2]), axis=1)
    s_sign = axes[np.arange(6), 1, s_axis]
    t_sign = axes[np.arange(6), 2, t_axis]
    return s_axis, s_sign, t_axis, t_sign


def direction_to_face(d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cube face index and face coordinates s, t ∈ [−1, 1] of directions ``d`` (..., 3).

    The face is the largest absolute component (ties go to x, then y); s grows
    along the face's column direction and t along its row direction (s, t in d's dtype).
    """
    d = np.asarray(d)
    axis = np.argmax(np.abs(d), axis=-1)
    major = np.take_along_axis(d, axis[..., None], axis=-1)[..., 0]
    face = 2 * axis + (major < 0)
    s_axis, s_sign, t_axis, t_sign = _face_components()
    inv = 1.0 / np.abs(major)
    s = np.take_along_axis(d, s_axis[face][..., None], axis=-1)[..., 0] * (s_sign.astype(d.dtype)[face] * inv)
    t = np.take_along_axis(d, t_axis[face][..., None], axis=-1)[..., 0] * (t_sign.astype(d.dtype)[face] * inv)
    return face, s, t


# --- seamless cube sampling -----------------------------------------------------------------------


@lru_cache(maxsize=32)
def _border_lookup(n: int) -> tuple[np.ndarray, np.ndarray]:
    """For an n² face padded to (n+2)²: which source texel each non-corner border texel copies.

    Returns (positions (K, 3) int: face, padded row, padded column; sources (K,) flat index
    into the unpadded (6·n·n) cube). The border texel's centre direction, one texel beyond
    the edge, lands in the neighbouring face's edge texel: a nearest lookup there gives
    exactly the texel GL's seamless filtering would blend with.
    """
    axes = face_axes()
    t, s = _face_grid(n, pad=1)
    border = np.zeros((n + 2, n + 2), dtype=bool)
    border[0, :] = border[-1, :] = border[:, 0] = border[:, -1] = True
    for corner in ((0, 0), (0, -1), (-1, 0), (-1, -1)):
        border[corner] = False
    rows, cols = np.nonzero(border)
    positions, sources = [], []
    for face in range(6):
        d = (axes[face, 0] + s[rows, cols, None] * axes[face, 1] + t[rows, cols, None] * axes[face, 2])
        f2, s2, t2 = direction_to_face(d)
        j = np.clip(np.floor((s2 + 1.0) * 0.5 * n), 0, n - 1).astype(np.int64)
        i = np.clip(np.floor((t2 + 1.0) * 0.5 * n), 0, n - 1).astype(np.int64)
        positions.append(np.stack([np.full_like(rows, face), rows, cols], axis=1))
        sources.append((f2 * n + i) * n + j)
    return np.concatenate(positions), np.concatenate(sources)


def pad_cube(cube: np.ndarray) -> np.ndarray:
    """(6, n, n, C) → (6, n+2, n+2, C): each face with a one-texel border from its neighbours.

    Bilinear lookups inside the padded faces then blend across cube edges as
    seamless cube-map filtering does, so adjacent faces agree on their shared
    edge. A corner of the border (where three faces meet) is the mean of the
    face's corner texel and its two border neighbours.
    """
    six, n = cube.shape[0], cube.shape[1]
    assert six == 6 and cube.shape[2] == n
    padded = np.zeros((6, n + 2, n + 2) + cube.shape[3:], dtype=cube.dtype)
    padded[:, 1:-1, 1:-1] = cube
    positions, sources = _border_lookup(n)
    flat = cube.reshape((6 * n * n,) + cube.shape[3:])
    padded[positions[:, 0], positions[:, 1], positions[:, 2]] = flat[sources]
    for (ci, cj), (ni, nj) in (((0, 0), (1, 1)), ((0, -1), (1, -2)), ((-1, 0), (-2, 1)), ((-1, -1), (-2, -2))):
        padded[:, ci, cj] = (padded[:, ni, nj] + padded[:, ci, nj] + padded[:, ni, cj]) / 3.0
    return padded


@dataclass(frozen=True)
class CubeChain:
    """A mip chain of padded cube faces flattened for vectorised lookups.

    ``texels`` (C, P) float32, channel-major (a lookup gathers each channel with
    one contiguous ``take``); level l (face size ``sizes[l]``) starts at
    ``offsets[l]`` and holds 6 padded faces of (sizes[l] + 2)² texels each.
    """

    texels: np.ndarray
    offsets: np.ndarray  # (levels,) int64
    sizes: np.ndarray  # (levels,) int64

    @classmethod
    def from_mips(cls, mips: list[np.ndarray]) -> "CubeChain":
        padded = [pad_cube(np.asarray(m, dtype=np.float32)) for m in mips]
        channels = padded[0].shape[-1]
        flats = [p.reshape(-1, channels) for p in padded]
        offsets = np.cumsum([0] + [len(f) for f in flats[:-1]]).astype(np.int64)
        texels = np.ascontiguousarray(np.concatenate(flats).T)
        return cls(texels, offsets, np.array([m.shape[1] for m in mips], dtype=np.int64))

    @property
    def levels(self) -> int:
        return len(self.sizes)

    def _bilinear(self, level: np.ndarray, face: np.ndarray, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(C, ...) float32 bilinear lookups at face coordinates of ``level`` (arrays broadcast)."""
        shape = np.broadcast_shapes(np.shape(level), np.shape(face), np.shape(s), np.shape(t))
        level, face, s, t = (np.broadcast_to(a, shape).ravel() for a in (level, face, s, t))
        n = self.sizes[level]
        stride = n + 2
        x = (s + 1.0) * 0.5 * n + 0.5  # padded texel coordinates (centres at k + 0.5 ↔ k + 1)
        y = (t + 1.0) * 0.5 * n + 0.5
        x0 = np.clip(np.floor(x), 0, n).astype(np.int64)
        y0 = np.clip(np.floor(y), 0, n).astype(np.int64)
        fx = np.clip(x - x0, 0.0, 1.0).astype(np.float32)
        fy = np.clip(y - y0, 0.0, 1.0).astype(np.float32)
        base = self.offsets[level] + (face * stride + y0) * stride + x0
        w11 = fx * fy
        w10 = fy - w11  # (1 − fx)·fy
        w01 = fx - w11  # fx·(1 − fy)
        w00 = 1.0 - fx - w10  # (1 − fx)(1 − fy)
        out = np.empty((self.texels.shape[0], base.size), dtype=np.float32)
        below = base + stride
        for c, channel in enumerate(self.texels):
            out[c] = (channel.take(base) * w00 + channel.take(base + 1) * w01
                      + channel.take(below) * w10 + channel.take(below + 1) * w11)
        return out.reshape((-1,) + shape)

    def bilinear_level(self, level: int, face: np.ndarray, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Like :meth:`_bilinear` for one scalar ``level``: (C, ...) float32, float32 arithmetic throughout."""
        n = int(self.sizes[level])
        stride = n + 2
        half = np.float32(0.5 * n)
        x = s.astype(np.float32, copy=False) * half + np.float32(0.5 * n + 0.5)
        y = t.astype(np.float32, copy=False) * half + np.float32(0.5 * n + 0.5)
        x0 = np.clip(np.floor(x), 0, n)
        y0 = np.clip(np.floor(y), 0, n)
        fx = np.clip(x - x0, 0, 1)
        fy = np.clip(y - y0, 0, 1)
        base = (face.astype(np.int64) * stride + y0.astype(np.int64)) * stride + x0.astype(np.int64)
        base += int(self.offsets[level])
        base = base.ravel()
        fx, fy = fx.ravel(), fy.ravel()
        w11 = fx * fy
        w10 = fy - w11
        w01 = fx - w11
        w00 = 1 - fx - w10
        below = base + stride
        out = np.empty((self.texels.shape[0], base.size), dtype=np.float32)
        for c, channel in enumerate(self.texels):
            out[c] = (channel.take(base) * w00 + channel.take(base + 1) * w01
                      + channel.take(below) * w10 + channel.take(below + 1) * w11)
        return out.reshape((-1,) + np.shape(face))

    def sample(self, d: np.ndarray, lod: np.ndarray | float = 0.0) -> np.ndarray:
        """Trilinear, seamless lookup along directions (..., 3) at mip ``lod`` (broadcast) → (..., C)."""
        return np.moveaxis(self.sample_channels(d, lod), 0, -1)

    def sample_channels(self, d: np.ndarray, lod: np.ndarray | float = 0.0) -> np.ndarray:
        """Like :meth:`sample`, channel-first: (C, ...) float32."""
        face, s, t = direction_to_face(d)
        lod = np.clip(np.broadcast_to(np.asarray(lod, dtype=np.float64), face.shape), 0.0, self.levels - 1)
        lo = np.floor(lod).astype(np.int64)
        hi = np.minimum(lo + 1, self.levels - 1)
        frac = (lod - lo).astype(np.float32)
        low = self._bilinear(lo, face, s, t)
        if self.levels == 1 or not np.any(frac):
            return low
        return low + (self._bilinear(hi, face, s, t) - low) * frac
