"""Culling on the CPU: which casters can shadow what the camera sees, which objects it sees at all.

A test per caster per light per frame (the culling half of CC shadow volumes,
Lloyd et al. 2004), evaluated by numpy for all the boxes of a pass at once
(:func:`casters_reach_view`, :func:`boxes_in_view`; the one-box functions call
them), conservative: a caster is culled only when no point the camera can see
can be in its shadow, hard or soft, so culling never changes an image.

The view region is the camera's pyramid with its apex at the eye: the four
side planes of the (infinite-far) frustum and the eye plane (view z <= 0).
The near plane is left out on purpose: the shadow methods draw with
GL_DEPTH_CLAMP, which rasterizes geometry between the eye and the near plane.

A caster's shadow region is written as a convex set ``conv(points) +
cone(directions)`` (homogeneous: points w = 1, directions w = 0) and culled
when one plane of the view region has all of it strictly outside. With the
caster's world box B (lo, hi) grown by ``e`` metres on every side
(:func:`widening`):

- a light at a position L (point, spot, sphere of radius R): points = the
  corners of B + e, directions = those corners − L. Every ray from a point
  of the light sphere through the caster leaves it along such a direction
  when e >= R (the ball of radius R around L is inside the cube of half-size
  R, and B ⊕ cube(R) is the grown box), so the region holds the umbra and
  the penumbra. L inside the grown box: never culled.
- a directional light towards s (unit) with a disc of half-angle θ:
  points = the corners of B + e, directions = −s + tan(θ + δ)·(±1, ±1, ±1)
  (the cube around −s contains every direction within θ + δ of it); never
  culled for θ + δ >= 60°.

``e`` also carries what a method reads beside the exact shadow ray: the
filter taps of a shadow map reach ``texels`` map texels away from the
receiver's own, which is ``texels × texel`` metres (orthographic layers) or
an angle ``δ`` (cube and perspective layers: e += D_max tan δ, D_max the
farthest corner of the box from the light).

A light ``range`` > 0 (KHR_lights_punctual; 0 = infinite) also culls a
caster whose grown box lies farther than ``range + 2R + e`` from L: whatever
it shadows is out of the light's reach, where the light adds nothing.

Objects in the G-buffer: :func:`box_in_view` (the same planes, the box alone).

Clamping (the other half of CC shadow volumes): :func:`clamp_planes` picks, per caster box, a plane at which
its shadow volume may end instead of at infinity, among planes the caller knows every counted point to lie
inside (:func:`box_planes` of the receivers' box, the view's planes); docs/hard-shadows.md "Clamping".
"""

from __future__ import annotations

import math

import numpy as np

#: Directional widening beyond which nothing is culled (the direction cube stops being a narrow cone).
MAX_DIRECTIONAL_WIDENING_DEG = 60.0


def box_of(points) -> np.ndarray | None:
    """(2, 3) float64 (lo, hi) of ``points`` (N, 3) metres, None when there are none."""
    p = np.asarray(points, np.float64).reshape(-1, 3)
    if not len(p):
        return None
    return np.stack([p.min(0), p.max(0)])


#: (8, 3) the corner selectors of a box: 0 takes lo, 1 takes hi, per axis.
_CORNER_BITS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], bool)
#: The 8 directions (±1, ±1, ±1) of the directional light's widening cube.
_SIGNS = np.where(_CORNER_BITS, 1.0, -1.0)


def _corners(boxes: np.ndarray) -> np.ndarray:
    """(..., 8, 3) float64 corners of the (..., 2, 3) boxes."""
    boxes = np.asarray(boxes, np.float64)
    return np.where(_CORNER_BITS, boxes[..., 1:2, :], boxes[..., 0:1, :])


def _outside(planes: np.ndarray, points: np.ndarray, directions: np.ndarray | None) -> np.ndarray:
    """(N,) bool: whether one of ``planes`` (P, 4) has every point of a set (N, M, 3) strictly outside and
    no direction of it ((N, K, 3), or (K, 3) shared by all) pointing in."""
    out = ((points @ planes[:, :3].T + planes[:, 3]) < 0.0).all(axis=-2)
    if directions is not None and directions.shape[-2]:
        inward = ((directions @ planes[:, :3].T) <= 0.0).all(axis=-2)
        out &= inward
    return out.any(axis=-1)


def _stacked(boxes) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2, 3) float64 of the non-empty ``boxes`` (a sequence of (2, 3) or None) and (N,) their indices."""
    index = np.array([i for i, b in enumerate(boxes) if b is not None], np.int64)
    stack = np.array([boxes[i] for i in index], np.float64).reshape(-1, 2, 3)
    return stack, index


def boxes_in_view(boxes, camera) -> np.ndarray:
    """(N,) bool for a sequence of N world boxes ((2, 3) lo, hi, or None = empty): whether each may be seen by
    ``camera`` (False only when it is wholly outside one plane of ``camera.view_planes``; None -> False)."""
    stack, index = _stacked(boxes)
    result = np.zeros(len(boxes), bool)
    result[index] = ~_outside(camera.view_planes, _corners(stack), None)
    return result


def box_in_view(box: np.ndarray | None, camera) -> bool:
    """:func:`boxes_in_view` of one box."""
    return bool(boxes_in_view([box], camera)[0])


def widening(light, boxes: np.ndarray, metres: float = 0.0, radians: float = 0.0) -> np.ndarray:
    """``e`` (metres, (...) float64) for ``light`` and the (..., 2, 3) boxes: the light's radius (positional
    lights), plus ``metres``, plus D_max tan(``radians``) for a positional light (see the module doc)."""
    boxes = np.asarray(boxes, np.float64)
    e = np.full(boxes.shape[:-2], float(metres))
    if not light.is_directional:
        e += float(light.radius)
        if radians > 0.0:
            d_max = np.linalg.norm(_corners(boxes) - np.asarray(light.position, np.float64), axis=-1).max(axis=-1)
            e += d_max * math.tan(min(float(radians), 1.5))
    return e


def casters_reach_view(boxes, light, camera, *, metres: float = 0.0, radians: float = 0.0) -> np.ndarray:
    """(N,) bool for a sequence of N caster world boxes ((2, 3) float64 lo, hi metres, or None = empty): whether
    each can shadow a point ``camera`` sees when lit by ``light`` (a :class:`penumbra_core.records.Light`), the
    filter reach of the method being ``metres`` (linear) and ``radians`` (angular; see the module doc).
    Conservative: False only when no visible point can be in the caster's hard or soft shadow. One numpy
    evaluation for all the boxes (a pass tests all its casters, or all the instances of a group, at once)."""
    stack, index = _stacked(boxes)
    result = np.zeros(len(boxes), bool)
    if not len(index):
        return result
    e = widening(light, stack, metres, radians)[:, None]
    grown = np.stack([stack[:, 0] - e, stack[:, 1] + e], axis=1)
    corners = _corners(grown)
    reach = np.zeros(len(index), bool)
    if light.is_directional:
        theta = math.radians(float(light.angular_radius)) + float(radians)
        if math.degrees(theta) >= MAX_DIRECTIONAL_WIDENING_DEG:
            result[index] = True
            return result
        travel = np.array(light.normalized().direction, np.float64)
        directions = travel + math.tan(theta) * _SIGNS
        test = np.ones(len(index), bool)
    else:
        position = np.asarray(light.position, np.float64)
        inside = np.all((grown[:, 0] <= position) & (position <= grown[:, 1]), axis=1)
        reach |= inside  # a light inside the grown box: never culled
        test = ~inside
        light_range = float(light.range)
        if light_range > 0.0:
            nearest = np.clip(position, grown[:, 0], grown[:, 1])
            test &= np.linalg.norm(nearest - position, axis=1) <= light_range + 2.0 * float(light.radius) + e[:, 0]
        directions = corners - position
    if test.any():
        shared = directions if directions.ndim == 2 else directions[test]
        reach[test] = ~_outside(camera.view_planes, corners[test], shared)
    result[index] = reach
    return result


def caster_reaches_view(box: np.ndarray | None, light, camera, *, metres: float = 0.0,
                        radians: float = 0.0) -> bool:
    """:func:`casters_reach_view` of one box."""
    return bool(casters_reach_view([box], light, camera, metres=metres, radians=radians)[0])


def rect_is_empty(rect: tuple[int, int, int, int] | None) -> bool:
    """Whether the scissor box ``rect`` (x, y, width, height) holds no pixel; None (the whole image) does."""
    return rect is not None and (rect[2] <= 0 or rect[3] <= 0)


def range_scissor(light, camera) -> tuple[int, int, int, int] | None:
    """The GL scissor box (x, y, width, height) pixels, origin bottom left, that holds the screen image of
    ``light``'s range sphere (centre ``position``, radius ``range``) for ``camera``, a pixel of margin
    each side, clamped to the image; None (the whole image) for an unbounded or directional light or a
    sphere reaching across the eye plane; a zero width or height when it is off screen (also when it lies
    wholly behind the eye plane). Outside it a light with a range adds exactly nothing (its window is 0
    there). The shadow passes limit their screen-space steps to the same rectangle
    (runtime/passes/shadows/base.py ``ShadowPass.range_rect``).

    The bounds are the sphere's own, not its bounding cube's: per image axis a, in the plane of a and the
    view direction, the two tangents from the eye to the circle of the sphere's centre (a, d) (d the depth in
    front of the eye, > range) have slopes (a t -+ r d) / (d t +- r a), t = sqrt(a^2 + d^2 - r^2), both
    denominators > 0 when d > r; the projection scales a slope by proj[a, a] (a symmetric frustum)."""
    light_range = float(light.range)
    if light.is_directional or light_range <= 0.0:
        return None
    center = camera.view.astype(np.float64) @ np.r_[np.asarray(light.position, np.float64), 1.0]
    depth = -center[2]  # in front of the eye: > 0
    if depth + light_range <= 0.0:
        return 0, 0, 0, 0  # wholly behind the eye plane: never seen
    if depth <= light_range * (1.0 + 1e-9):
        return None  # the sphere crosses the eye plane
    size = tuple(int(s) for s in camera.size)
    box = []
    for axis in (0, 1):
        a, r = center[axis], light_range
        t = math.sqrt(a * a + depth * depth - r * r)
        scale = float(camera.proj[axis, axis])
        lo = scale * (a * t - r * depth) / (depth * t + r * a)
        hi = scale * (a * t + r * depth) / (depth * t - r * a)
        n = size[axis]
        box.append((int(np.clip(math.floor((lo + 1.0) * 0.5 * n) - 1, 0, n)),
                    int(np.clip(math.ceil((hi + 1.0) * 0.5 * n) + 1, 0, n))))
    (x0, x1), (y0, y1) = box
    return x0, y0, max(x1 - x0, 0), max(y1 - y0, 0)


def box_planes(box: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """(6, 4) float64 planes (a, b, c, d), unit normals, of the box ``box`` (2, 3) (lo, hi) metres grown by
    ``margin`` metres on every side: inside where a x + b y + c z + d >= 0 (the form of ``Camera.view_planes``)."""
    box = np.asarray(box, np.float64)
    lo, hi = box[0] - margin, box[1] + margin
    eye = np.eye(3)
    return np.concatenate([np.c_[eye, -lo], np.c_[-eye, hi]])


def clamp_planes(boxes, light, planes: np.ndarray, clearance: float) -> np.ndarray:
    """(N, 4) float64: per caster world box ((2, 3) float64 lo, hi metres, or None) the plane (a, b, c, d) of
    ``planes`` (P, 4), inside where a x + b y + c z + d >= 0, at which its shadow volume may end (the clamping of
    CC shadow volumes, Lloyd et al. 2004), or 0 (no clamping: extrude to infinity).

    A plane qualifies when every corner of the box lies more than ``clearance`` metres inside it (the volume
    starts ``bias`` behind the caster) and every light ray through a corner heads out through it (a · ray < 0,
    ray = corner − position, or the light's direction): then every ray through any point of the caster crosses
    the plane beyond that point, and the volume cut there (the far cap on the plane) is closed and holds every
    point of the infinite one that lies inside. Of those qualifying, the one the corners' rays reach soonest
    (the smallest largest distance along the rays) is chosen. The caller's planes must hold every receiver point
    the pass counts (inside the scene's receivers, the view), so the cut changes no count there."""
    stack, index = _stacked(boxes)
    result = np.zeros((len(boxes), 4))
    planes = np.asarray(planes, np.float64).reshape(-1, 4)
    if not len(index) or not len(planes):
        return result
    corners = _corners(stack)  # (N, 8, 3)
    if light.is_directional:
        rays = np.broadcast_to(np.array(light.normalized().direction, np.float64), corners.shape)
    else:
        rays = corners - np.asarray(light.position, np.float64)
    rays = rays / np.maximum(np.linalg.norm(rays, axis=-1, keepdims=True), 1e-300)
    inside = corners @ planes[:, :3].T + planes[:, 3]  # (N, 8, P): distance inside each plane
    heading = rays @ planes[:, :3].T  # (N, 8, P): cosine toward the plane's outward side, negated
    ok = (inside > clearance).all(axis=1) & (heading < -1e-6).all(axis=1)  # (N, P)
    reach = np.where(heading < -1e-6, inside / np.maximum(-heading, 1e-6), np.inf).max(axis=1)  # (N, P)
    reach = np.where(ok, reach, np.inf)
    best = reach.argmin(axis=1)
    chosen = np.isfinite(reach[np.arange(len(index)), best])
    result[index[chosen]] = planes[best[chosen]]
    return result
