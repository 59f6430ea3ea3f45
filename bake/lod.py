"""Reduced-LOD shadow casters and the error they introduce.

:func:`simplify` decimates a caster with fast-simplification (quadric error
metrics); :func:`hausdorff` measures how far the result moved from the
original: deterministic surface samples and an exact float64 closest-point
query compiled with numba (:mod:`bake.lod_distance`). Both are pure and
deterministic: the same arrays give the same bytes in every process,
because the numbers end up in a pack that must be byte-identical.
"""

from __future__ import annotations

import dataclasses
import functools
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
#: on top of the mesh's vertices (docs/bake.md gives the cost).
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

    Sampling (why it is deterministic): each mesh is sampled here, without
    randomness: every referenced vertex, plus a barycentric lattice on every
    face whose longest edge exceeds the spacing (``ceil(longest / spacing)``
    steps per edge, so every lattice cell has edges <= spacing). ``spacing``
    is the smallest value, found by a fixed bisection, that keeps the
    lattice within ``samples`` points per mesh (vertices not counted).
    (MeshLab's own samplers are not usable: its face sampling draws from a
    process-wide RNG without a seed, its vertex sampling shuffles below the
    vertex count.) A one-sided figure is the largest, over one mesh's
    samples, of the minimum over all the other mesh's triangles of one
    float64 point-triangle formula (:func:`bake.lod_distance.max_distance`:
    a grid and an upper-bound test only prune, exactly), so the same arrays
    give the same bits in any process, any order of calls and any thread
    count.

    Accuracy: distance to a surface is 1-Lipschitz and every point of a face
    lies within ``cell edge / sqrt(3)`` of a lattice point, so each reported
    one-sided distance is at most ``spacing / sqrt(3)`` below the true one
    (and never above it, beyond rounding). The rounding: each sample's
    distance is within 1e-15 * (largest coordinate magnitude) of the exact
    distance of the float64 sample to the float64 triangles (checked against
    rational arithmetic in tests/test_lod.py; measured <= 1e-17 m on the
    demo); MeshLab's ``get_hausdorff_distance`` on the same samples agrees
    to its float32 output (docs/bake.md). Faces smaller than the spacing are
    sampled at their corners only, so the spacing is at least the longest
    edge of the denser mesh unless ``samples`` is about twice its triangle
    count or more.
    """
    a = _MeshArrays.of(positions_a, faces_a, "a")
    b = _MeshArrays.of(positions_b, faces_b, "b")
    diagonal = a.diagonal()
    if diagonal <= 0:
        raise ValueError("mesh a has a zero-size bounding box; relative distances are undefined")

    samples_a, spacing_a = _surface_samples(a, samples)
    samples_b, spacing_b = _surface_samples(b, samples)
    forward = _distance_module().max_distance(samples_a, b.triangles)
    backward = _distance_module().max_distance(samples_b, a.triangles)
    return HausdorffResult(
        forward=forward,
        backward=backward,
        symmetric=max(forward, backward),
        diagonal=diagonal,
        spacing=max(spacing_a, spacing_b),
    )


@dataclasses.dataclass(frozen=True)
class _MeshArrays:
    """A checked mesh: (N, 3) float64 positions, (T, 3) int32 faces."""

    positions: np.ndarray
    faces: np.ndarray

    @classmethod
    def of(cls, positions: np.ndarray, faces: np.ndarray, name: str) -> _MeshArrays:
        positions = np.ascontiguousarray(positions, dtype=np.float64)
        faces = np.asarray(faces)
        if positions.ndim != 2 or positions.shape[1] != 3:
            raise ValueError(f"positions_{name} must have shape (N, 3), got {positions.shape}")
        if not np.isfinite(positions).all():
            raise ValueError(f"positions_{name} must be finite")
        if faces.ndim != 2 or faces.shape[1] != 3 or faces.shape[0] == 0:
            raise ValueError(f"faces_{name} must have shape (T, 3) with T >= 1, got {faces.shape}")
        if not np.issubdtype(faces.dtype, np.integer):
            raise ValueError(f"faces_{name} must be an integer array, got dtype {faces.dtype}")
        if faces.min() < 0 or faces.max() >= positions.shape[0]:
            raise ValueError(f"faces_{name} indices must lie in [0, {positions.shape[0]})")
        return cls(positions, np.ascontiguousarray(faces, dtype=np.int32))

    @functools.cached_property
    def triangles(self):
        """The mesh prepared for lattices and distance queries (:class:`bake.lod_distance.Triangles`)."""
        return _distance_module().prepare(self.positions, self.faces)

    def referenced(self) -> np.ndarray:
        """(V, 3) float64 positions of the vertices some face uses, in index order."""
        used = np.zeros(self.positions.shape[0], dtype=bool)
        used[self.faces.ravel()] = True
        return self.positions[used]

    def diagonal(self) -> float:
        return _diagonal(self.referenced())


def _distance_module():
    """:mod:`bake.lod_distance`, imported on first use (numba is an optional dependency)."""
    require("numba", "measuring the LOD error (Hausdorff distance)")
    from bake import lod_distance

    return lod_distance


def _diagonal(points: np.ndarray) -> float:
    """Bounding-box diagonal of (n, 3) points, metres."""
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def _lattice_levels(longest: np.ndarray, spacing: float) -> np.ndarray:
    """Steps per edge for each face so that lattice cells have edges <= spacing."""
    levels = np.ceil(longest / spacing)
    return np.clip(levels, 1, _MAX_LATTICE_LEVEL).astype(np.int64)


def _lattice_size(longest: np.ndarray, spacing: float) -> int:
    """Lattice points, corners excluded, of faces with these longest edges at this spacing."""
    return int(_distance_module().lattice_size(longest, spacing, _MAX_LATTICE_LEVEL))


def _choose_spacing(longest: np.ndarray, budget: int) -> float:
    """Smallest spacing (to bisection precision) whose lattice fits ``budget``.

    Fixed iteration count and plain float arithmetic: the same input gives
    the same spacing everywhere.
    """
    high = float(longest.max())  # every face at level 1: vertices only
    if high == 0.0:
        return 1.0  # every face is a single point: nothing to subdivide
    low = high / _MAX_LATTICE_LEVEL  # the finest spacing no face needs clipping for
    if _lattice_size(longest, low) <= budget:
        return low
    for _ in range(40):
        middle = math.sqrt(low * high)
        if _lattice_size(longest, middle) <= budget:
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
    triangles = mesh.triangles
    longest = triangles.longest
    levels = _lattice_levels(longest, _choose_spacing(longest, max(0, int(budget))))
    # The longest lattice-cell edge actually achieved is what bounds the error.
    spacing = float((longest / levels).max())

    vertices = mesh.referenced()
    # Faces grouped by level, ascending, each group in face order; level 1 has no lattice.
    order = np.argsort(levels, kind="stable")
    order = order[levels[order] > 1]
    sizes = (levels[order] + 1) * (levels[order] + 2) // 2 - 3
    offsets = np.concatenate([[0], np.cumsum(sizes)]) + vertices.shape[0]
    points = np.empty((int(offsets[-1]), 3), dtype=np.float64)
    points[: vertices.shape[0]] = vertices
    _distance_module().lattice_points(triangles.corners, levels, order, offsets, points)
    return points, spacing
