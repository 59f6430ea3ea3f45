"""Shadow-caster mesh preparation: validation, welding, cleaning, edge counts.

Pure functions on numpy arrays. Positions are (N, 3) floating point in metres;
faces are (T, 3) integer vertex indices, counter-clockwise when front-facing.
The usual order for a caster is :func:`check_finite`, :func:`weld_by_position`,
:func:`clean_triangles`, then :func:`bake.adjacency.build_adjacency`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from bake.adjacency import first_occurrences, half_edge_partners, rows_isin
from penumbra_core.errors import PenumbraError

# A triangle counts as zero-area when |e1 x e2| <= _AREA_TOLERANCE * |e1| |e2|,
# i.e. the sine of its angle at v0 is below this. Exactly collinear float
# input can still leave a few ulps of cross product, hence not a strict == 0;
# 1e-12 rad is far below anything a real, intentionally thin triangle has.
_AREA_TOLERANCE = 1e-12


@dataclasses.dataclass(frozen=True)
class MeshReport:
    """What :func:`clean_triangles` found and did; all fields are counts.

    degenerate_index: triangles dropped because a vertex index repeats.
    degenerate_area: zero-area triangles with three distinct indices, kept
        (they are topologically valid and keep their neighbours closed).
    duplicate: triangles dropped as exact duplicates of an earlier one (same
        vertices, same orientation, any rotation).
    reversed_duplicate: pairs of kept triangles that are each other's reverse
        (a two-sided sheet); kept, their shared edges are always silhouettes.
    open_edges: kept half-edges left unpaired by the adjacency pairing rule
        (:mod:`bake.adjacency`): boundary edges, the surplus of non-manifold
        edges and inconsistently wound neighbours. The runtime treats each as
        an always-silhouette edge.
    non_manifold_edges: undirected edges used by more than two kept triangles.
    triangles: triangles kept.
    vertices: vertices of the position array (referenced or not).
    """

    degenerate_index: int
    degenerate_area: int
    duplicate: int
    reversed_duplicate: int
    open_edges: int
    non_manifold_edges: int
    triangles: int
    vertices: int

    def as_dict(self) -> dict[str, int]:
        """The counts as a plain dict in field order (for pack metadata)."""
        return dataclasses.asdict(self)


def _as_positions(positions: np.ndarray) -> np.ndarray:
    """(N, 3) float32 or float64 positions; other dtypes become float64."""
    positions = np.asarray(positions)
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError(f"positions must have shape (N, 3), got {positions.shape}")
    if positions.dtype not in (np.float32, np.float64):
        positions = positions.astype(np.float64)
    return positions


def _as_faces(faces: np.ndarray, vertex_count: int) -> np.ndarray:
    """(T, 3) int64 copy of ``faces``, every index checked against ``vertex_count``."""
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must have shape (T, 3), got {faces.shape}")
    if faces.size and not np.issubdtype(faces.dtype, np.integer):
        raise ValueError(f"faces must be an integer array, got dtype {faces.dtype}")
    faces = faces.astype(np.int64)
    if faces.size and (faces.min() < 0 or faces.max() >= vertex_count):
        raise ValueError(f"face indices must lie in [0, {vertex_count})")
    return faces


def check_finite(positions: np.ndarray, what: str, faces: np.ndarray | None = None) -> None:
    """Refuse a mesh that cannot become a shadow caster.

    positions: (N, 3) float, metres. what: names the mesh in the message
    (e.g. ``"meshes/statue.ply"``). faces: optional (T, 3) integer indices.
    Raises PenumbraError when there are no vertices, when any coordinate is
    NaN or infinite, and (with ``faces``) when there are no triangles or an
    index is outside ``[0, N)``.
    """
    positions = np.asarray(positions)
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise ValueError(f"positions must have shape (N, 3), got {positions.shape}")
    if positions.shape[0] == 0:
        raise PenumbraError(f"{what}: the mesh has no vertices")
    bad = ~np.isfinite(positions)
    if bad.any():
        first = int(np.flatnonzero(bad.any(axis=1))[0])
        raise PenumbraError(
            f"{what}: {int(bad.sum())} vertex coordinates are NaN or infinite "
            f"(first at vertex {first})"
        )
    if faces is not None:
        _check_faces(faces, positions.shape[0], what)


def _check_faces(faces: np.ndarray, vertex_count: int, what: str) -> None:
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must have shape (T, 3), got {faces.shape}")
    if faces.shape[0] == 0:
        raise PenumbraError(f"{what}: the mesh has no triangles")
    bad = (faces < 0) | (faces >= vertex_count)
    if bad.any():
        first = int(np.flatnonzero(bad.any(axis=1))[0])
        raise PenumbraError(
            f"{what}: {int(bad.sum())} triangle indices are outside [0, {vertex_count}) "
            f"(first at triangle {first})"
        )


def weld_by_position(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices whose coordinates are equal, so seams do not open edges.

    UV and normal seams duplicate vertices at one position; a shadow volume
    must see them as one vertex or every seam becomes a silhouette.

    positions: (N, 3) float32 or float64 (other dtypes become float64), metres.
    faces: (T, 3) integer indices into ``positions``.
    Returns ``(welded_positions (V, 3), welded_faces (T, 3) uint32)``, the
    positions in the input's float dtype. Coordinates are compared bit for bit
    after turning -0.0 into +0.0 (the same point); no tolerance, so nothing
    moves. Welded vertices keep the order of their first appearance in
    ``positions`` (each takes the coordinates of that first appearance);
    unreferenced vertices are kept too (see :func:`drop_unused_vertices`).
    """
    positions = _as_positions(positions)
    faces = _as_faces(faces, positions.shape[0])
    if positions.shape[0] == 0:
        return positions.copy(), faces.astype(np.uint32)

    uint = np.uint32 if positions.dtype == np.float32 else np.uint64
    # Adding +0.0 maps -0.0 to +0.0 and leaves every other value unchanged.
    bits = np.ascontiguousarray(positions + positions.dtype.type(0.0)).view(uint)
    _, first_index, group = np.unique(bits, axis=0, return_index=True, return_inverse=True)

    # np.unique numbers the groups in lexicographic order of their bits;
    # renumber them in order of first appearance.
    appearance = np.argsort(first_index, kind="stable")
    new_number = np.empty_like(appearance)
    new_number[appearance] = np.arange(appearance.size)
    vertex_map = new_number[group.reshape(-1)]

    welded_positions = positions[first_index[appearance]]
    welded_faces = vertex_map[faces].astype(np.uint32)
    return welded_positions, welded_faces


def drop_unused_vertices(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remove vertices no triangle references, keeping the others' order.

    positions: (N, 3) float; faces: (T, 3) integer indices.
    Returns ``(positions (V, 3) same dtype, faces (T, 3) uint32)``.
    """
    positions = np.asarray(positions)
    faces = _as_faces(faces, positions.shape[0])
    used = np.zeros(positions.shape[0], dtype=bool)
    used[faces.reshape(-1)] = True
    new_index = np.cumsum(used) - 1
    return positions[used], new_index[faces].astype(np.uint32)


def _canonical_rotation(faces: np.ndarray) -> np.ndarray:
    """Rotate each (T, 3) row so its smallest index comes first; orientation kept."""
    shift = np.argmin(faces, axis=1)
    columns = (shift[:, None] + np.arange(3)) % 3
    return np.take_along_axis(faces, columns, axis=1)


def _zero_area(faces: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(T,) bool: triangles whose edges at v0 are parallel (or vanish)."""
    corners = positions.astype(np.float64)[faces]
    e1 = corners[:, 1] - corners[:, 0]
    e2 = corners[:, 2] - corners[:, 0]
    cross = np.linalg.norm(np.cross(e1, e2), axis=1)
    scale = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    return cross <= _AREA_TOLERANCE * scale


def clean_triangles(faces: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, MeshReport]:
    """Drop triangles that break adjacency and count the other oddities.

    faces: (T, 3) integer indices, best welded first (:func:`weld_by_position`);
    positions: (N, 3) float, metres.
    Drops index-degenerate triangles (a repeated index) and exact duplicates
    (same oriented triangle up to rotation, the first occurrence is kept).
    Keeps, but counts, reversed duplicates and zero-area triangles.
    Returns ``(faces_kept (T', 3) uint32 in input order and rotation, report)``.
    """
    positions = _as_positions(positions)
    faces = _as_faces(faces, positions.shape[0])

    repeated = (
        (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
    )
    candidates = np.flatnonzero(~repeated)
    canonical = _canonical_rotation(faces[candidates])
    first = first_occurrences(canonical)
    kept = faces[candidates[first]]
    kept_canonical = canonical[first]

    # Reversing (a, b, c) gives (a, c, b); after deduplication each kept
    # triangle has at most one kept reverse, so matches come in pairs.
    reversed_canonical = _canonical_rotation(kept_canonical[:, [0, 2, 1]])
    has_reverse = rows_isin(kept_canonical, reversed_canonical)

    open_edges, non_manifold_edges = edge_stats(kept)
    report = MeshReport(
        degenerate_index=int(repeated.sum()),
        degenerate_area=int(_zero_area(kept, positions).sum()),
        duplicate=int(candidates.size - first.size),
        reversed_duplicate=int(has_reverse.sum()) // 2,
        open_edges=open_edges,
        non_manifold_edges=non_manifold_edges,
        triangles=int(kept.shape[0]),
        vertices=int(positions.shape[0]),
    )
    return kept.astype(np.uint32), report


def edge_stats(faces: np.ndarray) -> tuple[int, int]:
    """Count the edges a shadow volume has to treat specially.

    faces: (T, 3) integer indices.
    Returns ``(open_edges, non_manifold_edges)``:

    - open_edges: half-edges (triangle edge slots) left unpaired by the
      adjacency pairing rule of :mod:`bake.adjacency`; each becomes an
      always-silhouette edge at runtime. A boundary edge counts 1; an edge
      with three consistently wound triangles counts 1 (two pair, one is
      left); two triangles wound the same way along an edge count 2.
    - non_manifold_edges: undirected edges used by more than two triangle
      edge slots; each such edge counts once however many triangles share it.
    """
    faces = np.asarray(faces)
    if faces.shape[0] == 0:
        return 0, 0
    partners = half_edge_partners(faces)
    faces = faces.astype(np.int64)
    ends = faces[:, [1, 2, 0]]
    # One uint64 key per undirected edge: indices are < 2**32 (checked by
    # half_edge_partners), so (low, high) packs losslessly.
    low = np.minimum(faces, ends).astype(np.uint64)
    high = np.maximum(faces, ends).astype(np.uint64)
    _, uses = np.unique((low << np.uint64(32)) | high, return_counts=True)
    return int((partners < 0).sum()), int((uses > 2).sum())
