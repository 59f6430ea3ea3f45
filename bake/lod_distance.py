"""Compiled (numba) parts of the LOD-error measurement: surface lattices and exact point-to-mesh distances.

:func:`bake.lod.hausdorff` samples each mesh on a barycentric lattice
(:func:`lattice_size`, :func:`lattice_points`) and takes the largest distance
from those samples to the other mesh (:func:`max_distance`).

Distances: every point's squared distance is the minimum, over *all* the
mesh's triangles, of one fixed float64 formula (:func:`_point_triangle_sq`,
Ericson's closest-feature walk, *Real-Time Collision Detection* 5.1.5). A
uniform grid over the triangles only decides which triangles can be skipped,
with a margin that keeps every skipped triangle's computed distance at or
above the minimum, so the result does not depend on the grid, the thread
count or the order of the points: :func:`brute_nearest_squared` (every point
against every triangle) gives the same bits. :func:`max_distance` also skips
the points that provably cannot raise the maximum (:func:`_max_run`), and
gives the bits of measuring them all (tests/test_lod.py checks both).

Determinism: each point is computed alone, in a fixed order of operations,
with numba's default strict IEEE semantics (no ``fastmath``: no
reassociation, no FMA contraction); tasks of :data:`CHUNK` consecutive points
run on a pool of threads (the kernels release the GIL), each writing its own
slice or returning its own maximum, combined afterwards (a maximum does not
depend on order, and every value it can take is a fully measured point's).

Compilation is cached per machine (``cache=True``, into ``__pycache__``); a
fresh machine pays it once (docs/bake.md gives the figures). The functions
are few on purpose: numba's compile cost is mostly per function.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numba
import numpy as np
from numba import njit

#: Relative size of the pruning margin: a cell or triangle box is skipped only
#: when it is farther than the best distance so far plus ``MARGIN * scale``,
#: scale being the largest coordinate magnitude involved. Rounding moves a
#: computed distance by a few 1e-16 * scale, so a skipped triangle cannot have
#: a computed distance below the minimum.
MARGIN = 1e-9

#: Points per task (fixed: the tasks do not depend on the thread count).
CHUNK = 4096

# Grid sizing (:func:`_grid`): a cell's side is sqrt(_CELL_TRIANGLES * 2 * mean
# triangle area), at most this many cells and entries per triangle (and a
# fixed ceiling on the total). Measured on the demo casters: 1 to 3 are
# equally fast, and the results do not depend on it.
_CELL_TRIANGLES = 2.0
_MAX_CELLS_PER_TRIANGLE = 32
_MAX_CELLS = 1 << 22


class Triangles(NamedTuple):
    """A mesh prepared for sampling and distance queries (:func:`prepare`).

    corners: (T, 9) float64, metres, corners a, b, c of each face (reshape
        to (T, 3, 3) for ``positions[faces]``).
    boxes: (T, 6) float64 bounding box of each face, min then max.
    longest: (T,) float64 longest edge of each face, metres.
    area: total area, m².
    scale: largest |coordinate|, metres.
    """

    corners: np.ndarray
    boxes: np.ndarray
    longest: np.ndarray
    area: float
    scale: float


@njit(cache=True, error_model="numpy")
def _prepare(positions, faces):
    count = faces.shape[0]
    tri = np.empty((count, 9), np.float64)
    boxes = np.empty((count, 6), np.float64)
    longest = np.empty(count, np.float64)
    area = 0.0
    scale = 0.0
    for t in range(count):
        for corner in range(3):
            for d in range(3):
                tri[t, 3 * corner + d] = positions[faces[t, corner], d]
        for d in range(3):
            low = min(tri[t, d], tri[t, 3 + d], tri[t, 6 + d])
            high = max(tri[t, d], tri[t, 3 + d], tri[t, 6 + d])
            boxes[t, d] = low
            boxes[t, 3 + d] = high
            scale = max(scale, -low, high)
        edge = 0.0
        for e in range(3):  # |corner[(e + 1) % 3] - corner[e]|, summed x, y, z (numpy's norm)
            f = (e + 1) % 3
            dx = tri[t, 3 * f] - tri[t, 3 * e]
            dy = tri[t, 3 * f + 1] - tri[t, 3 * e + 1]
            dz = tri[t, 3 * f + 2] - tri[t, 3 * e + 2]
            edge = max(edge, math.sqrt(dx * dx + dy * dy + dz * dz))
        longest[t] = edge
        ux, uy, uz = tri[t, 3] - tri[t, 0], tri[t, 4] - tri[t, 1], tri[t, 5] - tri[t, 2]
        vx, vy, vz = tri[t, 6] - tri[t, 0], tri[t, 7] - tri[t, 1], tri[t, 8] - tri[t, 2]
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        area += 0.5 * math.sqrt(nx * nx + ny * ny + nz * nz)
    return tri, boxes, longest, area, scale


def prepare(positions: np.ndarray, faces: np.ndarray) -> Triangles:
    """:class:`Triangles` of a mesh: positions (N, 3) float, metres; faces (T, 3) integer indices in range."""
    return Triangles(*_prepare(np.ascontiguousarray(positions, dtype=np.float64),
                               np.ascontiguousarray(faces, dtype=np.int64)))


# --------------------------------------------------------------- the lattice


@njit(cache=True, error_model="numpy")
def lattice_size(longest, spacing, max_level):
    """Lattice points, corners excluded, of faces with these longest edges at this spacing.

    A face gets ``clip(ceil(longest / spacing), 1, max_level)`` steps per edge
    (:func:`bake.lod._lattice_levels`, the same float operations) and
    ``(level + 1)(level + 2) / 2 - 3`` points.
    """
    total = 0
    for t in range(longest.shape[0]):
        steps = int(min(max(math.ceil(longest[t] / spacing), 1.0), float(max_level)))
        total += (steps + 1) * (steps + 2) // 2 - 3
    return total


@njit(cache=True, error_model="numpy")
def lattice_points(corners, levels, order, offsets, out):
    """Write the lattice points of faces ``order`` into ``out`` (float64, metres).

    corners (T, 9) float64 (:class:`Triangles`); levels (T,) int64 steps per
    edge; face ``order[n]`` fills rows ``offsets[n]:offsets[n + 1]`` with
    the points ``(i / level) a + (j / level) b + (k / level) c``,
    i + j + k = level, i outer, j inner, the three corners left out, each
    sum taken left to right: the same numbers, in the same order, as numpy's
    ``einsum("mk,fkd->fmd", weights, corners)`` with those weights
    (tests/test_lod.py compares the bits).
    """
    for n in range(order.shape[0]):
        f = order[n]
        level = levels[f]
        row = offsets[n]
        for i in range(level + 1):
            for j in range(level + 1 - i):
                k = level - i - j
                if max(i, j, k) >= level:
                    continue
                w0 = i / level
                w1 = j / level
                w2 = k / level
                for d in range(3):
                    out[row, d] = w0 * corners[f, d] + w1 * corners[f, 3 + d] + w2 * corners[f, 6 + d]
                row += 1


# ----------------------------------------------------------------- distances


@njit(cache=True, error_model="numpy")
def _segment_sq(px, py, pz, ax, ay, az, ux, uy, uz):
    """Squared distance from p to the segment a .. a + u.

    Beyond an end: to that end. Beside the segment: |(p - a) x u|² / |u|²,
    which keeps its relative accuracy for points close to the line.
    """
    wx, wy, wz = px - ax, py - ay, pz - az
    uu = ux * ux + uy * uy + uz * uz
    wu = wx * ux + wy * uy + wz * uz
    if not uu > 0.0 or wu <= 0.0:
        return wx * wx + wy * wy + wz * wz
    if wu >= uu:
        ex, ey, ez = wx - ux, wy - uy, wz - uz
        return ex * ex + ey * ey + ez * ez
    cx = wy * uz - wz * uy
    cy = wz * ux - wx * uz
    cz = wx * uy - wy * ux
    return (cx * cx + cy * cy + cz * cz) / uu


@njit(cache=True, error_model="numpy")
def _point_triangle_sq(px, py, pz, tri, k):
    """Squared distance (m²) from p to triangle ``tri[k]`` ((T, 9) float64: corners a, b, c).

    Ericson's Voronoi-region walk picks the closest feature (corner, edge or
    face); the distance is then measured in the form that keeps its relative
    accuracy for points close to the feature: to a corner |p - corner|², to
    an edge :func:`_segment_sq`, to the face ((p - a) . n)² / |n|² with
    n = ab x ac. A triangle without area (collinear or coincident corners),
    where the walk can reach the face case, is measured as its three edges.
    """
    ax, ay, az = tri[k, 0], tri[k, 1], tri[k, 2]
    bx, by, bz = tri[k, 3], tri[k, 4], tri[k, 5]
    cx, cy, cz = tri[k, 6], tri[k, 7], tri[k, 8]
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return apx * apx + apy * apy + apz * apz
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bpx * bpx + bpy * bpy + bpz * bpz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        return _segment_sq(px, py, pz, ax, ay, az, abx, aby, abz)
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cpx * cpx + cpy * cpy + cpz * cpz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        return _segment_sq(px, py, pz, ax, ay, az, acx, acy, acz)
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        return _segment_sq(px, py, pz, bx, by, bz, cx - bx, cy - by, cz - bz)
    nx = aby * acz - abz * acy
    ny = abz * acx - abx * acz
    nz = abx * acy - aby * acx
    nn = nx * nx + ny * ny + nz * nz
    if not (va + vb + vc > 0.0 and nn > 0.0):  # no area: the closest point is on an edge
        return min(_segment_sq(px, py, pz, ax, ay, az, abx, aby, abz),
                   _segment_sq(px, py, pz, bx, by, bz, cx - bx, cy - by, cz - bz),
                   _segment_sq(px, py, pz, ax, ay, az, acx, acy, acz))
    h = apx * nx + apy * ny + apz * nz
    return h * h / nn


@njit(cache=True, error_model="numpy")
def _build_grid(boxes, origin, cell, dims, pad, budget):
    """CSR lists of the triangles whose padded bounding box meets each cell.

    boxes (T, 6) float64 (min, max); origin (3,) the grid's low corner; cell
    its side (m); dims (3,) int64 cells per axis; pad (m) widens every box so
    that rounding in the cell index cannot leave a triangle out of a cell it
    touches. Returns (start (C+1,) int64, items (K,) int32): cell (i, j, k),
    flat index (i * dims[1] + j) * dims[2] + k, holds
    items[start[c]:start[c+1]], in ascending triangle order; or two empty
    arrays if K would exceed ``budget``.
    """
    count = boxes.shape[0]
    span = np.empty((count, 6), np.int64)  # first and last cell per axis
    total = 0
    for t in range(count):
        entries = 1
        for d in range(3):
            span[t, d] = min(max(int(math.floor((boxes[t, d] - pad - origin[d]) / cell)), 0), dims[d] - 1)
            span[t, 3 + d] = min(max(int(math.floor((boxes[t, 3 + d] + pad - origin[d]) / cell)), 0),
                                 dims[d] - 1)
            entries *= span[t, 3 + d] - span[t, d] + 1
        total += entries
    if total > budget:
        return np.zeros(0, np.int64), np.zeros(0, np.int32)
    cells = dims[0] * dims[1] * dims[2]
    start = np.zeros(cells + 1, np.int64)
    items = np.empty(total, np.int32)
    for place in range(2):  # 0: count per cell, 1: place (advancing start[c])
        for t in range(count):
            for i in range(span[t, 0], span[t, 3] + 1):
                for j in range(span[t, 1], span[t, 4] + 1):
                    for k in range(span[t, 2], span[t, 5] + 1):
                        c = (i * dims[1] + j) * dims[2] + k
                        if place == 0:
                            start[c + 1] += 1
                        else:
                            items[start[c]] = t
                            start[c] += 1
        if place == 0:
            for c in range(cells):
                start[c + 1] += start[c]
    for c in range(cells, 0, -1):  # placing moved each start[c] to start[c + 1]: shift back
        start[c] = start[c - 1]
    start[0] = 0
    return start, items


@njit(cache=True, error_model="numpy")
def _nearest(px, py, pz, tri, boxes, origin, cell, dims, start, items, margin, best, arg):
    """(min over all triangles of the squared distance from p, a triangle that attains it).

    ``best`` and ``arg`` start the search: the squared distance to triangle
    ``arg`` (np.inf and -1 for none). Cells are visited in shells of growing
    Chebyshev radius around p's (clamped) cell (shell 0: that cell),
    skipping any cell or triangle box farther than sqrt(best) + margin; the
    walk stops when every cell outside the visited block is that far. Cost:
    a few box tests and a few triangles for a point near the surface; a
    point far from the mesh walks ~(distance / cell)³ cells.
    """
    nx, ny, nz = dims[0], dims[1], dims[2]
    reach = math.sqrt(best) + margin
    reach_sq = reach * reach
    ci = min(max(int(math.floor((px - origin[0]) / cell)), 0), nx - 1)
    cj = min(max(int(math.floor((py - origin[1]) / cell)), 0), ny - 1)
    ck = min(max(int(math.floor((pz - origin[2]) / cell)), 0), nz - 1)
    radius = 0
    while True:
        for a in range(max(ci - radius, 0), min(ci + radius, nx - 1) + 1):
            gx = max(origin[0] + a * cell - px, 0.0, px - (origin[0] + (a + 1) * cell))
            if gx * gx > reach_sq:
                continue
            rim_a = a == ci - radius or a == ci + radius
            for b in range(max(cj - radius, 0), min(cj + radius, ny - 1) + 1):
                gy = max(origin[1] + b * cell - py, 0.0, py - (origin[1] + (b + 1) * cell))
                if gx * gx + gy * gy > reach_sq:
                    continue
                # inside the shell's rim in x and y: only its two z faces are new
                step = 1 if rim_a or b == cj - radius or b == cj + radius else 2 * radius
                for c in range(ck - radius, ck + radius + 1, step):
                    if c < 0 or c >= nz:
                        continue
                    gz = max(origin[2] + c * cell - pz, 0.0, pz - (origin[2] + (c + 1) * cell))
                    if gx * gx + gy * gy + gz * gz > reach_sq:
                        continue
                    index = (a * ny + b) * nz + c
                    for n in range(start[index], start[index + 1]):
                        t = items[n]
                        hx = max(boxes[t, 0] - px, 0.0, px - boxes[t, 3])
                        hy = max(boxes[t, 1] - py, 0.0, py - boxes[t, 4])
                        hz = max(boxes[t, 2] - pz, 0.0, pz - boxes[t, 5])
                        if t == arg or hx * hx + hy * hy + hz * hz > reach_sq:
                            continue
                        d = _point_triangle_sq(px, py, pz, tri, t)
                        if d < best:
                            best = d
                            arg = t
                            reach = math.sqrt(best) + margin
                            reach_sq = reach * reach
        # Distance from p to the nearest grid cell outside the visited block.
        outside = np.inf
        if ci - radius > 0:
            outside = min(outside, px - (origin[0] + (ci - radius) * cell))
        if ci + radius < nx - 1:
            outside = min(outside, origin[0] + (ci + radius + 1) * cell - px)
        if cj - radius > 0:
            outside = min(outside, py - (origin[1] + (cj - radius) * cell))
        if cj + radius < ny - 1:
            outside = min(outside, origin[1] + (cj + radius + 1) * cell - py)
        if ck - radius > 0:
            outside = min(outside, pz - (origin[2] + (ck - radius) * cell))
        if ck + radius < nz - 1:
            outside = min(outside, origin[2] + (ck + radius + 1) * cell - pz)
        if outside > reach:
            return best, arg
        radius += 1


@njit(cache=True, nogil=True, error_model="numpy")
def _nearest_run(points, first, last, tri, boxes, origin, cell, dims, start, items, margin, out):
    """out[i] = min over all triangles of the squared distance from points[i], for i in [first, last).

    The triangle nearest to the previous point starts each search
    (neighbouring samples usually share it).
    """
    arg = -1
    for i in range(first, last):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        best = np.inf if arg < 0 else _point_triangle_sq(px, py, pz, tri, arg)
        out[i], arg = _nearest(px, py, pz, tri, boxes, origin, cell, dims, start, items, margin, best, arg)


@njit(cache=True, nogil=True, error_model="numpy")
def _max_run(points, first, last, tri, boxes, origin, cell, dims, start, items, margin, floor):
    """max(floor, the largest squared distance to the mesh of points[first:last]), m².

    Exact without measuring every point: the squared distance to any one
    triangle bounds a point's (a minimum over all triangles of the same
    numbers) from above, so a point whose distance to the triangle nearest
    the previous measured point is at most the running maximum cannot raise
    it, and is skipped. Every value the maximum takes is a fully measured
    point's, so the result is the bits :func:`_nearest_run` would give.
    """
    top = floor
    arg = -1
    for i in range(first, last):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        best = np.inf
        if arg >= 0:
            best = _point_triangle_sq(px, py, pz, tri, arg)
            if best <= top:
                continue
        best, arg = _nearest(px, py, pz, tri, boxes, origin, cell, dims, start, items, margin, best, arg)
        top = max(top, best)
    return top


@njit(cache=True, error_model="numpy")
def brute_nearest_squared(points, tri, out):
    """out[i] = min over every triangle of the squared distance from points[i] (the unpruned reference, tests)."""
    for i in range(points.shape[0]):
        best = np.inf
        for t in range(tri.shape[0]):
            d = _point_triangle_sq(points[i, 0], points[i, 1], points[i, 2], tri, t)
            if d < best:
                best = d
        out[i] = best


def _grid(mesh: Triangles, pad: float):
    """The grid over a mesh's triangles: (low corner (3,), cell side (m), cells per axis (3,) int64, start, items).

    The side is sqrt(_CELL_TRIANGLES * 2 * mean triangle area) (a few
    triangles per occupied cell), grown by 1.25x until the grid has at most
    ``_MAX_CELLS_PER_TRIANGLE * T + 4096`` cells (and ``_MAX_CELLS``) and as
    many (cell, triangle) entries; start and items as :func:`_build_grid`.
    """
    count = mesh.boxes.shape[0]
    low = mesh.boxes[:, :3].min(axis=0)
    extent = mesh.boxes[:, 3:].max(axis=0) - low
    biggest = float(extent.max())
    cell = math.sqrt(_CELL_TRIANGLES * 2.0 * mesh.area / count)
    if not cell > biggest * 1e-6:  # (nearly) no area: size by the extent
        cell = biggest if biggest > 0.0 else 1.0
    budget = min(_MAX_CELLS, _MAX_CELLS_PER_TRIANGLE * count + 4096)
    while True:
        dims = np.floor(extent / cell).astype(np.int64) + 1
        if np.prod(dims.astype(np.float64)) <= budget:
            start, items = _build_grid(mesh.boxes, low, cell, dims, pad, budget)
            if start.shape[0] > 0:
                return low, cell, dims, start, items
        cell *= 1.25


def _query(points: np.ndarray, mesh: Triangles):
    """Points as float64 and the grid arguments shared by the kernels: (points, args)."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    margin = MARGIN * max(mesh.scale, float(np.abs(points).max()), 1e-300)
    low, cell, dims, start, items = _grid(mesh, margin)
    return points, (mesh.corners, mesh.boxes, low, cell, dims, start, items, margin)


def _run_tasks(count: int, task) -> list:
    """``task(first, last)`` over [0, count) in ``CHUNK`` pieces on ``numba.get_num_threads()`` threads.

    Returns the results in task order; re-raises a task's exception.
    """
    tasks = [(first, min(count, first + CHUNK)) for first in range(0, count, CHUNK)]
    threads = min(numba.get_num_threads(), len(tasks))
    if threads <= 1:
        return [task(*bounds) for bounds in tasks]
    with ThreadPoolExecutor(max_workers=threads) as pool:
        return list(pool.map(lambda bounds: task(*bounds), tasks))


def distances_squared(points: np.ndarray, mesh: Triangles) -> np.ndarray:
    """(n,) float64 squared distance (m²) from each of (n, 3) finite points (metres) to the mesh.

    Runs on ``numba.get_num_threads()`` threads (``NUMBA_NUM_THREADS``,
    ``numba.set_num_threads``); the bits do not depend on it.
    """
    out = np.empty(len(points), np.float64)
    if len(points) == 0:
        return out
    points, args = _query(points, mesh)
    _run_tasks(len(points), lambda first, last: _nearest_run(points, first, last, *args, out))
    return out


#: :func:`max_distance` first measures every SEED_STRIDE-th point, so that every
#: task starts from a maximum close to the final one and skips most points.
SEED_STRIDE = 64


def max_distance(points: np.ndarray, mesh: Triangles) -> float:
    """Largest distance (metres) from any of (n, 3) finite points to the mesh; 0.0 for no points.

    The same bits as ``sqrt(distances_squared(points, mesh).max())`` (tests/test_lod.py),
    without measuring the points that provably cannot raise the maximum (:func:`_max_run`).
    """
    if len(points) == 0:
        return 0.0
    points, args = _query(points, mesh)
    seeds = np.ascontiguousarray(points[::SEED_STRIDE])
    floor = _max_run(seeds, 0, len(seeds), *args, 0.0)
    tops = _run_tasks(len(points), lambda first, last: _max_run(points, first, last, *args, floor))
    return float(np.sqrt(max(tops)))
