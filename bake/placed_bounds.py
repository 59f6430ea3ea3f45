"""World bounds of one object-space point set placed by many matrices, without placing every point.

An instance's automatic shadow center is the centre of the world bounds of its placed full caster
(docs/bake.md, "Instances"): the float32 points ``float32(points @ M[:3, :3].T + M[:3, 3])`` (the
product in float64, :func:`bake.render_mesh.transform_points`, as a world-space bake computes them),
their per-axis minimum and maximum. Placing all V points of every instance costs O(N · V).

:class:`PlacedBounds` gives the same float32 bounds from a few points per instance. Once per point set,
the points are sorted along a Morton (Z-order) curve and cut into blocks of :data:`BLOCK` consecutive
points, each with its float64 bounding box. For one matrix and one world axis (row r, offset t), a block's
points cannot exceed ``r·c + |r|·h + t`` (c, h: its box's centre and half extents), and the first point
of every block, placed, gives a value that the maximum reaches. Only the blocks whose bound reaches that
value (less a margin far above float64 rounding, :data:`MARGIN`) can hold the maximum (likewise the
minimum), and only their points are placed, with :func:`transform_points` itself. numpy's matrix
product gives a row the same bits whichever other rows share the array (the loader's placement and the
world-space bake rely on that too), and rounding to float32 is monotonic, so the float32 of the float64
extreme is the extreme of the float32 points: the result is the full placement's, bit for bit
(tests/test_instances.py checks it against placing every point). For the bench's 20k-triangle knot
(10k vertices) about 1,700 points per instance are placed.
"""

from __future__ import annotations

import numpy as np

from bake.render_mesh import transform_points

#: Points per block. Smaller blocks prune tighter and cost more bounds per instance.
BLOCK = 32
#: Margin of the pruning test, relative to the magnitude of the values compared (|r|·max|p| + |t|):
#: float64 placement errs by a few 1e-16 of it; this is 1e-9, so no block that may hold an extreme is dropped.
MARGIN = 1e-9


def _morton_order(points: np.ndarray) -> np.ndarray:
    """(V,) int64 order of ``points`` (V, 3) float64 along a Z-order curve of 2^10 cells per axis."""
    low, high = points.min(axis=0), points.max(axis=0)
    span = np.where(high > low, high - low, 1.0)
    cells = np.minimum(((points - low) / span * 1024.0).astype(np.int64), 1023)
    code = np.zeros(len(points), dtype=np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
    return np.argsort(code, kind="stable")


class PlacedBounds:
    """The float32 world bounds of ``points`` (V, 3), any dtype (read as float64), V ≥ 1, under any affine
    matrices, exactly as placing every point and taking its min and max would give them."""

    def __init__(self, points: np.ndarray):
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(points) == 0:
            raise ValueError("PlacedBounds needs at least one point")
        ordered = points[_morton_order(points)]
        blocks = -(-len(ordered) // BLOCK)
        padding = blocks * BLOCK - len(ordered)  # repeats of the last point: they change no bound
        ordered = np.concatenate([ordered, np.repeat(ordered[-1:], padding, axis=0)])
        self._blocks = ordered.reshape(blocks, BLOCK, 3)  # (B, BLOCK, 3)
        low, high = self._blocks.min(axis=1), self._blocks.max(axis=1)
        self._centre = (low + high) * 0.5  # (B, 3)
        self._half = (high - low) * 0.5  # (B, 3), ≥ 0
        self._representatives = np.ascontiguousarray(self._blocks[:, 0])  # (B, 3): one real point per block
        self._magnitude = float(np.abs(points).max())

    def bounds(self, matrices: np.ndarray) -> np.ndarray:
        """(N, 2, 3) float32: per matrix of ``matrices`` (N, 4, 4) float64 (affine), the min (row 0) and
        max (row 1) per world axis of ``float32(transform_points(matrix, points))``."""
        matrices = np.asarray(matrices, dtype=np.float64).reshape(-1, 4, 4)
        linear, offset = matrices[:, :3, :3], matrices[:, :3, 3]  # (N, 3, 3), (N, 3)
        reach = np.abs(linear)
        # (N, 3, B): each block's centre value and how far its box reaches from it, per world axis
        centre = linear @ self._centre.T + offset[:, :, None]
        spread = reach @ self._half.T
        slack = MARGIN * (reach.sum(axis=2) * self._magnitude + np.abs(offset))[:, :, None]  # (N, 3, 1)
        represented = linear @ self._representatives.T + offset[:, :, None]
        most = represented.max(axis=2, keepdims=True)  # (N, 3, 1): values some point reaches
        least = represented.min(axis=2, keepdims=True)
        candidates = ((centre + spread >= most - slack) | (centre - spread <= least + slack)).any(axis=1)  # (N, B)
        out = np.empty((len(matrices), 2, 3), dtype=np.float32)
        for n in range(len(matrices)):
            placed = transform_points(matrices[n], self._blocks[candidates[n]].reshape(-1, 3))
            by_axis = np.ascontiguousarray(placed.T)  # (3, K): numpy reduces along a contiguous axis fastest
            out[n, 0] = by_axis.min(axis=1)  # float64 → float32: rounding is monotonic
            out[n, 1] = by_axis.max(axis=1)
        return out
