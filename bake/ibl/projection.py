"""Environment images to cubes and back: equirect and cube crosses (docs/ibl.md, "Input").

The equirect mapping is the one ``assets_src/generate.py`` documents: pixel
(i, j) of a W × H (= 2H × H) image samples u = (j + 0.5)/W, v = (i + 0.5)/H,
longitude λ = 2π(u − 0.5), polar angle θ = πv, direction
(sin θ sin λ, cos θ, −sin θ cos λ): u = 0.5 looks down −Z, v = 0 is +Y.
"""

from __future__ import annotations

import math

import numpy as np

from bake.ibl.cube import CubeChain, _face_grid, direction_to_face, face_axes


# --- equirect <-> direction -----------------------------------------------------------------------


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
    the direction :func:`penumbra_core.ibl.face_directions` gives).
    """
    image = np.asarray(image, dtype=np.float32)
    k = equirect_supersampling(image.shape[1], size)
    return _resample_to_cube(lambda d: sample_equirect(image, d), size, k, image.shape[2])


# --- cube crosses ---------------------------------------------------------------------------------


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


# --- cube -> equirect -----------------------------------------------------------------------------


def cube_to_equirect(cube: np.ndarray, height: int) -> np.ndarray:
    """(6, n, n, C) cube → (height, 2·height, C) float32 equirect by seamless bilinear lookups."""
    chain = CubeChain.from_mips([cube])
    return chain.sample(equirect_directions(2 * height, height))
