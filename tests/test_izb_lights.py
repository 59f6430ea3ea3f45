"""Irregular z-buffer shadows (``izb``) of directional and spot lights against Embree ray casts.

Directional: one orthographic grid fitted to the receivers; the reference rays run from each
G-buffer point along −direction without end (``light.homogeneous()``). Spot: one perspective face
over the outer cone (or the cube); only pixels inside the outer cone are compared. The bars are the
point light's (tests/test_izb.py): no mismatch farther than 1 px from a reference shadow boundary,
at most 0.5 % of the compared pixels mismatched.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from runtime.scene import Light
from tests.support import raytrace
from tests.support import sv_scenes as S
from tests.test_izb import render_izb
from tests.test_shadow_volume import SCENES, _build

SIZE = (256, 144)
AIM = np.array([0.0, 0.4, 0.0])  # the generated scenes' casters sit around here


def _sun(scene, direction=None, name="key") -> Light:
    """A directional light shining from the scene's point light toward AIM (or along ``direction``)."""
    d = AIM - np.asarray(scene.lights[0].position) if direction is None else np.asarray(direction, float)
    return Light(name, type="directional", direction=tuple(map(float, d)))


def _spot(scene, outer_cone: float) -> Light:
    """A spot at the scene's point light aimed at AIM."""
    p = np.asarray(scene.lights[0].position)
    return Light("key", type="spot", position=tuple(map(float, p)), direction=tuple(map(float, AIM - p)),
                 inner_cone=0.8 * outer_cone, outer_cone=outer_cone)


def _check_directional(scene, out, name):
    light = scene.lights[0]
    pos, vis = out["position"], out["visibility"]
    covered = pos[..., 3] > 0.5
    h = light.homogeneous()
    r, rp = raytrace.hard_shadow_figures(pos, vis, scene.casters, h, out["bias"])
    shadowed = float(((vis < 0.5) & covered).sum()) / max(r["covered"], 1)
    print(f"\n[{name}] covered={r['covered']} shadowed={shadowed:.1%} bias={out['bias']:.4g} m\n"
          f"    eps=bias:  mismatches={r['mismatches']} ({r['mismatch_fraction']:.4%}) "
          f"far_from_boundary={r['mismatches_far_from_boundary']}\n"
          f"    physical:  mismatches={rp['mismatches']} ({rp['mismatch_fraction']:.4%}) "
          f"far_from_boundary={rp['mismatches_far_from_boundary']} slab_px={rp['ignored']}")
    assert r["covered"] > 0.3 * SIZE[0] * SIZE[1]
    assert 0.01 < shadowed < 0.95, "the scene must show both lit and shadowed pixels"
    for figures in (r, rp):
        assert figures["mismatches_far_from_boundary"] == 0
        assert figures["mismatch_fraction"] <= 0.005
    # light_depth: finite exactly where shadowed; there it is the distance from the receiver to its
    # nearest occluder beyond the bias, which Embree measures too (but for grazing hits)
    depth, mask = out["light_depth"], out["mask"]
    inside = (vis < 0.5) & covered
    assert np.array_equal(np.isfinite(depth) & covered, inside)
    assert np.array_equal(mask[..., 0] > 0.5, inside)
    assert np.all(depth[inside] > out["bias"])
    hit = raytrace.first_hit(pos, scene.casters, h, eps=out["bias"])
    both = inside & np.isfinite(hit)
    agree = np.isclose(depth[both], hit[both], rtol=1e-3, atol=1e-3)
    assert agree.mean() > 0.99, f"{(~agree).sum()} of {both.sum()} occluder distances differ"
    # a directional light's shadows have full strength (light_distance = 0)
    assert np.allclose(mask[..., 1][inside], 1.0, atol=1e-3)
    assert np.all(mask[..., 1][~inside] == 0.0)
    assert np.all(vis[~covered] == 1.0)


@pytest.mark.parametrize("name", list(SCENES))
def test_izb_directional_matches_ray_tracing(ctx, name):
    scene = _build(name)
    scene.lights = [_sun(scene)]
    _check_directional(scene, render_izb(ctx, scene), name)


@pytest.mark.parametrize("direction", [(0.05, -1.0, 0.02), (-1.0, -0.45, 0.3)], ids=["overhead", "low"])
def test_izb_directional_overhead_and_low_sun(ctx, direction):
    """A sun almost straight down (the frame's other helper axis) and a low one (long shadows)."""
    scene = _build("concave")
    scene.lights = [_sun(scene, direction)]
    _check_directional(scene, render_izb(ctx, scene), f"concave {direction}")


def test_izb_directional_caster_beyond_the_receivers(ctx):
    """Casters far toward the light, outside the view and the receivers' depth range, still shadow:
    the grid is fitted in x, y only and nothing is clipped in depth."""
    roof = trimesh.creation.box(extents=(1.5, 0.2, 1.5)).apply_translation((0.3, 30.0, -0.2))
    scene = S.build_scene({"roof": roof, "hull": S.random_hull(3, (-1.0, 0.8, 0.6), 0.5)},
                          (0.0, 5.0, 0.0), (0.0, 6.0, 5.0), (0.0, 0.0, 0.0))
    scene.lights = [_sun(scene, (0.02, -1.0, 0.01))]
    out = render_izb(ctx, scene)
    _check_directional(scene, out, "roof 30 m up")
    covered = out["position"][..., 3] > 0.5
    assert np.any(out["light_depth"][covered] > 25.0), "the roof's shadow is on the ground"


def test_izb_directional_fit_and_resolution(ctx):
    """The GPU reduction's bounds are the receivers' (numpy over the same G-buffer); the read-back fit
    and other grid resolutions give the same shadow (the grid only buckets the samples)."""
    from runtime.camera import Camera
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows.izb import IrregularZBufferPass

    scene = _build("convex")
    scene.lights = [_sun(scene)]
    camera = Camera.from_view(scene.views[0], SIZE)
    gpu = GpuScene(ctx, scene)
    gbuffer = GBufferPass(ctx, gpu, SIZE)
    shadow = IrregularZBufferPass(ctx, gpu, gbuffer.resources, scene.lights[0])
    try:
        assert shadow.screen == "ortho"
        gbuffer.run(camera)
        shadow.run(camera)
        pos = gbuffer.read("position")
        p = pos[pos[..., 3] > 0.5][:, :3].astype(np.float64)
        u, v, d = (np.array(a) for a in shadow.light_axes())
        assert np.allclose(np.array([u @ v, u @ d, v @ d]), 0.0, atol=1e-9)
        xy = np.c_[p @ u, p @ v]
        assert np.allclose(shadow.read_bounds(), np.r_[xy.min(0), xy.max(0)], atol=1e-4)
    finally:
        shadow.release(), gbuffer.release(), gpu.release()
    base = render_izb(ctx, scene)["visibility"]
    for kwargs in ({"fit": "readback"}, {"resolution": 64, "clust": 1}, {"resolution": 512},
                   {"walk": "geometry"}):
        assert np.array_equal(render_izb(ctx, scene, **kwargs)["visibility"], base), kwargs


def test_izb_directional_nothing_covered(ctx):
    """No receiver in view (empty bounds): everything lit, nothing drawn out of bounds."""
    scene = _build("convex")
    scene.lights = [_sun(scene)]
    scene.views[0] = type(scene.views[0])("sky", (0.0, 50.0, 0.0), (0.0, 100.0, 0.1))
    out = render_izb(ctx, scene, size=(64, 36))
    assert not np.any(out["position"][..., 3] > 0.5)
    assert np.all(out["visibility"] == 1.0) and not np.any(np.isfinite(out["light_depth"]))


@pytest.mark.parametrize("name,cone", [("convex", 30.0), ("concave", 60.0), ("light_close_to_caster", 75.0)])
def test_izb_spot_matches_ray_tracing(ctx, name, cone):
    """A spot through its perspective face and through the cube: inside the outer cone both match
    Embree's rays to the spot's position, and each other exactly."""
    from runtime.passes.shadows.izb import default_screen

    scene = _build(name)
    scene.lights = [_spot(scene, cone)]
    light = scene.lights[0]
    assert default_screen(light) == "spot"
    assert default_screen(_spot(scene, 80.0)) == "cube"
    visibilities = {}
    for screen in ("spot", "cube"):
        out = render_izb(ctx, scene, screen=screen)
        pos = out["position"]
        in_cone = raytrace.inside_outer_cone(pos, light)
        compared = pos.copy()
        compared[..., 3] = in_cone
        r, rp = raytrace.hard_shadow_figures(compared, out["visibility"], scene.casters, light.position, out["bias"])
        vis = out["visibility"]
        shadowed = float(((vis < 0.5) & in_cone).sum()) / max(r["covered"], 1)
        print(f"\n[{name} spot {cone} deg, {screen}] in_cone={r['covered']} shadowed={shadowed:.1%} "
              f"mismatches={r['mismatches']} far={r['mismatches_far_from_boundary']} "
              f"physical={rp['mismatches']} far={rp['mismatches_far_from_boundary']}")
        assert r["covered"] > 0.1 * SIZE[0] * SIZE[1]
        assert 0.01 < shadowed < 0.99
        for figures in (r, rp):
            assert figures["mismatches_far_from_boundary"] == 0
            assert figures["mismatch_fraction"] <= 0.005
        d = np.linalg.norm(pos[..., :3] - np.asarray(light.position), axis=-1)
        inside = (vis < 0.5) & in_cone
        assert np.allclose(out["mask"][..., 1][inside], (out["falloff"] / (out["falloff"] + d))[inside], atol=2e-3)
        visibilities[screen] = np.where(in_cone, vis, 1.0)
    assert np.array_equal(visibilities["spot"], visibilities["cube"])


def test_izb_refuses_a_screen_for_the_wrong_light(ctx):
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows.izb import IrregularZBufferPass

    scene = _build("convex")
    gpu = GpuScene(ctx, scene)
    gbuffer = GBufferPass(ctx, gpu, (16, 16))
    try:
        for light, screen in ((_sun(scene), "cube"), (scene.lights[0], "ortho"), (scene.lights[0], "spot")):
            with pytest.raises(ValueError, match="cannot shadow"):
                IrregularZBufferPass(ctx, gpu, gbuffer.resources, light, screen=screen)
    finally:
        gbuffer.release(), gpu.release()
