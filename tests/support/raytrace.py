"""Ground truth for hard shadows: Embree ray casts from the position AOV to a point light.

Independent of the GL code: only the caster triangles (world space) and the
G-buffer positions are shared with the render.

``light`` is a position (3,) (a point or spot light, a sphere light's centre)
or a homogeneous point (4,): (position, 1), or (−direction, 0) for a
directional light, whose rays run along −direction without end
(:meth:`penumbra_core.records.Light.homogeneous`).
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


#: Length of the rays toward a directional light, metres (as good as endless for any test scene).
DIRECTIONAL_RAY_LENGTH = 1.0e6


def toward_light(light, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) vectors from the points ``p`` toward ``light`` (see the module doc) and (N,) their lengths
    to the light (:data:`DIRECTIONAL_RAY_LENGTH` for a directional light, whose vectors are unit)."""
    light = np.asarray(light, np.float64)
    if light.shape == (4,) and light[3] == 0.0:
        toward = light[:3] / np.linalg.norm(light[:3])
        return (np.broadcast_to(toward, p.shape).copy() * DIRECTIONAL_RAY_LENGTH,
                np.full(len(p), DIRECTIONAL_RAY_LENGTH))
    if light.shape == (4,):
        light = light[:3] / light[3]
    to_light = light - p
    return to_light, np.linalg.norm(to_light, axis=1)


def inside_outer_cone(position: np.ndarray, light) -> np.ndarray:
    """(H, W) bool: the covered pixels of the ``position`` AOV (H, W, 4) that ``light`` (a
    :class:`penumbra_core.records.Light`) can reach: for a spot those inside its outer cone (where its
    visibility is defined), for every other light all of them. float64."""
    covered = position[..., 3] > 0.5
    if not light.is_spot:
        return covered
    rays = position[..., :3].astype(np.float64) - np.asarray(light.position, np.float64)
    cos = rays @ np.asarray(light.normalized().direction) / np.maximum(np.linalg.norm(rays, axis=-1), 1e-12)
    return covered & (cos > np.cos(np.radians(light.outer_cone)))


def _rays(position: np.ndarray, light, eps: float):
    """Origins (N, 3), unit directions (N, 3), distances (N,) and pixel indices of covered pixels."""
    covered = position[..., 3] > 0.5
    p = position[covered][:, :3].astype(np.float64)
    to_light, dist = toward_light(light, p)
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
            hit &= np.einsum("ij,ij->i", n, toward_light(light, v[:, 0])[0]) > 0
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


# --- Area lights: Monte-Carlo visibility of a sphere light -------------------------------------------------------


def _embree_scene(casters):
    """An embreex scene of all casters' triangles (float32), for occlusion queries with a ray length."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    mesh = caster_mesh(casters)
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene=scene, vertices=np.asarray(mesh.vertices, np.float32),
                 indices=np.asarray(mesh.faces, np.int32))
    return scene


def stratified_cap_samples(samples: int, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    """(count, samples) u, v in [0, 1): one jittered sample per cell of a g x g grid (g^2 = samples)."""
    g = int(round(np.sqrt(samples)))
    if g * g != samples:
        raise ValueError(f"samples must be a perfect square, got {samples}")
    cell = np.arange(samples)
    i, j = (cell // g).astype(np.float32), (cell % g).astype(np.float32)
    u = (i[None, :] + rng.random((count, samples), dtype=np.float32)) / np.float32(g)
    v = (j[None, :] + rng.random((count, samples), dtype=np.float32)) / np.float32(g)
    return u, v


def area_light_visibility(position: np.ndarray, casters, center, radius: float, *, samples: int = 256,
                          eps: float = 1e-4, normal: np.ndarray | None = None, seed: int = 0,
                          chunk_rays: int = 1_000_000) -> np.ndarray:
    """(H, W) float32: the fraction of a sphere light that each pixel's point sees past the casters.

    The sphere (``center`` (3,) metres, ``radius`` > 0) seen from a point p at
    distance D subtends a cone of half-angle asin(radius / D); ``samples``
    directions (a perfect square, >= 256 for the tests) stratified uniformly
    in solid angle over that cone (cos(theta) = 1 - u (1 - cos(theta_max)),
    phi = 2 pi v, one jittered sample per cell of a g x g grid in (u, v),
    fixed ``seed``), each a ray from p + eps toward the sphere that ends where it
    meets the sphere; the result is the fraction no caster blocks (every
    direction of the cone carries the same radiance for a uniformly
    emitting sphere, so this is the light's visibility, without the
    receiver's cosine). Embree occlusion queries against the casters'
    triangles. Points inside the sphere and background pixels are 1.

    ``normal`` (H, W, >= 3), optional: the receivers' normals (the ``normal``
    AOV). Then directions below a point's tangent plane are left out and the
    result is the unblocked fraction of the part of the light above it: the
    receiver's own horizon is the lighting's cosine term, not a shadow, and
    the runtime's visibility (one factor times the lighting of the light's
    centre) does not contain it. Where no part of the light is above the
    tangent plane (a surface turned away from the whole light, which the
    lighting leaves dark whatever its visibility) the result is NaN, and
    :func:`soft_errors` leaves those pixels out.
    """
    covered = position[..., 3] > 0.5
    p = position[covered][:, :3].astype(np.float64)
    c = np.asarray(center, np.float64)
    w = c - p
    dist = np.linalg.norm(w, axis=1)
    w = w / np.maximum(dist, 1e-30)[:, None]
    sin_max = np.minimum(radius / np.maximum(dist, 1e-30), 1.0)

    def sphere_distance(cos_t, sin_t, s):
        # distance to the sphere's near surface along d: D cos - sqrt(r^2 - D^2 sin^2)
        dd = dist[s, None].astype(np.float32)
        return dd * cos_t - np.sqrt(np.maximum(np.float32(radius * radius) - dd * dd * sin_t * sin_t, 0.0))

    result = _cone_visibility(position, covered, p, w, sin_max, sphere_distance, casters, samples=samples,
                              eps=eps, normal=normal, seed=seed, chunk_rays=chunk_rays)
    result[covered] = np.where(dist <= radius * (1.0 + 1e-9), 1.0, result[covered])
    return result


def disc_light_visibility(position: np.ndarray, casters, direction, angular_radius: float, *,
                          samples: int = 256, eps: float = 1e-4, normal: np.ndarray | None = None,
                          seed: int = 0, chunk_rays: int = 1_000_000) -> np.ndarray:
    """(H, W) float32: the fraction of a directional light's disc that each pixel's point sees.

    The light travels along ``direction`` (3,) from a disc of half-angle
    ``angular_radius`` (radians, > 0) around −direction, the same from every
    point: the directions are stratified uniformly in solid angle over that
    cone exactly as in :func:`area_light_visibility`, each an endless ray
    (:data:`DIRECTIONAL_RAY_LENGTH`). ``normal`` as there (directions below
    the tangent plane left out, NaN where the whole disc is below it).
    """
    covered = position[..., 3] > 0.5
    p = position[covered][:, :3].astype(np.float64)
    toward = -np.asarray(direction, np.float64)
    w = np.broadcast_to(toward / np.linalg.norm(toward), p.shape)
    sin_max = np.full(len(p), np.sin(angular_radius))

    def endless(cos_t, sin_t, s):
        return np.full(cos_t.shape, DIRECTIONAL_RAY_LENGTH, np.float32)

    return _cone_visibility(position, covered, p, w, sin_max, endless, casters, samples=samples, eps=eps,
                            normal=normal, seed=seed, chunk_rays=chunk_rays)


def _cone_visibility(position, covered, p, w, sin_max, ray_length, casters, *, samples, eps, normal, seed,
                     chunk_rays) -> np.ndarray:
    """The unblocked fraction of the cones of axis ``w`` (N, 3) and half-angle asin(``sin_max``) (N,) at the
    points ``p`` (N, 3) of the ``covered`` pixels; ``ray_length(cos_t, sin_t, chunk)`` how far each sampled
    ray goes. Background pixels 1; ``normal`` as in :func:`area_light_visibility`."""
    out = np.ones(position.shape[:2], np.float32)
    if not len(p):
        return out
    nrm = None
    if normal is not None:
        nrm = np.asarray(normal)[covered][:, :3].astype(np.float64)
        nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-30)
    # an orthonormal frame (t1, t2, w) per point
    helper = np.where(np.abs(w[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    t1 = np.cross(helper, w)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(w, t1)
    cos_max = np.sqrt(np.maximum(1.0 - sin_max * sin_max, 0.0))
    scene = _embree_scene(casters)
    rng = np.random.default_rng(seed)
    result = np.ones(len(p), np.float64)
    per_chunk = max(1, chunk_rays // samples)
    f32 = np.float32
    p32, t1, t2, w = p.astype(f32), t1.astype(f32), t2.astype(f32), np.asarray(w).astype(f32)
    for start in range(0, len(p), per_chunk):
        s = slice(start, min(start + per_chunk, len(p)))
        n = s.stop - s.start
        u, v = stratified_cap_samples(samples, rng, n)
        cos_t = (1.0 - u * (1.0 - cos_max[s, None])).astype(f32)
        sin_t = np.sqrt(np.maximum(1.0 - cos_t * cos_t, 0.0))
        phi = (2.0 * np.pi * v).astype(f32)
        a, b = sin_t * np.cos(phi), sin_t * np.sin(phi)
        d = a[..., None] * t1[s, None, :]
        d += b[..., None] * t2[s, None, :]
        d += cos_t[..., None] * w[s, None, :]
        t_hit = ray_length(cos_t, sin_t, s)
        origins = p32[s, None, :] + d * f32(eps)
        length = np.maximum(t_hit - f32(eps), f32(1e-9))
        hit = scene.run(origins.reshape(-1, 3), d.reshape(-1, 3), dists=length.reshape(-1), query="OCCLUDED")
        blocked = (np.asarray(hit) != -1).reshape(n, samples)
        if nrm is None:
            result[s] = 1.0 - blocked.mean(axis=1)
        else:
            above = np.einsum("nsk,nk->ns", d, nrm[s].astype(f32)) > 0.0
            count = above.sum(axis=1)
            free = (above & ~blocked).sum(axis=1)
            result[s] = np.where(count > 0, free / np.maximum(count, 1), np.nan)
    out[covered] = result.astype(np.float32)
    return out


def dilate(mask: np.ndarray, pixels: int) -> np.ndarray:
    """(H, W) bool: ``mask`` grown by ``pixels`` (square neighbourhood)."""
    grown = np.asarray(mask, bool).copy()
    h, w = grown.shape
    for _ in range(int(pixels)):
        pad = np.pad(grown, 1)
        step = grown.copy()
        for di in (0, 1, 2):
            for dj in (0, 1, 2):
                step |= pad[di : di + h, dj : dj + w]
        grown = step
    return grown


def penumbra_region(reference: np.ndarray, covered: np.ndarray, *, low: float = 0.02, high: float = 0.98,
                    grow: int = 2) -> np.ndarray:
    """(H, W) bool: covered pixels whose reference visibility lies strictly in (low, high), grown by ``grow`` px."""
    ref = np.asarray(reference)
    core = covered & np.isfinite(ref) & (ref > low) & (ref < high)
    return dilate(core, grow) & covered


def soft_errors(visibility_render: np.ndarray, reference: np.ndarray, covered: np.ndarray,
                region: np.ndarray | None = None) -> dict:
    """MAE, RMSE and max error of a visibility against the reference, in the penumbra and on all covered pixels.

    ``region``: the penumbra pixels (default :func:`penumbra_region`).
    Pixels where the reference is NaN (facing away from the whole light) are left out.
    Returns dict(mae_penumbra, rmse_penumbra, max_penumbra, mae_all, rmse_all, penumbra_pixels, covered).
    """
    covered = np.asarray(covered, bool) & np.isfinite(reference)
    region = penumbra_region(reference, covered) if region is None else np.asarray(region, bool) & covered
    err = np.asarray(visibility_render, np.float64) - np.asarray(reference, np.float64)

    def stats(sel):
        e = err[sel]
        if not e.size:
            return 0.0, 0.0, 0.0
        return float(np.abs(e).mean()), float(np.sqrt((e * e).mean())), float(np.abs(e).max())

    mae_p, rmse_p, max_p = stats(region)
    mae_a, rmse_a, _ = stats(covered)
    return dict(mae_penumbra=mae_p, rmse_penumbra=rmse_p, max_penumbra=max_p, mae_all=mae_a, rmse_all=rmse_a,
                penumbra_pixels=int(region.sum()), covered=int(covered.sum()))


# --- Alpha-tested casters: rays that pass through cut-out points ------------------------------------------------


def bilinear_alpha(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(N,) float64 alpha of an (H, W, 4) uint8 image (top row first) at uvs (N, 2), as the runtime
    samples it for the alpha test: uploaded with row 0 at v = 1 (runtime/gpu_scene.py), level 0,
    bilinear between texel centres, repeat wrap."""
    from tests.support.surface_textures import bilinear

    alpha = image[::-1, :, 3:].astype(np.float64) / 255.0  # row j = GL texel row j (v up)
    return bilinear(alpha, np.asarray(uv, np.float64))[:, 0]


def alpha_tested_visibility(position: np.ndarray, casters, alpha_meshes, light, eps: float) -> np.ndarray:
    """(H, W) float64 1 lit / 0 shadowed toward ``light`` (see :func:`visibility`) where ``casters`` are
    opaque and each of ``alpha_meshes`` — (positions (V, 3), uvs (V, 2), triangles (T, 3), cut(uv (N, 2))
    -> (N,) bool) — lets a ray through at the points it cuts out: every hit (Embree, multiple hits) on
    an alpha mesh gets its uv from the hit's barycentrics, and only hits not cut out block the ray."""
    origins, dirs, dist, covered = _rays(position, light, eps)
    lit = np.ones(len(origins), bool)
    if len(origins):
        if len(casters):
            lit &= ~np.isfinite(first_hit(position, casters, light, eps)[covered])
        for positions, uvs, triangles, cut in alpha_meshes:
            mesh = trimesh.Trimesh(np.asarray(positions, np.float64), np.asarray(triangles, np.int64), process=False)
            locations, ray_index, tri_index = RayMeshIntersector(mesh).intersects_location(
                origins, dirs, multiple_hits=True)
            if not len(ray_index):
                continue
            t = np.einsum("ij,ij->i", locations - origins[ray_index], dirs[ray_index])
            corners = mesh.vertices[mesh.faces[tri_index]]
            bary = trimesh.triangles.points_to_barycentric(corners, locations)
            uv = np.einsum("nk,nkc->nc", bary, np.asarray(uvs, np.float64)[mesh.faces[tri_index]])
            opaque = (t > 0.0) & (t < dist[ray_index]) & ~cut(uv)
            lit[ray_index[opaque]] = False
    out = np.ones(position.shape[:2])
    out[covered] = lit.astype(np.float64)
    return out
