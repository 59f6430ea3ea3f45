"""A reference for the environment's specular term on normal-mapped, self-occluding surfaces.

What horizon fading approximates, computed by ray casting: per pixel of one
object, the single-scattering specular lobe of the documented BRDF around the
pixel's *shading* normal (the normal map's), lit by the environment cube as
the runtime sees it at mip 0, with every direction that the object's own
surface blocks taken out:

    S(v) = ∫ L_env(l) f_ss(v, l) (n_s·l)⁺ V(x, l) dω_l,
    V = 0 where l points below the geometric surface (l·n_g ≤ 0) or the ray
        from x along l hits the object's own triangles (Embree), else 1.

The walls, floor and other objects do not count: the runtime's image-based
term sees the environment at infinity whatever stands around, and horizon
fading is about the surface that carries the normal map. The same estimate
with V = 1 (``unoccluded``) is what an exact split sum would give, so the two
separate the lobe's self-occlusion from the split sum's own error.

Estimator: multiple importance sampling (balance heuristic), K samples per
pixel of each of two strategies: Heitz's 2018 visible normals of the pixel's
lobe, and the environment's texels ∝ luminance (the probe's sun is far too
small for the lobe alone to find). The lobe and its albedo are those of
``F0·A + B``. Inputs are the G-buffer's position, normal, albedo and
material AOVs (shared with the render, as the hard-shadow references share the
position AOV); which object a pixel shows and its geometric normal come from a
primary ray cast of the render meshes, not from the render.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from trimesh.ray.ray_pyembree import RayMeshIntersector

from bake.ibl.ggx import tangent_frames
from tests.support.path_tracer import (Environment, MIN_PERCEPTUAL_ROUGHNESS, g2_correlated, ggx_d, sample_vndf,
                                       smith_lambda)


def _trimesh(meshes) -> tuple[trimesh.Trimesh, np.ndarray]:
    """All render meshes as one trimesh (world space) and each triangle's mesh index."""
    verts, faces, owner, base = [], [], [], 0
    for index, mesh in enumerate(meshes):
        p = np.asarray(mesh.positions, np.float64)
        f = np.asarray(mesh.indices, np.int64).reshape(-1, 3)
        verts.append(p)
        faces.append(f + base)
        owner.append(np.full(len(f), index))
        base += len(p)
    return trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False), np.concatenate(owner)


@dataclass
class SurfacePixels:
    """The pixels of one object in a frame (P of them), from the G-buffer and a primary ray cast.

    index (P,) flat pixel indices (top row first); position, shading_normal, geometric_normal, view
    (P, 3) float64 world (metres, unit vectors; both normals face the camera); base_color (P, 3)
    linear; metallic, roughness (P,) as the G-buffer stores them.
    """

    index: np.ndarray
    position: np.ndarray
    shading_normal: np.ndarray
    geometric_normal: np.ndarray
    view: np.ndarray
    base_color: np.ndarray
    metallic: np.ndarray
    roughness: np.ndarray


def object_pixels(meshes, object_name: str, eye, aovs: dict, *, stride: int = 1, tolerance: float = 1e-3):
    """:class:`SurfacePixels` of the mesh named ``object_name`` and that mesh as a trimesh.

    aovs: ``position`` (H, W, 4) float32, ``normal`` (H, W, ≥3), ``albedo`` (H, W, ≥3), ``material``
    (H, W, ≥2) float (metallic, roughness, 0..1), as :meth:`runtime.renderer.Renderer.aov` returns them. A pixel counts when the ray from ``eye`` to its
    G-buffer position first hits that mesh within ``tolerance`` metres of the position (so pixels on
    its silhouette, whose G-buffer point is ambiguous, are left out); every ``stride``-th one is kept.
    """
    everything, owner = _trimesh(meshes)
    target = [m.name for m in meshes].index(object_name)
    position = aovs["position"].reshape(-1, 4).astype(np.float64)
    covered = np.flatnonzero(position[:, 3] > 0.5)
    eye = np.asarray(eye, np.float64)
    to_point = position[covered, :3] - eye
    distance = np.linalg.norm(to_point, axis=1)
    directions = to_point / distance[:, None]
    locations, rays, triangles = RayMeshIntersector(everything).intersects_location(
        np.repeat(eye[None], len(covered), 0), directions, multiple_hits=False)
    hit_distance = np.einsum("ij,ij->i", locations - eye, directions[rays])
    keep = (owner[triangles] == target) & (np.abs(hit_distance - distance[rays]) < tolerance)
    rays, triangles = rays[keep][::stride], triangles[keep][::stride]
    index = covered[rays]
    view = -directions[rays]
    n_g = everything.face_normals[triangles]
    n_g *= np.where(np.einsum("ij,ij->i", n_g, view) < 0, -1.0, 1.0)[:, None]
    flat = {name: np.asarray(aovs[name]).reshape(-1, np.shape(aovs[name])[-1]) for name in ("normal", "albedo", "material")}
    normal = flat["normal"][index, :3].astype(np.float64)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    material = flat["material"][index].astype(np.float64)
    pixels = SurfacePixels(index=index, position=position[index, :3], shading_normal=normal,
                           geometric_normal=n_g, view=view,
                           base_color=flat["albedo"][index, :3].astype(np.float64),
                           metallic=material[:, 0], roughness=material[:, 1])
    mesh = meshes[target]
    own = trimesh.Trimesh(np.asarray(mesh.positions, np.float64), np.asarray(mesh.indices, np.int64).reshape(-1, 3),
                          process=False)
    return pixels, own


def specular_reference(pixels: SurfacePixels, own: trimesh.Trimesh, environment: Environment, *, samples: int = 256,
                       intensity: float = 1.0, offset: float = 1e-4, seed: int = 0):
    """S(v) per pixel, each (P, 3) linear radiance: ``{"occluded": with V, "horizon": with only the
    geometric horizon in V (l·n_g > 0), "unoccluded": V = 1, "error": the standard error of
    "occluded"}``.

    Pixels are grouped by their stored roughness (the G-buffer's 8 bits), one lobe per group.
    """
    rng = np.random.default_rng(seed)
    out = {name: np.zeros((len(pixels.index), 3)) for name in ("occluded", "horizon", "unoccluded", "error")}
    intersector = RayMeshIntersector(own)
    for roughness in np.unique(pixels.roughness):
        group = np.flatnonzero(pixels.roughness == roughness)
        alpha = float(np.clip(roughness, MIN_PERCEPTUAL_ROUGHNESS, 1.0)) ** 2
        n = pixels.shading_normal[group]
        tangent, bitangent = tangent_frames(n)
        to_tangent = np.stack([tangent, bitangent, n], axis=1)  # rows T, B, N
        v = np.einsum("pij,pj->pi", to_tangent, pixels.view[group])
        v[:, 2] = np.maximum(v[:, 2], 1e-4)
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        f0 = 0.04 * (1 - pixels.metallic[group, None]) + pixels.base_color[group] * pixels.metallic[group, None]
        n_g = pixels.geometric_normal[group]
        origins = pixels.position[group] + offset * n_g
        u = rng.random((len(group), samples, 5))
        h = sample_vndf(v, alpha, u[..., 0], u[..., 1])
        from_lobe = 2 * np.einsum("pk,pjk->pj", v, h)[..., None] * h - v[:, None]
        from_environment, _ = environment.sample(u[..., 2:5])
        total = np.zeros((3, len(group), samples, 3))  # unoccluded, horizon, occluded
        for l_tangent in (from_lobe, np.einsum("pij,pkj->pki", to_tangent, from_environment)):
            l_world = np.einsum("pji,pkj->pki", to_tangent, l_tangent)
            f_cos, pdf_lobe = _specular_lobe(v, l_tangent, f0, alpha)
            weight = f_cos * (intensity * environment.radiance(l_world)
                              / np.maximum(pdf_lobe + environment.pdf(l_world), 1e-30)[..., None])
            above = np.einsum("pj,pkj->pk", n_g, l_world) > 0
            free = above & (f_cos.max(axis=-1) > 0)
            rays = np.flatnonzero(free)
            blocked = intersector.intersects_any(np.repeat(origins, samples, axis=0)[rays],
                                                 l_world.reshape(-1, 3)[rays])
            free.reshape(-1)[rays[blocked]] = False
            total[0] += weight
            total[1] += weight * above[..., None]
            total[2] += weight * free[..., None]
        for name, estimate in zip(("unoccluded", "horizon", "occluded"), total):
            out[name][group] = estimate.mean(axis=1)
        out["error"][group] = total[2].std(axis=1) / np.sqrt(samples)
    return out


def _specular_lobe(v, l, f0, alpha):
    """f_ss(v, l)·(n·l)⁺ (P, K, 3) and the visible-normal pdf of l (P, K); tangent space, n = z.

    f_ss = D G₂ F / (4 n·v n·l), F = Schlick at v·h (docs/runtime.md); pdf = G₁(v) D / (4 n·v).
    """
    cos_v = v[:, 2:3]
    cos_l = l[..., 2]
    h = v[:, None] + l
    h /= np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-12)
    cos_h = np.clip(h[..., 2], 0, 1)
    v_dot_h = np.sum(v[:, None] * h, -1)
    valid = (cos_l > 0) & (v_dot_h > 0)
    d = ggx_d(cos_h, alpha)
    fresnel = f0[:, None] + (1 - f0[:, None]) * ((1 - np.clip(v_dot_h, 0, 1)) ** 5)[..., None]
    f_cos = np.where(valid, d * g2_correlated(cos_v, np.maximum(cos_l, 1e-9), alpha) / (4 * cos_v), 0.0)
    pdf = np.where(valid, d / ((1 + smith_lambda(cos_v, alpha)) * 4 * cos_v), 0.0)
    return f_cos[..., None] * fresnel, pdf


def horizon_fade(pixels: SurfacePixels) -> np.ndarray:
    """(P,) Filament's horizon fading, (clamp(1 + R·n_g, 0, 1))², R the mirror of v about n_s."""
    n, v = pixels.shading_normal, pixels.view
    mirror = 2 * np.einsum("ij,ij->i", n, v)[:, None] * n - v
    return np.clip(1 + np.einsum("ij,ij->i", mirror, pixels.geometric_normal), 0, 1) ** 2


def luminance(rgb: np.ndarray) -> np.ndarray:
    return rgb @ np.array([0.2126, 0.7152, 0.0722])


def relative_errors(estimate: np.ndarray, reference: np.ndarray) -> dict:
    """Mean relative error |Δ| / mean reference and bias Δ / mean reference (luminance)."""
    e, r = luminance(estimate), luminance(reference)
    scale = max(float(r.mean()), 1e-12)
    return {"mean": float(np.abs(e - r).mean() / scale), "bias": float((e - r).mean() / scale)}
