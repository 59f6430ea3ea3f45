"""Render-mesh attributes: transforms, creased normals, tangents along +U."""

from __future__ import annotations

import math

import numpy as np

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


def test_box_normals_stay_hard_at_corners():
    positions, uvs, faces = _box_with_seams()
    normals = render_mesh.vertex_normals(positions, faces)
    # Each split corner vertex keeps its face's axis normal, not the diagonal.
    assert np.allclose(np.abs(normals).max(axis=1), 1.0)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)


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
    normals = render_mesh.vertex_normals(positions, faces)
    radial = positions.copy()
    radial[:, 1] = 0.0
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    # Smooth everywhere, including the two split columns at the seam.
    assert np.einsum("ij,ij->i", normals, radial).min() > 0.999


def test_tangents_follow_plus_u_and_are_orthonormal():
    positions, uvs, faces = _cylinder_with_seam()
    normals = render_mesh.vertex_normals(positions, faces)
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
