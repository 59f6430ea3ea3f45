"""Object transforms and render-mesh attributes: pure functions on arrays.

Conventions: world is right-handed, +Y up, metres. ``rotation`` is Euler XYZ
in degrees applied extrinsically (first about world X, then Y, then Z), i.e.
``R = Rz @ Ry @ Rx``; the object-to-world matrix is ``T @ R @ S``.
"""

from __future__ import annotations

import math

import numpy as np

# Corners whose faces bend by more than this against the position-averaged
# normal keep their own normal: a box corner (54.7°) stays hard, a cylinder's
# UV seam (≈ 0°) is smoothed across. See docs/bake.md.
CREASE_ANGLE_DEG = 30.0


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


def vertex_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(N, 3) float64 unit normals, smooth across seams, hard at creases.

    Each vertex first gets the area-weighted average of its own faces; vertices
    at the same position then share their combined normal unless it bends by
    more than :data:`CREASE_ANGLE_DEG` from the vertex's own one. Split vertices
    at UV seams are thus shaded smoothly, split vertices at hard edges are not.
    """
    count = len(positions)
    weighted = face_normals(positions, faces)
    own = np.zeros((count, 3))
    for k in range(3):
        np.add.at(own, faces[:, k], weighted)
    _, group = np.unique(positions, axis=0, return_inverse=True)
    group = group.reshape(-1)
    shared = np.zeros((group.max() + 1, 3))
    np.add.at(shared, group, own)
    own_unit = _normalize(own, fallback=np.array([0.0, 1.0, 0.0]))
    shared_unit = _normalize(shared[group], fallback=own_unit)
    smooth = np.einsum("ij,ij->i", own_unit, shared_unit) >= math.cos(math.radians(CREASE_ANGLE_DEG))
    return np.where(smooth[:, None], shared_unit, own_unit)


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

    Returns ``positions`` (V,3) float32 metres, ``normals`` (V,3) float32 unit,
    ``tangents`` (V,4) float32, ``uvs`` (V,2) float32 (zeros when the file has
    none) and ``indices`` (T,3) uint32 counter-clockwise.
    """
    world = transform_points(matrix, positions)
    faces = orient_faces(matrix, faces)
    uvs = np.zeros((len(positions), 2)) if uvs is None else uvs
    normals = vertex_normals(world, faces)
    tangents = vertex_tangents(world, normals, uvs, faces)
    return {
        "positions": world.astype(np.float32),
        "normals": normals.astype(np.float32),
        "tangents": tangents.astype(np.float32),
        "uvs": uvs.astype(np.float32),
        "indices": faces.astype(np.uint32),
    }
