"""Image-based lighting bake: pure numpy functions on in-memory arrays (docs/ibl.md).

Nothing here touches a file. Conventions come from :mod:`runtime.ibl` (cube
face order and texel directions, the roughness ↔ mip mapping) and
:class:`runtime.scene.Environment` (what each map holds):

- cubes are (6, n, n, C) arrays in face order +X −X +Y −Y +Z −Z, texel
  (i, j) of face f looking along ``face_directions(n)[f, i, j]``;
- radiance is linear, never divided by π; the irradiance cube holds E/π;
- mip m of the prefiltered specular chain holds perceptual roughness
  m / (levels − 1), GGX α = roughness²;
- every sample set is deterministic (Hammersley), so two bakes give the same
  bytes.

The equirect mapping is the one ``assets_src/generate.py`` documents: pixel
(i, j) of a W × H (= 2H × H) image samples u = (j + 0.5)/W, v = (i + 0.5)/H,
longitude λ = 2π(u − 0.5), polar angle θ = πv, direction
(sin θ sin λ, cos θ, −sin θ cos λ): u = 0.5 looks down −Z, v = 0 is +Y.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from runtime.ibl import FACE_AXES, face_directions, roughness_for_mip

def face_axes() -> np.ndarray:
    """(6, 3, 3) float64 per face (major axis, +column direction, +row direction): :data:`runtime.ibl.FACE_AXES`."""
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


# --- equirect <-> direction ------------------------------------------------------------------


def equirect_direction(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unit directions (..., 3) float64 of equirect coordinates u, v ∈ [0, 1] (module docstring)."""
    lam = 2.0 * np.pi * (np.asarray(u, dtype=np.float64) - 0.5)
    theta = np.pi * np.asarray(v, dtype=np.float64)
    sin_t = np.sin(theta)
    return np.stack([sin_t * np.sin(lam), np.cos(theta) + 0.0 * lam, -sin_t * np.cos(lam)], axis=-1)


def direction_to_equirect(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Equirect (u, v) of unit directions (..., 3): u = 0.5 + atan2(x, −z)/2π ∈ [0, 1), v = acos(y)/π."""
    d = np.asarray(d, dtype=np.float64)
    u = 0.5 + np.arctan2(d[..., 0], -d[..., 2]) / (2.0 * np.pi)
    u = np.where(u >= 1.0, u - 1.0, u)
    v = np.arccos(np.clip(d[..., 1], -1.0, 1.0)) / np.pi
    return u, v


def equirect_directions(width: int, height: int) -> np.ndarray:
    """(height, width, 3) float64 directions of the pixel centres of a width × height equirect."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    return equirect_direction(u[None, :], v[:, None])


def sample_equirect(image: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Bilinear lookup of an (H, W, C) equirect along directions (..., 3) → (..., C) float32.

    Longitude wraps (column −1 is column W − 1); latitude clamps at the poles'
    first and last rows.
    """
    height, width = image.shape[:2]
    u, v = direction_to_equirect(d)
    x = u * width - 0.5
    y = np.clip(v * height - 0.5, 0.0, height - 1.0)
    x0 = np.floor(x)
    y0 = np.minimum(np.floor(y), height - 2) if height > 1 else np.zeros_like(y)
    fx = (x - x0)[..., None].astype(np.float32)
    fy = (y - y0)[..., None].astype(np.float32)
    x0 = x0.astype(np.int64) % width
    x1 = (x0 + 1) % width
    y0 = y0.astype(np.int64)
    y1 = np.minimum(y0 + 1, height - 1)
    img = np.asarray(image, dtype=np.float32)
    top = img[y0, x0] * (1 - fx) + img[y0, x1] * fx
    bottom = img[y1, x0] * (1 - fx) + img[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def equirect_supersampling(width: int, size: int) -> int:
    """Sub-samples per cube-texel axis so that no equirect texel is skipped.

    A cube texel spans about 2/n radians at a face centre, an equirect texel
    2π/W at the equator: when the equirect is finer, ⌈W / (π n)⌉² bilinear
    lookups per cube texel are averaged (capped at 8 per axis).
    """
    return int(min(8, max(1, math.ceil(width / (math.pi * size) - 1e-9))))


def equirect_to_cube(image: np.ndarray, size: int) -> np.ndarray:
    """(H, 2H, C) equirect (linear radiance) → (6, size, size, C) float32 cube.

    Each cube texel averages k × k bilinear lookups at evenly spread points of
    the texel (k from :func:`equirect_supersampling`; k = 1 samples the centre,
    the direction :func:`runtime.ibl.face_directions` gives).
    """
    image = np.asarray(image, dtype=np.float32)
    k = equirect_supersampling(image.shape[1], size)
    return _resample_to_cube(lambda d: sample_equirect(image, d), size, k, image.shape[2])


# --- cube crosses -----------------------------------------------------------------------------------

#: Face regions of the two cross layouts, as seen from inside the cube looking at the front face −Z
#: with +Y up (the equirect's centre u = 0.5): per face in GL order, (row block, column block,
#: the direction the region's columns grow along, the direction its rows grow along).
CROSS_LAYOUTS = {
    "hcross": (4, 3, (  # 4 faces wide, 3 tall:      +Y / −X −Z +X +Z / −Y
        (1, 2, (0, 0, 1), (0, -1, 0)),    # +X
        (1, 0, (0, 0, -1), (0, -1, 0)),   # −X
        (0, 1, (1, 0, 0), (0, 0, -1)),    # +Y
        (2, 1, (1, 0, 0), (0, 0, 1)),     # −Y
        (1, 3, (-1, 0, 0), (0, -1, 0)),   # +Z
        (1, 1, (1, 0, 0), (0, -1, 0)),    # −Z
    )),
    "vcross": (3, 4, (  # 3 faces wide, 4 tall:      +Y / −X −Z +X / −Y / +Z (upside down)
        (1, 2, (0, 0, 1), (0, -1, 0)),    # +X
        (1, 0, (0, 0, -1), (0, -1, 0)),   # −X
        (0, 1, (1, 0, 0), (0, 0, -1)),    # +Y
        (2, 1, (1, 0, 0), (0, 0, 1)),     # −Y
        (3, 1, (1, 0, 0), (0, 1, 0)),     # +Z
        (1, 1, (1, 0, 0), (0, -1, 0)),    # −Z
    )),
}


def environment_layout(width: int, height: int) -> str | None:
    """"equirect" (W = 2H), "hcross" (3W = 4H), "vcross" (4W = 3H), or None for any other shape."""
    if width == 2 * height and height >= 2:
        return "equirect"
    if 3 * width == 4 * height and width % 4 == 0:
        return "hcross"
    if 4 * width == 3 * height and width % 3 == 0:
        return "vcross"
    return None


def cross_directions(width: int, height: int, layout: str) -> np.ndarray:
    """(height, width, 3) float64 pixel-centre directions of a cross image; NaN outside the six faces."""
    columns, rows, regions = CROSS_LAYOUTS[layout]
    k = width // columns
    out = np.full((height, width, 3), np.nan)
    t, s = _face_grid(k)
    for face, (row, col, right, down) in enumerate(regions):
        d = face_axes()[face, 0] + s[..., None] * np.array(right) + t[..., None] * np.array(down)
        out[row * k:(row + 1) * k, col * k:(col + 1) * k] = d / np.linalg.norm(d, axis=-1, keepdims=True)
    return out


def _sample_cross(image: np.ndarray, layout: str, d: np.ndarray) -> np.ndarray:
    """Bilinear lookup of a cross image along directions (..., 3), clamped inside each face region."""
    columns, _, regions = CROSS_LAYOUTS[layout]
    k = image.shape[1] // columns
    face, _, _ = direction_to_face(d)
    table = np.array([[row, col, *right, *down] for row, col, right, down in regions], dtype=np.float64)
    entry = table[face]
    major = np.abs(np.take_along_axis(d, (face // 2)[..., None], axis=-1)[..., 0])
    s = np.einsum("...k,...k->...", d, entry[..., 2:5]) / major
    t = np.einsum("...k,...k->...", d, entry[..., 5:8]) / major
    x = np.clip((s + 1.0) * 0.5 * k - 0.5, 0.0, k - 1.0)
    y = np.clip((t + 1.0) * 0.5 * k - 0.5, 0.0, k - 1.0)
    x0 = np.minimum(np.floor(x), max(k - 2, 0))
    y0 = np.minimum(np.floor(y), max(k - 2, 0))
    fx = (x - x0)[..., None].astype(np.float32)
    fy = (y - y0)[..., None].astype(np.float32)
    col0 = (entry[..., 1] * k + x0).astype(np.int64)
    row0 = (entry[..., 0] * k + y0).astype(np.int64)
    col1 = col0 + (k > 1)
    row1 = row0 + (k > 1)
    img = np.asarray(image, dtype=np.float32)
    top = img[row0, col0] * (1 - fx) + img[row0, col1] * fx
    bottom = img[row1, col0] * (1 - fx) + img[row1, col1] * fx
    return top * (1 - fy) + bottom * fy


def _resample_to_cube(lookup, size: int, k: int, channels: int) -> np.ndarray:
    """(6, size, size, C) float32: each texel the mean of k × k ``lookup(directions)`` at sub-texel points."""
    axes = face_axes()
    out = np.zeros((6, size, size, channels), dtype=np.float32)
    offsets = (np.arange(k) + 0.5) / k - 0.5  # sub-texel positions, in texels
    coords = (np.arange(size, dtype=np.float64) + 0.5) / size * 2.0 - 1.0
    for face in range(6):
        accum = np.zeros((size, size, channels), dtype=np.float64)
        for oy in offsets:
            for ox in offsets:
                t = coords[:, None] + oy * 2.0 / size
                s = coords[None, :] + ox * 2.0 / size
                d = axes[face, 0] + s[..., None] * axes[face, 1] + t[..., None] * axes[face, 2]
                accum += lookup(d / np.linalg.norm(d, axis=-1, keepdims=True))
        out[face] = accum / (k * k)
    return out


def cross_to_cube(image: np.ndarray, size: int) -> np.ndarray:
    """A horizontal (4:3) or vertical (3:4) cross (layouts in :data:`CROSS_LAYOUTS`) → (6, size, size, C) float32.

    Converted straight to the cube, without an equirect in between: bilinear
    inside each face region (clamped at its border), ⌈k/size⌉² lookups per
    texel when the cross faces (k²) are finer than the cube.
    """
    layout = environment_layout(image.shape[1], image.shape[0])
    if layout not in CROSS_LAYOUTS:
        raise ValueError(f"{image.shape[1]}×{image.shape[0]} is not a cross layout")
    k = image.shape[1] // CROSS_LAYOUTS[layout][0]
    ss = int(min(8, max(1, math.ceil(k / size - 1e-9))))
    return _resample_to_cube(lambda d: _sample_cross(image, layout, d), size, ss, image.shape[2])


def environment_to_cube(image: np.ndarray, size: int) -> np.ndarray:
    """Equirect or cross (by its shape, :func:`environment_layout`) → (6, size, size, C) float32 radiance cube."""
    layout = environment_layout(image.shape[1], image.shape[0])
    if layout == "equirect":
        return equirect_to_cube(image, size)
    if layout is None:
        raise ValueError(f"{image.shape[1]}×{image.shape[0]} is neither an equirect nor a cross")
    return cross_to_cube(image, size)


# --- seamless cube sampling ---------------------------------------------------------------------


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


def cube_to_equirect(cube: np.ndarray, height: int) -> np.ndarray:
    """(6, n, n, C) cube → (height, 2·height, C) float32 equirect by seamless bilinear lookups."""
    chain = CubeChain.from_mips([cube])
    return chain.sample(equirect_directions(2 * height, height))


# --- mip chain, SH, irradiance ----------------------------------------------------------------


def box_mip_chain(cube: np.ndarray, smallest: int = 1) -> list[np.ndarray]:
    """Mip chain of a (6, n, n, C) cube down to ``smallest``² faces (n a power of two).

    Each level averages 2 × 2 children weighted by their solid angle, so every
    level holds the same radiant power Σ L·ω as the one above (the box filter
    that filtered importance sampling assumes). float32.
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


def irradiance_cube(mips: list[np.ndarray], size: int = 32, source_size: int = 32,
                    bright: "BrightTexels | None" = None, chunk: int = 512) -> np.ndarray:
    """(6, size, size, C) float32 E/π by direct cosine convolution.

    Uses the level of ``mips`` (a :func:`box_mip_chain`) whose face is
    ``source_size`` (or the base when smaller): E(n)/π = Σ L max(0, n·d) ω / Σ max(0, n·d) ω
    over all its texels (the normalisation puts the discrete value of π in the
    denominator, so a constant environment L gives exactly L), plus, when the
    mips were made from a :func:`split_bright` clamped cube, the exact
    Σ R max(0, n·d) ω / π of its bright excess. No SH truncation: no ringing
    and no negative lobes opposite a bright sun.
    """
    source = next((m for m in mips if m.shape[1] <= source_size), mips[-1])
    m = source.shape[1]
    src_d = face_directions(m).reshape(-1, 3).astype(np.float32)
    src_w = np.tile(texel_solid_angles(m).reshape(-1), 6).astype(np.float32)
    radiance = source.reshape(-1, source.shape[-1]).astype(np.float32)
    normals = face_directions(size).reshape(-1, 3)
    out_d = normals.astype(np.float32)
    out = np.empty((len(out_d), radiance.shape[1]), dtype=np.float32)
    for start in range(0, len(out_d), chunk):
        o = out_d[start:start + chunk]
        cos = (o[:, 0:1] * src_d[None, :, 0] + o[:, 1:2] * src_d[None, :, 1] + o[:, 2:3] * src_d[None, :, 2])
        weight = np.maximum(cos, 0.0) * src_w[None, :]
        out[start:start + chunk] = (np.einsum("os,sc->oc", weight, radiance)
                                    / weight.sum(axis=1, dtype=np.float64)[:, None])
    if bright is not None and bright.count:
        cos = np.maximum(np.einsum("ok,bk->ob", normals, bright.directions), 0.0) * bright.solid_angle[None, :]
        out += (np.einsum("ob,bc->oc", cos, bright.radiance) / np.pi).astype(np.float32)
    return out.reshape(6, size, size, -1)


# --- GGX sampling ---------------------------------------------------------------------------------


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


def bright_specular(bright: BrightTexels, roughness: float, normals: np.ndarray, chunk: int = 1 << 20) -> np.ndarray:
    """(T, C) exact GGX prefilter of the sparse bright excess at unit directions (T, 3).

    Σ_i R_i D(N·h_i) max(0, N·l_i) ω_i / W(α), h_i = normalize(N + l_i): the
    same integral the sampled part estimates, summed over every bright texel.
    """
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


def prefilter_specular(chain: CubeChain, roughness: float, size: int, samples: int,
                       lod_offset: float = DEFAULT_LOD_OFFSET, bright: BrightTexels | None = None,
                       budget: int = 1 << 19) -> np.ndarray:
    """(6, size, size, C) float32 GGX-prefiltered radiance at perceptual ``roughness``.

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
        out += bright_specular(bright, roughness, face_directions(size).reshape(-1, 3)).astype(np.float32)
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
    :func:`prefilter_specular` at roughness m/(levels − 1) (runtime.ibl) with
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


# --- BRDF LUT -------------------------------------------------------------------------------------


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

    Row r ↔ perceptual roughness (r + 0.5)/size (α = roughness²), column c ↔
    N·V = (c + 0.5)/size. GGX NDF, height-correlated Smith G₂ (Heitz 2014),
    Schlick F = F0 + (1 − F0)(1 − V·H)⁵. ``samples`` Hammersley half vectors per
    cell from the distribution of visible normals (:func:`ggx_visible_normals`),
    so each sample weighs G = G₂/G₁(v) where N·L > 0: A = mean[(1 − Fc) G],
    B = mean[Fc G], Fc = (1 − V·H)⁵.
    """
    cells = (np.arange(size, dtype=np.float64) + 0.5) / size
    n_dot_v = cells[:, None]  # columns, broadcast against samples
    v = np.concatenate([np.sqrt(1.0 - n_dot_v * n_dot_v), np.zeros_like(n_dot_v), n_dot_v], axis=1)
    xi = hammersley(samples)
    lut = np.empty((size, size, 2), dtype=np.float32)
    for row, roughness in enumerate(cells):
        alpha = roughness * roughness
        h = ggx_visible_normals(v, xi, alpha)  # (S, K, 3)
        v_dot_h = np.maximum(np.einsum("sk,sjk->sj", v, h), 0.0)
        n_dot_l = 2.0 * v_dot_h * h[..., 2] - n_dot_v
        lambda_v = smith_lambda(n_dot_v, alpha)
        g = np.where(n_dot_l > 0.0, (1.0 + lambda_v) / (1.0 + lambda_v + smith_lambda(n_dot_l, alpha)), 0.0)
        fc = (1.0 - v_dot_h) ** 5
        lut[row, :, 0] = ((1.0 - fc) * g).mean(axis=1)
        lut[row, :, 1] = (fc * g).mean(axis=1)
    return lut


# --- settings -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class IBLSettings:
    """Every knob of the IBL bake; all of it is part of the environment step's cache key."""

    irradiance_size: int = 32  # M: faces of the irradiance cube
    irradiance_source: int = 32  # face size of the (clamped) radiance mip convolved into it
    smallest_mip: int = 8  # the last prefiltered specular mip has faces ≥ this
    base_samples: int = 256  # samples per texel at specular mip 1, ×2 per mip…
    max_samples: int = 1024  # …up to this
    lod_offset: float = DEFAULT_LOD_OFFSET  # added to the filtered-importance-sampling lod
    firefly_threshold: float = 16.0  # × mean brightness; texels above are integrated exactly; 0 = off
    firefly_max_texels: int = 1024  # at most this many texels are split off
    lut_size: int = 128  # S
    lut_samples: int = 1024

    def as_dict(self) -> dict:
        return asdict(self)
