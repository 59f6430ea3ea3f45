"""Casters culled by what they can shadow, objects by what the camera sees (runtime/culling.py).

A caster just outside the view casts its shadow into it (a point light and a directional light beside
it) and must be drawn; a caster behind the camera, lit from in front, must be culled. The culled frames
are compared bit for bit with the same frames drawn without culling, for every method, and the hard
ones against Embree ray casts.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from penumbra_core.records import Light
from tests.support import raytrace
from tests.support import sv_scenes as S

SIZE = (160, 90)
EYE, TARGET = (0.0, 2.5, 5.0), (0.0, 0.3, 0.0)
LIGHTS = {
    "point": Light("key", type="point", position=(-7.5, 4.5, 0.5)),
    "directional": Light("key", type="directional", direction=(1.0, -0.9, -0.15)),
}
#: The soft methods get the area version of each light.
AREA = {"point": {"type": "sphere", "radius": 0.3}, "directional": {"angular_radius": 2.0}}
METHODS = ("volume", "soft", "wedge", "izb", "map", "pcss")


def scene_for(kind: str, method: str):
    casters = {
        "side": S.split_box((0.6, 0.3, 0.6), (-5.0, 1.6, 0.5)),  # outside the view, its shadow inside
        "inside": S.split_box((0.5, 0.5, 0.5), (0.8, 0.5, -0.5)),  # in view
        "behind": S.split_box((0.8, 0.8, 0.8), (0.0, 0.8, 8.0)),  # behind the camera, shadow away from view
        "far": S.split_box((0.5, 0.5, 0.5), (3.0, 0.5, -4.0)),  # in view, beyond the range test's light
    }
    scene = S.build_scene(casters, (0.0, 3.0, 0.0), EYE, TARGET, ground_mesh=S.ground(30.0, 0.0, 16))
    light = LIGHTS[kind]
    if method in ("soft", "wedge", "pcss"):
        light = dataclasses.replace(light, **AREA[kind])
    scene.lights = [dataclasses.replace(light, shadow=method)]
    return scene


def test_setup_is_what_the_test_claims():
    """The side caster is outside the view but reaches it; the one behind the camera does not."""
    from runtime.camera import Camera
    from runtime.culling import box_in_view, box_of, caster_reaches_view

    camera = Camera.look(EYE, TARGET, SIZE)
    scene = scene_for("point", "volume")
    boxes = {c.name: box_of(c.positions) for c in scene.casters}
    for light in LIGHTS.values():
        assert not box_in_view(boxes["side"], camera)
        assert caster_reaches_view(boxes["side"], light, camera)
        assert caster_reaches_view(boxes["inside"], light, camera)
        assert not caster_reaches_view(boxes["behind"], light, camera)
        assert not box_in_view(boxes["behind"], camera)
        # a light behind the caster behind the camera throws its shadow into the view: drawn
        toward = dataclasses.replace(light, position=(0.0, 3.0, 12.0), direction=(0.0, -0.4, -1.0))
        assert caster_reaches_view(boxes["behind"], toward, camera)


def _render(ctx, scene, cull: bool):
    from runtime.camera import Camera
    from runtime.gl.readback import read_texture
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows import SHADOW_PASSES

    camera = Camera.from_view(scene.views[0], SIZE)
    gpu = GpuScene(ctx, scene)
    gbuffer = shadow = None
    try:
        gbuffer = GBufferPass(ctx, gpu, SIZE)
        gbuffer.cull = cull
        light = scene.lights[0]
        shadow = SHADOW_PASSES[light.shadow](ctx, gpu, gbuffer.resources, light)
        shadow.cull = cull
        gbuffer.run(camera)
        for _, step in shadow.steps(camera):
            step()
        culled = (shadow.culled, gbuffer.culled)
        return dict(position=gbuffer.read("position"), albedo=gbuffer.read("albedo"),
                    visibility=read_texture(shadow.textures["visibility"])[..., 0].copy(),
                    mask=read_texture(shadow.textures["mask"]).copy(), culled=culled,
                    bias=getattr(shadow, "bias", 0.0))
    finally:
        for p in (shadow, gbuffer, gpu):
            if p is not None:
                p.release()


@pytest.mark.parametrize("kind", tuple(LIGHTS))
@pytest.mark.parametrize("method", METHODS)
def test_culling_changes_nothing(ctx, method, kind):
    """Visibility, mask and G-buffer bit for bit with culling on and off; something was culled; the side
    caster's shadow is in the image (Embree, the side caster alone)."""
    scene = scene_for(kind, method)
    on, off = _render(ctx, scene, True), _render(ctx, scene, False)
    assert min(on["culled"]) >= 1 and off["culled"] == (0, 0)  # (caster draws, G-buffer objects)
    for key in ("position", "albedo", "visibility", "mask"):
        assert np.array_equal(on[key], off[key]), key
    side = [c for c in scene.casters if c.name == "side"]
    covered = on["position"][..., 3] > 0.5
    light = scene.lights[0]
    shadow_of_side = (raytrace.visibility(on["position"], side, _reference_light(light), eps=1e-3) < 0.5) & covered
    assert shadow_of_side.sum() > 50, "the outside caster must shadow the view"
    assert (on["visibility"][shadow_of_side] < 0.99).mean() > 0.9  # soft: penumbra values


def test_soft_searches_the_centres_of_the_casters_that_reach_the_view(ctx):
    """The gradient's shadow centres are those of the casters whose shadow can reach the view, in caster order,
    whatever the culling switch says (so that it cannot change the image): with an empty caster first, the
    centres' rows and the casters' indices differ by one, and the behind-the-camera box's row is left out."""
    from runtime.camera import Camera
    from runtime.culling import box_of, caster_reaches_view
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows.soft import SoftShadowPass
    from runtime.scene import Caster

    scene = scene_for("point", "soft")
    empty = Caster("empty", np.zeros((0, 3), np.float32), np.zeros((0, 6), np.uint32), np.zeros(3, np.float32))
    scene.casters = scene.full_casters = [empty, *scene.casters]
    camera = Camera.from_view(scene.views[0], SIZE)
    light = scene.lights[0]
    reaching = [c.name for c in scene.casters[1:] if caster_reaches_view(box_of(c.positions), light, camera)]
    assert "behind" not in reaching and "side" in reaching
    gpu = GpuScene(ctx, scene)
    gbuffer = shadow = None
    try:
        gbuffer = GBufferPass(ctx, gpu, SIZE)
        shadow = SoftShadowPass(ctx, gpu, gbuffer.resources, light)
        gbuffer.run(camera)
        for cull in (True, False):
            shadow.cull = cull
            assert shadow.volume.cull == cull  # the hard volume step follows the switch
            shadow.run(camera)
            rows = shadow.center_rows()
            assert shadow.shadow_centers.caster_index == list(range(1, len(scene.casters)))
            assert [scene.casters[shadow.shadow_centers.caster_index[r]].name for r in rows] == reaching
            stored = np.frombuffer(shadow._centers.read(), np.float32)[: 4 * len(rows)].reshape(-1, 4)
            np.testing.assert_array_equal(stored, shadow.centers[rows])
            away = len(scene.casters) - 1 - len(reaching)  # the empty caster draws nothing, so it is not culled
            assert away >= 1 and shadow.culled == (2 * away if cull else 0)  # each one's volume and its wedges
    finally:
        for p in (shadow, gbuffer, gpu):
            if p is not None:
                p.release()


def _reference_light(light):
    """What tests/support/raytrace.py takes for a light: the homogeneous light (a directional one: w = 0)."""
    return np.asarray(light.homogeneous(), np.float64)


@pytest.mark.parametrize("kind", tuple(LIGHTS))
@pytest.mark.parametrize("method", ("volume", "izb"))
def test_culled_hard_shadows_match_embree(ctx, method, kind):
    scene = scene_for(kind, method)
    out = _render(ctx, scene, True)
    bias = out["bias"] or 1e-3
    r, rp = raytrace.hard_shadow_figures(out["position"], out["visibility"], scene.casters,
                                         _reference_light(scene.lights[0]), bias)
    for figures in (r, rp):
        assert figures["mismatches_far_from_boundary"] == 0, figures
        assert figures["mismatch_fraction"] <= 0.005, figures


def _lit(ctx, scene, cull: bool = True):
    """The ``lit`` AOV (direct light only: no environment, no ambient) of one frame, and the pass counts."""
    from penumbra_core.render_settings import SSRSettings
    from runtime.renderer import Renderer

    renderer = Renderer(ctx, scene, SIZE, ssr=SSRSettings(enabled=False), bloom=0.0, ambient=(0.0, 0.0, 0.0))
    try:
        for frame_pass in renderer.passes:
            if hasattr(frame_pass, "cull"):
                frame_pass.cull = cull
        renderer.render(renderer.camera())
        shadow = renderer.shadow_passes[scene.lights[0].name]
        return renderer.aov("lit")[..., :3].copy(), renderer.aov("position").copy(), shadow.culled
    finally:
        renderer.release()


def test_range_window_scissor_and_range_culling(ctx):
    """A light with a range: the lit image is the unbounded one times KHR's window at every pixel
    (exactly 0 beyond the range, though the light's draw is scissored to the range sphere's rectangle);
    the caster beyond the range is culled, and the image is the same bit for bit without culling."""
    from penumbra_core.records import range_window
    from runtime.camera import Camera
    from runtime.culling import range_scissor

    scene = scene_for("point", "volume")
    light = dataclasses.replace(scene.lights[0], position=(-2.0, 1.5, -3.0))
    bounded = dataclasses.replace(light, range=3.0)
    rect = range_scissor(bounded, Camera.from_view(scene.views[0], SIZE))
    assert rect is not None and 0 < rect[2] * rect[3] < SIZE[0] * SIZE[1]  # the scissor is exercised
    free, position, _ = _lit(ctx, dataclasses.replace(scene, lights=[light]))
    lit, _, culled = _lit(ctx, dataclasses.replace(scene, lights=[bounded]))
    unculled, _, none_culled = _lit(ctx, dataclasses.replace(scene, lights=[bounded]), cull=False)
    covered = position[..., 3] > 0.5
    d = np.linalg.norm(position[..., :3].astype(np.float64) - np.asarray(light.position), axis=-1)
    window = range_window(d, bounded.range)
    assert (covered & (d > bounded.range)).sum() > 100 and (covered & (d < 0.8 * bounded.range)).sum() > 100
    assert np.all(lit[covered & (d >= bounded.range)] == 0.0)
    np.testing.assert_allclose(lit[covered], free[covered] * window[covered][:, None], rtol=2e-3, atol=1e-6)
    assert culled > none_culled == 0
    assert np.array_equal(lit, unculled)
