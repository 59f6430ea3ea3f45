"""Render-mesh attributes: transforms, normals split at creases (flat faces stay flat), tangents along +U."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bake import render_mesh
from tests.conftest import _box_with_seams


def test_euler_xyz_is_extrinsic_x_then_y_then_z():
    matrix = render_mesh.object_to_world((1.0, 2.0, 3.0), (90.0, 90.0, 0.0), (1.0, 1.0, 1.0))
    # +Y about X by 90° → +Z; then about Y by 90° → +X.
    moved = render_mesh.transform_points(matrix, np.array([[0.0, 1.0, 0.0]]))
    np.testing.assert_allclose(moved, [[2.0, 2.0, 3.0]], atol=1e-12)


def test_mirroring_scale_keeps_front_faces_outward():
    positions, uvs, faces = _box_with_seams()
    matrix = render_mesh.object_to_world((0, 0, 0), (0, 0, 0), (-1.0, 1.0, 1.0))
    arrays = render_mesh.build_render_mesh(positions, faces, uvs, matrix)
    p, f = arrays["positions"].astype(np.float64), arrays["indices"].astype(np.int64)
    signed_volume = np.einsum("ij,ij->i", p[f[:, 0]], np.cross(p[f[:, 1]], p[f[:, 2]])).sum() / 6.0
    assert math.isclose(signed_volume, 1.0, rel_tol=1e-6)


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in radians between vectors along the last axis (atan2: exact near 0, unlike acos)."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.einsum("...j,...j->...", a, b))


def _box_shared() -> tuple[np.ndarray, None, np.ndarray]:
    """The unit cube as 8 vertices shared by all faces (no UVs), as many exporters write it."""
    positions, _, faces = _box_with_seams()
    welded, inverse = np.unique(positions, axis=0, return_inverse=True)
    return welded, None, inverse.reshape(-1)[faces]


BOXES = {  # (scale, rotation in degrees): a cube, thin slabs, a long bar, turned boxes
    "cube": ((1.0, 1.0, 1.0), (0.0, 0.0, 0.0)),
    "slab": ((10.0, 0.05, 10.0), (0.0, 0.0, 0.0)),
    "door": ((0.9, 2.0, 0.05), (0.0, 0.0, 0.0)),
    "bar": ((4.0, 0.2, 0.5), (0.0, 0.0, 0.0)),
    "bar_turned": ((4.0, 0.2, 0.5), (30.0, 0.0, 0.0)),
    "slab_turned": ((10.0, 0.05, 10.0), (0.0, 30.0, 30.0)),
}


@pytest.mark.parametrize("layout", ["seams", "shared"])
@pytest.mark.parametrize("box", list(BOXES))
def test_every_box_face_keeps_its_flat_normal(box, layout):
    scale, rotation = BOXES[box]
    positions, uvs, faces = _box_with_seams() if layout == "seams" else _box_shared()
    matrix = render_mesh.object_to_world((0.3, 0.1, -0.2), rotation, scale)
    arrays = render_mesh.build_render_mesh(positions, faces, uvs, matrix)
    # The exact face normals, from the float64 world positions (not the float32 output).
    world = render_mesh.transform_points(matrix, positions)
    exact = render_mesh.face_normals(world, faces)
    normals = arrays["normals"].astype(np.float64)[arrays["indices"].astype(np.int64)]  # (T, 3 corners, 3)
    assert _angle(normals, exact[:, None, :]).max() < 1e-5
    # Each corner of the box is three vertices, one per face: the shared box is split, the seamed one kept.
    assert len(arrays["positions"]) == 24
    if layout == "seams":
        np.testing.assert_array_equal(arrays["indices"], faces)
    # Tangents lie in the face, orthogonal to its normal.
    tangents = arrays["tangents"][:, :3].astype(np.float64)[arrays["indices"].astype(np.int64)]
    assert np.abs(np.einsum("tkj,tj->tk", tangents, exact / np.linalg.norm(exact, axis=1, keepdims=True))).max() < 1e-5


def test_box_with_seams_keeps_its_vertices_and_tangents_follow_each_face_u():
    positions, uvs, faces = _box_with_seams()
    source, split_faces, normals = render_mesh.split_creases(positions, faces)
    np.testing.assert_array_equal(source, np.arange(24))  # nothing to split: already one vertex per face corner
    np.testing.assert_array_equal(split_faces, faces)
    tangents = render_mesh.vertex_tangents(positions, normals, uvs, faces)
    # u runs along each face's u_axis (conftest): the next axis after the normal's.
    for face in range(6):
        axis = face // 2
        u_axis = np.zeros(3)
        u_axis[(axis + 1) % 3] = 1.0
        corner = slice(4 * face, 4 * face + 4)
        np.testing.assert_allclose(tangents[corner, :3], np.tile(u_axis, (4, 1)), atol=1e-12)
        np.testing.assert_array_equal(tangents[corner, 3], 1.0)


def _roof(ridge_degrees: float) -> tuple[np.ndarray, np.ndarray]:
    """Two unit squares sharing the edge x = 0 (8 vertices, 2 shared), each tilted ridge/2 from flat."""
    half = math.radians(ridge_degrees) / 2.0
    down = np.array([math.cos(half), -math.sin(half), 0.0])
    left, right = -down * [1.0, -1.0, 1.0], down
    ridge = [(0.0, 0.0, 0.0), (0.0, 0.0, -1.0)]
    positions = np.array(ridge + [tuple(left), tuple(left + [0.0, 0.0, -1.0]), tuple(right), tuple(right + [0.0, 0.0, -1.0])])
    faces = np.array([(2, 0, 1), (2, 1, 3), (0, 4, 5), (0, 5, 1)])
    return positions, faces


@pytest.mark.parametrize("ridge", [20.0, render_mesh.CREASE_ANGLE_DEG - 1.0])
def test_edges_below_the_crease_angle_are_smooth(ridge):
    positions, faces = _roof(ridge)
    source, _, normals = render_mesh.split_creases(positions, faces)
    assert len(source) == 6  # the ridge vertices stay shared
    on_ridge = normals[source < 2]
    np.testing.assert_allclose(on_ridge, [[0.0, 1.0, 0.0]] * 2, atol=1e-12)


@pytest.mark.parametrize("ridge", [render_mesh.CREASE_ANGLE_DEG + 1.0, 90.0, 150.0])
def test_edges_beyond_the_crease_angle_split_into_flat_faces(ridge):
    positions, faces = _roof(ridge)
    source, split_faces, normals = render_mesh.split_creases(positions, faces)
    assert len(source) == 8  # each ridge vertex once per side
    exact = render_mesh.face_normals(positions, faces)
    assert _angle(normals[split_faces], exact[:, None, :]).max() < 1e-12


def _uv_sphere(segments: int = 32, rings: int = 16):
    """Unit UV sphere: a seam column of split copies at u = 0 and 1, one vertex at each pole."""
    lon = 2.0 * np.pi * np.arange(segments + 1) / segments
    lat = np.pi * np.arange(1, rings) / rings
    lon, lat = (g.ravel() for g in np.meshgrid(lon, lat, indexing="xy"))
    ring = np.c_[np.sin(lat) * np.cos(lon), np.cos(lat), -np.sin(lat) * np.sin(lon)].reshape(rings - 1, segments + 1, 3)
    ring[:, -1] = ring[:, 0]  # the seam: identical bits
    positions = np.concatenate([ring.reshape(-1, 3), [[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]])
    uvs = np.concatenate([np.c_[lon / (2.0 * np.pi), 1.0 - lat / np.pi], [[0.5, 1.0], [0.5, 0.0]]])
    n, top, bottom, last = segments + 1, len(positions) - 2, len(positions) - 1, (rings - 2) * (segments + 1)
    faces = [(k * n + j, (k + 1) * n + j, k * n + j + 1) for k in range(rings - 2) for j in range(segments)]
    faces += [(k * n + j + 1, (k + 1) * n + j, (k + 1) * n + j + 1) for k in range(rings - 2) for j in range(segments)]
    faces += [(top, j, j + 1) for j in range(segments)] + [(bottom, last + j + 1, last + j) for j in range(segments)]
    return positions, uvs, np.array(faces)


def test_uv_sphere_stays_smooth_and_close_to_the_analytic_normal():
    positions, uvs, faces = _uv_sphere()
    matrix = render_mesh.object_to_world((1.0, 2.0, 0.0), (10.0, 20.0, 30.0), (0.5, 0.5, 0.5))
    arrays = render_mesh.build_render_mesh(positions, faces, uvs, matrix)
    assert len(arrays["positions"]) == len(positions)  # no vertex split, the seam included
    centre = np.array([1.0, 2.0, 0.0])
    analytic = arrays["positions"].astype(np.float64) - centre
    assert np.degrees(_angle(arrays["normals"].astype(np.float64), analytic)).max() < 0.5
    # The seam copies agree bit for bit, so the seam cannot show.
    at_seam = np.flatnonzero(uvs[:, 0] == 0.0)[:-1]
    np.testing.assert_array_equal(arrays["normals"][at_seam], arrays["normals"][at_seam + 32])


def _cylinder_with_seam(segments: int = 32):
    """An open tube whose first and last columns are split copies at the same positions."""
    angles = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    angles[-1] = 0.0  # the seam column duplicates the first one exactly
    ring = np.c_[np.cos(angles), np.zeros_like(angles), -np.sin(angles)]
    positions = np.concatenate([ring, ring + [0.0, 1.0, 0.0]])
    u = np.linspace(0.0, 1.0, segments + 1)
    uvs = np.concatenate([np.c_[u, np.zeros_like(u)], np.c_[u, np.ones_like(u)]])
    n = segments + 1
    faces = [(i, i + 1, n + i + 1) for i in range(segments)] + [(i, n + i + 1, n + i) for i in range(segments)]
    return positions, uvs, np.array(faces)


def test_uv_seam_is_shaded_smoothly():
    positions, uvs, faces = _cylinder_with_seam()
    source, _, normals = render_mesh.split_creases(positions, faces)
    np.testing.assert_array_equal(source, np.arange(len(positions)))  # the seam columns are not split further
    radial = positions.copy()
    radial[:, 1] = 0.0
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    # Smooth everywhere, including the two split columns at the seam.
    assert np.einsum("ij,ij->i", normals, radial).min() > 0.999


def test_tangents_follow_plus_u_and_are_orthonormal():
    positions, uvs, faces = _cylinder_with_seam()
    _, _, normals = render_mesh.split_creases(positions, faces)
    tangents = render_mesh.vertex_tangents(positions, normals, uvs, faces)
    assert np.allclose(np.einsum("ij,ij->i", tangents[:, :3], normals), 0.0, atol=1e-9)
    assert np.allclose(np.linalg.norm(tangents[:, :3], axis=1), 1.0)
    # u grows with the angle, i.e. the tangent points along d(position)/d(angle) = (-sin, 0, -cos).
    angle = np.arctan2(-positions[:, 2], positions[:, 0])
    expected = np.c_[-np.sin(angle), np.zeros_like(angle), -np.cos(angle)]
    interior = (uvs[:, 0] > 0.0) & (uvs[:, 0] < 1.0)
    assert np.einsum("ij,ij->i", tangents[interior, :3], expected[interior]).min() > 0.99
    assert set(np.unique(tangents[:, 3])) <= {-1.0, 1.0}


def test_missing_uvs_give_perpendicular_tangents():
    positions, _, faces = _box_with_seams()
    arrays = render_mesh.build_render_mesh(positions, faces, None, np.eye(4))
    t, n = arrays["tangents"], arrays["normals"]
    assert np.allclose(np.einsum("ij,ij->i", t[:, :3], n), 0.0, atol=1e-6)
    assert np.allclose(np.linalg.norm(t[:, :3], axis=1), 1.0, atol=1e-6)
