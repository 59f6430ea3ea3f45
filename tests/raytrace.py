"""Ground truth for hard shadows: Embree ray casts from the position AOV to a point light.

Independent of the GL code: only the caster triangles (world space) and the
G-buffer positions are shared with the render.
"""

from __future__ import annotations

import numpy as np
import trimesh
from trimesh.ray.ray_pyembree import RayMeshIntersector


def caster_mesh(casters) -> trimesh.Trimesh:
    """All casters' triangles as one trimesh (world space, float64)."""
    verts, faces, base = [], [], 0
    for c in casters:
        p = np.asarray(c.positions, np.float64)
        verts.append(p)
        faces.append(np.asarray(c.triangles, np.int64) + base)
        base += len(p)
    return trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)


def _rays(position: np.ndarray, light, eps: float):
    """Origins (N, 3), unit directions (N, 3), distances (N,) and pixel indices of covered pixels."""
    covered = position[..., 3] > 0.5
    p = position[covered][:, :3].astype(np.float64)
    to_light = np.asarray(light, np.float64) - p
    dist = np.linalg.norm(to_light, axis=1)
    d = to_light / np.maximum(dist, 1e-30)[:, None]
    return p + d * eps, d, dist - eps, covered


def first_hit(position: np.ndarray, casters, light, eps: float) -> np.ndarray:
    """(H, W) float64: distance (metres) from each pixel's point to the first caster hit toward the light.

    position: (H, W, 4) float32 (xyz world, alpha 1 covered). The ray starts
    ``eps`` metres toward the light from the point (so the point's own surface
    does not count) and ends at the light; inf where nothing is hit and on
    background pixels.
    """
    origins, dirs, dist, covered = _rays(position, light, eps)
    out = np.full(position.shape[:2], np.inf)
    if not len(origins):
        return out
    inter = RayMeshIntersector(caster_mesh(casters))
    locations, ray_index, _ = inter.intersects_location(origins, dirs, multiple_hits=False)
    hit = np.full(len(origins), np.inf)
    if len(ray_index):
        t = np.einsum("ij,ij->i", locations - origins[ray_index], dirs[ray_index])
        ok = t < dist[ray_index]
        hit[ray_index[ok]] = t[ok] + eps
    out[covered] = hit
    return out


def visibility(position: np.ndarray, casters, light, eps: float) -> np.ndarray:
    """(H, W) float32: 1 where the segment from the pixel's point to the light is free, else 0.

    The ray starts ``eps`` metres toward the light (see :func:`first_hit`);
    background pixels are 1.
    """
    return np.where(np.isfinite(first_hit(position, casters, light, eps)), 0.0, 1.0).astype(np.float32)


def surface_counts(position: np.ndarray, casters, light, eps: float) -> np.ndarray:
    """(H, W) int: per pixel, the number of caster surfaces the z-fail stencil must count.

    For a closed caster: the triangles facing the light crossed by the segment
    point -> light (the entries into the caster); for an open caster: every
    triangle crossed. Background pixels are 0.
    """
    origins, dirs, dist, covered = _rays(position, light, eps)
    total = np.zeros(len(origins), np.int64)
    light = np.asarray(light, np.float64)
    for c in casters:
        mesh = caster_mesh([c])
        inter = RayMeshIntersector(mesh)
        locations, ray_index, tri = inter.intersects_location(origins, dirs, multiple_hits=True)
        if not len(ray_index):
            continue
        t = np.einsum("ij,ij->i", locations - origins[ray_index], dirs[ray_index])
        hit = t < dist[ray_index]
        if c.closed:
            v = mesh.vertices[mesh.faces[tri]]
            n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
            hit &= np.einsum("ij,ij->i", n, light - v[:, 0]) > 0
        np.add.at(total, ray_index[hit], 1)
    out = np.zeros(position.shape[:2], np.int64)
    out[covered] = total
    return out


def boundary(reference: np.ndarray, covered: np.ndarray | None = None) -> np.ndarray:
    """(H, W) bool: pixels within 1 px (8-neighbourhood) of a pixel where ``reference`` changes.

    A pixel "changes" when any 4-neighbour holds a different value (coverage
    edges count too when ``covered`` is given).
    """
    ref = np.asarray(reference, np.float64).copy()
    if covered is not None:
        ref = np.where(covered, ref, -1.0)
    change = np.zeros(ref.shape, bool)
    dv = ref[1:, :] != ref[:-1, :]
    dh = ref[:, 1:] != ref[:, :-1]
    change[1:, :] |= dv
    change[:-1, :] |= dv
    change[:, 1:] |= dh
    change[:, :-1] |= dh
    grown = change.copy()
    pad = np.pad(change, 1)
    h, w = ref.shape
    for di in (0, 1, 2):
        for dj in (0, 1, 2):
            grown |= pad[di : di + h, dj : dj + w]
    return grown


def compare_hard(visibility_render, visibility_ref, covered, ignore=None) -> dict:
    """Mismatch figures of a binary visibility against the reference, on covered pixels.

    ``ignore`` (H, W) bool, optional: pixels left out of the mismatch counts
    (e.g. those whose nearest occluder lies within the volumes' bias slab).
    Returns dict(mismatch_fraction: mismatched / covered, mismatches_far_from_boundary:
    count of mismatches more than 1 px from any pixel where the reference changes,
    mismatches, boundary_pixels: covered pixels within 1 px of a change, covered: count,
    ignored: covered pixels in ``ignore``, ignored_mismatches: mismatches among those).
    """
    covered = np.asarray(covered, bool)
    render = np.asarray(visibility_render) > 0.5
    ref = np.asarray(visibility_ref) > 0.5
    near = boundary(ref, covered)
    ignore = np.zeros(covered.shape, bool) if ignore is None else np.asarray(ignore, bool)
    differ = (render != ref) & covered
    wrong = differ & ~ignore
    n = int(covered.sum())
    return dict(
        mismatch_fraction=float(wrong.sum()) / max(n, 1),
        mismatches_far_from_boundary=int((wrong & ~near).sum()),
        mismatches=int(wrong.sum()),
        boundary_pixels=int((near & covered).sum()),
        covered=n,
        ignored=int((ignore & covered).sum()),
        ignored_mismatches=int((differ & ignore).sum()),
    )


def hard_shadow_figures(position: np.ndarray, visibility_render: np.ndarray, casters, light, bias: float):
    """Both hard-shadow comparisons used throughout the tests, as (by_bias, physical) figure dicts.

    by_bias: rays start ``bias`` toward the light (the shadow volumes' own
    convention). physical: rays start 1e-5 m off, and pixels whose nearest
    occluder lies within 2 × bias (where the bias decides) are left out.
    """
    covered = position[..., 3] > 0.5
    by_bias = compare_hard(visibility_render, visibility(position, casters, light, eps=bias), covered)
    hit = first_hit(position, casters, light, eps=1e-5)
    physical = compare_hard(visibility_render, np.where(np.isfinite(hit), 0.0, 1.0), covered,
                            ignore=hit < 2.0 * bias)
    return by_bias, physical
