"""The studio environment: a neutral HDR made by code (``[environment] map = "studio"``, docs/scene-format.md).

No file is read: :func:`studio_equirect` evaluates :func:`studio_radiance` at the
pixel centres of an equirect (the mapping of :mod:`bake.ibl.projection`), and the
environment step bakes it as it would bake an ``.exr``. The radiance, grey (R = G = B),
linear, depends only on the height y of the unit direction (y up):

- ground, y < 0: :data:`GROUND` (a darker floor all round);
- sky, y > 0: :data:`SKY_HORIZON` + (:data:`SKY_ZENITH` − :data:`SKY_HORIZON`) · y;
- a soft top light: + :data:`TOP_LIGHT` · y^:data:`TOP_POWER` (half its peak at
  y = 0.5^(1/24), 13.7° from the zenith: a large soft box overhead);
- a horizon band: + :data:`HORIZON` · exp(−(y / :data:`HORIZON_WIDTH`)²);

the ground and sky meet in a smoothstep over |y| < :data:`BLEND` so the cube has
no hard edge to alias.
"""

from __future__ import annotations

import numpy as np

from bake.ibl.projection import equirect_directions

GROUND = 0.08
SKY_HORIZON = 0.35
SKY_ZENITH = 0.55
TOP_LIGHT = 2.5
TOP_POWER = 24.0
HORIZON = 0.5
HORIZON_WIDTH = 0.06
BLEND = 0.02
#: Height of the generated equirect (its width is twice this): fine enough for the top light's lobe.
STUDIO_HEIGHT = 256
#: The cube size a studio environment bakes at unless ``cube_size`` says otherwise (the map is smooth).
STUDIO_CUBE_SIZE = 128
#: Bump when :func:`studio_radiance` or :data:`STUDIO_HEIGHT` change (part of the step's cache key).
STUDIO_VERSION = 1


def studio_radiance(directions: np.ndarray) -> np.ndarray:
    """Radiance (..., 3) float64, linear grey, along unit ``directions`` (..., 3) (module docstring)."""
    y = np.clip(np.asarray(directions, dtype=np.float64)[..., 1], -1.0, 1.0)
    up = np.maximum(y, 0.0)
    sky = SKY_HORIZON + (SKY_ZENITH - SKY_HORIZON) * up + TOP_LIGHT * up ** TOP_POWER
    t = np.clip((y + BLEND) / (2.0 * BLEND), 0.0, 1.0)
    blend = t * t * (3.0 - 2.0 * t)
    value = GROUND + (sky - GROUND) * blend + HORIZON * np.exp(-(y / HORIZON_WIDTH) ** 2)
    return np.repeat(value[..., None], 3, axis=-1)


def studio_equirect(height: int = STUDIO_HEIGHT) -> np.ndarray:
    """The studio as a (height, 2·height, 3) float32 equirect, top row first (the layout of an ``.exr``)."""
    return studio_radiance(equirect_directions(2 * height, height)).astype(np.float32)


def studio_irradiance(normal, samples: int = 512) -> float:
    """Irradiance E = ∫ L(ω) max(0, n·ω) dω (one channel, W/m² in the scene's units) of the studio on a
    surface of unit ``normal`` (3,), by the midpoint rule on a ``samples`` × 2·``samples`` equirect grid
    (the solid angle of a cell is sin θ dθ dλ). A white Lambert surface there has radiance E/π."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    d = equirect_directions(2 * samples, samples)
    theta = (np.arange(samples) + 0.5) / samples * np.pi
    cell = (np.pi / samples) * (2.0 * np.pi / (2 * samples)) * np.sin(theta)[:, None]
    cosine = np.maximum(d @ n, 0.0)
    return float(np.sum(studio_radiance(d)[..., 0] * cosine * cell))
