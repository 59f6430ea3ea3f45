"""The planar shadow maps of ``map`` and ``pcss``: where their layers lie (numpy only, no GL).

Which map a light gets (:func:`projection_of`):

- a directional light: ``orthographic`` cascades (1 .. ``max_cascades``
  square layers of one 2D array, each an orthographic map along the light
  fitted to one slice of the view, :func:`fit_cascades`);
- a spot light whose ``outer_cone`` is at most ``spot_max_cone`` (default
  :data:`SPOT_MAX_CONE`, 60 degrees): one ``perspective`` map, the spot's
  square frustum of half-angle ``outer_cone`` (:func:`spot_layout`); a wider
  cone would stretch the map's edge texels by 1 + tan^2 (4x at 60 degrees)
  and spend most texels outside the cone, so it falls back to the ``cube``;
- point and sphere lights (and wider spots): the ``cube`` of
  runtime/passes/shadows/map.py.

Cascades (Zhang et al. 2006, "parallel-split shadow maps", with their
practical split). The view range [n, f] is the range of camera view depths
(metres along the view axis) of the part of the camera frustum inside the
scene's bounding box (render meshes and casters): the convex polytope
frustum ∩ box, enumerated exactly (:func:`polytope_vertices`), n at least
the camera's near plane. Number of cascades: the fewest N such that a
log-split slice, whose depth ratio is (f / n)^(1/N), keeps one texel (the
slice's far-end width over R texels) at most ``texel_ratio`` pixels wide at
the slice's near end (a pixel there is that width over the image width W):
(f / n)^(1/N) <= texel_ratio x R / W, so

    N = clamp(ceil(log(f / n) / log(texel_ratio R / W)), 1, max_cascades)

(``max_cascades`` where texel_ratio R / W <= 1). Split depths, practical
split with lambda = ``split_lambda`` (default 0.75):

    z_i = lambda n (f / n)^(i / N) + (1 - lambda) (n + (f - n) i / N),  i = 0 .. N.

Cascade k covers the view depths [z_k - b_(k-1), z_(k+1)], b_k =
``cascade_blend`` x (z_(k+1) - z_k) the blend band before split k + 1 (none
for the first): receivers in the band take the mix of cascades k and k + 1,
linear in view depth, so the mask has no jump at a split line. Each cascade
is fitted to the light-space (U, V) bounds of the polytope of its slice ∩
the scene box, made square, padded by ``pad`` texels on each side (the PCF
disk and the normal offset stay inside), and its centre snapped to whole
texels (a moving camera moves the map by whole texels: edges do not crawl).
Casters outside the fitted box still cast: the map does not clip along the
light (clip z = 0).

Layouts are float64 numpy; the GL side (runtime/passes/shadows/map.py)
uploads them as the uniforms of shaders/shadows/common/planar.glsl.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from runtime import culling
from runtime.camera import Camera
from runtime.scene import Light

ORTHOGRAPHIC, PERSPECTIVE, CUBE = "orthographic", "perspective", "cube"
#: Default widest spot (outer_cone, degrees) drawn into one perspective map; wider spots use the cube.
SPOT_MAX_CONE = 60.0
#: The most cascades (layers of the orthographic map) the passes allow.
MAX_CASCADES = 4
#: Texels of margin on each side of a fitted layer (PCF radius + normal offset stay inside).
PAD_TEXELS = 4.0


def projection_of(light: Light, spot_max_cone: float = SPOT_MAX_CONE) -> str:
    """The shadow map ``light`` gets: ORTHOGRAPHIC (directional), PERSPECTIVE (a spot with
    outer_cone <= ``spot_max_cone`` degrees) or CUBE (point, sphere, wider spots)."""
    if light.is_directional:
        return ORTHOGRAPHIC
    if light.is_spot and float(light.outer_cone) <= float(spot_max_cone):
        return PERSPECTIVE
    return CUBE


def light_basis(direction) -> np.ndarray:
    """(3, 3) float64 rows U, V, A: A = ``direction`` normalised, U and V unit and orthogonal to it
    (a right-handed frame U x V = A)."""
    a = np.asarray(direction, np.float64)
    a = a / np.linalg.norm(a)
    helper = np.array([0.0, 1.0, 0.0]) if abs(a[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(helper, a)
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    return np.stack([u, v, a])


def point_bounds(point_sets) -> tuple[np.ndarray, np.ndarray] | None:
    """(lo, hi) (3,) float64 of every (N, 3) array of ``point_sets``; None when they hold no point."""
    pts = [np.asarray(p, np.float64).reshape(-1, 3) for p in point_sets]
    pts = [p for p in pts if len(p)]
    if not pts:
        return None
    every = np.concatenate(pts)
    return every.min(0), every.max(0)


def box_planes(lo, hi) -> np.ndarray:
    """(6, 4) half-spaces a . x + b >= 0 of the box [lo, hi] (:func:`runtime.culling.box_planes`)."""
    return culling.box_planes(np.stack([np.asarray(lo, np.float64), np.asarray(hi, np.float64)]))


def view_axis(camera: Camera) -> np.ndarray:
    """(4,) float64: camera view depth (metres in front of the eye) = dot(p, [:3]) + [3]."""
    row = camera.view.astype(np.float64)[2]
    return -row


def frustum_planes(camera: Camera, z0: float, z1: float) -> np.ndarray:
    """(6, 4) half-spaces (a . x + b >= 0, world) of the camera frustum between view depths z0 and z1."""
    m = camera.view_proj.astype(np.float64)
    axis = view_axis(camera)
    sides = np.stack([m[3] + m[0], m[3] - m[0], m[3] + m[1], m[3] - m[1]])
    return np.concatenate([sides, (axis - [0, 0, 0, z0])[None], (-axis + [0, 0, 0, z1])[None]])


def polytope_vertices(planes: np.ndarray, tolerance: float = 1e-7) -> np.ndarray:
    """(K, 3) float64 vertices of the bounded convex polytope {x : a . x + b >= 0 for every plane}:
    the points where three planes meet that satisfy all of them (K = 0 when it is empty)."""
    planes = np.asarray(planes, np.float64)
    scale = np.linalg.norm(planes[:, :3], axis=1, keepdims=True)
    planes = planes / np.maximum(scale, 1e-300)
    triples = np.array(list(itertools.combinations(range(len(planes)), 3)))
    a = planes[triples, :3]
    b = -planes[triples, 3]
    det = np.linalg.det(a)
    ok = np.abs(det) > 1e-12
    if not ok.any():
        return np.zeros((0, 3))
    x = np.linalg.solve(a[ok], b[ok][..., None])[..., 0]
    extent = 1.0 + np.abs(x).max(axis=1, keepdims=True)
    inside = (x @ planes[:, :3].T + planes[:, 3] >= -tolerance * extent).all(axis=1)
    return x[inside]


def view_depth_range(camera: Camera, lo, hi) -> tuple[float, float] | None:
    """(n, f) metres: view depths of the part of the camera frustum inside the box [lo, hi], n at least
    the camera's near plane; None when the frustum misses the box."""
    corners = np.array(list(itertools.product(*zip(lo, hi))), np.float64)
    far = float(np.linalg.norm(corners - camera.eye, axis=1).max()) + camera.near + 1.0
    verts = polytope_vertices(np.concatenate([frustum_planes(camera, camera.near, far), box_planes(lo, hi)]))
    if not len(verts):
        return None
    depth = verts @ view_axis(camera)[:3] + view_axis(camera)[3]
    n, f = max(float(depth.min()), camera.near), float(depth.max())
    return (n, f) if f > n else None


def cascade_count(n: float, f: float, width: int, resolution: int, texel_ratio: float, max_cascades: int) -> int:
    """N = clamp(ceil(log(f / n) / log(texel_ratio R / W)), 1, max_cascades) (see the module doc)."""
    per_cascade = float(texel_ratio) * float(resolution) / float(width)
    if f <= n:
        return 1
    if per_cascade <= 1.0:
        return int(max_cascades)
    return int(min(max(math.ceil(math.log(f / n) / math.log(per_cascade) - 1e-9), 1), max_cascades))


def practical_splits(n: float, f: float, count: int, split_lambda: float) -> np.ndarray:
    """(count + 1,) float64 split depths z_0 = n .. z_count = f of the practical split (module doc)."""
    i = np.arange(count + 1, dtype=np.float64) / count
    z = split_lambda * n * (f / n) ** i + (1.0 - split_lambda) * (n + (f - n) * i)
    z[0], z[-1] = n, f
    return z


@dataclass(frozen=True)
class PlanarLayout:
    """One frame's layers of a planar map (what shaders/shadows/common/planar.glsl reads).

    clip (L, 4, 4) float64 world -> clip per layer (row-major, acting on column vectors);
    texel (L,) metres per texel (orthographic) or metres per texel at 1 m from the light
    (perspective); layers = L in use; orthographic only: split_far (L,) view depth (metres) where
    cascade k ends, split_band (L,) the blend band before it (metres, 0 for the last),
    depth_axis (4,) light-view depth = dot(p, [:3]) + [3], view_axis (4,) the camera's view depth,
    splits (L + 1,) the split depths z_i, depth_range (n, f).
    """

    projection: str
    clip: np.ndarray
    texel: np.ndarray
    layers: int
    split_far: np.ndarray | None = None
    split_band: np.ndarray | None = None
    depth_axis: np.ndarray | None = None
    view_axis: np.ndarray | None = None
    splits: np.ndarray | None = None
    depth_range: tuple[float, float] | None = None


def _ortho_layer(points: np.ndarray, basis: np.ndarray, origin: np.ndarray, resolution: int,
                 pad: float) -> tuple[np.ndarray, float]:
    """The clip matrix (4, 4) and texel size (metres) of a square orthographic layer covering ``points``."""
    uv = (points - origin) @ basis[:2].T
    lo, hi = uv.min(0), uv.max(0)
    half = max(float((hi - lo).max()) * 0.5, 1e-4)
    half *= resolution / max(resolution - 2.0 * pad, 1.0)
    texel = 2.0 * half / resolution
    center = np.round((lo + hi) * 0.5 / texel) * texel
    clip = np.zeros((4, 4))
    for row in range(2):
        clip[row, :3] = basis[row] / half
        clip[row, 3] = (-basis[row] @ origin - center[row]) / half
    clip[3, 3] = 1.0
    return clip, texel


def fit_cascades(camera: Camera, bounds: tuple[np.ndarray, np.ndarray], direction, resolution: int, *,
                 max_cascades: int = MAX_CASCADES, split_lambda: float = 0.75, texel_ratio: float = 2.0,
                 cascade_blend: float = 0.1, pad: float = PAD_TEXELS) -> PlanarLayout:
    """The orthographic cascades of a directional light travelling along ``direction`` (3,) for the
    view of ``camera`` over the scene box ``bounds`` = (lo, hi) metres (module doc)."""
    lo, hi = (np.asarray(b, np.float64) for b in bounds)
    basis = light_basis(direction)
    origin = 0.5 * (lo + hi)
    corners = np.array(list(itertools.product(*zip(lo, hi))), np.float64)
    axis = view_axis(camera)
    depth_axis = np.r_[basis[2], -basis[2] @ origin]
    depth_range = view_depth_range(camera, lo, hi)
    if depth_range is None:  # the camera sees none of the scene: one layer over the whole box
        clip, texel = _ortho_layer(corners, basis, origin, resolution, pad)
        return PlanarLayout(ORTHOGRAPHIC, clip[None], np.array([texel]), 1, np.array([np.inf]), np.zeros(1),
                            depth_axis, axis, None, None)
    n, f = depth_range
    count = cascade_count(n, f, camera.size[0], resolution, texel_ratio, max_cascades)
    z = practical_splits(n, f, count, split_lambda)
    band = np.zeros(count)
    band[:-1] = cascade_blend * np.diff(z)[:-1]
    clips, texels = [], []
    planes_box = box_planes(lo, hi)
    for k in range(count):
        start = z[k] - (band[k - 1] if k else 0.0)
        verts = polytope_vertices(np.concatenate([frustum_planes(camera, start, z[k + 1]), planes_box]))
        clip, texel = _ortho_layer(verts if len(verts) else corners, basis, origin, resolution, pad)
        clips.append(clip)
        texels.append(texel)
    split_far = z[1:].copy()
    split_far[-1] = np.inf  # the last cascade takes everything beyond
    return PlanarLayout(ORTHOGRAPHIC, np.stack(clips), np.array(texels), count, split_far, band, depth_axis,
                        axis, z, (n, f))


def spot_layout(light: Light, resolution: int, near: float, pad: float = PAD_TEXELS) -> PlanarLayout:
    """The perspective map of a spot: centred on its direction, square, half-angle ``outer_cone``
    widened by ``pad`` texels each side; far plane at infinity, near plane ``near`` metres."""
    basis = light_basis(light.direction)
    p = np.asarray(light.position, np.float64)
    t = math.tan(math.radians(float(light.outer_cone))) * resolution / max(resolution - 2.0 * pad, 1.0)
    clip = np.zeros((4, 4))
    clip[0, :3], clip[0, 3] = basis[0] / t, -basis[0] @ p / t
    clip[1, :3], clip[1, 3] = basis[1] / t, -basis[1] @ p / t
    clip[2, :3], clip[2, 3] = basis[2], -basis[2] @ p - 2.0 * near
    clip[3, :3], clip[3, 3] = basis[2], -basis[2] @ p
    return PlanarLayout(PERSPECTIVE, clip[None], np.array([2.0 * t / resolution]), 1)
