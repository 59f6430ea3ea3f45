"""Alpha: MASK cut-outs in the G-buffer and in the map / pcss / izb shadows, BLEND's dithered coverage.

References: the G-buffer's hole is checked against the alpha test evaluated at
each pixel's uv by intersecting the eye ray with the quad's plane (analytic),
the shadows against Embree rays that pass through the cut-out points
(tests/support/raytrace.py ``alpha_tested_visibility``), with the alpha looked
up as the runtime samples it (level 0, bilinear, repeat: ``bilinear_alpha``).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from runtime.scene import Caster, Light, Material, RenderMesh, View
from tests.support import raytrace
from tests.support import sv_scenes as S

SIZE = (192, 128)
QUAD_Y = 1.0
HALF = 0.8  # the quad spans x, z in [-HALF, HALF] at y = QUAD_Y, uv = ((x + HALF), (z + HALF)) / (2 HALF)
CUTOFF = 0.5
EYE = (1.2, 3.4, 3.0)


def checker(cells: int = 8, texels: int = 2) -> np.ndarray:
    """(H, W, 4) uint8: white, alpha 255 / 0 in a checkerboard of ``cells`` × ``cells`` (each
    ``texels`` texels wide), and a round hole (alpha 0) in the middle."""
    n = cells * texels
    j, i = np.mgrid[0:n, 0:n]
    alpha = np.where(((i // texels) + (j // texels)) % 2 == 0, 255, 0)
    r = np.hypot(i + 0.5 - n / 2, j + 0.5 - n / 2)
    alpha = np.where(r < n / 5, 0, np.where(r < n / 3.2, 255, alpha))
    image = np.full((n, n, 4), 255, np.uint8)
    image[..., 3] = alpha
    return image


def quad_mesh(material: str = "cutout") -> RenderMesh:
    """Two triangles facing +Y, split into 4 × 4 cells (uvs linear in x, z)."""
    k = 5
    s = np.linspace(-HALF, HALF, k)
    x, z = np.meshgrid(s, s)
    pos = np.stack([x.ravel(), np.full(k * k, QUAD_Y), z.ravel()], 1).astype(np.float32)
    uv = np.stack([(x.ravel() + HALF) / (2 * HALF), (z.ravel() + HALF) / (2 * HALF)], 1).astype(np.float32)
    faces = []
    for r in range(k - 1):
        for c in range(k - 1):
            a, b, d, e = r * k + c, r * k + c + 1, (r + 1) * k + c, (r + 1) * k + c + 1
            faces += [(a, d, b), (b, d, e)]  # counter-clockwise seen from +Y
    n = len(pos)
    return RenderMesh("quad", pos, np.tile([0.0, 1.0, 0.0], (n, 1)).astype(np.float32),
                      np.tile([1.0, 0.0, 0.0, 1.0], (n, 1)).astype(np.float32), uv,
                      np.asarray(faces, np.uint32), material)


def alpha_scene(material: Material, light: Light, image: np.ndarray):
    quad = quad_mesh(material.name)
    caster = S.caster_from_trimesh(trimesh.Trimesh(quad.positions, quad.indices, process=False), "quad")
    caster = Caster(caster.name, caster.positions, caster.adjacency, caster.center, caster.open_edges, object="quad")
    floor = S.render_mesh_from_trimesh(S.ground(8.0, 0.0, 4), "ground")
    scene = S.Scene(name="alpha", meshes=[floor, quad],
                    materials={"grey": Material("grey"), material.name: material},
                    textures={"checker": image}, casters=[caster], full_casters=[caster], lights=[light],
                    views=[View("main", EYE, (0.0, 0.3, 0.0), fov=55.0)])
    return scene, quad


def cut(image: np.ndarray, cutoff: float = CUTOFF, factor: float = 1.0):
    return lambda uv: factor * raytrace.bilinear_alpha(image, uv) < cutoff


def plane_uv(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """uvs (N, 2) where the eye rays to ``points`` cross the quad's plane, and (N,) whether inside the quad."""
    eye = np.asarray(EYE, np.float64)
    d = points - eye
    t = (QUAD_Y - eye[1]) / d[:, 1]
    hit = eye + t[:, None] * d
    inside = (t > 0) & (t < 1) & (np.abs(hit[:, 0]) < HALF) & (np.abs(hit[:, 2]) < HALF)
    return np.stack([(hit[:, 0] + HALF) / (2 * HALF), (hit[:, 2] + HALF) / (2 * HALF)], 1), inside


def mask_material(**fields) -> Material:
    return Material("cutout", base_color=(0.9, 0.9, 0.9), base_color_map="checker", alpha_mode="MASK",
                    alpha_cutoff=CUTOFF, **fields)


def test_mask_hole_in_gbuffer_matches_alpha_test(ctx):
    image = checker()
    scene, _ = alpha_scene(mask_material(), Light("key", position=(0.3, 3.0, 0.2), shadow="map"), image)
    out = S.render_shadows(ctx, scene, {"key": "map"}, size=SIZE)
    try:
        position = out["position"]
    finally:
        out["release"]()
    covered = position[..., 3] > 0.5
    p = position[covered][:, :3].astype(np.float64)
    on_quad = np.abs(p[:, 1] - QUAD_Y) < 1e-3
    # A pixel shows the quad only where the test keeps it; a floor pixel's eye ray crosses the quad
    # only where the test cuts it out.
    quad_uv = (p[on_quad][:, [0, 2]] + HALF) / (2 * HALF)
    alpha_quad = raytrace.bilinear_alpha(image, quad_uv)
    floor_uv, crosses = plane_uv(p[~on_quad])
    alpha_floor = raytrace.bilinear_alpha(image, floor_uv[crosses])
    assert on_quad.sum() > 500 and crosses.sum() > 300, (on_quad.sum(), crosses.sum())  # both sides of the test are exercised
    assert np.all(alpha_quad >= CUTOFF)  # no kept fragment below the cut-off
    # floor pixels seen through the quad: all cut out (1e-3: float noise of the pixel's ray at a texel edge)
    assert np.all(alpha_floor < CUTOFF + 1e-3), np.sort(alpha_floor)[-5:]


@pytest.mark.parametrize("method", ["map", "izb", "pcss"])
@pytest.mark.parametrize("light", [
    Light("key", position=(0.3, 3.0, 0.2)),
    Light("key", type="directional", direction=(-0.25, -1.0, -0.15)),
    Light("key", type="spot", position=(0.3, 3.0, 0.2), direction=(0.0, -1.0, 0.0), outer_cone=50.0),
], ids=["point", "directional", "spot"])
def test_mask_shadow_matches_embree(ctx, method, light):
    image = checker()
    scene, quad = alpha_scene(mask_material(), light, image)
    params = {"map": {"pcf_radius": 0.0, "taps": 1, "resolution": 1024},
              "pcss": {"resolution": 1024}, "izb": {}}
    out = S.render_shadows(ctx, scene, {"key": method}, size=SIZE, params=params)
    try:
        position, vis = out["position"], out["visibility:key"]
        bias = out["bias"]
    finally:
        out["release"]()
    covered = position[..., 3] > 0.5
    receiver = covered & (np.abs(position[..., 1]) < 1e-3)  # the floor (the quad shadows only it)
    ref = raytrace.alpha_tested_visibility(position, [], [(quad.positions, quad.uvs, quad.indices, cut(image))],
                                           light.homogeneous(), eps=bias)
    assert (ref[receiver] < 0.5).sum() > 300 and (ref[receiver] > 0.5).sum() > 300
    if method == "pcss":  # soft: the mask follows the reference away from the edges (a point light: thin penumbrae)
        near = raytrace.dilate(raytrace.boundary(ref, receiver), 3)
        far = receiver & ~near
        assert np.mean(np.abs(vis[far] - ref[far]) > 0.5) < 0.002
        return
    figures = raytrace.compare_hard(vis, ref, receiver)
    limit = 0 if method == "izb" else 5
    assert figures["mismatches_far_from_boundary"] <= limit, figures
    assert figures["mismatch_fraction"] < (0.002 if method == "izb" else 0.02), figures
    # the opaque quad's reference differs: the cut-out is really in the render, not a coincidence
    solid = raytrace.alpha_tested_visibility(position, [], [(quad.positions, quad.uvs, quad.indices,
                                                             lambda uv: np.zeros(len(uv), bool))],
                                             light.homogeneous(), eps=bias)
    assert np.sum((solid[receiver] > 0.5) != (vis[receiver] > 0.5)) > 200
