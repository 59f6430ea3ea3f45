"""Deterministic generator of the Penumbra demo scene sources.

Usage::

    python assets_src/generate.py [--out DIR]      # default DIR: this folder

It writes, under DIR:

- ``meshes/``   the room (walls + floor, facing inward), a door, a curtain
  (open sheet), a high-poly sculpture (closed, >= 150k triangles), a box, a
  pillar and a torus knot, in OBJ, binary PLY and GLB;
- ``textures/`` small procedural PNGs (albedo sRGB; metallic-roughness and
  normal maps linear);
- ``env/sky.exr`` an analytic equirectangular sky (linear radiance, half float);
- ``scene.toml`` the manifest placing all of it (format: docs/scene-format.md).

Running it twice gives the same bytes: there is no random number generator
(per-plank and per-tile variation comes from an integer hash), no timestamp,
and every writer is ours except the EXR one, whose compression and metadata
are fixed. ``tests/test_assets.py`` regenerates and compares.

Conventions
-----------
- World and object space: right-handed, metres, +Y up. Front faces are
  counter-clockwise; closed meshes face outward, the room faces inward.
- Floor-standing props (sculpture, box, pillar, door) have their pivot at the
  centre of their base (object y = 0 touches the floor); the curtain's hem is
  at y = 0; the knot is centred on the origin.
- Texture coordinates: OBJ/OpenGL convention, v = 0 is the bottom row of the
  image (the GLB stores 1 - v, as glTF requires; loaders flip it back).
  Right-handed UVs everywhere: u grows to the right and v upward as seen from
  the front, so tangent frames are never mirrored.
- Normal maps: tangent space, OpenGL convention (+Y = +v, "green up").
- Metallic-roughness maps: glTF packing, R = 255 (unused), G = roughness,
  B = metallic. Material factors in scene.toml multiply the maps, as in glTF.

Sky mapping (``env/sky.exr``, W x H = 2:1, row 0 at the top)
-------------------------------------------------------------
Pixel (i, j) samples its centre: u = (j + 0.5) / W, v = (i + 0.5) / H.
Longitude lam = 2 pi (u - 0.5), polar angle theta = pi v (0 = straight up):

    direction = (sin(theta) sin(lam), cos(theta), -sin(theta) cos(lam))

so u = 0.5 looks down -Z, u = 0.75 down +X, u = 0 and 1 down +Z; v = 0 is +Y,
v = 0.5 the horizon, v = 1 is -Y. Inverse: u = 0.5 + atan2(x, -z) / (2 pi),
v = acos(y) / pi.
"""

from __future__ import annotations

import argparse
import json
import math
import struct
import sys
import tempfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# --- Scene layout (metres) ---------------------------------------------------

ROOM_SIZE = (8.0, 3.0, 6.0)  # x, y, z: the room spans [-4, 4] x [0, 3] x [-3, 3]
FLOOR_TEXTURE_METRES = 1.2  # one repeat of floor_albedo.png (2 x 2 tiles of 0.6 m)
FLOOR_POLISH = (0.06, 0.14)  # perceptual roughness range of the polished marble tiles
TEXTURE_SIZE = 256  # texels per side of every PNG

# Quantization steps: the outputs are rounded onto these grids so that a last-bit
# difference in a transcendental function (numpy picks SIMD kernels per CPU) can
# only change a file if it lands exactly on a rounding boundary.
POSITION_STEP = 1e-5  # metres (10 micrometres)
UNIT_STEP = 1e-5  # normals and texture coordinates

# The "reflections" view: eye 0.45 m above the floor near the front wall,
# looking slightly down across the polished floor towards the back-left corner.
# Every floor-standing object is in the frame with open floor in front of it
# (curtain, sculpture, box, pillar, door), and the knot above.
REFLECTIONS_EYE = [1.2, 0.45, 2.7]
REFLECTIONS_TARGET = [-0.3, 0.3, -1.5]

KEY_POSITION = [-3.2, 2.2, 1.4]  # point light, front-left, low: long hard shadows
LAMP_POSITION = [0.4, 2.6, -0.2]  # sphere light above the knot: a wide penumbra on the floor
SPOT_POSITION = [3.4, 2.8, 1.2]  # spot high in the front-right corner, aimed at the pillar
SPOT_TARGET = [1.9, 1.0, -1.6]  # the pillar's middle: its shadow falls on the back wall, in the cone

SUN_ELEVATION_DEG = 35.0
SUN_U = 0.625  # longitude of the sun in the equirect map (u = 0.625: between -Z and +X)
SUN_RADIANCE = 4.0e4  # linear radiance at the centre of the disc: extracted, the sun lights the room as strongly as the key
SUN_ANGULAR_RADIUS_DEG = 0.75  # enlarged from the real 0.27 deg so it spans about 2 texels
# The sky's level is modest (horizon ~0.5) because image-based lighting knows
# nothing of the walls: a bright sky would light every shadow in the room.


def _sun_direction() -> np.ndarray:
    """(3,) float64 unit vector towards the sun, from SUN_U and SUN_ELEVATION_DEG."""
    lam = 2.0 * math.pi * (SUN_U - 0.5)
    theta = math.radians(90.0 - SUN_ELEVATION_DEG)
    return np.array(
        [math.sin(theta) * math.sin(lam), math.cos(theta), -math.sin(theta) * math.cos(lam)]
    )


SUN_DIRECTION = _sun_direction()


# --- Small numeric helpers ---------------------------------------------------


def quantize(values: np.ndarray, step: float) -> np.ndarray:
    """Round float values onto a grid of ``step``; returns float64 of the same shape.

    Adding 0.0 turns -0.0 into +0.0, so text files never print "-0.00000".
    """
    return np.round(np.asarray(values, dtype=np.float64) / step) * step + 0.0


def normalize(vectors: np.ndarray) -> np.ndarray:
    """Unit vectors along the last axis; (..., 3) float64 -> (..., 3) float64."""
    vectors = np.asarray(vectors, dtype=np.float64)
    return vectors / np.linalg.norm(vectors, axis=-1, keepdims=True)


def hash01(*keys: np.ndarray | int) -> np.ndarray:
    """Deterministic pseudo-random floats in [0, 1) from integer keys (any shapes that broadcast).

    A 32-bit integer mixer ("lowbias32", C. Wellons) instead of an RNG: the value
    of plank 3 depends on nothing but the number 3, not on a draw order.
    """
    h = np.zeros(np.broadcast_shapes(*(np.shape(k) for k in keys)), dtype=np.uint32)
    for key in keys:  # in-place array arithmetic: wraps modulo 2**32, silently
        h ^= np.asarray(key, dtype=np.uint32)
        h += np.uint32(0x9E3779B9)
        h ^= h >> np.uint32(16)
        h *= np.uint32(0x7FEB352D)
        h ^= h >> np.uint32(15)
        h *= np.uint32(0x846CA68B)
        h ^= h >> np.uint32(16)
    return h.astype(np.float64) / 4294967296.0


def smoothstep(edge0: float, edge1: float, x: np.ndarray) -> np.ndarray:
    """Hermite step from 0 at edge0 to 1 at edge1 (float64, shape of x)."""
    t = np.clip((np.asarray(x, dtype=np.float64) - edge0) / (edge1 - edge0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


# --- Meshes --------------------------------------------------------------------


@dataclass(frozen=True)
class Mesh:
    """An indexed triangle mesh in object space.

    positions (V, 3) float64 metres; faces (F, 3) int64, counter-clockwise front;
    normals (V, 3) float64 unit or None; uvs (V, 2) float64 (v = 0 at the image
    bottom) or None. Seams are split vertices: same position, different uv/normal.
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None

    def quantized(self) -> Mesh:
        """This mesh with every attribute rounded onto its grid (see POSITION_STEP)."""
        return Mesh(
            positions=quantize(self.positions, POSITION_STEP),
            faces=self.faces,
            normals=None if self.normals is None else quantize(self.normals, UNIT_STEP),
            uvs=None if self.uvs is None else quantize(self.uvs, UNIT_STEP),
        )


def concat(meshes: list[Mesh]) -> Mesh:
    """One mesh holding all of ``meshes`` (which all have normals and uvs)."""
    offsets = np.cumsum([0] + [len(m.positions) for m in meshes[:-1]])
    return Mesh(
        positions=np.concatenate([m.positions for m in meshes]),
        faces=np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]),
        normals=np.concatenate([m.normals for m in meshes]),
        uvs=np.concatenate([m.uvs for m in meshes]),
    )


def grid_faces(rows: int, cols: int, wrap_cols: bool = False) -> np.ndarray:
    """Triangles of a rows x cols vertex grid (vertex k * cols + j); (F, 3) int64.

    Columns run "right" and rows run "up": the front (counter-clockwise) side is
    the one where right x up points. With ``wrap_cols`` the last column connects
    back to the first (a closed ring without a seam).
    """
    quads_per_row = cols if wrap_cols else cols - 1
    k, j = np.meshgrid(np.arange(rows - 1), np.arange(quads_per_row), indexing="ij")
    j1 = (j + 1) % cols
    a, b = k * cols + j, k * cols + j1  # lower edge
    c, d = (k + 1) * cols + j, (k + 1) * cols + j1  # upper edge
    tris = np.stack([np.stack([a, b, c], -1), np.stack([b, d, c], -1)], axis=2)
    return tris.reshape(-1, 3).astype(np.int64)


def plane(origin, right, up, cells: tuple[int, int], uv_size: tuple[float, float]) -> Mesh:
    """A flat rectangle subdivided into cells = (n_right, n_up) quads.

    origin, right, up: (3,) metres; the rectangle is origin + s right + t up for
    s, t in [0, 1], and it faces along right x up. uv = (s |right|, t |up|) / uv_size,
    so uv_size is the size in metres of one texture repeat.
    """
    origin, right, up = (np.asarray(x, dtype=np.float64) for x in (origin, right, up))
    n_right, n_up = cells
    t, s = np.meshgrid(np.linspace(0, 1, n_up + 1), np.linspace(0, 1, n_right + 1), indexing="ij")
    s, t = s.ravel(), t.ravel()
    positions = origin + s[:, None] * right + t[:, None] * up
    normal = normalize(np.cross(right, up))
    uvs = np.stack(
        [s * np.linalg.norm(right) / uv_size[0], t * np.linalg.norm(up) / uv_size[1]], axis=-1
    )
    return Mesh(positions, grid_faces(n_up + 1, n_right + 1), np.tile(normal, (len(s), 1)), uvs)


def room_walls() -> Mesh:
    """Four walls facing into the room, 1 m cells, uv in metres; 168 triangles.

    There is no ceiling on purpose: the room is an open courtyard, so views
    that look up see the sky, and the IBL (which knows nothing of walls) stays
    plausible.
    """
    sx, sy, sz = ROOM_SIZE
    hx, hz = sx / 2, sz / 2
    walls = [  # (origin, right, up) as seen from inside the room
        ((-hx, 0, -hz), (sx, 0, 0), (0, sy, 0)),  # back wall z = -3, faces +Z
        ((hx, 0, hz), (-sx, 0, 0), (0, sy, 0)),  # front wall z = +3, faces -Z
        ((-hx, 0, hz), (0, 0, -sz), (0, sy, 0)),  # left wall x = -4, faces +X
        ((hx, 0, -hz), (0, 0, sz), (0, sy, 0)),  # right wall x = +4, faces -X
    ]
    return concat(
        [
            plane(o, r, u, (round(np.linalg.norm(r)), round(sy)), (1.0, 1.0))
            for o, r, u in walls
        ]
    )


def room_floor() -> Mesh:
    """The floor, facing +Y, 1 m cells, uv = (x, -z) / FLOOR_TEXTURE_METRES; 96 triangles."""
    sx, _, sz = ROOM_SIZE
    return plane(
        (-sx / 2, 0, sz / 2),
        (sx, 0, 0),
        (0, 0, -sz),
        (round(sx), round(sz)),
        (FLOOR_TEXTURE_METRES, FLOOR_TEXTURE_METRES),
    )


# (outward normal, right, up) of the six faces of a box, each right-handed
# (right x up = normal) so that every face's uv is unmirrored from outside.
_BOX_FACES = (
    ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
    ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
    ((0, 1, 0), (1, 0, 0), (0, 0, -1)),
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
)


def box(size: tuple[float, float, float]) -> Mesh:
    """An axis-aligned box standing on y = 0, centred in x and z; 24 vertices, 12 triangles.

    size: (x, y, z) metres. Every face has its own four vertices and uv 0..1,
    so each corner is three vertices at one position (the UV seams a caster
    must weld by position).
    """
    size = np.asarray(size, dtype=np.float64)
    centre = np.array([0.0, size[1] / 2, 0.0])
    faces = []
    for axes in _BOX_FACES:
        normal, right, up = (np.asarray(axis, dtype=np.float64) for axis in axes)
        depth, width, height = (abs(axis @ size) for axis in (normal, right, up))  # metres
        origin = centre + (normal * depth - right * width - up * height) / 2
        faces.append(plane(origin, right * width, up * height, (1, 1), (width, height)))
    return concat(faces)


def curtain(width: float = 1.6, height: float = 2.4, cols: int = 61, rows: int = 37) -> Mesh:
    """An open, single-sided sheet with folds, hem at y = 0, facing +Z; 4320 triangles.

    A (rows x cols) vertex grid over x in [-width/2, width/2], y in [0, height];
    z (metres) is a sum of sines: five folds that deepen towards the hem (the
    rod gathers the top) and a slow sway of the lower half. uv = (x / width + 0.5,
    y / height). Normals from the grid's tangents, pointing to +Z-ish.
    """
    y, x = np.meshgrid(
        np.linspace(0, height, rows), np.linspace(-width / 2, width / 2, cols), indexing="ij"
    )
    hang = 1.0 - y / height  # 0 at the rod, 1 at the hem
    folds = (0.035 + 0.045 * hang) * np.sin(2 * np.pi * 5 * x / width + 0.8 * hang)
    ripples = 0.008 * np.sin(2 * np.pi * 13 * x / width + 3.0 * y) * hang
    sway = 0.07 * hang**2 * np.sin(np.pi * (x / width + 0.5))
    positions = np.stack([x, y, folds + ripples + sway], axis=-1)
    d_right = np.gradient(positions, axis=1)
    d_up = np.gradient(positions, axis=0)
    normals = normalize(np.cross(d_right, d_up))
    uvs = np.stack([x / width + 0.5, y / height], axis=-1)
    return Mesh(
        positions.reshape(-1, 3), grid_faces(rows, cols), normals.reshape(-1, 3), uvs.reshape(-1, 2)
    )


def sculpture_profile(
    n_base: int = 12, n_side: int = 140, n_dome: int = 38
) -> tuple[np.ndarray, np.ndarray]:
    """The sculpture's meridian before displacement: radius r and height y (metres).

    Returns two (n_base + n_side + n_dome + 1,) float64 arrays running from the
    bottom pole (r = 0, y = 0) across the flat base, up the waisted side
    (y in [0, 1] m) and over a dome to the top pole (r = 0, y = 1.2 m).
    """
    side_height, dome_height = 1.0, 0.2

    def side_radius(y):  # waisted column: 0.30 m at the ends, 0.20 m at mid-height
        return 0.25 + 0.05 * np.cos(2 * np.pi * y / side_height)

    base_r = side_radius(0.0) * np.arange(n_base + 1) / n_base
    side_y = side_height * np.arange(1, n_side + 1) / n_side
    alpha = 0.5 * np.pi * np.arange(1, n_dome + 1) / n_dome
    r = np.concatenate([base_r, side_radius(side_y), side_radius(side_height) * np.cos(alpha)])
    y = np.concatenate([np.zeros(n_base + 1), side_y, side_height + dome_height * np.sin(alpha)])
    r[-1] = 0.0  # cos(pi/2) is 6e-17, not 0: make the top pole exact
    return r, y


def sculpture_radial_scale(phi: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Radial displacement factor (> 0.7 everywhere) as a sum of sines.

    phi: longitude (radians), y: height (metres), broadcasting. Four twisted
    lobes, a slower counter-twist and two fine ridge sets (so a 10 % LOD loses
    visible detail). Integer frequencies in phi keep it periodic without a seam.
    """
    return (
        1.0
        + 0.20 * np.sin(4 * (phi + 1.6 * y))
        + 0.07 * np.sin(9 * phi - 5.0 * y + 1.0)
        + 0.012 * np.sin(36 * phi + 20.0 * y)
        + 0.010 * np.sin(52 * phi - 31.0 * y + 2.0)
    )


def sculpture(n_lon: int = 400) -> Mesh:
    """A closed, watertight, twisted lobed column 1.2 m tall; positions only.

    A surface of revolution of sculpture_profile() with n_lon longitudes, every
    ring scaled radially by sculpture_radial_scale(). Scaling each half-plane
    phi = const by a positive factor keeps the meridian simple, so the surface
    never intersects itself. Poles are single vertices closed by triangle fans.
    2 * n_lon * (interior rings) = 2 * 400 * 189 = 151,200 triangles by default.
    """
    r, y = sculpture_profile()
    rings_r, rings_y = r[1:-1, None], y[1:-1, None]  # (R, 1): interior rings
    phi = 2 * np.pi * np.arange(n_lon)[None, :] / n_lon  # (1, n_lon)
    radius = rings_r * sculpture_radial_scale(phi, rings_y)
    # x = r cos(phi), z = -r sin(phi): phi grows counter-clockwise seen from above,
    # so (columns = phi, rows = up the meridian) faces outward in grid_faces().
    ring_pts = np.stack(
        [radius * np.cos(phi), np.broadcast_to(rings_y, radius.shape), -radius * np.sin(phi)], -1
    ).reshape(-1, 3)
    n_rings = len(rings_r)
    bottom, top = n_rings * n_lon, n_rings * n_lon + 1
    j = np.arange(n_lon)
    j1 = (j + 1) % n_lon
    first, last = 0, (n_rings - 1) * n_lon
    bottom_fan = np.stack([np.full(n_lon, bottom), first + j1, first + j], -1)
    top_fan = np.stack([last + j, last + j1, np.full(n_lon, top)], -1)
    positions = np.concatenate([ring_pts, [[0.0, y[0], 0.0], [0.0, y[-1], 0.0]]])
    faces = np.concatenate([bottom_fan, grid_faces(n_rings, n_lon, wrap_cols=True), top_fan])
    return Mesh(positions, faces.astype(np.int64))


def pillar(radius: float = 0.18, height: float = 2.0, n_around: int = 32, n_up: int = 8) -> Mesh:
    """A capped cylinder standing on y = 0; 576 triangles.

    The side is an (n_up + 1) x (n_around + 1) grid whose last column repeats the
    first at identical positions (the UV seam, u = 0 and u = 1); uv = (around,
    y / height). Each cap has its own vertices (flat normal, planar uv in [0, 1]).
    """
    phi = 2 * np.pi * np.arange(n_around + 1) / n_around
    ring = np.stack([np.cos(phi), np.zeros_like(phi), -np.sin(phi)], -1)
    ring[-1] = ring[0]  # the seam: copy, so the two columns sit at the same bits
    ys = height * np.arange(n_up + 1) / n_up
    side_pos = (radius * ring[None, :, :] + ys[:, None, None] * np.array([0, 1, 0])).reshape(-1, 3)
    side_uv = np.stack(np.meshgrid(phi / (2 * np.pi), ys / height, indexing="xy"), -1).reshape(-1, 2)
    side = Mesh(
        side_pos, grid_faces(n_up + 1, n_around + 1), np.tile(ring, (n_up + 1, 1)), side_uv
    )
    return concat([side, _cap(ring[:-1], radius, height, up=True), _cap(ring[:-1], radius, 0.0, up=False)])


def _cap(ring: np.ndarray, radius: float, y: float, up: bool) -> Mesh:
    """A disc fan closing a cylinder: ring (N, 3) unit directions in the XZ plane."""
    n = len(ring)
    positions = np.concatenate([[[0.0, y, 0.0]], radius * ring + [0.0, y, 0.0]])
    j = np.arange(n)
    ccw_from_above = np.stack([np.zeros(n, int), 1 + j, 1 + (j + 1) % n], -1)
    faces = ccw_from_above if up else ccw_from_above[:, [0, 2, 1]]
    normal = [0.0, 1.0 if up else -1.0, 0.0]
    # Planar uv seen from outside the cap: u along +X, v along -Z on top, +Z below.
    flat = positions[:, [0, 2]] / radius
    uvs = np.stack([0.5 + 0.5 * flat[:, 0], 0.5 + 0.5 * (-flat[:, 1] if up else flat[:, 1])], -1)
    return Mesh(positions, faces, np.tile(normal, (n + 1, 1)), uvs)


def torus_knot_curve(
    t: np.ndarray, p: int = 2, q: int = 3, big_r: float = 0.25, small_r: float = 0.1
) -> np.ndarray:
    """(p, q) torus knot lying in the XZ plane: t (N,) radians -> (N, 3) metres."""
    rho = big_r + small_r * np.cos(q * t)
    return np.stack([rho * np.cos(p * t), small_r * np.sin(q * t), -rho * np.sin(p * t)], -1)


def torus_knot(tube: float = 0.07, n_along: int = 256, n_around: int = 16) -> Mesh:
    """A (2, 3) torus knot tube, about 0.78 x 0.34 x 0.80 m, centred; 8192 triangles.

    The tube's rings follow a rotation-minimizing frame (rotation_minimizing_frame)
    rather than the Frenet frame: where this knot's curvature is lowest, its
    Frenet normal spins by up to 23 degrees per step, which shears the quads
    into folds (faces up to 58 degrees off the surface). tube = 0.07 m stays below the
    smallest curvature radius (0.19 m) and half the closest approach of two
    strands (0.1 m), so the surface does not intersect itself. Both seams
    (along and around) repeat the first row/column at identical positions;
    uv = (around, along), each in [0, 1].
    """
    t = 2 * np.pi * np.arange(n_along) / n_along
    h = 1e-3  # central differences; analytic-quality for this smooth curve
    c = torus_knot_curve(t)
    tangent = normalize(torus_knot_curve(t + h) - torus_knot_curve(t - h))
    bend = torus_knot_curve(t + h) - 2 * c + torus_knot_curve(t - h)
    start = normalize(bend[0] - (bend[0] @ tangent[0]) * tangent[0])  # the Frenet normal at t = 0
    normal = rotation_minimizing_frame(c, tangent, start)
    binormal = np.cross(tangent, normal)
    theta = 2 * np.pi * np.arange(n_around) / n_around
    # Rows go along the curve ("up" = T), columns around (right = B at theta = 0):
    # B x T = N, the outward direction there, as grid_faces() wants.
    radial = (
        np.cos(theta)[None, :, None] * normal[:, None, :]
        + np.sin(theta)[None, :, None] * binormal[:, None, :]
    )  # (n_along, n_around, 3)
    radial = _close_seams(radial)
    positions = c[np.r_[np.arange(n_along), 0]][:, None, :] + tube * radial
    rows, cols = n_along + 1, n_around + 1
    uvs = np.stack(
        np.meshgrid(np.arange(cols) / n_around, np.arange(rows) / n_along, indexing="xy"), -1
    )
    return Mesh(
        positions.reshape(-1, 3), grid_faces(rows, cols), radial.reshape(-1, 3), uvs.reshape(-1, 2)
    )


def rotation_minimizing_frame(points: np.ndarray, tangents: np.ndarray, start: np.ndarray) -> np.ndarray:
    """(N, 3) unit normals along a closed curve that twist as little as possible.

    points, tangents: (N, 3) samples of a closed curve (the last joins the
    first) and its unit tangents; start: (3,) unit normal at sample 0. Each
    step carries the normal on by two reflections (Wang, Juettler, Zheng and
    Liu 2008, "double reflection"), which turns it only as much as the tangent
    turns. Back at the start the carried normal is off by some angle (the
    curve's total twist); that angle is spread evenly over the samples so the
    frame closes exactly.
    """
    n = len(points)
    normals = np.zeros_like(points)
    normals[0] = start
    for i in range(n):
        j = (i + 1) % n
        v1 = points[j] - points[i]
        r_left = normals[i] - (2.0 / (v1 @ v1)) * (v1 @ normals[i]) * v1
        t_left = tangents[i] - (2.0 / (v1 @ v1)) * (v1 @ tangents[i]) * v1
        v2 = tangents[j] - t_left
        carried = r_left - (2.0 / (v2 @ v2)) * (v2 @ r_left) * v2 if v2 @ v2 > 0.0 else r_left
        if j == 0:
            closure = math.atan2(np.cross(start, carried) @ tangents[0], start @ carried)
        else:
            normals[j] = carried
    # Undo the closure angle: sample i turns back by closure * i / n about its tangent.
    angle = -closure * np.arange(n) / n
    cross = np.cross(tangents, normals)
    turned = normals * np.cos(angle)[:, None] + cross * np.sin(angle)[:, None]
    return normalize(turned - np.sum(turned * tangents, -1, keepdims=True) * tangents)


def _close_seams(grid: np.ndarray) -> np.ndarray:
    """Append copies of the first row and column of a periodic (R, C, ...) grid."""
    grid = np.concatenate([grid, grid[:1]], axis=0)
    return np.concatenate([grid, grid[:, :1]], axis=1)


def volume_centroid(mesh: Mesh) -> np.ndarray:
    """(3,) float64: centre of mass of the solid a closed outward mesh bounds."""
    a, b, c = (mesh.positions[mesh.faces[:, i]] for i in range(3))
    volumes = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0  # tetrahedra with the origin
    return (volumes[:, None] * (a + b + c) / 4.0).sum(0) / volumes.sum()


# --- Mesh writers --------------------------------------------------------------


def obj_bytes(mesh: Mesh, name: str) -> bytes:
    """Wavefront OBJ text with v, vt, vn and f v/vt/vn (one index for all three)."""
    mesh = mesh.quantized()
    lines = [f"# {name}: generated by assets_src/generate.py; do not edit", f"o {name}"]
    lines += ["v %.5f %.5f %.5f" % tuple(p) for p in mesh.positions]
    lines += ["vt %.5f %.5f" % tuple(t) for t in mesh.uvs]
    lines += ["vn %.5f %.5f %.5f" % tuple(n) for n in mesh.normals]
    lines += ["f %d/%d/%d %d/%d/%d %d/%d/%d" % tuple(np.repeat(f + 1, 3)) for f in mesh.faces]
    return ("\n".join(lines) + "\n").encode("ascii")


def ply_bytes(mesh: Mesh, name: str) -> bytes:
    """Binary little-endian PLY: float32 x y z [nx ny nz] [s t], uchar/uint32 faces."""
    mesh = mesh.quantized()
    columns = [("x", 0), ("y", 1), ("z", 2)]
    arrays = [mesh.positions]
    if mesh.normals is not None:
        columns += [("nx", 0), ("ny", 1), ("nz", 2)]
        arrays.append(mesh.normals)
    if mesh.uvs is not None:
        columns += [("s", 0), ("t", 1)]  # trimesh reads (s, t) as texture coordinates
        arrays.append(mesh.uvs)
    vertices = np.concatenate(arrays, axis=1).astype("<f4")
    faces = np.zeros(len(mesh.faces), dtype=[("n", "u1"), ("v", "<u4", (3,))])
    faces["n"], faces["v"] = 3, mesh.faces
    header = [
        "ply",
        "format binary_little_endian 1.0",
        f"comment {name}: generated by assets_src/generate.py; do not edit",
        f"element vertex {len(vertices)}",
        *(f"property float {c}" for c, _ in columns),
        f"element face {len(faces)}",
        "property list uchar uint vertex_indices",
        "end_header",
    ]
    return ("\n".join(header) + "\n").encode("ascii") + vertices.tobytes() + faces.tobytes()


def glb_bytes(mesh: Mesh, name: str) -> bytes:
    """Binary glTF 2.0 with one primitive: POSITION, NORMAL, TEXCOORD_0, uint32 indices.

    glTF puts the uv origin at the top-left, so v is stored as 1 - v. The
    placeholder material is there because loaders (trimesh) only read
    TEXCOORD_0 of primitives that have one; scene.toml assigns the real one.
    """
    mesh = mesh.quantized()
    blobs = [
        mesh.positions.astype("<f4"),
        mesh.normals.astype("<f4"),
        np.stack([mesh.uvs[:, 0], 1.0 - mesh.uvs[:, 1]], -1).astype("<f4"),
        mesh.faces.astype("<u4").ravel(),
    ]
    float32, uint32, vertices, indices = 5126, 5125, 34962, 34963  # glTF enums
    kinds = [("VEC3", float32, vertices), ("VEC3", float32, vertices), ("VEC2", float32, vertices),
             ("SCALAR", uint32, indices)]
    views, accessors, offset = [], [], 0
    for index, (blob, (type_, component, target)) in enumerate(zip(blobs, kinds)):
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": blob.nbytes, "target": target})
        accessors.append(
            {"bufferView": index, "componentType": component, "count": len(blob), "type": type_}
        )
        offset += blob.nbytes  # every blob is a multiple of 4 bytes: no padding needed
    accessors[0]["min"] = [float(v) for v in blobs[0].min(0)]
    accessors[0]["max"] = [float(v) for v in blobs[0].max(0)]
    document = {
        "asset": {"version": "2.0", "generator": "penumbra assets_src/generate.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": name}],
        "meshes": [
            {
                "name": name,
                "primitives": [
                    {
                        "attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2},
                        "indices": 3,
                        "material": 0,
                        "mode": 4,
                    }
                ],
            }
        ],
        "materials": [{"name": "placeholder", "pbrMetallicRoughness": {"metallicFactor": 0.0}}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": offset}],
    }
    json_chunk = json.dumps(document, sort_keys=True, separators=(",", ":")).encode("ascii")
    json_chunk += b" " * (-len(json_chunk) % 4)
    bin_chunk = b"".join(blob.tobytes() for blob in blobs)
    total = 12 + 8 + len(json_chunk) + 8 + len(bin_chunk)
    return (
        struct.pack("<4sII", b"glTF", 2, total)
        + struct.pack("<I4s", len(json_chunk), b"JSON")
        + json_chunk
        + struct.pack("<I4s", len(bin_chunk), b"BIN\0")
        + bin_chunk
    )


# --- Textures ------------------------------------------------------------------


def texel_uv(n: int = TEXTURE_SIZE) -> tuple[np.ndarray, np.ndarray]:
    """(n, n) float64 u and v at texel centres; row 0 is the top (v close to 1)."""
    centres = (np.arange(n) + 0.5) / n
    return np.meshgrid(centres, centres[::-1], indexing="xy")


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    """sRGB transfer function (IEC 61966-2-1) on values in [0, 1]."""
    linear = np.clip(linear, 0.0, 1.0)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)


def to_rgb8(values: np.ndarray) -> np.ndarray:
    """(H, W, 3) floats in [0, 1] -> (H, W, 3) uint8, rounded to nearest."""
    return np.clip(np.round(values * 255.0), 0, 255).astype(np.uint8)


def normal_map(height: np.ndarray) -> np.ndarray:
    """Tangent-space normal map (OpenGL, +Y = +v) from a periodic height field.

    height: (n, n) float64 in uv units (0.01 = 1 % of the texture width), row 0
    at the top. Central differences wrap around, so the map tiles. Returns
    (n, n, 3) float64 in [0, 1]: unit normal * 0.5 + 0.5.
    """
    n = height.shape[0]
    dh_du = (np.roll(height, -1, axis=1) - np.roll(height, 1, axis=1)) * n / 2
    # v grows upward, rows grow downward: the row above is +v.
    dh_dv = (np.roll(height, 1, axis=0) - np.roll(height, -1, axis=0)) * n / 2
    normals = normalize(np.stack([-dh_du, -dh_dv, np.ones_like(height)], -1))
    return normals * 0.5 + 0.5


def packed_metallic_roughness(roughness: np.ndarray, metallic: np.ndarray) -> np.ndarray:
    """glTF packing: (n, n) roughness and metallic in [0, 1] -> (n, n, 3): R = 1, G, B."""
    return np.stack([np.ones_like(roughness), roughness, metallic], -1)


def wood_planks() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Door: five vertical planks with grain, gaps and one end joint each.

    Returns albedo (n, n, 3) linear, roughness (n, n), height (n, n) in uv units.
    """
    u, v = texel_uv()
    n_planks = 5
    plank = np.floor(u * n_planks).astype(int)
    across = u * n_planks - plank  # 0..1 across one plank
    joint_v = 0.25 + 0.5 * hash01(plank, 1)  # each plank is two boards end to end
    board = plank * 2 + (v > joint_v)
    # Grain: stretched rings, warped along the board so the lines meander.
    warp = 0.35 * np.sin(2 * np.pi * (2 * v + hash01(board, 2))) + 0.15 * np.sin(2 * np.pi * 7 * v)
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * (9 * across + warp + 5 * hash01(board, 3)))
    grain = rings**3
    tone = 0.75 + 0.5 * hash01(board, 4)  # boards differ in shade
    light, dark = np.array([0.40, 0.22, 0.10]), np.array([0.18, 0.08, 0.03])
    albedo = tone[..., None] * (light + (dark - light) * grain[..., None])
    # Gaps between planks and at the joints: dark, rough, recessed.
    gap_u = smoothstep(0.035, 0.015, np.minimum(across, 1 - across))
    gap_v = smoothstep(0.006, 0.002, np.abs(v - joint_v))
    gap = np.maximum(gap_u, gap_v)
    albedo = albedo * (1 - 0.8 * gap[..., None])
    roughness = 0.55 + 0.15 * grain + 0.3 * gap
    height = -0.004 * gap + 0.0004 * grain
    return albedo, roughness, height


def fabric_stripes() -> tuple[np.ndarray, np.ndarray]:
    """Curtain: vertical stripes (4 repeats across) in a plain weave.

    Returns albedo (n, n, 3) linear and height (n, n) in uv units; both tile.
    """
    u, v = texel_uv()
    palette = np.array(
        [[0.45, 0.04, 0.05], [0.70, 0.62, 0.45], [0.30, 0.02, 0.03], [0.70, 0.62, 0.45], [0.55, 0.38, 0.08]]
    )
    widths = np.array([0.40, 0.15, 0.25, 0.15, 0.05])  # fractions of one repeat
    phase = (u * 4) % 1.0
    stripe = np.searchsorted(np.cumsum(widths), phase, side="right")
    threads = 64  # threads per texture edge each way: 4 texels per thread
    warp = np.sin(2 * np.pi * threads * u)
    weft = np.sin(2 * np.pi * threads * v)
    # Plain weave: warp threads rise where the weft thread they cross dips.
    weave = 0.5 + 0.5 * warp * weft
    albedo = palette[stripe] * (0.8 + 0.2 * weave)[..., None]
    height = 0.0012 * weave
    return albedo, height


def floor_tiles() -> tuple[np.ndarray, np.ndarray]:
    """Floor: 2 x 2 polished marble tiles per repeat in a checker of two stones, with grout.

    Returns albedo (n, n, 3) linear and roughness (n, n); both tile. The
    tiles are polished (roughness FLOOR_POLISH, a little more along the veins)
    so that the floor mirrors the room; the grout stays matt (about 0.8).
    """
    u, v = texel_uv()
    tiles = 2
    tu, tv = np.floor(u * tiles).astype(int), np.floor(v * tiles).astype(int)
    fu, fv = u * tiles - tu, v * tiles - tv
    seed = tu + 7 * tv
    # Veins: the zero lines of a diagonal sine whose phase is warped by a few
    # octaves of other sines (a cheap turbulence), thinned by a high power.
    warp = sum(
        amplitude * np.sin(2 * np.pi * (a * fu + b * fv + hash01(seed, octave)))
        for octave, (amplitude, a, b) in enumerate([(0.5, 1, 2), (0.25, 3, -2), (0.12, 5, 7)])
    )
    veins = (1 - np.abs(np.sin(np.pi * (1.5 * fu + 2.5 * fv + warp)))) ** 10
    light = ((tu + tv) % 2 == 0)[..., None]
    base = np.where(light, [0.72, 0.68, 0.60], [0.07, 0.07, 0.075])  # dark granite: shows reflections, and still the shadows on it
    vein = np.where(light, [0.35, 0.33, 0.30], [0.30, 0.29, 0.28])
    albedo = base + (vein - base) * (0.7 * veins)[..., None]
    grout_width = 0.012  # in tile units on each side of the edge: 3 texels in all
    grout = smoothstep(grout_width, grout_width * 0.5, np.minimum.reduce([fu, 1 - fu, fv, 1 - fv]))
    albedo = albedo + (np.array([0.30, 0.29, 0.27]) - albedo) * grout[..., None]
    lo, hi = FLOOR_POLISH
    polish = lo + (hi - lo) * (0.6 * hash01(seed, 3) + 0.4 * veins)  # per tile, rougher veins
    roughness = polish + (0.8 - polish) * grout
    return albedo, roughness


def png_bytes(pixels: np.ndarray) -> bytes:
    """PNG (colour type 2 or 6, 8 bits) from (H, W, 3 | 4) uint8, top row first.

    The image data goes into *stored* (uncompressed) deflate blocks, written
    here: zlib, zlib-ng and libdeflate compress differently, and the bytes must
    not depend on which one Python was built with. The cost is size (~200 kB
    per 256 x 256 RGB texture); git compresses them in its own packs.
    """
    height, width, channels = pixels.shape
    rows = np.concatenate([np.zeros((height, 1), np.uint8), pixels.reshape(height, -1)], axis=1)
    raw = rows.tobytes()  # filter type 0 (None) on every row
    blocks = [raw[i : i + 0xFFFF] for i in range(0, len(raw), 0xFFFF)]
    deflate = b"".join(
        struct.pack("<BHH", int(i == len(blocks) - 1), len(b), 0xFFFF ^ len(b)) + b
        for i, b in enumerate(blocks)
    )
    stream = b"\x78\x01" + deflate + struct.pack(">I", zlib.adler32(raw))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    colour_type = {3: 2, 4: 6}[channels]
    header = struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", stream) + chunk(b"IEND", b"")


def textures() -> dict[str, bytes]:
    """Every PNG under textures/, by relative path."""
    wood_albedo, wood_roughness, wood_height = wood_planks()
    cloth_albedo, cloth_height = fabric_stripes()
    tile_albedo, tile_roughness = floor_tiles()
    no_metal = np.zeros_like(wood_roughness)
    images = {
        "door_albedo": linear_to_srgb(wood_albedo),
        "door_mr": packed_metallic_roughness(wood_roughness, no_metal),
        "door_n": normal_map(wood_height),
        "curtain_albedo": linear_to_srgb(cloth_albedo),
        "curtain_n": normal_map(cloth_height),
        "floor_albedo": linear_to_srgb(tile_albedo),
        "floor_mr": packed_metallic_roughness(tile_roughness, no_metal),
    }
    return {f"textures/{name}.png": png_bytes(to_rgb8(image)) for name, image in images.items()}


# --- Environment -----------------------------------------------------------------


def equirect_directions(width: int, height: int) -> np.ndarray:
    """(height, width, 3) float64 unit directions of the texel centres (module docstring)."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    lam = 2 * np.pi * (u[None, :] - 0.5)
    theta = np.pi * v[:, None]
    up = np.broadcast_to(np.cos(theta), (height, width))
    return np.stack([np.sin(theta) * np.sin(lam), up, -np.sin(theta) * np.cos(lam)], -1)


def sky_radiance(directions: np.ndarray, texel_angle: float) -> np.ndarray:
    """Analytic clear sky: (..., 3) unit directions -> (..., 3) float64 linear radiance.

    A zenith-to-horizon gradient, a glow around the sun, a sun disc of
    SUN_RADIANCE with limb darkening (its edge antialiased over texel_angle
    radians), and a uniform brown ground below a slightly blurred horizon.
    Non-negative and finite everywhere.
    """
    y = directions[..., 1]
    cos_gamma = np.clip(directions @ SUN_DIRECTION, -1.0, 1.0)
    gamma = np.arccos(cos_gamma)  # angle to the sun, radians
    zenith, horizon = np.array([0.06, 0.12, 0.32]), np.array([0.40, 0.43, 0.48])
    height = np.clip(y, 0.0, 1.0)
    sky = horizon + (zenith - horizon) * (1 - (1 - height) ** 3)[..., None]
    sun_colour = np.array([1.0, 0.92, 0.80])
    glow = (1.5 * np.exp(-gamma / 0.08) + 0.2 * np.exp(-gamma / 0.5))[..., None] * sun_colour
    ground = np.array([0.12, 0.10, 0.08])
    above = smoothstep(-0.02, 0.0, y)[..., None]
    radiance = ground + (sky + glow - ground) * above
    sun_radius = math.radians(SUN_ANGULAR_RADIUS_DEG)
    coverage = np.clip((sun_radius - gamma) / texel_angle + 0.5, 0.0, 1.0)
    mu = np.sqrt(np.clip(1 - (gamma / sun_radius) ** 2, 0.0, 1.0))  # cosine across the disc
    disc = SUN_RADIANCE * (0.4 + 0.6 * mu) * coverage
    return radiance + disc[..., None] * sun_colour


def sky_exr_bytes(width: int = 512, height: int = 256) -> bytes:
    """env/sky.exr: half-float RGB, zip compression, no timestamp."""
    import OpenImageIO as oiio  # only this writer needs it

    radiance = sky_radiance(equirect_directions(width, height), texel_angle=np.pi / height)
    pixels = radiance.astype(np.float16)  # round here, once, rather than inside OIIO
    spec = oiio.ImageSpec(width, height, 3, "half")
    spec.attribute("compression", "zip")
    spec.attribute("DateTime", "")  # an empty DateTime keeps OIIO from stamping the time
    with tempfile.TemporaryDirectory() as scratch:
        path = str(Path(scratch) / "sky.exr")
        out = oiio.ImageOutput.create(path)
        if out is None or not out.open(path, spec) or not out.write_image(pixels) or not out.close():
            raise RuntimeError(f"writing sky.exr failed: {oiio.geterror()}")
        return Path(path).read_bytes()


# --- Scene manifest --------------------------------------------------------------

SCENE_HEADER = """# Penumbra demo scene. GENERATED by assets_src/generate.py: do not edit by hand,
# change the generator and run `make assets` (tests/test_assets.py checks that the
# committed sources regenerate bit for bit). Format: docs/scene-format.md.
# Metres, degrees, +Y up; the room spans x [-4, 4], y [0, 3], z [-3, 3].
# Material factors multiply their maps (glTF), so textured materials use 1.0."""

MATERIALS = {
    "stone": {"base_color": [0.62, 0.60, 0.56], "metallic": 0.0, "roughness": 0.7},
    "wood": {
        "base_color": [1.0, 1.0, 1.0],
        "metallic": 0.0,
        "roughness": 1.0,
        "base_color_map": "textures/door_albedo.png",
        "metallic_roughness_map": "textures/door_mr.png",
        "normal_map": "textures/door_n.png",
    },
    "fabric": {
        "base_color": [1.0, 1.0, 1.0],
        "metallic": 0.0,
        "roughness": 0.85,
        "base_color_map": "textures/curtain_albedo.png",
        "normal_map": "textures/curtain_n.png",
    },
    "plaster": {"base_color": [0.80, 0.78, 0.72], "metallic": 0.0, "roughness": 0.9},
    "floor": {
        "base_color": [1.0, 1.0, 1.0],
        "metallic": 0.0,
        "roughness": 1.0,
        "base_color_map": "textures/floor_albedo.png",
        "metallic_roughness_map": "textures/floor_mr.png",
    },
    # Gold, polished enough (0.2) that the knot mirrors the room around it.
    "metal": {"base_color": [1.0, 0.77, 0.34], "metallic": 1.0, "roughness": 0.2},
    "paint": {"base_color": [0.60, 0.10, 0.07], "metallic": 0.0, "roughness": 0.45},
    "concrete": {"base_color": [0.55, 0.54, 0.52], "metallic": 0.0, "roughness": 0.8},
}


def placed(name, mesh, material, position, rotation_y=0.0, caster=None) -> dict:
    """One [[objects]] table; rotation only about Y (degrees), scale 1."""
    table = {
        "name": name,
        "mesh": mesh,
        "material": material,
        "position": [round(float(x), 4) for x in position],  # 4 decimals: no 2.9730000000000003
        "rotation": [0.0, float(rotation_y), 0.0],
        "scale": 1.0,
    }
    if caster is not None:
        table["caster"] = caster
    return table


def auto_caster(**lod) -> dict:
    """An [objects.caster] table: lod = fraction or lod_triangles = count, center "auto"."""
    return {**lod, "center": "auto"}


def rotate_y(point: np.ndarray, degrees: float) -> np.ndarray:
    """(3,) point rotated about +Y by ``degrees`` (right-handed: +X turns towards -Z)."""
    a = math.radians(degrees)
    x, y, z = point
    return np.array([x * math.cos(a) + z * math.sin(a), y, -x * math.sin(a) + z * math.cos(a)])


def scene_document(sculpture_centroid: np.ndarray) -> dict:
    """The manifest as nested dicts/lists, in file order.

    sculpture_centroid: (3,) object-space centre of mass. The sculpture carries
    the manifest's one manual shadow center: its centre of mass in world space,
    computed rather than typed so it follows any change of the shape (it sits
    a little below the bounding-box centre that "auto" would give).
    """
    sculpture_pos, sculpture_rot = np.array([-1.3, 0.0, -1.0]), 20.0
    centre = sculpture_pos + rotate_y(sculpture_centroid, sculpture_rot)
    objects = [
        # The walls cast too (open sheets): the sun comes in through the open top, and they shade
        # the floor it cannot reach.
        placed("walls", "meshes/room_walls.obj", "plaster", [0, 0, 0], 0.0, auto_caster(lod=1.0)),
        placed("floor", "meshes/room_floor.obj", "floor", [0, 0, 0]),
        # In the back wall, 2 mm proud of it so the two never z-fight.
        placed("door", "meshes/door.obj", "wood", [2.4, 0.0, -3.0 + 0.025 + 0.002]),
        placed(
            "sculpture", "meshes/sculpture.ply", "stone", sculpture_pos, sculpture_rot,
            {"lod": 0.1, "center": [round(float(c), 3) for c in centre]},
        ),
        # The box has 12 triangles: its "LOD" keeps them all.
        placed("box", "meshes/box.obj", "paint", [0.9, 0.0, 0.4], 30.0, auto_caster(lod_triangles=12)),
        placed("pillar", "meshes/pillar.glb", "concrete", [1.9, 0.0, -1.6], 0.0, auto_caster(lod_triangles=256)),
        # Floats above the floor so its shadow is detached from it.
        placed("knot", "meshes/torus_knot.ply", "metal", [0.2, 1.35, -0.6], 25.0, auto_caster(lod_triangles=2048)),
        # Hangs 0.1 m off the floor, 0.5 m in front of the left wall, facing +X;
        # an open caster: its border edges are always silhouettes.
        placed("curtain", "meshes/curtain.obj", "fabric", [-3.5, 0.1, 0.6], 90.0, auto_caster(lod=0.5)),
    ]
    # The two lights stand on either side of the sculpture's floor so that their shadows cross
    # there (the view "sculpture"), and each one is the stronger light where the other's shadow
    # falls. The key is low in the front-left corner: its hard shadows run long across the
    # floor towards the back wall (the sculpture's, the curtain's on the left wall). The lamp
    # hangs 1.25 m above the floating knot (r = 0.15 m), so the knot's
    # shadow on the floor is mostly penumbra. tests/test_demo_scene.py measures both in `ldr`.
    lights = [
        {
            "name": "key", "type": "point", "position": KEY_POSITION, "color": [1.0, 0.95, 0.88],
            "intensity": 28.0, "radius": 0.0, "shadow": "volume", "particles": 0,
        },
        {
            "name": "lamp", "type": "sphere", "position": LAMP_POSITION, "color": [1.0, 0.8, 0.6],
            "intensity": 30.0, "radius": 0.15, "shadow": "soft", "particles": 256,
        },
        # A spot high in the front-right corner, aimed at the pillar: the pillar's shadow runs up the back
        # wall beside the door (the view "door"), inside a cone whose edge is soft.
        {
            "name": "spot", "type": "spot", "position": SPOT_POSITION,
            "direction": [round(t - p, 4) for p, t in zip(SPOT_POSITION, SPOT_TARGET)],
            "color": [0.85, 0.9, 1.0], "intensity": 90.0, "radius": 0.0, "inner_cone": 14.0, "outer_cone": 24.0,
            "shadow": "map", "particles": 0,
        },
    ]
    views = [
        {"name": "main", "eye": [3.3, 1.8, 2.6], "target": [-0.6, 0.5, -1.2], "fov": 60.0},
        {"name": "sculpture", "eye": [0.3, 1.4, 1.2], "target": [-1.5, 0.4, -1.3], "fov": 50.0},
        {"name": "curtain", "eye": [0.4, 1.5, 2.4], "target": [-3.6, 0.9, -0.2], "fov": 55.0},
        {"name": "door", "eye": [-1.6, 1.6, 2.5], "target": [1.9, 0.7, -2.4], "fov": 55.0},
        # Low over the polished floor, looking across it at what stands on it: once
        # screen-space reflections run, their mirror images fill the lower half.
        {"name": "reflections", "eye": REFLECTIONS_EYE, "target": REFLECTIONS_TARGET, "fov": 60.0},
    ]
    return {
        "scene": {"name": "demo"},
        # The sky lights the room through its open top, while IBL sees no walls:
        # scaled down, it fills the shadows without washing them out.
        # The sky's sun becomes a directional light that casts shadows (docs/ibl.md, "Sun extraction").
        "environment": {"map": "env/sky.exr", "cube_size": 256, "intensity": 0.12, "sun": "extract"},
        # Screen-space reflections on (the default, spelled out: the floor and the knot need them).
        "render": {"ssr": True},
        "materials": MATERIALS,
        "objects": objects,
        "lights": lights,
        "views": views,
    }


def toml_value(value) -> str:
    """A TOML literal for a str, bool, int, float or list of those."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # shortest round-trip form, always with "." or "e"
    if isinstance(value, str):
        return json.dumps(value)  # ASCII JSON strings are TOML basic strings
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {value!r}")


def toml_text(document: dict, header: str) -> str:
    """TOML for what scene_document() returns.

    Top-level values must be tables, tables of tables ([materials.stone]) or
    arrays of tables ([[objects]]); a table inside an array element becomes a
    sub-table ([objects.caster]).
    """
    out = [header]

    def table(path: str, values: dict, array: bool = False) -> None:
        out.append(f"\n[[{path}]]" if array else f"\n[{path}]")
        subtables = {k: v for k, v in values.items() if isinstance(v, dict)}
        for key, value in values.items():
            if key not in subtables:
                out.append(f"{key} = {toml_value(value)}")
        for key, value in subtables.items():
            table(f"{path}.{key}", value)

    for name, section in document.items():
        if isinstance(section, list):
            for item in section:
                table(name, item, array=True)
        elif all(isinstance(v, dict) for v in section.values()):
            for key, value in section.items():
                table(f"{name}.{key}", value)
        else:
            table(name, section)
    return "\n".join(out) + "\n"


# --- Putting it together --------------------------------------------------------


def meshes() -> tuple[dict[str, bytes], np.ndarray]:
    """Every file under meshes/, by relative path, and the sculpture's (3,) centroid."""
    statue = sculpture()
    files = {
        "meshes/room_walls.obj": obj_bytes(room_walls(), "room_walls"),
        "meshes/room_floor.obj": obj_bytes(room_floor(), "room_floor"),
        "meshes/door.obj": obj_bytes(box((0.9, 2.0, 0.05)), "door"),
        "meshes/curtain.obj": obj_bytes(curtain(), "curtain"),
        "meshes/sculpture.ply": ply_bytes(statue, "sculpture"),
        "meshes/box.obj": obj_bytes(box((0.6, 0.6, 0.6)), "box"),
        "meshes/pillar.glb": glb_bytes(pillar(), "pillar"),
        "meshes/torus_knot.ply": ply_bytes(torus_knot(), "torus_knot"),
    }
    return files, volume_centroid(statue.quantized())


def build_all() -> dict[str, bytes]:
    """Every generated file, relative path -> bytes (paths use "/")."""
    files, centroid = meshes()
    files.update(textures())
    files["env/sky.exr"] = sky_exr_bytes()
    files["scene.toml"] = toml_text(scene_document(centroid), SCENE_HEADER).encode("ascii")
    return files


def write_tree(files: dict[str, bytes], out: Path) -> None:
    """Write each file under ``out``, creating folders; existing files are replaced."""
    for relative, data in files.items():
        path = out / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent, help="output folder")
    args = parser.parse_args(argv)
    files = build_all()
    write_tree(files, args.out)
    total = sum(len(data) for data in files.values())
    print(f"wrote {len(files)} files ({total / 1e6:.1f} MB) to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
