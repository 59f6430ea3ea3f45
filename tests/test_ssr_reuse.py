"""SSR reuse over frames (runtime/passes/ssr/reuse.py, docs/ssr.md "Reuse over frames").

The reuse skips recomputing values that a full frame would compute alike: with a still camera every
frame must equal, bit for bit, the frame of the same settings without reuse (temporal_frames 1), the
first frame included, while most of the pixels that send rays take their previous result; whatever
resets the history (a light, a shadow method, the environment) makes the next frame trace every pixel.
The 256×144 scenes of tests/support/ssr_scenes.py, rendered by the Renderer (its own passes and order).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from penumbra_core.render_settings import SSRSettings
from runtime.passes.ssr import classes
from runtime.renderer import Renderer
from tests.support import ssr_scenes as S

AOVS = ("reflection", "beauty", "ssr", "ssr_hit")


def _renderers(ctx, scene, periods=(1, 4)):
    return {n: Renderer(ctx, scene, S.SIZE, ssr=SSRSettings(temporal_frames=n)) for n in periods}


def _reused(renderer) -> float:
    """The share of the pixels that send rays which took their previous result in the last frame."""
    codes = renderer.pass_named("ssr").classes.read()
    rays = sum(np.count_nonzero(np.abs(codes - c) < 1e-3) for c in classes.RAY_CLASSES)
    reused = sum(np.count_nonzero(np.abs(codes - classes.REUSED[c]) < 1e-3) for c in classes.RAY_CLASSES)
    return reused / max(rays + reused, 1)


def _matte():
    from scripts.ssr_cost import matte_scene

    return matte_scene(1)  # the cost figures' matte scene: a sphere on a rough floor, nearly all class half


@pytest.mark.parametrize("scene_name", ["curved_receivers", "roughness_strips", "matte"])
def test_a_still_camera_renders_the_full_frame_bit_for_bit(ctx, scene_name):
    renderers = _renderers(ctx, _matte() if scene_name == "matte" else S.SSR_SCENES[scene_name]())
    try:
        camera = renderers[1].camera()
        for frame in range(6):
            images = {}
            for n, renderer in renderers.items():
                renderer.render(camera)
                images[n] = {name: renderer.aov(name) for name in AOVS}
            for name in AOVS:
                assert np.array_equal(images[1][name], images[4][name]), (scene_name, frame, name)
            share = _reused(renderers[4])
            # the first frame has no history; then 3 pixels in 4 take theirs (the phases of the 2 x 2 blocks)
            assert share == 0.0 if frame == 0 else share > 0.7, (frame, share)
            assert _reused(renderers[1]) == 0.0
    finally:
        for renderer in renderers.values():
            renderer.release()


def test_without_reuse_the_frame_has_no_history_step(ctx):
    renderers = _renderers(ctx, S.roughness_strips())
    try:
        camera = renderers[1].camera()
        labels = {n: [label for label, _ in r.frame(camera)] for n, r in renderers.items()}
        assert "ssr:history" not in labels[1] and "ssr:history" in labels[4]
        assert renderers[1].pass_named("ssr").reuse is None
    finally:
        for renderer in renderers.values():
            renderer.release()


def test_lights_shadows_and_the_environment_reset_the_history(ctx):
    scene = S.curved_receivers()
    renderer = Renderer(ctx, scene, S.SIZE, ssr=SSRSettings(temporal_frames=4))
    try:
        camera = renderer.camera()
        ssr = renderer.pass_named("ssr")
        light = scene.lights[0]
        resets = [lambda: renderer.set_light(dataclasses.replace(light, intensity=light.intensity * 0.5)),
                  lambda: renderer.set_shadow_method(light.name, "map" if renderer.methods[light.name] != "map"
                                                     else "volume"),
                  lambda: ssr.use_environment(ssr.environment, ssr.ambient)]
        renderer.render(camera)
        for reset in resets:
            renderer.render(camera)
            assert _reused(renderer) > 0.7
            reset()
            renderer.render(camera)
            assert _reused(renderer) == 0.0
    finally:
        renderer.release()


def test_a_frame_that_stops_before_the_composite_leaves_no_history(ctx):
    renderer = Renderer(ctx, S.roughness_strips(), S.SIZE, ssr=SSRSettings(temporal_frames=4))
    try:
        camera = renderer.camera()
        renderer.render(camera)
        ssr = renderer.pass_named("ssr")
        ssr.run(camera)  # no composite: the history is not this frame's
        ssr.run(camera)
        assert _reused(renderer) == 0.0
    finally:
        renderer.release()


#: the bin errors against the Embree glossy reference on the last frame of an orbit of 0.5° a frame over 8
#: frames, with the defaults (k = reuse.TURN 0.5, bilinear), measured (scripts.ssr_reuse_motion): strips
#: 3.2 / 3.7 / 3.2 %, curved 2.6 / 3.9 / 3.7 % (the full frames 3.1 / 3.7 / 2.3 % and 2.6 / 3.4 / 3.5 %); issue
#: 18's target is 5 % in every bin, moving or not. Against the full frame of the same camera, over the frames:
#: at most 2.5 % (strips) and 4.1 % (curved) per bin.
MOTION_DEG = 0.5


@pytest.mark.parametrize("scene_name", ["roughness_strips", "curved_receivers"])
def test_an_orbiting_camera_keeps_every_bin_within_the_target(ctx, scene_name):
    from runtime.passes.ssr import reuse
    from scripts.ssr_reuse_motion import motion
    from tests.support import ssr_measure as M

    scene = S.SSR_SCENES[scene_name]()
    result = motion(ctx, scene, scene.views[0].name, MOTION_DEG, 8, [reuse.TURN])
    reused = result[f"k={reuse.TURN:g}"]
    for b in M.GLOSSY_BINS:
        print(f"\n{scene_name} {b}: vs reference {reused['vs_reference'][b]:.4f} (full frame "
              f"{result['full']['vs_reference'][b]:.4f}), vs full max {max(reused['vs_full'][b]):.4f}")
        assert reused["vs_reference"][b] <= 0.05, b
        assert max(reused["vs_full"][b]) <= 0.05, b
    # the reuse is not idle while the camera moves: most rough pixels keep their result
    assert np.mean(reused["reused"]["half"]) > 0.5


def test_a_still_camera_keeps_the_mip_chains_at_most_a_period(ctx):
    """The mirror pixels' mip chains are built from values a still camera does not change: they are kept,
    but rebuilt once every temporal_frames frames (at most that minus 1 frames old, as a reused result), and every frame
    the camera moves."""
    from runtime.bench import orbited
    from runtime.camera import Camera

    scene = S.roughness_strips()
    renderer = Renderer(ctx, scene, S.SIZE, ssr=SSRSettings(temporal_frames=4))
    try:
        mips = renderer.pass_named("ssr").mips
        built = []
        original = mips.build
        mips.build = lambda *args, **kwargs: (built.append(1), original(*args, **kwargs))
        camera = renderer.camera()
        pattern = []
        for _ in range(9):
            count = len(built)
            renderer.render(camera)
            pattern.append(len(built) - count)
        assert pattern == [1, 0, 0, 0, 1, 0, 0, 0, 1]  # at most 3 frames old, as a reused pixel
        count = len(built)
        for k in range(1, 4):
            renderer.render(Camera.from_view(orbited(scene.views[0], 0.5 * k), S.SIZE))
        assert len(built) - count == 3
    finally:
        renderer.release()


def test_a_camera_that_stops_renders_the_full_frame_again(ctx):
    """After a moving camera stops, the reused results of the motion are refreshed within two reuse periods
    (each pixel traces within one, its resolve reads its neighbours' rays), and from then on every frame is
    the full frame bit for bit, while the history copies and the mip chains are skipped as settled."""
    from runtime.bench import orbited
    from runtime.camera import Camera

    scene = S.roughness_strips()
    renderers = _renderers(ctx, scene)
    try:
        moving = [Camera.from_view(orbited(scene.views[0], 0.5 * k), S.SIZE) for k in range(4)]
        for camera in moving:
            for renderer in renderers.values():
                renderer.render(camera)
        for frame in range(12):
            images = {}
            for n, renderer in renderers.items():
                renderer.render(moving[-1])
                images[n] = {name: renderer.aov(name) for name in AOVS}
            if frame >= 8:  # 2 periods of 4 after the stop
                for name in AOVS:
                    assert np.array_equal(images[1][name], images[4][name]), (frame, name)
        assert renderers[4].pass_named("ssr").reuse.settled
    finally:
        for renderer in renderers.values():
            renderer.release()
