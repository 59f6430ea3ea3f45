"""Reduced-LOD shadow casters and the error they introduce.

:func:`simplify` decimates a caster with fast-simplification (quadric error
metrics); :func:`hausdorff` measures how far the result moved from the
original with MeshLab's point-to-surface distance (pymeshlab). Both are pure
and deterministic: the same arrays give the same bytes in every process,
because the numbers end up in a pack that must be byte-identical.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from bake.deps import require
from bake.mesh import clean_triangles, drop_unused_vertices
from penumbra_core.errors import PenumbraError

# fast-simplification's default: the collapse threshold grows as
# 1e-9 * (iteration + 3) ** 7, which reaches the targets we ask for within its
# 100 iterations while still collapsing low-error edges first.
_AGGRESSIVENESS = 7.0

#: Stated accuracy of :func:`simplify` for targets of at least
#: ``TOLERANCE_MIN_TARGET`` triangles on meshes with at most two triangles per
#: edge: ``target - TRIANGLE_TOLERANCE <= achieved <= target``.
TRIANGLE_TOLERANCE = 2
TOLERANCE_MIN_TARGET = 16

#: Default number of surface samples :func:`hausdorff` places on each mesh,
#: on top of the mesh's vertices (about 0.5 s per direction for 200k samples).
DEFAULT_SAMPLES = 200_000

# Faces are sampled with a barycentric lattice of at most this many steps per
# edge, so one huge sliver cannot take the whole sample budget.
_MAX_LATTICE_LEVEL = 256


def simplify(
    positions: np.ndarray,
    faces: np.ndarray,
    *,
    fraction: float | None = None,
    triangles: int | None = None,
    progress: Callable[[float], None] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Decimate a mesh to a triangle budget with quadric edge collapses.

    positions: (N, 3) float32 or float64, metres; faces: (T, 3) integer
    indices, welded and cleaned (:mod:`bake.mesh`). Give exactly one of
    ``fraction`` (> 0, share of the T triangles to keep; the target is
    ``max(1, round(fraction * T))``) or ``triangles`` (>= 1, the target).
    A target of T or more returns copies of the input unchanged (faces as
    uint32). ``progress``, if given, is called with 0.0 before and 1.0 after
    the decimation (the library reports nothing in between).

    Returns ``(positions (V, 3), faces (T', 3) uint32)``, positions in the
    input's float dtype (float64 for any other), without unused vertices,
    index-degenerate or duplicate triangles.

    Accuracy of the count (the stated tolerance): for targets of at least
    ``TOLERANCE_MIN_TARGET`` (16) on meshes with at most two triangles per
    edge, ``target - TRIANGLE_TOLERANCE <= T' <= target`` with
    ``TRIANGLE_TOLERANCE = 2``. Why: the simplifier stops at the first
    collapse that brings the count to the target or below, and a collapse
    removes the one or two triangles on its edge (so T' >= target - 1),
    plus one of margin for a triangle the cleaning may drop. Measured over
    sweeps of targets on spheres, a torus, a box and an open hemisphere:
    always exact or one below (closed meshes have even counts). Edges with
    k > 2 triangles remove k per collapse; below 16 triangles a torus ended
    up to 3 below; the count stays above the target only if every remaining
    collapse would flip a triangle (not seen at these sizes).

    Deterministic (single-threaded C++, no RNG). Not thread-safe: the
    extension keeps its mesh in module globals, so run it in one thread per
    process. Raises PenumbraError if the mesh collapses to nothing.
    """
    positions = np.asarray(positions)
    faces = np.asarray(faces)
    float_dtype = positions.dtype if positions.dtype in (np.float32, np.float64) else np.float64
    target = target_count(faces.shape[0], fraction, triangles)
    if target >= faces.shape[0]:
        return positions.astype(float_dtype, copy=True), faces.astype(np.uint32, copy=True)

    fast_simplification = require("fast_simplification", "simplifying shadow-caster LODs")
    if progress is not None:
        progress(0.0)
    index_dtype = np.int32 if positions.shape[0] <= np.iinfo(np.int32).max else np.int64
    points, triangles_out = fast_simplification.simplify(
        np.ascontiguousarray(positions, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=index_dtype),
        target_count=target,
        agg=_AGGRESSIVENESS,
    )
    kept, _ = clean_triangles(triangles_out, points)
    points, kept = drop_unused_vertices(points, kept)
    if kept.shape[0] == 0:
        raise PenumbraError(
            f"simplifying {faces.shape[0]} triangles to {target} left no triangles; "
            "choose a larger lod"
        )
    if progress is not None:
        progress(1.0)
    return points.astype(float_dtype), kept


def target_count(count: int, fraction: float | None, triangles: int | None) -> int:
    """The triangle target for ``count`` input triangles (see :func:`simplify`)."""
    if (fraction is None) == (triangles is None):
        raise ValueError("give exactly one of fraction and triangles")
    if fraction is not None:
        if not (math.isfinite(fraction) and fraction > 0):
            raise ValueError(f"fraction must be a positive number, got {fraction}")
        return max(1, round(fraction * count))
    if isinstance(triangles, bool) or int(triangles) != triangles or triangles < 1:
        raise ValueError(f"triangles must be a positive integer, got {triangles}")
    return int(triangles)


@dataclasses.dataclass(frozen=True)
class HausdorffResult:
    """Distances between two surfaces A (the reference) and B, in metres.

    forward: max over A of the distance to B's surface.
    backward: max over B of the distance to A's surface.
    symmetric: max(forward, backward), the Hausdorff distance.
    diagonal: bounding-box diagonal of A's referenced vertices.
    spacing: sample spacing; every reported one-sided distance is at most
        ``spacing / sqrt(3)`` below the true one (see :func:`hausdorff`).
    """

    forward: float
    backward: float
    symmetric: float
    diagonal: float
    spacing: float

    @property
    def relative_forward(self) -> float:
        """forward / diagonal."""
        return self.forward / self.diagonal

    @property
    def relative_backward(self) -> float:
        """backward / diagonal."""
        return self.backward / self.diagonal

    @property
    def relative_symmetric(self) -> float:
        """symmetric / diagonal."""
        return self.symmetric / self.diagonal

    def as_dict(self) -> dict[str, float]:
        """Absolute (metres) and relative values, for pack metadata."""
        values = dataclasses.asdict(self)
        values["relative_forward"] = self.relative_forward
        values["relative_backward"] = self.relative_backward
        values["relative_symmetric"] = self.relative_symmetric
        return values


def hausdorff(
    positions_a: np.ndarray,
    faces_a: np.ndarray,
    positions_b: np.ndarray,
    faces_b: np.ndarray,
    *,
    samples: int = DEFAULT_SAMPLES,
) -> HausdorffResult:
    """Symmetric Hausdorff distance between two triangle meshes.

    positions_*: (N, 3) float, metres; faces_*: (T, 3) integer indices, at
    least one triangle each. A is the reference (the full-resolution caster):
    the relative values divide by its bounding-box diagonal.

    Sampling (why it is deterministic): MeshLab's own face sampling
    (``sampleface``) draws Monte-Carlo points from a process-wide RNG that has
    no seed parameter; the sequence starts the same in every process but
    advances with every call, so a result would depend on what ran before it
    (a second call in one process already differs). Its vertex sampling
    shuffles when ``samplenum`` is below the vertex count. So each mesh is
    sampled here, in numpy: every referenced vertex, plus a barycentric
    lattice on every face whose longest edge exceeds the spacing
    (``ceil(longest / spacing)`` steps per edge, so every lattice cell has
    edges <= spacing). ``spacing`` is the smallest value, found by a fixed
    bisection, that keeps the lattice within ``samples`` points per mesh
    (vertices not counted). The points go to pymeshlab as a point cloud with
    vertex sampling of all of them (``samplenum`` = point count: no shuffle,
    no RNG) and an exact float64 closest-point query against the other
    mesh's triangles. The same arrays therefore give the same bits in any
    process, in any order of calls.

    Accuracy: distance to a surface is 1-Lipschitz and every point of a face
    lies within ``cell edge / sqrt(3)`` of a lattice point, so each reported
    one-sided distance is at most ``spacing / sqrt(3)`` below the true one
    (and never above it). Faces smaller than the spacing are sampled at their
    corners only, so the spacing is at least the longest edge of the denser
    mesh unless ``samples`` is about twice its triangle count or more.
    """
    pymeshlab = require("pymeshlab", "measuring the LOD error (Hausdorff distance)")
    a = _MeshArrays.of(positions_a, faces_a, "a")
    b = _MeshArrays.of(positions_b, faces_b, "b")
    diagonal = a.diagonal()
    if diagonal <= 0:
        raise ValueError("mesh a has a zero-size bounding box; relative distances are undefined")

    samples_a, spacing_a = _surface_samples(a, samples)
    samples_b, spacing_b = _surface_samples(b, samples)
    mesh_set = pymeshlab.MeshSet()
    for vertices, faces in ((a.positions, a.faces), (b.positions, b.faces)):
        mesh_set.add_mesh(pymeshlab.Mesh(vertex_matrix=vertices, face_matrix=faces))
    # No distance can exceed the diagonal of everything together; MeshLab
    # ignores samples farther than maxdist, so stay well above it.
    reach = 2.0 * _diagonal(np.concatenate([a.positions, b.positions])) + 1.0
    forward = _one_sided(pymeshlab, mesh_set, samples_a, target_id=1, reach=reach)
    backward = _one_sided(pymeshlab, mesh_set, samples_b, target_id=0, reach=reach)
    return HausdorffResult(
        forward=forward,
        backward=backward,
        symmetric=max(forward, backward),
        diagonal=diagonal,
        spacing=max(spacing_a, spacing_b),
    )


@dataclasses.dataclass(frozen=True)
class _MeshArrays:
    """A mesh as pymeshlab wants it: (N, 3) float64 and (T, 3) int32."""

    positions: np.ndarray
    faces: np.ndarray

    @classmethod
    def of(cls, positions: np.ndarray, faces: np.ndarray, name: str) -> _MeshArrays:
        positions = np.ascontiguousarray(positions, dtype=np.float64)
        faces = np.asarray(faces)
        if positions.ndim != 2 or positions.shape[1] != 3:
            raise ValueError(f"positions_{name} must have shape (N, 3), got {positions.shape}")
        if faces.ndim != 2 or faces.shape[1] != 3 or faces.shape[0] == 0:
            raise ValueError(f"faces_{name} must have shape (T, 3) with T >= 1, got {faces.shape}")
        if not np.issubdtype(faces.dtype, np.integer):
            raise ValueError(f"faces_{name} must be an integer array, got dtype {faces.dtype}")
        if faces.min() < 0 or faces.max() >= positions.shape[0]:
            raise ValueError(f"faces_{name} indices must lie in [0, {positions.shape[0]})")
        return cls(positions, np.ascontiguousarray(faces, dtype=np.int32))

    def diagonal(self) -> float:
        return _diagonal(self.positions[np.unique(self.faces)])


def _diagonal(points: np.ndarray) -> float:
    """Bounding-box diagonal of (n, 3) points, metres."""
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def _one_sided(pymeshlab, mesh_set, points: np.ndarray, *, target_id: int, reach: float) -> float:
    """Max distance from (n, 3) float64 points to mesh ``target_id`` of ``mesh_set``."""
    mesh_set.add_mesh(pymeshlab.Mesh(vertex_matrix=points))
    sampled_id = mesh_set.current_mesh_id()
    result = mesh_set.get_hausdorff_distance(
        sampledmesh=sampled_id,
        targetmesh=target_id,
        samplevert=True,
        sampleedge=False,
        samplefauxedge=False,
        sampleface=False,
        # samplenum >= vertex count: MeshLab uses every vertex, in order,
        # instead of a random subset.
        samplenum=points.shape[0],
        maxdist=pymeshlab.PureValue(reach),
    )
    if result["n_samples"] != points.shape[0]:
        raise RuntimeError(
            f"pymeshlab measured {result['n_samples']} of {points.shape[0]} samples"
        )
    return float(result["max"])


def _lattice_weights(level: int) -> np.ndarray:
    """Barycentric weights (m, 3) float64 of a level-``level`` triangle lattice.

    All points ``(i, j, k) / level`` with ``i + j + k = level``, except the
    three corners (the mesh's vertices are sampled once, separately).
    """
    weights = [
        (i, j, level - i - j)
        for i in range(level + 1)
        for j in range(level + 1 - i)
        if max(i, j, level - i - j) < level
    ]
    return np.array(weights, dtype=np.float64).reshape(-1, 3) / level


def _lattice_levels(longest: np.ndarray, spacing: float) -> np.ndarray:
    """Steps per edge for each face so that lattice cells have edges <= spacing."""
    levels = np.ceil(longest / spacing)
    return np.clip(levels, 1, _MAX_LATTICE_LEVEL).astype(np.int64)


def _lattice_size(levels: np.ndarray) -> int:
    """Lattice points of faces with these levels, corners excluded."""
    return int(((levels + 1) * (levels + 2) // 2 - 3).sum())


def _choose_spacing(longest: np.ndarray, budget: int) -> float:
    """Smallest spacing (to bisection precision) whose lattice fits ``budget``.

    Fixed iteration count and plain float arithmetic: the same input gives
    the same spacing everywhere.
    """
    high = float(longest.max())  # every face at level 1: vertices only
    if high == 0.0:
        return 1.0  # every face is a single point: nothing to subdivide
    low = high / _MAX_LATTICE_LEVEL  # the finest spacing no face needs clipping for
    if _lattice_size(_lattice_levels(longest, low)) <= budget:
        return low
    for _ in range(40):
        middle = math.sqrt(low * high)
        if _lattice_size(_lattice_levels(longest, middle)) <= budget:
            high = middle
        else:
            low = middle
    return high


def _surface_samples(mesh: _MeshArrays, budget: int) -> tuple[np.ndarray, float]:
    """Deterministic surface samples of a mesh and their spacing.

    Returns ((n, 3) float64 points in metres, spacing in metres): every
    referenced vertex once, then the lattice points of each face, faces
    grouped by lattice level in ascending order.
    """
    corners = mesh.positions[mesh.faces]
    edges = corners[:, [1, 2, 0]] - corners
    longest = np.linalg.norm(edges, axis=2).max(axis=1)
    levels = _lattice_levels(longest, _choose_spacing(longest, max(0, int(budget))))
    # The longest lattice-cell edge actually achieved is what bounds the error.
    spacing = float((longest / levels).max())

    points = [mesh.positions[np.unique(mesh.faces)]]
    for level in np.unique(levels[levels > 1]):
        weights = _lattice_weights(int(level))
        points.append(np.einsum("mk,fkd->fmd", weights, corners[levels == level]).reshape(-1, 3))
    return np.concatenate(points), spacing
