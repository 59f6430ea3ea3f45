"""build_adjacency against a brute-force reference, plus its invariants."""

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from bake.adjacency import (
    build_adjacency,
    half_edge_partners,
    open_edge_mask,
    rows_isin,
    validate_adjacency,
)
from bake.mesh import clean_triangles, weld_by_position

# ---------------------------------------------------------------- reference


def reference_adjacency(faces) -> np.ndarray:
    """The pairing rule spelled out with plain loops (quadratic, small meshes only).

    For edge slot k of triangle t (edge a -> b), list every half-edge a -> b and
    every half-edge b -> a in (triangle, slot) order; if t's edge is the i-th
    of the first list and the second has an i-th entry, the adjacent vertex is
    that entry's opposite vertex, otherwise t's own opposite vertex.
    """
    faces = [tuple(int(i) for i in face) for face in faces]
    rows = []
    for t, face in enumerate(faces):
        row = []
        for k in range(3):
            a, b, own_opposite = face[k], face[(k + 1) % 3], face[(k + 2) % 3]
            same, reverse = [], []
            for u, other in enumerate(faces):
                for j in range(3):
                    edge = (other[j], other[(j + 1) % 3])
                    if edge == (a, b):
                        same.append((u, j))
                    if edge == (b, a):
                        reverse.append((u, j))
            i = same.index((t, k))
            if a != b and i < len(reverse):
                u, j = reverse[i]
                row += [a, faces[u][(j + 2) % 3]]
            else:
                row += [a, own_opposite]
        rows.append(row)
    return np.array(rows, dtype=np.uint32).reshape(-1, 6)


# ------------------------------------------------------------------ helpers


def assert_adjacency_invariants(faces, adjacency):
    """Properties every output must have, checked independently of the rule."""
    faces = np.asarray(faces, dtype=np.int64)
    partners = half_edge_partners(faces)
    assert adjacency.dtype == np.uint32
    assert adjacency.shape == (len(faces), 6)
    np.testing.assert_array_equal(adjacency[:, 0::2], faces)

    flat = partners.reshape(-1)
    paired = np.flatnonzero(flat >= 0)
    # Symmetric: if t's slot pairs u's slot, u's slot pairs t's.
    np.testing.assert_array_equal(flat[flat[paired]], paired)
    for h in range(flat.size):
        t, k = divmod(h, 3)
        a, b, own = faces[t, k], faces[t, (k + 1) % 3], faces[t, (k + 2) % 3]
        named = adjacency[t, 2 * k + 1]
        if flat[h] < 0:
            assert named == own
            continue
        u, j = divmod(int(flat[h]), 3)
        # The neighbour uses the reversed edge, and the slot names its opposite vertex.
        assert (faces[u, j], faces[u, (j + 1) % 3]) == (b, a)
        assert named == faces[u, (j + 2) % 3]
    vertex_count = int(faces.max()) + 1 if faces.size else 0
    validate_adjacency(adjacency, vertex_count)


def check_against_reference(faces):
    adjacency = build_adjacency(np.asarray(faces, dtype=np.int64).reshape(-1, 3))
    np.testing.assert_array_equal(adjacency, reference_adjacency(faces))
    assert_adjacency_invariants(np.asarray(faces).reshape(-1, 3), adjacency)
    return adjacency


def icosphere_faces(subdivisions):
    return np.asarray(trimesh.creation.icosphere(subdivisions).faces, dtype=np.int64)


def split_per_face(mesh):
    """Every face gets its own three vertices: the worst case of UV seams."""
    positions = np.asarray(mesh.vertices)[np.asarray(mesh.faces).reshape(-1)]
    return positions, np.arange(len(positions)).reshape(-1, 3)


TETRAHEDRON = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]

# ---------------------------------------------------------------- fixed cases


def test_tetrahedron_is_closed():
    adjacency = check_against_reference(TETRAHEDRON)
    assert not open_edge_mask(adjacency).any()
    # Across edge 0->2 of the first triangle lies triangle (0, 3, 2): vertex 3.
    assert adjacency[0, 1] == 3


def test_cube_is_closed():
    adjacency = check_against_reference(trimesh.creation.box().faces)
    assert not open_edge_mask(adjacency).any()


def test_icosphere_is_closed():
    adjacency = check_against_reference(icosphere_faces(2))
    assert not open_edge_mask(adjacency).any()


def test_single_triangle_is_all_open():
    adjacency = check_against_reference([[0, 1, 2]])
    np.testing.assert_array_equal(adjacency, [[0, 2, 1, 0, 2, 1]])
    assert open_edge_mask(adjacency).all()


def test_strip_pairs_only_inner_edges():
    strip = [[0, 1, 2], [2, 1, 3], [2, 3, 4], [4, 3, 5]]
    adjacency = check_against_reference(strip)
    assert open_edge_mask(adjacency).sum() == 6  # 4 * 3 half-edges, 3 interior pairs
    assert adjacency[0, 3] == 3  # across 1->2 lies (2, 1, 3)


def test_hole_opens_exactly_its_rim():
    faces = icosphere_faces(2)
    removed = [0, 7, 100]
    holed = np.delete(faces, removed, axis=0)
    adjacency = check_against_reference(holed)
    rim = {tuple(sorted((f[k], f[(k + 1) % 3]))) for f in faces[removed] for k in range(3)}
    opened = {
        tuple(sorted((face[k], face[(k + 1) % 3])))
        for face, mask in zip(holed, open_edge_mask(adjacency))
        for k in range(3)
        if mask[k]
    }
    assert opened == rim


@pytest.mark.parametrize(
    "faces, expected_adj01",
    [
        # three triangles on edge {0, 1}: the first two pair, the third is open
        # and names its own opposite vertex
        ([[0, 1, 2], [1, 0, 3], [0, 1, 4]], [3, 2, 4]),
        ([[1, 0, 2], [0, 1, 3], [1, 0, 4]], [3, 2, 4]),
        # four: two pairs, in (triangle, slot) order
        ([[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 0, 5]], [3, 2, 5, 4]),
        # four, three wound the same way: the first 0->1 pairs the only 1->0
        ([[0, 1, 2], [0, 1, 3], [1, 0, 4], [0, 1, 5]], [4, 3, 2, 5]),
    ],
)
def test_non_manifold_pairs_in_order(faces, expected_adj01):
    adjacency = check_against_reference(faces)
    np.testing.assert_array_equal(adjacency[:, 1], expected_adj01)


def test_inconsistent_winding_stays_open():
    adjacency = check_against_reference([[0, 1, 2], [0, 1, 3]])
    assert open_edge_mask(adjacency).all()


def test_reversed_duplicate_pairs_but_reads_as_silhouette():
    adjacency = check_against_reference([[0, 1, 2], [1, 0, 2]])
    assert (half_edge_partners([[0, 1, 2], [1, 0, 2]]) >= 0).all()
    # The neighbour's opposite vertex is the triangle's own: always a silhouette.
    assert open_edge_mask(adjacency).all()


@pytest.mark.parametrize("mesh", [trimesh.creation.box(), trimesh.creation.icosphere(1)])
def test_uv_seams_close_after_welding(mesh):
    positions, split_faces = split_per_face(mesh)
    assert open_edge_mask(build_adjacency(split_faces)).all()
    welded_positions, welded_faces = weld_by_position(positions, split_faces)
    assert len(welded_positions) == len(mesh.vertices)
    adjacency = check_against_reference(welded_faces)
    assert not open_edge_mask(adjacency).any()


def test_degenerate_triangles_cleaned_first():
    positions = np.asarray(trimesh.creation.box().vertices)
    faces = np.concatenate([trimesh.creation.box().faces, [[0, 0, 1], [2, 3, 3]]])
    faces = np.concatenate([faces, faces[:2]])  # exact duplicates too
    kept, report = clean_triangles(faces, positions)
    assert report.degenerate_index == 2 and report.duplicate == 2
    adjacency = check_against_reference(kept)
    assert not open_edge_mask(adjacency).any()


def test_index_degenerate_edges_never_pair():
    # Rule as specified: a self-loop edge a -> a is open; the rest follows the rule.
    check_against_reference([[0, 0, 1], [1, 0, 0], [0, 1, 2]])


def test_empty_input():
    adjacency = build_adjacency(np.zeros((0, 3), dtype=np.uint32))
    assert adjacency.shape == (0, 6) and adjacency.dtype == np.uint32
    validate_adjacency(adjacency, 0)
    assert open_edge_mask(adjacency).shape == (0, 3)


def test_rejects_bad_faces():
    with pytest.raises(ValueError):
        build_adjacency(np.zeros((2, 4), dtype=np.int64))
    with pytest.raises(ValueError):
        build_adjacency(np.array([[0, 1, -1]]))
    with pytest.raises(ValueError):
        build_adjacency(np.array([[0.0, 1.0, 2.0]]))


def test_large_closed_mesh_vectorised():
    faces = icosphere_faces(5)  # 20480 triangles, too many for the reference
    adjacency = build_adjacency(faces)
    assert not open_edge_mask(adjacency).any()
    validate_adjacency(adjacency, int(faces.max()) + 1)
    # Symmetry of the closed mesh: the neighbour across edge (a, b) names
    # back this triangle's opposite vertex across (b, a).
    partners = half_edge_partners(faces).reshape(-1)
    own_opposite = faces[:, [2, 0, 1]].reshape(-1)
    np.testing.assert_array_equal(adjacency[:, 1::2].reshape(-1)[partners], own_opposite)


# ---------------------------------------------------------------- validation


def test_validate_rejects_out_of_range():
    adjacency = build_adjacency(TETRAHEDRON)
    with pytest.raises(ValueError, match="outside"):
        validate_adjacency(adjacency, 3)
    signed = adjacency.astype(np.int64)
    signed[1, 3] = -1
    with pytest.raises(ValueError, match="outside"):
        validate_adjacency(signed, 4)


def test_validate_rejects_wrong_neighbour():
    adjacency = build_adjacency(icosphere_faces(1))
    corrupted = adjacency.copy()
    corrupted[5, 1] = corrupted[5, 0]  # a vertex of the edge itself
    with pytest.raises(ValueError, match="name no neighbour"):
        validate_adjacency(corrupted, 42)


def test_validate_rejects_bad_shape():
    with pytest.raises(ValueError, match="shape"):
        validate_adjacency(np.zeros((3, 5), dtype=np.uint32), 10)


def test_rows_isin():
    table = np.array([[1, 2, 3], [4, 5, 6]])
    query = np.array([[4, 5, 6], [3, 2, 1], [1, 2, 3], [1, 2, 3]])
    np.testing.assert_array_equal(rows_isin(query, table), [True, False, True, True])


# ---------------------------------------------------------------- properties

SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def random_meshes(draw):
    """Small arbitrary triangle lists: non-manifold, degenerate, anything."""
    vertex_count = draw(st.integers(3, 7))
    index = st.integers(0, vertex_count - 1)
    return draw(st.lists(st.tuples(index, index, index), min_size=1, max_size=25))


@SETTINGS
@given(random_meshes())
def test_random_meshes_match_reference(faces):
    check_against_reference(faces)


@SETTINGS
@given(random_meshes())
def test_cleaned_random_meshes_match_reference(faces):
    positions = np.random.default_rng(0).normal(size=(8, 3))
    kept, _ = clean_triangles(faces, positions)
    assume(len(kept) > 0)
    check_against_reference(kept)


ICOSPHERE_1 = icosphere_faces(1)


@SETTINGS
@given(st.lists(st.booleans(), min_size=len(ICOSPHERE_1), max_size=len(ICOSPHERE_1)))
def test_icosphere_subsets_match_reference(keep):
    subset = ICOSPHERE_1[np.array(keep)]
    assume(len(subset) > 0)
    adjacency = check_against_reference(subset)
    if all(keep):
        assert not open_edge_mask(adjacency).any()


@SETTINGS
@given(st.permutations(range(int(ICOSPHERE_1.max()) + 1)))
def test_vertex_relabelling_commutes(permutation):
    relabel = np.array(permutation)
    adjacency = build_adjacency(relabel[ICOSPHERE_1])
    np.testing.assert_array_equal(adjacency, relabel[build_adjacency(ICOSPHERE_1)])
    assert not open_edge_mask(adjacency).any()


@SETTINGS
@given(random_meshes(), st.data())
def test_vertex_relabelling_commutes_on_random_meshes(faces, data):
    faces = np.array(faces)
    relabel = np.array(data.draw(st.permutations(range(int(faces.max()) + 1))))
    np.testing.assert_array_equal(
        build_adjacency(relabel[faces]), relabel[build_adjacency(faces)]
    )


@SETTINGS
@given(
    st.permutations(range(len(ICOSPHERE_1))),
    st.lists(st.integers(0, 2), min_size=len(ICOSPHERE_1), max_size=len(ICOSPHERE_1)),
)
def test_closed_mesh_survives_face_order_and_rotation(order, shifts):
    # On a closed manifold every edge has one partner, so the order of the
    # triangles and the rotation of their corners cannot change the pairing.
    faces = ICOSPHERE_1[np.array(order)]
    faces = np.array([np.roll(face, -shift) for face, shift in zip(faces, shifts)])
    adjacency = build_adjacency(faces)
    assert not open_edge_mask(adjacency).any()
    assert_adjacency_invariants(faces, adjacency)


@SETTINGS
@given(random_meshes(), st.data())
def test_validate_accepts_output_and_rejects_corruption(faces, data):
    faces = np.array(faces)
    vertex_count = int(faces.max()) + 1
    adjacency = build_adjacency(faces)
    validate_adjacency(adjacency, vertex_count)

    t = data.draw(st.integers(0, len(faces) - 1))
    k = data.draw(st.integers(0, 2))
    value = data.draw(st.integers(0, vertex_count - 1))
    a, b, own = faces[t, k], faces[t, (k + 1) % 3], faces[t, (k + 2) % 3]
    # (b, a, value) as any rotation of a triangle would make the slot legitimate.
    legitimate = {tuple(np.roll(face, s)) for face in faces.tolist() for s in range(3)}
    assume(value != own and (b, a, value) not in legitimate)
    corrupted = adjacency.copy()
    corrupted[t, 2 * k + 1] = value
    with pytest.raises(ValueError, match="name no neighbour"):
        validate_adjacency(corrupted, vertex_count)

    out_of_range = adjacency.copy()
    out_of_range[t, data.draw(st.integers(0, 5))] = vertex_count
    with pytest.raises(ValueError, match="outside"):
        validate_adjacency(out_of_range, vertex_count)
