"""Caster preparation: welding, refusal of bad meshes, cleaning, edge counts."""

from collections import Counter

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from bake.mesh import (
    MeshReport,
    check_finite,
    clean_triangles,
    drop_unused_vertices,
    edge_stats,
    weld_by_position,
)
from runtime.errors import PenumbraError

QUAD = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)


def split_per_face(mesh):
    positions = np.asarray(mesh.vertices)[np.asarray(mesh.faces).reshape(-1)]
    return positions, np.arange(len(positions)).reshape(-1, 3)


# ------------------------------------------------------------------- welding


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_weld_merges_seams_in_order_of_first_appearance(dtype):
    positions = np.array(
        [[5, 5, 5], [0, 0, 0], [5, 5, 5], [1, 0, 0], [0, 0, 0], [9, 9, 9]], dtype=dtype
    )
    faces = np.array([[0, 1, 3], [2, 4, 5]])
    welded, welded_faces = weld_by_position(positions, faces)
    assert welded.dtype == dtype and welded_faces.dtype == np.uint32
    np.testing.assert_array_equal(welded, [[5, 5, 5], [0, 0, 0], [1, 0, 0], [9, 9, 9]])
    np.testing.assert_array_equal(welded_faces, [[0, 1, 2], [0, 1, 3]])


def test_weld_treats_negative_zero_as_zero():
    positions = np.array([[0.0, 1.0, 0.0], [-0.0, 1.0, 0.0], [1.0, 2.0, 3.0]])
    welded, faces = weld_by_position(positions, [[0, 1, 2]])
    assert len(welded) == 2
    np.testing.assert_array_equal(faces, [[0, 0, 1]])


def test_weld_is_exact_not_tolerant():
    positions = np.array([[0.0, 0.0, 0.0], [np.nextafter(0.0, 1.0), 0.0, 0.0], [1.0, 0.0, 0.0]])
    welded, _ = weld_by_position(positions, [[0, 1, 2]])
    assert len(welded) == 3


@pytest.mark.parametrize("mesh", [trimesh.creation.box(), trimesh.creation.icosphere(2)])
def test_weld_closes_uv_seams(mesh):
    positions, faces = split_per_face(mesh)
    assert edge_stats(faces)[0] == 3 * len(faces)
    welded, welded_faces = weld_by_position(positions, faces)
    assert len(welded) == len(mesh.vertices)
    assert edge_stats(welded_faces) == (0, 0)
    # Geometry is untouched: the same corner positions in the same order.
    np.testing.assert_array_equal(welded[welded_faces], positions[faces])


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(*[st.sampled_from([0.0, -0.0, 1.0, 2.5])] * 3), min_size=3, max_size=30),
       st.data())
def test_weld_properties(points, data):
    positions = np.array(points, dtype=np.float64)
    n = len(positions)
    index = st.integers(0, n - 1)
    faces = np.array(data.draw(st.lists(st.tuples(index, index, index), min_size=1, max_size=10)))
    welded, welded_faces = weld_by_position(positions, faces)
    # Same geometry, no two welded vertices equal, order of first appearance.
    np.testing.assert_array_equal(welded[welded_faces], positions[faces])
    assert len({tuple(p) for p in (welded + 0.0).tolist()}) == len(welded)
    firsts = []
    for p in (positions + 0.0).tolist():
        if p not in firsts:
            firsts.append(p)
    np.testing.assert_array_equal(welded + 0.0, np.array(firsts).reshape(-1, 3))


def test_drop_unused_vertices_keeps_order():
    positions = np.arange(15, dtype=np.float32).reshape(5, 3)
    kept, faces = drop_unused_vertices(positions, [[4, 1, 3]])
    np.testing.assert_array_equal(kept, positions[[1, 3, 4]])
    np.testing.assert_array_equal(faces, [[2, 0, 1]])
    assert faces.dtype == np.uint32 and kept.dtype == np.float32


# ------------------------------------------------------------------ refusals


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_check_finite_refuses_non_finite(bad):
    positions = QUAD.copy()
    positions[2, 1] = bad
    positions[3, 0] = bad
    with pytest.raises(PenumbraError) as caught:
        check_finite(positions, "meshes/statue.ply")
    assert str(caught.value) == (
        "meshes/statue.ply: 2 vertex coordinates are NaN or infinite (first at vertex 2)"
    )


def test_check_finite_refuses_empty_meshes():
    with pytest.raises(PenumbraError, match="^meshes/empty.obj: .*no vertices"):
        check_finite(np.zeros((0, 3)), "meshes/empty.obj")
    with pytest.raises(PenumbraError, match="^meshes/empty.obj: .*no triangles"):
        check_finite(QUAD, "meshes/empty.obj", faces=np.zeros((0, 3), dtype=np.int64))


def test_check_finite_refuses_bad_indices():
    with pytest.raises(PenumbraError, match="^m.ply: 1 triangle indices are outside"):
        check_finite(QUAD, "m.ply", faces=[[0, 1, 2], [0, 2, 4]])


def test_check_finite_accepts_a_good_mesh():
    check_finite(QUAD, "quad", faces=[[0, 1, 2], [0, 2, 3]])


# ------------------------------------------------------------------- cleaning


def test_clean_counts_and_drops():
    faces = np.array(
        [
            [0, 1, 2],  # kept
            [1, 2, 0],  # exact duplicate (rotation): dropped
            [0, 0, 3],  # index-degenerate: dropped
            [0, 2, 1],  # reversed duplicate of the first: kept, counted
            [0, 2, 3],  # kept
            [2, 3, 0],  # duplicate of [0, 2, 3]: dropped
            [3, 3, 3],  # index-degenerate: dropped
        ]
    )
    kept, report = clean_triangles(faces, QUAD)
    np.testing.assert_array_equal(kept, [[0, 1, 2], [0, 2, 1], [0, 2, 3]])
    assert kept.dtype == np.uint32
    assert report.degenerate_index == 2
    assert report.duplicate == 2
    assert report.reversed_duplicate == 1
    assert report.degenerate_area == 0
    assert report.triangles == 3 and report.vertices == 4


def test_clean_keeps_zero_area_triangles_but_counts_them():
    positions = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [0, 0, 0]], dtype=np.float32)
    faces = [[0, 1, 3], [0, 2, 1], [0, 4, 1]]  # collinear; coincident corners
    kept, report = clean_triangles(faces, positions)
    assert len(kept) == 3
    assert report.degenerate_area == 2


def test_clean_thin_but_real_triangle_is_not_zero_area():
    positions = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-6, 0]])
    _, report = clean_triangles([[0, 1, 2]], positions)
    assert report.degenerate_area == 0


def test_clean_keeps_first_occurrence_and_order():
    faces = np.array([[3, 1, 2], [0, 1, 2], [1, 2, 3], [2, 3, 1]])
    kept, report = clean_triangles(faces, QUAD)
    np.testing.assert_array_equal(kept, [[3, 1, 2], [0, 1, 2]])
    assert report.duplicate == 2


def test_clean_empty_face_list():
    kept, report = clean_triangles(np.zeros((0, 3), dtype=np.int64), QUAD)
    assert kept.shape == (0, 3)
    assert report.triangles == 0 and report.open_edges == 0


def test_report_is_frozen_and_ordered():
    _, report = clean_triangles([[0, 1, 2], [0, 2, 3]], QUAD)
    assert list(report.as_dict()) == [
        "degenerate_index",
        "degenerate_area",
        "duplicate",
        "reversed_duplicate",
        "open_edges",
        "non_manifold_edges",
        "triangles",
        "vertices",
    ]
    assert report.as_dict()["open_edges"] == 4
    with pytest.raises(AttributeError):
        report.triangles = 0  # type: ignore[misc]
    assert isinstance(report, MeshReport)


def test_clean_on_closed_mesh_reports_nothing():
    sphere = trimesh.creation.icosphere(2)
    kept, report = clean_triangles(sphere.faces, sphere.vertices)
    assert len(kept) == len(sphere.faces)
    assert report.as_dict() == {
        "degenerate_index": 0,
        "degenerate_area": 0,
        "duplicate": 0,
        "reversed_duplicate": 0,
        "open_edges": 0,
        "non_manifold_edges": 0,
        "triangles": len(sphere.faces),
        "vertices": len(sphere.vertices),
    }


# ---------------------------------------------------------------- edge stats


@pytest.mark.parametrize(
    "faces, expected",
    [
        ([[0, 1, 2]], (3, 0)),
        ([[0, 1, 2], [0, 2, 3]], (4, 0)),  # a quad: 4 boundary edges
        ([[0, 1, 2], [0, 1, 3]], (6, 0)),  # inconsistent winding: shared edge twice open
        ([[0, 1, 2], [1, 0, 3], [0, 1, 4]], (7, 1)),  # 3 on an edge: 6 rim + 1 surplus
        ([[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 0, 5]], (8, 1)),  # 4 on an edge: all paired
        ([[0, 1, 2], [1, 0, 2]], (0, 0)),  # two-sided sheet: every edge pairs
    ],
)
def test_edge_stats(faces, expected):
    assert edge_stats(faces) == expected


def test_edge_stats_of_a_holed_sphere():
    faces = np.delete(trimesh.creation.icosphere(2).faces, [0, 1, 2, 3, 4, 50, 51], axis=0)
    uses = Counter(
        frozenset((int(face[k]), int(face[(k + 1) % 3]))) for face in faces for k in range(3)
    )
    # Consistently wound manifold: the open half-edges are the rim edges.
    assert edge_stats(faces) == (sum(1 for n in uses.values() if n == 1), 0)
