"""Object transforms and render-mesh attributes: pure functions on arrays.

Conventions: world is right-handed, +Y up, metres. ``rotation`` is Euler XYZ
in degrees applied extrinsically (first about world X, then Y, then Z), i.e.
``R = Rz @ Ry @ Rx``; the object-to-world matrix is ``T @ R @ S``.
"""

from __future__ import annotations

import math

import numpy as np

# Two faces sharing an edge are shaded as one smooth surface when their normals
# differ by less than this, and split along the edge (a crease) otherwise. Box
# and slab edges (90°) and a pentagonal prism's (72°) stay hard; curved
# surfaces sampled coarsely stay smooth: a 16-sided tube (22.5°), the demo
# curtain's fold crests near the hem (up to 60°) and the sculpture's fine
# ridges (up to 58°). See docs/bake.md, "Render mesh".
CREASE_ANGLE_DEG = 65.0


def object_to_world(position, rotation_deg, scale) -> np.ndarray:
    """(4, 4) float64 matrix mapping object-space points to world space."""
    rx, ry, rz = (math.radians(a) for a in rotation_deg)
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    rot_x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    rot_y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rot_z = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    matrix = np.eye(4)
    matrix[:3, :3] = rot_z @ rot_y @ rot_x @ np.diag(np.asarray(scale, dtype=np.float64))
    matrix[:3, 3] = position
    return matrix


def transform_points(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 3) float64 points through a (4, 4) affine matrix."""
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def orient_faces(matrix: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Faces re-wound after a mirroring transform so front faces stay counter-clockwise."""
    if np.linalg.det(matrix[:3, :3]) < 0.0:
        return faces[:, [0, 2, 1]]
    return faces


def face_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(T, 3) float64 area-weighted (unnormalised, length = 2 × area) face normals."""
    p0, p1, p2 = (positions[faces[:, k]] for k in range(3))
    return np.cross(p1 - p0, p2 - p0)


def _normalize(vectors: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    lengths = np.linalg.norm(vectors, axis=-1, keepdims=True)
    safe = np.where(lengths > 0.0, lengths, 1.0)
    out = vectors / safe
    if fallback is not None:
        out = np.where(lengths > 0.0, out, fallback)
    return out


def corner_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(T, 3, 3) float64 unit normal of each face corner: smooth across soft edges, flat at creases.

    Vertices are welded by float32 position (what the GPU will see), so split
    copies at UV seams count as one. An edge two faces share is *soft* when
    their normals differ by less than :data:`CREASE_ANGLE_DEG`, a *crease*
    otherwise. Around each welded vertex, the corners joined through soft edges
    form one smooth fan; every corner of a fan gets the same normal, the
    corner-angle-weighted mean of the fan's face normals. Creases are never
    crossed, so a face whose edges are all creases (a box side) sees only
    itself and the faces coplanar with it, and keeps its exact normal however
    large or small the faces across the crease are. Weighting by corner angle
    keeps the result independent of how a surface is triangulated. Faces of
    zero area have no normal and join no fan; their corners take the mean of
    the faces around the vertex, or +Y.
    """
    return _corner_fans(positions, faces)[0].reshape(-1, 3, 3)


def _corner_fans(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3T, 3) unit corner normals and (3T,) fan of each corner (its fan's smallest corner number)."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    count = len(faces) * 3
    corners = positions[faces]  # (T, 3 corners, xyz)
    unit = _normalize(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]))
    to_next = np.roll(corners, -1, axis=1) - corners
    to_prev = np.roll(corners, 1, axis=1) - corners
    angle = np.arctan2(np.linalg.norm(np.cross(to_next, to_prev), axis=-1),
                       np.einsum("tkj,tkj->tk", to_next, to_prev)).reshape(-1)
    _, welded = np.unique(positions.astype(np.float32), axis=0, return_inverse=True)
    at = welded.reshape(-1)[faces]  # (T, 3) welded vertex of each corner

    # Every edge as (low vertex, high vertex) with the corners of its face at both ends.
    here = np.arange(count).reshape(-1, 3)
    there = np.roll(here, -1, axis=1)
    a, b = at.reshape(-1), np.roll(at, -1, axis=1).reshape(-1)
    low_first = a < b
    key = np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1)
    corner_low = np.where(low_first, here.reshape(-1), there.reshape(-1))
    corner_high = np.where(low_first, there.reshape(-1), here.reshape(-1))
    keep = a != b  # an edge collapsed to a point joins nothing
    key, corner_low, corner_high = key[keep], corner_low[keep], corner_high[keep]
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, corner_low, corner_high = key[order], corner_low[order], corner_high[order]
    # Pairs of faces on one edge: every pair within a run of equal keys.
    starts = np.flatnonzero(np.r_[True, np.any(key[1:] != key[:-1], axis=1)])
    sizes = np.diff(np.r_[starts, len(key)])
    first, second = _pairs_within_runs(starts, sizes)
    f1, f2 = corner_low[first] // 3, corner_low[second] // 3
    soft = np.einsum("ij,ij->i", unit[f1], unit[f2]) >= math.cos(math.radians(CREASE_ANGLE_DEG))
    soft &= np.any(unit[f1] != 0.0, axis=1) & np.any(unit[f2] != 0.0, axis=1)
    links = np.concatenate([np.stack([corner_low[first], corner_low[second]], 1)[soft],
                            np.stack([corner_high[first], corner_high[second]], 1)[soft]])
    fan = _components(count, links)

    weighted = unit.repeat(3, axis=0) * angle[:, None]
    summed = np.stack([np.bincount(fan, weights=weighted[:, k], minlength=count) for k in range(3)], 1)[fan]
    around = np.stack([np.bincount(at.reshape(-1), weights=weighted[:, k], minlength=len(positions))
                       for k in range(3)], 1)[at.reshape(-1)]
    around = _normalize(around, fallback=np.array([0.0, 1.0, 0.0]))
    return _normalize(summed, fallback=around), fan


def _pairs_within_runs(starts: np.ndarray, sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j), i < j, of every two rows within each run [start, start + size)."""
    pair_counts = sizes * (sizes - 1) // 2
    run = np.repeat(np.arange(len(sizes)), pair_counts)
    rank = np.arange(int(pair_counts.sum())) - np.repeat(np.cumsum(pair_counts) - pair_counts, pair_counts)
    # rank -> (i, j) in the upper triangle of a size x size matrix, row by row.
    size = sizes[run]
    i = np.zeros_like(rank)
    remaining = rank.copy()
    row_length = size - 1
    while np.any(remaining >= row_length):
        step = remaining >= row_length
        remaining = np.where(step, remaining - row_length, remaining)
        i = np.where(step, i + 1, i)
        row_length = np.where(step, row_length - 1, row_length)
    return starts[run] + i, starts[run] + i + 1 + remaining


def _components(count: int, links: np.ndarray) -> np.ndarray:
    """(count,) label of each node's connected component: its smallest node; links (L, 2)."""
    labels = np.arange(count)
    while True:
        left, right = labels[links[:, 0]], labels[links[:, 1]]
        if np.array_equal(left, right):
            return labels
        # Hook each root onto the smaller root across a link, then flatten every chain.
        np.minimum.at(labels, np.maximum(left, right), np.minimum(left, right))
        while True:
            jumped = labels[labels]
            if np.array_equal(jumped, labels):
                break
            labels = jumped


def split_creases(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices split wherever the corners that share them disagree on the normal.

    Returns ``source`` (V,) int64, the input vertex each output vertex copies;
    ``faces`` (T, 3) int64 into the output vertices, same triangles and
    winding; ``normals`` (V, 3) float64 unit, from :func:`corner_normals`.
    A vertex whose corners all agree (a smooth surface, a box already split
    per face) stays one vertex; an 8-vertex box becomes 24. Output vertices
    are ordered by source vertex, so a mesh that needs no split keeps its
    order; vertices no face uses are dropped.
    """
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    normals, fan = _corner_fans(positions, faces)
    # Every corner of a fan has the same normal, so one output vertex per (vertex, fan).
    key = faces.reshape(-1) * max(len(fan), 1) + fan
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    return faces.reshape(-1)[first], inverse.reshape(-1, 3).astype(np.int64), normals[first]


def vertex_tangents(positions: np.ndarray, normals: np.ndarray, uvs: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(N, 4) float64 tangents: xyz along +U, orthogonal to the normal; w = ±1 bitangent sign.

    Per-triangle UV derivatives (Lengyel) accumulated per vertex, then
    Gram-Schmidt against the normal. Where UVs give no direction (missing or
    degenerate), any unit vector perpendicular to the normal is used, w = 1.
    """
    p0, p1, p2 = (positions[faces[:, k]] for k in range(3))
    t0, t1, t2 = (uvs[faces[:, k]] for k in range(3))
    e1, e2 = p1 - p0, p2 - p0
    d1, d2 = t1 - t0, t2 - t0
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    inv = np.where(np.abs(det) > 1e-20, 1.0 / np.where(det == 0.0, 1.0, det), 0.0)[:, None]
    sdir = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * inv
    tdir = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * inv
    tan = np.zeros_like(positions)
    bit = np.zeros_like(positions)
    for k in range(3):
        np.add.at(tan, faces[:, k], sdir)
        np.add.at(bit, faces[:, k], tdir)
    tangent = tan - normals * np.einsum("ij,ij->i", normals, tan)[:, None]
    fallback = _any_perpendicular(normals)
    tangent = _normalize(tangent, fallback=fallback)
    handedness = np.where(np.einsum("ij,ij->i", np.cross(normals, tangent), bit) < 0.0, -1.0, 1.0)
    return np.concatenate([tangent, handedness[:, None]], axis=1)


def _any_perpendicular(normals: np.ndarray) -> np.ndarray:
    helper = np.where(np.abs(normals[:, 0:1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    return _normalize(np.cross(np.cross(normals, helper), normals))


def build_render_mesh(positions: np.ndarray, faces: np.ndarray, uvs: np.ndarray | None,
                      matrix: np.ndarray) -> dict[str, np.ndarray]:
    """World-space render arrays for one object.

    Vertices are split at creases (:func:`split_creases`), so V may exceed
    the file's vertex count. Returns ``positions`` (V,3) float32 metres,
    ``normals`` (V,3) float32 unit, ``tangents`` (V,4) float32, ``uvs`` (V,2)
    float32 (zeros when the file has none) and ``indices`` (T,3) uint32
    counter-clockwise.
    """
    world = transform_points(matrix, positions)
    faces = orient_faces(matrix, faces)
    uvs = np.zeros((len(positions), 2)) if uvs is None else uvs
    source, faces, normals = split_creases(world, faces)
    world, uvs = world[source], uvs[source]
    tangents = vertex_tangents(world, normals, uvs, faces)
    return {
        "positions": world.astype(np.float32),
        "normals": normals.astype(np.float32),
        "tangents": tangents.astype(np.float32),
        "uvs": uvs.astype(np.float32),
        "indices": faces.astype(np.uint32),
    }
