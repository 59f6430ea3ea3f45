"""Triangle adjacency for shadow-volume extrusion (``GL_TRIANGLES_ADJACENCY``).

The geometry shader that extrudes silhouettes receives six indices per
triangle, ``(v0, adj01, v1, adj12, v2, adj20)``: the triangle's own corners in
the even slots and, in each odd slot, the vertex of the neighbouring triangle
across that edge which is not on the edge. The shader compares the facing of
the triangle with the facing of ``(v1, v0, adj01)`` (and likewise for the
other two edges) and emits a silhouette quad where they differ.

Pairing rule (deterministic, the contract of :func:`half_edge_partners`)
-----------------------------------------------------------------------
Half-edge ``h = 3 * t + k`` is edge slot ``k`` of triangle ``t``: it runs from
``faces[t, k]`` to ``faces[t, (k + 1) % 3]``, and its *own opposite vertex* is
``faces[t, (k + 2) % 3]``.

1. For every undirected edge ``{a, b}`` (``a != b``) collect its half-edges
   ``a -> b`` and its half-edges ``b -> a``, each list in ascending
   ``(triangle, slot)`` order, i.e. ascending ``h``.
2. The i-th half-edge ``a -> b`` is paired with the i-th half-edge ``b -> a``.
   Only consistently wound neighbours (which traverse the shared edge in
   opposite directions) can pair.
3. Every half-edge left over is **open**: a boundary edge, the surplus of a
   non-manifold edge (three or more triangles on one edge), an edge whose
   neighbours are wound inconsistently (both traverse it ``a -> b``), or an
   edge from a vertex to itself (an index-degenerate triangle; clean those
   first with :func:`bake.mesh.clean_triangles`).

An open slot stores the triangle's **own** opposite vertex (for edge
``v0 -> v1`` that is ``v2``). The neighbour the shader then reconstructs,
``(v1, v0, v2)``, is the triangle itself reversed, whose facing always differs:
the runtime treats the edge as a silhouette whatever the light position,
which is what an open edge needs.

The result does not depend on vertex labels (relabelling the vertices
relabels the output), only on the order of the triangles and of their slots.
"""

from __future__ import annotations

import numpy as np

# Column of the vertex opposite edge slot k (edge k runs from column k to
# column (k + 1) % 3), and the column where slot k's adjacency is stored.
_NEXT = np.array([1, 2, 0])
_OPPOSITE = np.array([2, 0, 1])

_MAX_INDEX = np.iinfo(np.uint32).max


def _as_faces(faces: np.ndarray) -> np.ndarray:
    """Validate a ``(T, 3)`` integer index array and return it as int64.

    Indices must lie in ``[0, 2**32)`` because the output is uint32 and the
    undirected-edge key packs two indices into one uint64.
    """
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must have shape (T, 3), got {faces.shape}")
    if faces.size and not np.issubdtype(faces.dtype, np.integer):
        raise ValueError(f"faces must be an integer array, got dtype {faces.dtype}")
    faces = faces.astype(np.int64, copy=False)
    if faces.size and (faces.min() < 0 or faces.max() > _MAX_INDEX):
        raise ValueError("face indices must lie in [0, 2**32)")
    return faces


def _run_starts(is_start: np.ndarray) -> np.ndarray:
    """For each position of a sorted array, the position where its run starts.

    ``is_start`` (n,) bool marks the first element of every run.
    """
    positions = np.arange(is_start.size)
    return np.maximum.accumulate(np.where(is_start, positions, 0))


def half_edge_partners(faces: np.ndarray) -> np.ndarray:
    """Pair the half-edges of a triangle list by the module's pairing rule.

    faces: (T, 3) integer vertex indices (any integer dtype).
    Returns (T, 3) int64: ``partners[t, k]`` is the half-edge id ``3 * u + j``
    paired with edge slot ``k`` of triangle ``t``, or -1 where that half-edge
    is open. Pairing is symmetric: ``partners.flat[partners[t, k]] == 3 * t + k``.
    """
    faces = _as_faces(faces)
    count = faces.shape[0]
    start = faces.reshape(-1)
    end = faces[:, _NEXT].reshape(-1)

    low = np.minimum(start, end).astype(np.uint64)
    high = np.maximum(start, end).astype(np.uint64)
    edge_key = (low << np.uint64(32)) | high
    # reverse = True for half-edges running from the larger to the smaller
    # index; a self-loop (start == end) is never "reverse", so it never pairs.
    reverse = start > end

    # lexsort is stable, so within one (edge, direction) group the half-edges
    # stay in ascending id = (triangle, slot) order, as the rule requires.
    order = np.lexsort((reverse, edge_key))
    key_sorted = edge_key[order]
    reverse_sorted = reverse[order]

    n = order.size
    new_key = np.ones(n, dtype=bool)
    new_key[1:] = key_sorted[1:] != key_sorted[:-1]
    new_group = new_key.copy()
    new_group[1:] |= reverse_sorted[1:] != reverse_sorted[:-1]

    key_start = _run_starts(new_key)
    group_start = _run_starts(new_group)
    rank = np.arange(n) - group_start
    # Within one edge the forward block [key_start, group_start) precedes the
    # reverse block, so for a reverse half-edge the forward count is
    # group_start - key_start (0 when the edge has no forward half-edge).
    forward_count = group_start - key_start
    paired_reverse = np.flatnonzero(reverse_sorted & (rank < forward_count))
    paired_forward = key_start[paired_reverse] + rank[paired_reverse]

    partners = np.full(n, -1, dtype=np.int64)
    partners[order[paired_reverse]] = order[paired_forward]
    partners[order[paired_forward]] = order[paired_reverse]
    return partners.reshape(count, 3)


def build_adjacency(faces: np.ndarray) -> np.ndarray:
    """Build the ``GL_TRIANGLES_ADJACENCY`` index buffer of a triangle list.

    faces: (T, 3) integer vertex indices, counter-clockwise front faces,
    ideally welded by position and cleaned (:mod:`bake.mesh`).
    Returns (T, 6) uint32 rows ``(v0, adj01, v1, adj12, v2, adj20)``; an open
    edge (see the module docstring for the pairing rule) stores the
    triangle's own opposite vertex.
    """
    faces = _as_faces(faces)
    count = faces.shape[0]
    adjacency = np.empty((count, 6), dtype=np.uint32)
    if count == 0:
        return adjacency

    partners = half_edge_partners(faces).reshape(-1)
    own_opposite = faces[:, _OPPOSITE].reshape(-1)
    paired = partners >= 0
    neighbour_opposite = own_opposite.copy()
    neighbour_opposite[paired] = own_opposite[partners[paired]]

    adjacency[:, 0::2] = faces
    adjacency[:, 1::2] = neighbour_opposite.reshape(count, 3)
    return adjacency


def open_edge_mask(adjacency: np.ndarray) -> np.ndarray:
    """Which adjacency slots the runtime treats as always-silhouette edges.

    adjacency: (T, 6) integer, layout ``(v0, adj01, v1, adj12, v2, adj20)``.
    Returns (T, 3) bool, column k for edge slot k, True where the slot holds
    the triangle's own opposite vertex. That covers every open half-edge and
    also an edge paired with a reversed duplicate (a two-sided sheet), whose
    two triangles always face opposite ways, so it is a silhouette anyway.
    """
    adjacency = np.asarray(adjacency)
    if adjacency.ndim != 2 or adjacency.shape[1] != 6:
        raise ValueError(f"adjacency must have shape (T, 6), got {adjacency.shape}")
    corners = adjacency[:, 0::2]
    return adjacency[:, 1::2] == corners[:, _OPPOSITE]


def _first_of_equal_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sort (n, 3) integer rows and mark where each run of equal rows starts.

    Returns ``(order, is_start)``: ``order`` (n,) sorts the rows
    lexicographically and, being stable, keeps equal rows in input order;
    ``is_start`` (n,) bool is True at the first sorted position of each run.
    """
    order = np.lexsort((rows[:, 2], rows[:, 1], rows[:, 0]))
    ordered = rows[order]
    is_start = np.ones(order.size, dtype=bool)
    is_start[1:] = (ordered[1:] != ordered[:-1]).any(axis=1)
    return order, is_start


def first_occurrences(rows: np.ndarray) -> np.ndarray:
    """Ascending indices of the first occurrence of each distinct (n, 3) row."""
    order, is_start = _first_of_equal_rows(np.asarray(rows))
    return np.sort(order[is_start])


def rows_isin(query: np.ndarray, table: np.ndarray) -> np.ndarray:
    """(n,) bool: which rows of (n, 3) ``query`` equal some row of (m, 3) ``table``.

    Sorting-based (no hashing, no Python loops), exact for integer rows.
    """
    query = np.asarray(query)
    combined = np.concatenate([table, query]).astype(np.int64, copy=False)
    order, is_start = _first_of_equal_rows(combined)
    # Stability puts table rows (lower positions) first within each run, so a
    # query row is present exactly when its run starts with a table row.
    run_start = _run_starts(is_start)
    found_sorted = order[run_start] < len(table)
    found = np.empty(combined.shape[0], dtype=bool)
    found[order] = found_sorted
    return found[len(table):]


def validate_adjacency(adjacency: np.ndarray, vertex_count: int) -> None:
    """Check an adjacency buffer before it is written into a pack.

    adjacency: (T, 6) integer, layout ``(v0, adj01, v1, adj12, v2, adj20)``.
    vertex_count: number of vertices the indices refer to.
    Raises ValueError naming the first problem: a wrong shape or dtype, an
    index outside ``[0, vertex_count)``, or a non-open slot (one that does not
    hold the triangle's own opposite vertex) for edge ``a -> b`` naming a
    vertex ``x`` although no triangle of the buffer is ``(b, a, x)`` up to
    rotation, i.e. no triangle uses the reversed edge with ``x`` opposite.
    """
    adjacency = np.asarray(adjacency)
    if adjacency.ndim != 2 or adjacency.shape[1] != 6:
        raise ValueError(f"adjacency must have shape (T, 6), got {adjacency.shape}")
    if adjacency.size == 0:
        return
    if not np.issubdtype(adjacency.dtype, np.integer):
        raise ValueError(f"adjacency must be an integer array, got dtype {adjacency.dtype}")
    _check_index_range(adjacency, vertex_count)
    _check_neighbours(adjacency.astype(np.uint32))


def _check_index_range(adjacency: np.ndarray, vertex_count: int) -> None:
    bad = (adjacency < 0) | (adjacency >= vertex_count)
    if bad.any():
        row, column = np.argwhere(bad)[0]
        raise ValueError(
            f"{int(bad.sum())} adjacency indices are outside [0, {vertex_count}) "
            f"(first at triangle {row}, column {column}: {adjacency[row, column]})"
        )


def _check_neighbours(adjacency: np.ndarray) -> None:
    corners = adjacency[:, 0::2]
    starts = corners.reshape(-1)
    ends = corners[:, _NEXT].reshape(-1)
    opposites = corners[:, _OPPOSITE].reshape(-1)
    named = adjacency[:, 1::2].reshape(-1)

    # Every half-edge of the buffer as (start, end, opposite): a slot for edge
    # a -> b naming x is valid when (b, a, x) is one of these triples.
    existing = np.stack([starts, ends, opposites], axis=1)
    claimed = np.stack([ends, starts, named], axis=1)
    interior = named != opposites
    valid = ~interior
    valid[interior] = rows_isin(claimed[interior], existing)
    if not valid.all():
        h = int(np.flatnonzero(~valid)[0])
        raise ValueError(
            f"{int((~valid).sum())} adjacency slots name no neighbour (first at triangle "
            f"{h // 3}, edge {starts[h]}->{ends[h]}: vertex {named[h]}, but no triangle "
            f"uses edge {ends[h]}->{starts[h]} with that vertex opposite)"
        )
