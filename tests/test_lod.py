"""LOD simplification (triangle budget, valid output) and the Hausdorff measurement."""

import json
import math
import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import trimesh

from bake import lod, lod_distance
from bake.adjacency import build_adjacency, validate_adjacency
from bake.lod import (
    TOLERANCE_MIN_TARGET,
    TRIANGLE_TOLERANCE,
    HausdorffResult,
    hausdorff,
    simplify,
)
from bake.mesh import edge_stats

REPO = Path(__file__).resolve().parents[1]


def _sphere(subdivisions):
    mesh = trimesh.creation.icosphere(subdivisions)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


SPHERE = _sphere(6)  # unit sphere, 81920 triangles, vertices on the sphere


def _displaced_sphere():
    positions, faces = _sphere(5)
    x, y = positions[:, :1], positions[:, 1:2]
    return positions * (1.0 + 0.1 * np.sin(5.0 * x) * np.cos(3.0 * y)), faces


DISPLACED = _displaced_sphere()


def assert_valid_mesh(positions, faces):
    assert faces.dtype == np.uint32 and faces.ndim == 2 and faces.shape[1] == 3
    assert len(faces) > 0 and faces.max() < len(positions)
    assert np.isfinite(positions).all()
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
    assert not repeated.any()
    assert len(np.unique(faces)) == len(positions)  # no unused vertices
    validate_adjacency(build_adjacency(faces), len(positions))


# ---------------------------------------------------------------- simplify


@pytest.mark.parametrize("mesh", [SPHERE, DISPLACED], ids=["sphere", "displaced"])
@pytest.mark.parametrize("fraction", [0.5, 0.1, 0.02])
def test_fraction_hits_target_within_tolerance(mesh, fraction):
    positions, faces = mesh
    target = max(1, round(fraction * len(faces)))
    lod_positions, lod_faces = simplify(positions, faces, fraction=fraction)
    assert target - TRIANGLE_TOLERANCE <= len(lod_faces) <= target
    assert_valid_mesh(lod_positions, lod_faces)


@pytest.mark.parametrize("target", [TOLERANCE_MIN_TARGET, 17, 99, 1000, 5001])
def test_triangle_count_hits_target_within_tolerance(target):
    positions, faces = DISPLACED
    lod_positions, lod_faces = simplify(positions, faces, triangles=target)
    assert target - TRIANGLE_TOLERANCE <= len(lod_faces) <= target
    assert_valid_mesh(lod_positions, lod_faces)


def _torus():
    mesh = trimesh.creation.torus(1.0, 0.3, major_sections=48, minor_sections=24)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


@pytest.mark.parametrize("mesh", [_sphere(4), _torus()], ids=["sphere", "torus"])
def test_tolerance_holds_over_a_sweep_of_targets(mesh):
    positions, faces = mesh
    targets = np.unique(np.geomspace(TOLERANCE_MIN_TARGET, len(faces) - 1, 40).astype(int))
    for target in targets:
        _, lod_faces = simplify(positions, faces, triangles=int(target))
        assert target - TRIANGLE_TOLERANCE <= len(lod_faces) <= target, target


def test_open_mesh_hits_target_within_tolerance():
    positions, faces = SPHERE
    half = faces[positions[faces].mean(axis=1)[:, 1] > 0.1]
    lod_positions, lod_faces = simplify(positions, half, triangles=3001)
    assert 3001 - TRIANGLE_TOLERANCE <= len(lod_faces) <= 3001
    assert_valid_mesh(lod_positions, lod_faces)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_keeps_float_dtype(dtype):
    positions, faces = _sphere(3)
    lod_positions, lod_faces = simplify(positions.astype(dtype), faces, fraction=0.25)
    assert lod_positions.dtype == dtype and lod_faces.dtype == np.uint32


@pytest.mark.parametrize(
    "kwargs", [{"fraction": 1.0}, {"fraction": 2.5}, {"triangles": 1280}, {"triangles": 10**6}]
)
def test_target_at_or_above_count_returns_input(kwargs):
    positions, faces = _sphere(3)  # 1280 triangles
    lod_positions, lod_faces = simplify(positions, faces, **kwargs)
    np.testing.assert_array_equal(lod_positions, positions)
    np.testing.assert_array_equal(lod_faces, faces)
    assert lod_faces.dtype == np.uint32
    assert lod_positions is not positions


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"fraction": 0.5, "triangles": 10}, {"fraction": 0.0}, {"fraction": -1.0},
     {"fraction": float("nan")}, {"triangles": 0}, {"triangles": 2.5}, {"triangles": True}],
)
def test_rejects_bad_targets(kwargs):
    positions, faces = _sphere(1)
    with pytest.raises(ValueError):
        simplify(positions, faces, **kwargs)


def test_deterministic_and_reports_progress():
    positions, faces = DISPLACED
    calls = []
    first = simplify(positions, faces, fraction=0.1, progress=calls.append)
    second = simplify(positions, faces, fraction=0.1)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a, b)
    assert calls == [0.0, 1.0]


def test_sphere_lod_stays_closed():
    lod_positions, lod_faces = simplify(*SPHERE, fraction=0.02)
    assert edge_stats(lod_faces) == (0, 0)


# --------------------------------------------------------------- hausdorff


def _sphere_deviation_bound(positions, faces):
    """Upper bound on the Hausdorff distance between a closed mesh and the unit sphere.

    Valid for a closed mesh around the origin: every ray from the origin meets
    it at a distance t from the origin between the nearest point of any
    triangle (trimesh's closest-point query) and the largest vertex norm
    (norms are convex, so a triangle's farthest point is a corner), and the
    sphere point on that ray is |1 - t| away; every mesh point p is
    |1 - |p|| from the sphere, which the same two extremes bound.
    """
    corners = positions[faces]
    nearest = trimesh.triangles.closest_point(corners, np.zeros((len(faces), 3)))
    r_min = np.linalg.norm(nearest, axis=1).min()
    r_max = np.linalg.norm(positions, axis=1).max()
    return max(1.0 - r_min, r_max - 1.0)


def _winding_number_of_origin(positions, faces):
    """Solid angle the mesh subtends at the origin over 4 pi (Van Oosterom & Strackee)."""
    a, b, c = (positions[faces[:, k]] for k in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    numerator = np.einsum("ij,ij->i", a, np.cross(b, c))
    denominator = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc
                   + np.einsum("ij,ij->i", b, c) * la + np.einsum("ij,ij->i", c, a) * lb)
    return 2.0 * np.arctan2(numerator, denominator).sum() / (4.0 * math.pi)


@pytest.mark.parametrize("fraction", [0.1, 0.02])
def test_sphere_lod_distance_is_bounded(fraction):
    positions, faces = SPHERE
    lod_positions, lod_faces = simplify(positions, faces, fraction=fraction)
    assert edge_stats(lod_faces) == (0, 0)
    assert _winding_number_of_origin(lod_positions, lod_faces) == pytest.approx(1.0)
    result = hausdorff(positions, faces, lod_positions, lod_faces, samples=50_000)

    # Upper bound: H(full, lod) <= H(full, sphere) + H(sphere, lod).
    full_bound = _sphere_deviation_bound(positions, faces)
    upper = full_bound + _sphere_deviation_bound(lod_positions, lod_faces)
    assert 0.0 <= result.symmetric <= upper + 1e-12
    assert upper < 0.05  # a few percent of the radius at 2 % of the triangles

    # Lower bound: a LOD vertex p is at least |1 - |p|| - H(full, sphere) from the full
    # mesh, and vertices are always sampled, so no sampling slack is needed.
    radial = np.abs(np.linalg.norm(lod_positions, axis=1) - 1.0)
    assert result.backward >= radial.max() - full_bound - 1e-12
    # Face centroids lie inside the sphere; they are sampled up to the spacing.
    centroids = np.linalg.norm(lod_positions[lod_faces].mean(axis=1), axis=1)
    assert result.backward + result.spacing / math.sqrt(3) >= (1.0 - centroids).max() - full_bound


def test_result_fields_are_consistent():
    positions, faces = DISPLACED
    lod_positions, lod_faces = simplify(positions, faces, fraction=0.05)
    result = hausdorff(positions, faces, lod_positions, lod_faces, samples=20_000)
    assert isinstance(result, HausdorffResult)
    assert result.forward >= 0 and result.backward >= 0
    assert result.symmetric == max(result.forward, result.backward)
    extent = positions.max(axis=0) - positions.min(axis=0)
    assert result.diagonal == pytest.approx(float(np.linalg.norm(extent)))
    values = result.as_dict()
    assert values["relative_symmetric"] == result.symmetric / result.diagonal
    json.dumps(values)  # plain floats, ready for metadata


def test_identical_meshes_are_zero():
    positions, faces = DISPLACED
    result = hausdorff(positions, faces, positions, faces, samples=20_000)
    # Zero up to the rounding of closest-point queries in float64.
    assert result.symmetric <= 1e-12 * result.diagonal


def test_parallel_squares_and_direction():
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    quad = np.array([[0, 1, 2], [0, 2, 3]])
    lifted = square + [0.0, 0.0, 0.25]
    result = hausdorff(square, quad, lifted, quad, samples=1000)
    assert result.forward == pytest.approx(0.25) and result.backward == pytest.approx(0.25)

    # B = A plus a triangle 0.5 above A's interior: B reaches farther from A than A from B.
    extra = np.array([[0.2, 0.2, 0.5], [0.8, 0.2, 0.5], [0.5, 0.8, 0.5]])
    positions_b = np.concatenate([square, extra])
    faces_b = np.concatenate([quad, [[4, 5, 6]]])
    result = hausdorff(square, quad, positions_b, faces_b, samples=1000)
    assert result.forward == pytest.approx(0.0, abs=1e-12)
    assert result.backward == pytest.approx(0.5)
    assert result.symmetric == result.backward


@pytest.mark.parametrize("samples", [0, 10, 100, 10_000])
def test_sampling_error_stays_within_the_stated_spacing(samples):
    # A is an equilateral triangle; B is three tiny triangles on A's corners. The
    # farthest point of A from B is A's centre, 1/sqrt(3) from the corners: only
    # face sampling can see it, and the stated bound must cover what it misses.
    side, tiny = 1.0, 1e-3
    corners = np.array([[0, 0, 0], [side, 0, 0], [side / 2, side * math.sqrt(3) / 2, 0]])
    offsets = np.array([[0, 0, 0], [tiny, 0, 0], [0, tiny, 0]])
    positions_b = (corners[:, None, :] + offsets[None]).reshape(-1, 3)
    faces_b = np.arange(9).reshape(3, 3)
    result = hausdorff(corners, [[0, 1, 2]], positions_b, faces_b, samples=samples)
    true_forward_low, true_forward_high = side / math.sqrt(3) - 2 * tiny, side / math.sqrt(3)
    assert result.forward <= true_forward_high + 1e-12
    assert result.forward + result.spacing / math.sqrt(3) >= true_forward_low
    if samples >= 10_000:
        assert result.forward >= true_forward_low - 0.01


def test_rejects_empty_meshes():
    positions, faces = _sphere(1)
    with pytest.raises(ValueError):
        hausdorff(positions, faces, positions, np.zeros((0, 3), dtype=np.int64))


_DETERMINISM_SCRIPT = """
import hashlib, json, sys
import numpy as np, pymeshlab, trimesh
from bake.lod import hausdorff, simplify
mesh = trimesh.creation.icosphere(4)
positions = mesh.vertices * (1.0 + 0.1 * np.sin(4.0 * mesh.vertices[:, :1]))
if sys.argv[1] == "disturb":
    # Advance MeshLab's process-wide RNG first: a result that depended on it would change.
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=positions, face_matrix=mesh.faces.astype(np.int32)))
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=positions * 1.01,
                               face_matrix=mesh.faces.astype(np.int32)))
    ms.get_hausdorff_distance(sampledmesh=1, targetmesh=0, sampleface=True, samplenum=5000)
lod_positions, lod_faces = simplify(positions, mesh.faces, fraction=0.1)
result = hausdorff(positions, mesh.faces, lod_positions, lod_faces, samples=20000)
digest = hashlib.sha256(lod_positions.tobytes() + lod_faces.tobytes()).hexdigest()
print(json.dumps({"lod": digest, "hausdorff": [v.hex() for v in result.as_dict().values()]}))
"""


def test_deterministic_across_processes():
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    outputs = [
        subprocess.run([sys.executable, "-c", _DETERMINISM_SCRIPT, mode], cwd=REPO,
                       env={**env, "NUMBA_NUM_THREADS": threads},
                       capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1]
        for mode, threads in (("plain", "1"), ("disturb", str(os.cpu_count() or 1)))
    ]
    assert outputs[0] == outputs[1]
    # And the same in this process, after everything else that ran here.
    mesh = trimesh.creation.icosphere(4)
    positions = mesh.vertices * (1.0 + 0.1 * np.sin(4.0 * mesh.vertices[:, :1]))
    lod_positions, lod_faces = simplify(positions, mesh.faces, fraction=0.1)
    result = hausdorff(positions, mesh.faces, lod_positions, lod_faces, samples=20000)
    assert json.loads(outputs[0])["hausdorff"] == [v.hex() for v in result.as_dict().values()]


# ------------------------------------------- the closest-point query (bake/lod_distance.py)


def _exact_segment_sq(p, a, b):
    u = [b[i] - a[i] for i in range(3)]
    w = [p[i] - a[i] for i in range(3)]
    uu = sum(x * x for x in u)
    t = Fraction(0) if uu == 0 else min(max(sum(w[i] * u[i] for i in range(3)) / uu, Fraction(0)), Fraction(1))
    return sum((w[i] - t * u[i]) ** 2 for i in range(3))


def _exact_triangle_sq(p, a, b, c):
    """Squared distance from p to triangle abc in rational arithmetic (exact).

    Not Ericson's region walk: the unconstrained minimiser over the plane
    (2x2 normal equations) if its barycentrics lie in the triangle, else the
    nearest of the three edges.
    """
    ab = [b[i] - a[i] for i in range(3)]
    ac = [c[i] - a[i] for i in range(3)]
    ap = [p[i] - a[i] for i in range(3)]
    m00, m01, m11 = (sum(x * y for x, y in zip(u, v)) for u, v in ((ab, ab), (ab, ac), (ac, ac)))
    r0, r1 = sum(x * y for x, y in zip(ab, ap)), sum(x * y for x, y in zip(ac, ap))
    det = m00 * m11 - m01 * m01
    if det != 0:
        v, w = (r0 * m11 - r1 * m01) / det, (m00 * r1 - m01 * r0) / det
        if v >= 0 and w >= 0 and v + w <= 1:
            return sum((ap[i] - v * ab[i] - w * ac[i]) ** 2 for i in range(3))
    return min(_exact_segment_sq(p, a, b), _exact_segment_sq(p, b, c), _exact_segment_sq(p, c, a))


def _exact_distance(point, positions, faces):
    """Distance from a float64 point to the float64 mesh, exact up to the final rounding to float."""
    p = [Fraction(float(x)) for x in point]
    corners = [[Fraction(float(x)) for x in row] for row in positions]
    return math.sqrt(float(min(_exact_triangle_sq(p, *(corners[k] for k in face)) for face in faces)))


def _query_mesh():
    """A small displaced sphere with a sliver, a zero-area and a single-point triangle added."""
    positions, faces = _sphere(1)
    positions = positions * (1.0 + 0.2 * np.sin(3.0 * positions[:, :1])) + [0.3, -1.2, 2.0]
    extra = np.array([[0.0, 0.0, 0.0], [2.0, 1e-7, 0.0], [1.0, 0.0, 1e-9],    # sliver
                      [0.0, 1.0, 0.0], [1.0, 2.0, 0.0], [2.0, 3.0, 0.0],      # collinear
                      [-1.0, -1.0, -1.0]])                                     # a point
    faces = np.concatenate([faces, len(positions) + np.array([[0, 1, 2], [3, 4, 5], [6, 6, 6]])])
    return np.concatenate([positions, extra]), faces


def _query_points(positions, faces, count, seed):
    """Points on, near and far from the mesh: vertices, edge midpoints, face points pushed off, far ones."""
    rng = np.random.default_rng(seed)
    corners = positions[faces]
    weights = rng.dirichlet([1.0, 1.0, 1.0], count)
    on_faces = np.einsum("fk,fkd->fd", weights, corners[rng.integers(0, len(faces), count)])
    return np.concatenate([
        positions,
        corners[:, :2].mean(axis=1),
        on_faces + rng.normal(scale=0.05, size=on_faces.shape),
        on_faces,
        rng.normal(scale=5.0, size=(count // 4, 3)),
    ])


def test_query_matches_exact_rational_arithmetic():
    positions, faces = _query_mesh()
    points = _query_points(positions, faces, 30, seed=5)
    ours = np.sqrt(lod_distance.distances_squared(points, lod_distance.prepare(positions, faces)))
    scale = max(np.abs(positions).max(), np.abs(points).max())
    for point, distance in zip(points, ours):
        exact = _exact_distance(point, positions, faces)
        # The stated per-sample accuracy (bake/lod.py): 1e-15 of the largest coordinate.
        assert abs(distance - exact) <= 1e-15 * scale, (point, distance, exact)


@pytest.mark.parametrize("seed", [1, 2])
def test_grid_gives_the_bits_of_brute_force(seed):
    # The grid only prunes: every distance is the minimum over all triangles of
    # the same formula, bit for bit, for points inside, near and outside the grid.
    positions, faces = DISPLACED
    lod_positions, lod_faces = simplify(positions, faces, fraction=0.05)
    for points_of, (target_positions, target_faces) in (
        ((positions, faces), (lod_positions, lod_faces)),
        ((lod_positions, lod_faces), (positions, faces)),
        ((positions, faces), _query_mesh()),
    ):
        points = _query_points(*points_of, 3000, seed)
        target = lod_distance.prepare(target_positions, target_faces)
        fast = lod_distance.distances_squared(points, target)
        brute = np.empty_like(fast)
        lod_distance.brute_nearest_squared(points, target.corners, brute)
        np.testing.assert_array_equal(fast, brute)


@pytest.mark.parametrize("seed", [1, 2])
def test_max_distance_is_the_max_of_every_distance(seed):
    # max_distance skips points that provably cannot raise the maximum; the
    # bits must be those of measuring every point.
    positions, faces = DISPLACED
    lod_positions, lod_faces = simplify(positions, faces, fraction=0.05)
    for points_of, target in (((positions, faces), (lod_positions, lod_faces)),
                              ((lod_positions, lod_faces), (positions, faces)),
                              ((positions, faces), _query_mesh())):
        mesh = lod_distance.prepare(*target)
        for points in (_query_points(*points_of, 20_000, seed),
                       lod._surface_samples(lod._MeshArrays.of(*points_of, "a"), 30_000)[0]):
            every = float(np.sqrt(lod_distance.distances_squared(points, mesh).max()))
            assert lod_distance.max_distance(points, mesh) == every
            assert lod_distance.max_distance(points[::-1], mesh) == every


def test_query_agrees_with_trimesh():
    positions, faces = _query_mesh()
    positions, faces = positions[: -7], faces[: -3]  # trimesh's formula wants triangles with area
    points = _query_points(positions, faces, 400, seed=9)
    corners = positions[faces]
    # Every point against every triangle with trimesh's closest point on a triangle.
    pairs_t, pairs_p = np.meshgrid(np.arange(len(faces)), np.arange(len(points)))
    nearest = trimesh.triangles.closest_point(corners[pairs_t.ravel()], points[pairs_p.ravel()])
    expected = np.linalg.norm(nearest - points[pairs_p.ravel()], axis=1).reshape(pairs_p.shape).min(axis=1)
    ours = np.sqrt(lod_distance.distances_squared(points, lod_distance.prepare(positions, faces)))
    np.testing.assert_allclose(ours, expected, rtol=1e-9, atol=1e-12)


def _reference_samples(positions, faces, budget):
    """lod._surface_samples rebuilt in plain numpy: vertices, then einsum over each level's weights."""
    mesh = lod._MeshArrays.of(positions, faces, "a")
    corners = mesh.positions[mesh.faces]
    longest = np.linalg.norm(corners[:, [1, 2, 0]] - corners, axis=2).max(axis=1)
    levels = lod._lattice_levels(longest, lod._choose_spacing(longest, budget))
    points = [mesh.positions[np.unique(mesh.faces)]]
    for level in np.unique(levels[levels > 1]):
        level = int(level)
        weights = np.array([(i, j, level - i - j) for i in range(level + 1) for j in range(level + 1 - i)
                            if max(i, j, level - i - j) < level], dtype=np.float64) / level
        points.append(np.einsum("mk,fkd->fmd", weights, corners[levels == level]).reshape(-1, 3))
    return np.concatenate(points), float((longest / levels).max())


@pytest.mark.parametrize("budget", [0, 1000, 50_000])
def test_samples_are_the_numpy_lattice(budget):
    for positions, faces in (DISPLACED, _torus(), _query_mesh()):
        points, spacing = lod._surface_samples(lod._MeshArrays.of(positions, faces, "a"), budget)
        expected, expected_spacing = _reference_samples(positions, faces, budget)
        assert spacing == expected_spacing
        np.testing.assert_array_equal(points, expected)


def _pymeshlab_max(points, positions, faces):
    """MeshLab's get_hausdorff_distance: max distance from every one of the points to the mesh."""
    pymeshlab = pytest.importorskip("pymeshlab")
    mesh_set = pymeshlab.MeshSet()
    mesh_set.add_mesh(pymeshlab.Mesh(vertex_matrix=np.asarray(positions, np.float64),
                                     face_matrix=np.asarray(faces, np.int32)))
    mesh_set.add_mesh(pymeshlab.Mesh(vertex_matrix=points))
    result = mesh_set.get_hausdorff_distance(
        sampledmesh=1, targetmesh=0, samplevert=True, sampleedge=False, samplefauxedge=False,
        sampleface=False, samplenum=len(points),  # every vertex, in order: no RNG
        maxdist=pymeshlab.PureValue(1e3))
    assert result["n_samples"] == len(points)
    return result["max"]


def _wavy_sheet():
    """An open curtain-like sheet, 24 x 48 quads, folded in z."""
    u, v = np.meshgrid(np.linspace(0.0, 1.6, 25), np.linspace(0.0, 2.4, 49), indexing="ij")
    positions = np.stack([u, v, 0.1 * np.sin(6.0 * u) * (1.0 + 0.2 * v)], axis=-1).reshape(-1, 3)
    index = np.arange(25 * 49).reshape(25, 49)
    quads = np.stack([index[:-1, :-1], index[1:, :-1], index[1:, 1:], index[:-1, 1:]], axis=-1).reshape(-1, 4)
    return positions, np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


def _box_pair():
    """A box and the same box with every face split into a 4 x 4 grid (the same surface)."""
    coarse = trimesh.creation.box([0.8, 0.6, 0.8])
    fine = coarse.subdivide().subdivide()
    return (np.asarray(fine.vertices), np.asarray(fine.faces)), (np.asarray(coarse.vertices),
                                                                 np.asarray(coarse.faces))


def _demo_like_pairs():
    pairs = {"box": _box_pair()}
    for name, full in (("displaced", DISPLACED), ("torus", _torus()), ("sheet", _wavy_sheet())):
        pairs[name] = (full, simplify(*full, fraction=0.1))
    return pairs


@pytest.mark.parametrize("name", ["displaced", "torus", "sheet", "box"])
def test_matches_pymeshlab_on_the_same_samples(name):
    # MeshLab measures the same samples with its own closest-point code and
    # reports the maximum rounded to float32; its float64 distances carry
    # their own rounding, up to ~1e-8 of the diagonal on exactly coplanar
    # surfaces (docs/bake.md). The stated tolerance: one float32 step
    # relative, plus 1e-8 of the diagonal.
    (positions, faces), (lod_positions, lod_faces) = _demo_like_pairs()[name]
    result = hausdorff(positions, faces, lod_positions, lod_faces, samples=50_000)
    samples_a, _ = lod._surface_samples(lod._MeshArrays.of(positions, faces, "a"), 50_000)
    samples_b, _ = lod._surface_samples(lod._MeshArrays.of(lod_positions, lod_faces, "b"), 50_000)
    for ours, points, target in ((result.forward, samples_a, (lod_positions, lod_faces)),
                                 (result.backward, samples_b, (positions, faces))):
        theirs = _pymeshlab_max(points, *target)
        assert abs(ours - theirs) <= 2.0**-23 * theirs + 1e-8 * result.diagonal, (ours, theirs)


def test_same_bits_on_one_thread_and_all():
    numba = pytest.importorskip("numba")
    positions, faces = DISPLACED
    lod_positions, lod_faces = simplify(positions, faces, fraction=0.05)
    points = _query_points(positions, faces, 20_000, seed=4)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = (hausdorff(positions, faces, lod_positions, lod_faces, samples=50_000),
               lod_distance.distances_squared(points, lod_distance.prepare(lod_positions, lod_faces)))
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        every = (hausdorff(positions, faces, lod_positions, lod_faces, samples=50_000),
                 lod_distance.distances_squared(points, lod_distance.prepare(lod_positions, lod_faces)))
    finally:
        numba.set_num_threads(threads)
    assert one[0] == every[0]
    np.testing.assert_array_equal(one[1], every[1])


def test_order_of_points_does_not_change_a_distance():
    positions, faces = DISPLACED
    lod_positions, lod_faces = simplify(positions, faces, fraction=0.05)
    points = _query_points(positions, faces, 5000, seed=6)
    permutation = np.random.default_rng(6).permutation(len(points))
    forward = lod_distance.distances_squared(points, lod_distance.prepare(lod_positions, lod_faces))
    shuffled = lod_distance.distances_squared(points[permutation], lod_distance.prepare(lod_positions, lod_faces))
    np.testing.assert_array_equal(forward[permutation], shuffled)


def test_rejects_non_finite_positions():
    positions, faces = _sphere(1)
    bad = positions.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError):
        hausdorff(bad, faces, positions, faces)
