"""Sun extraction: the dominant compact bright region of a radiance cube, as an analytic directional light.

``[environment] sun = "extract"`` (docs/ibl.md, "Sun extraction"). Pure functions on in-memory
(6, n, n, 3) cubes (:mod:`penumbra_core.ibl` conventions); nothing here touches a file.

The rule:

1. Luminance Y = 0.2126 R + 0.7152 G + 0.0722 B of every texel; Ȳ its solid-angle-weighted mean
   over the sphere; the peak texel p = argmax Y.
2. No sun unless Y_p ≥ :data:`MIN_CONTRAST` · Ȳ (an overcast sky, a room lit by windows).
3. The region: the texels with Y ≥ T = max(:data:`PEAK_FRACTION` · Y_p, :data:`MIN_CONTRAST` · Ȳ)
   connected to the peak through their four edge neighbours, across face edges
   (:func:`texel_neighbours`), grown from the peak.
4. No sun either if the region's extent — the half-angle of a disc of the region's solid angle Σω —
   exceeds ``max_radius`` degrees (a window, a bright sky: not a sun); the fill stops there.
5. The background level B (RGB): the solid-angle-weighted mean of the ring of texels just outside
   the region (its one-texel dilation). Each region texel keeps min(L, B) per channel in the
   remainder; its excess X = L − min(L, B) is the sun. So remainder + excess = original, texel by
   texel: nothing is lost, nothing counted twice.
6. The light: its direction (the way it travels) is minus the unit luminance-weighted centroid c
   of the excess, Σ Y(X) ω d; ``color · intensity`` per channel the excess's irradiance on a
   surface facing c, Σ X (c·d) ω (for every normal that sees the whole region, the irradiance
   n·Σ X d ω of the region is that times n·c, exactly what a directional light gives). ``color``
   is normalised to a largest channel of 1, ``intensity`` carries the rest.
7. Its angular radius: the half-angle of the disc that, at the excess's peak luminance, holds the
   excess's luminous energy: ω_eq = Σ Y(X) ω / max Y(X), r = acos(1 − ω_eq / 2π). A sun resolved
   by the cube gives its own radius; one smaller than a texel gives (at most) a texel's.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from bake.ibl.cube import direction_to_face
from penumbra_core.ibl import FACE_AXES, face_directions, texel_solid_angles

#: Rec. 709 luminance weights.
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
#: The region's threshold as a fraction of the peak's luminance.
PEAK_FRACTION = 0.02
#: The peak (and the region's threshold) must be at least this many times the mean luminance.
MIN_CONTRAST = 32.0
#: The region grows by a ring of texels while that ring's mean luminance is more than this many times the
#: next ring's: the sun's edge has not yet faded into the sky.
FADE_RATIO = 1.5
#: Default largest extent of a sun (the half-angle of the disc of the region's solid angle), degrees.
DEFAULT_MAX_RADIUS = 8.0


@dataclass(frozen=True)
class Sun:
    """A sun found in an environment.

    direction (3,) float64 unit, the way its light travels; angular_radius degrees; color (3,) linear
    RGB, largest channel 1; intensity ≥ 0, ``color · intensity`` the irradiance (linear radiance · sr)
    on a surface facing it; texels how many cube texels the region holds; extent degrees, the
    half-angle of a disc of the region's solid angle.
    """

    direction: np.ndarray
    angular_radius: float
    color: np.ndarray
    intensity: float
    texels: int
    extent: float

    @property
    def irradiance(self) -> np.ndarray:
        """(3,) float64 ``color · intensity``."""
        return self.color * self.intensity

    def record(self) -> dict:
        """JSON-able: what the environment step's record and the pack's environment record carry."""
        return {"direction": [float(c) for c in self.direction], "angular_radius": float(self.angular_radius),
                "color": [float(c) for c in self.color], "intensity": float(self.intensity),
                "texels": int(self.texels), "extent": float(self.extent)}


@dataclass(frozen=True)
class SunExtraction:
    """What :func:`extract_sun` found: the ``sun`` (None when there is none, ``problem`` then says why)
    and the ``remainder`` (6, n, n, 3) float32 cube with the sun's energy taken out (the input itself
    when there is no sun)."""

    sun: Sun | None
    remainder: np.ndarray
    problem: str | None = None


@lru_cache(maxsize=8)
def texel_neighbours(n: int) -> np.ndarray:
    """(6·n·n, 4) int64: the flat index of each texel's four edge neighbours, across face edges.

    The neighbour of texel (f, i, j) one step along s or t is the texel whose face holds the
    direction major + s'·right + t'·down, s' (or t') one texel (2/n) past the centre: inside the
    face that is (i, j ± 1) or (i ± 1, j); past an edge it lands in the adjoining face's edge texel.
    """
    coords = (np.arange(n, dtype=np.float64) + 0.5) / n * 2.0 - 1.0
    t, s = np.meshgrid(coords, coords, indexing="ij")
    step = 2.0 / n
    out = np.empty((6, n, n, 4), dtype=np.int64)
    for f in range(6):
        major, right, down = FACE_AXES[f]
        for k, (ds, dt) in enumerate(((step, 0.0), (-step, 0.0), (0.0, step), (0.0, -step))):
            d = major + (s + ds)[..., None] * right + (t + dt)[..., None] * down
            f2, s2, t2 = direction_to_face(d)
            j2 = np.clip(np.floor((s2 + 1.0) * 0.5 * n), 0, n - 1).astype(np.int64)
            i2 = np.clip(np.floor((t2 + 1.0) * 0.5 * n), 0, n - 1).astype(np.int64)
            out[f, :, :, k] = (f2 * n + i2) * n + j2
    return out.reshape(-1, 4)


def disc_radius(solid_angle: float) -> float:
    """Degrees: the half-angle of a disc (spherical cap) of ``solid_angle`` sr, 2π(1 − cos r)."""
    return float(np.degrees(np.arccos(np.clip(1.0 - solid_angle / (2.0 * np.pi), -1.0, 1.0))))


def extract_sun(cube: np.ndarray, max_radius: float = DEFAULT_MAX_RADIUS) -> SunExtraction:
    """Find the sun in a (6, n, n, 3) linear radiance cube and take it out (module docstring, rule 1–7).

    ``max_radius`` degrees: the largest extent accepted. Returns a :class:`SunExtraction`; with no
    sun its ``remainder`` is ``cube`` (float32) and ``problem`` one line saying why.
    """
    cube = np.asarray(cube, dtype=np.float32)
    n = cube.shape[1]
    flat = cube.reshape(-1, 3).astype(np.float64)
    omega = np.tile(texel_solid_angles(n).reshape(-1), 6)
    luminance = flat @ LUMINANCE
    mean = float((luminance * omega).sum() / omega.sum())
    peak = int(np.argmax(luminance))
    if not luminance[peak] > MIN_CONTRAST * mean:
        ratio = luminance[peak] / mean if mean > 0 else 0.0
        return SunExtraction(None, cube, f"no compact bright region: the brightest texel is {ratio:.1f}× the mean "
                                         f"luminance (a sun needs ≥ {MIN_CONTRAST:g}×)")
    threshold = max(PEAK_FRACTION * luminance[peak], MIN_CONTRAST * mean)
    above = luminance >= threshold
    neighbours = texel_neighbours(n)
    limit = 2.0 * np.pi * (1.0 - np.cos(np.radians(max_radius)))
    region = np.zeros(len(flat), dtype=bool)
    region[peak] = True
    count = 1
    while True:
        grown = (region | region[neighbours].any(axis=1)) & above
        grown_count = int(np.count_nonzero(grown))
        if omega[grown].sum() > limit:
            return SunExtraction(None, cube, f"no compact bright region: the region around the brightest texel "
                                             f"spans more than {max_radius:g}° (a disc of its solid angle)")
        if grown_count == count:
            break
        region, count = grown, grown_count
    # The disc's antialiased edge (and a limb, a halo) lies below the threshold but far above the sky: grow
    # the region ring by ring while each ring is still clearly brighter than the next one out, so that the
    # background is taken where the sun has faded into the sky (else the remainder keeps a bright spot).
    ring = region[neighbours].any(axis=1) & ~region
    while True:
        outer = (region | ring)[neighbours].any(axis=1) & ~(region | ring)
        if not outer.any() or omega[region | ring].sum() > limit:
            break
        ring_level = float((luminance[ring] * omega[ring]).sum() / omega[ring].sum())
        outer_level = float((luminance[outer] * omega[outer]).sum() / omega[outer].sum())
        if not ring_level > FADE_RATIO * outer_level:
            break
        region, ring = region | ring, outer
    count = int(np.count_nonzero(region))
    background = (flat[ring] * omega[ring, None]).sum(axis=0) / omega[ring].sum()
    kept = np.minimum(flat[region], background[None, :])
    excess = flat[region] - kept
    d = face_directions(n).reshape(-1, 3)[region]
    w = omega[region]
    y = excess @ LUMINANCE
    centroid = (d * (y * w)[:, None]).sum(axis=0)
    if not np.linalg.norm(centroid) > 0:
        return SunExtraction(None, cube, "no compact bright region: nothing above the surrounding level")
    centroid /= np.linalg.norm(centroid)
    irradiance = (excess * (w * (d @ centroid))[:, None]).sum(axis=0)
    intensity = float(irradiance.max())
    color = irradiance / intensity
    radius = min(disc_radius(float((y * w).sum() / y.max())), max_radius)
    remainder = flat.copy()
    remainder[region] = kept
    sun = Sun(direction=-centroid, angular_radius=radius, color=color, intensity=intensity,
              texels=count, extent=disc_radius(float(w.sum())))
    return SunExtraction(sun, remainder.astype(np.float32).reshape(cube.shape))


def irradiance_on(cube: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(K, 3) float64 Σ L max(0, n·d) ω over a (6, n, n, 3) cube for unit normals (K, 3): the
    irradiance the energy check compares (the texel sum, not E/π)."""
    n = cube.shape[1]
    flat = np.asarray(cube, dtype=np.float64).reshape(-1, 3)
    omega = np.tile(texel_solid_angles(n).reshape(-1), 6)
    cos = np.maximum(np.asarray(normals, dtype=np.float64) @ face_directions(n).reshape(-1, 3).T, 0.0)
    return (cos * omega[None, :]) @ flat


def sun_irradiance_on(sun: Sun, normals: np.ndarray) -> np.ndarray:
    """(K, 3) float64 what the directional light gives unit normals (K, 3): color·intensity·max(0, n·(−direction))."""
    cos = np.maximum(np.asarray(normals, dtype=np.float64) @ -sun.direction, 0.0)
    return cos[:, None] * sun.irradiance[None, :]
