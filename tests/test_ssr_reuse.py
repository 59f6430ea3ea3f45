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
from runtime.passes.ssr import classes, reuse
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


def _renderers_by_flag(ctx, monkeypatch, scene, module, flag: str) -> dict[bool, Renderer]:
    """Two renderers of ``scene`` with reuse over 4 frames, built with ``module.flag`` False and True (the flag is
    read when the passes are built)."""
    renderers = {}
    try:
        for value in (False, True):
            monkeypatch.setattr(module, flag, value)
            renderers[value] = Renderer(ctx, scene, S.SIZE, ssr=SSRSettings(temporal_frames=4))
    except BaseException:
        for renderer in renderers.values():
            renderer.release()
        raise
    return renderers


def _frame_state(renderer) -> dict[str, np.ndarray]:
    """What a frame leaves that the exactness tests compare: the SSR AOVs, the class buffer and Hi-Z levels 0
    and 3 (both channels)."""
    ssr = renderer.pass_named("ssr")
    state = {name: renderer.aov(name) for name in AOVS}
    state["classes"] = ssr.classes.read()
    state.update({f"hiz {level}": ssr.hiz.read(level, 1) for level in (0, 3)})
    return state


def _matte():
    from scripts.ssr_cost import matte_scene

    return matte_scene(1)  # the cost figures' matte scene: a sphere on a rough floor, nearly all class half


@pytest.mark.parametrize("scene_name", ["curved_receivers", "roughness_strips", "matte"])
def test_a_still_camera_renders_the_full_frame_bit_for_bit(ctx, scene_name):
    renderers = _renderers(ctx, _matte() if scene_name == "matte" else S.SSR_SCENES[scene_name]())
    try:
        camera = renderers[1].camera()
        shares = []
        for frame in range(6):
            images = {}
            for n, renderer in renderers.items():
                renderer.render(camera)
                images[n] = {name: renderer.aov(name) for name in AOVS}
            for name in AOVS:
                assert np.array_equal(images[1][name], images[4][name]), (scene_name, frame, name)
            shares.append(_reused(renderers[4]))
            assert _reused(renderers[1]) == 0.0
        # the first frame has no history; then each pixel traces once in every 4 frames (its phase tile's turn)
        # and takes its previous result on the other 3: a share that varies by frame with the tiles (those of
        # the half pixels are 32 px wide), 3 in 4 over a period
        assert shares[0] == 0.0 and min(shares[1:]) > 0.6 and abs(np.mean(shares[1:5]) - 0.75) < 1e-6, shares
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
            assert _reused(renderer) > 0.6  # 3 in 4 over a period, 0.70-0.81 by frame (the phase tiles)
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
#: frames, with k = reuse.TURN 0.5, bilinear, and the results following the reflection (reuse_follow 1; the default
#: reuse.FOLLOW 0 is the surface point's texel, whose figures are in docs/ssr-measurements.md),
#: measured (scripts.ssr_reuse_motion): strips 4.4 / 3.9 / 2.9 %, curved 2.6 / 4.0 / 3.9 % (the full frames
#: 2.9 / 3.7 / 2.3 % and 2.4 / 3.5 / 3.5 %); issue 18's target is 5 % in every bin, moving or not. Against the
#: full frame of the same camera, over the frames: at most 3.6 % (strips) and 4.1 % (curved) per bin. Reused on
#: the strips: glossy 66 %, multi_fast 66 % (53 % and 2 % before the reuse followed the reflection).
MOTION_DEG = 0.5


@pytest.mark.parametrize("follow", [reuse.FOLLOW, 1], ids=["default", "follow"])
@pytest.mark.parametrize("scene_name", ["roughness_strips", "curved_receivers"])
def test_an_orbiting_camera_keeps_every_bin_within_the_target(ctx, scene_name, follow):
    from scripts.ssr_reuse_motion import motion
    from tests.support import ssr_measure as M

    scene = S.SSR_SCENES[scene_name]()
    result = motion(ctx, scene, scene.views[0].name, MOTION_DEG, 8, [],
                    extra={"reused": {"reuse_turn": reuse.TURN, "reuse_follow": follow}})
    reused = result["reused"]
    for b in M.GLOSSY_BINS:
        print(f"\n{scene_name} {b}: vs reference {reused['vs_reference'][b]:.4f} (full frame "
              f"{result['full']['vs_reference'][b]:.4f}), vs full max {max(reused['vs_full'][b]):.4f}")
        assert reused["vs_reference"][b] <= 0.05, b
        assert max(reused["vs_full"][b]) <= 0.05, b
    # the reuse is not idle while the camera moves: most rough pixels keep their result, and on the planar strips
    # most narrow-lobe ones (whose reflection moves with parallax: reused as they follow it)
    assert np.mean(reused["reused"]["half"]) > 0.5
    if scene_name == "roughness_strips" and follow:
        assert np.mean(reused["reused"]["glossy"]) > 0.5 and np.mean(reused["reused"]["multi_fast"]) > 0.5


#: mirror_floor/main orbited 0.5° a frame over 8 frames (scripts.ssr_reuse_motion), measured: mirror pixels reused
#: 59 % (before the reuse followed the reflection: 0 %), the last frame's mirror precision / recall against Embree
#: 0.9835 / 0.9851 (the full frame 0.9851 / 0.9848), reflection against the full frame 0.4 % (max over frames)
def test_followed_mirror_pixels_are_reused_under_motion_at_the_targets(ctx):
    from runtime.passes.ssr import reuse
    from scripts.ssr_reuse_motion import motion

    scene = S.mirror_floor()
    result = motion(ctx, scene, "main", MOTION_DEG, 8, [],
                    extra={"followed": {"reuse_turn": reuse.TURN, "reuse_follow": 1}})
    reused = result["followed"]
    print(f"\nmirror: reused {np.mean(reused['reused']['mirror']):.3f}, P {reused['mirror']['precision']:.4f} "
          f"R {reused['mirror']['recall']:.4f} (full frame {result['full']['mirror']}), vs full max "
          f"{max(reused['mirror_vs_full']):.4f}")
    assert np.mean(reused["reused"]["mirror"]) > 0.5
    assert reused["mirror"]["precision"] >= 0.98 and reused["mirror"]["recall"] >= 0.95
    assert max(reused["mirror_vs_full"]) <= 0.01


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


def test_the_half_trace_keeps_its_sample_major_tiles_under_reuse(ctx):
    """The reuse's phase of the half-resolution texels (one per tile of the half trace's layout, docs/ssr.md
    "Reuse over frames") leaves the half trace its sample-major tiles: the tiles laid out so are those of the
    frame without reuse, and each of them is fresh or reused as a whole (its SIMD groups walk one point of the
    sample set each, none a mix of fresh and reused fragments), fresh once in every 4 frames."""
    from runtime.passes.ssr import trace

    renderers = _renderers(ctx, _matte())
    try:
        camera = renderers[1].camera()
        fresh_count = None
        for frame in range(9):
            tiles = {}
            for n, renderer in renderers.items():
                renderer.render(camera)
                pixel_classes = renderer.pass_named("ssr").classes
                w, h = pixel_classes.tiles.size
                tiles[n] = np.frombuffer(pixel_classes.tiles.read(alignment=1), np.uint8).reshape(h, w) > 127
            assert tiles[1].sum() >= 4 and np.array_equal(tiles[1], tiles[4]), frame
            if frame == 0:
                continue
            pixel_classes = renderers[4].pass_named("ssr").classes
            w, h = pixel_classes.half_depth.size
            codes = np.frombuffer(pixel_classes.half_depth.read(alignment=1), np.float32).reshape(h, w)
            side = trace.HALF_TILE
            fresh_tiles = np.zeros_like(tiles[4])
            for ty, tx in zip(*np.nonzero(tiles[4])):
                tile = codes[ty * side:(ty + 1) * side, tx * side:(tx + 1) * side]
                fresh = np.abs(tile - classes.HALF) < 1e-3
                reused = np.abs(tile - classes.REUSED[classes.HALF]) < 1e-3
                assert np.all(fresh | reused) and (fresh.all() or reused.all()), (frame, ty, tx)
                fresh_tiles[ty, tx] = fresh.all()
            fresh_count = fresh_tiles.astype(int) if (frame - 1) % 4 == 0 else fresh_count + fresh_tiles
            if frame % 4 == 0:  # frames 1-4, 5-8: every tile traced once
                assert np.array_equal(fresh_count, tiles[4].astype(int)), frame
    finally:
        for renderer in renderers.values():
            renderer.release()


def test_a_settled_frame_decides_as_the_history_checks_would(ctx, monkeypatch):
    """A settled frame (the camera still for more than 2 periods, or since a frame without history) keeps the last
    frame's Hi-Z pyramid, writes its classes from the last keys and the phases, writes no keys, and keeps the hit
    mask's mips (reuse.SETTLED_SHORTCUT); the next frame that moves derives the ages of the older keys from the
    phases. Over still and moving stretches, every frame's classes, pyramid and images equal, bit for bit, those
    of the level-0 pass, its checks and keys every frame."""
    from runtime.bench import orbited
    from runtime.camera import Camera
    from runtime.passes.ssr import reuse

    scene = S.curved_receivers()
    renderers = _renderers_by_flag(ctx, monkeypatch, scene, reuse, "SETTLED_SHORTCUT")
    try:
        still = Camera.from_view(scene.views[0], S.SIZE)
        moving = [Camera.from_view(orbited(scene.views[0], 0.5 * k), S.SIZE) for k in range(1, 7)]
        cameras = [still] * 3 + moving[:3] + [moving[2]] * 11 + moving[3:] + [moving[-1]] * 2
        taken = []
        for frame, camera in enumerate(cameras):
            images = {}
            for shortcut, renderer in renderers.items():
                renderer.render(camera)
                images[shortcut] = _frame_state(renderer)
                ssr = renderer.pass_named("ssr")
                images[shortcut]["tiles"] = np.frombuffer(ssr.classes.tiles.read(alignment=1), np.uint8)
                images[shortcut]["half classes"] = ssr.classes.read(half=True)
            taken.append(renderers[True].pass_named("ssr").reuse.shortcut)
            assert not renderers[False].pass_named("ssr").reuse.shortcut
            for name in images[True]:
                assert np.array_equal(images[False][name], images[True][name]), (frame, name)
            if frame in (3, 17):  # the first moving frames after settled ones reuse what the keys allow
                assert _reused(renderers[True]) > 0.3, frame
        # frames 1-2 (after the frame without history) and 14-16 (still since frame 6) take it
        assert taken == [False] + [True] * 2 + [False] * 11 + [True] * 3 + [False] * 5, taken
    finally:
        for renderer in renderers.values():
            renderer.release()


def test_a_frame_without_history_writes_what_the_history_checks_would(ctx, monkeypatch):
    """A frame without history (the first, or after a reset) runs the level-0 program without the history
    checks (hiz.FRESH_PROGRAM: ``HISTORY`` 0, keys only), which never reuse there: its classes, pyramid and
    keys, and every frame after it (whose checks read those keys), equal bit for bit those of the program
    with the checks, over a still stretch, a reset, and an orbit."""
    from runtime.bench import orbited
    from runtime.camera import Camera
    from runtime.passes.ssr import hiz

    scene = S.curved_receivers()
    renderers = _renderers_by_flag(ctx, monkeypatch, scene, hiz, "FRESH_PROGRAM")
    try:
        assert renderers[True].pass_named("ssr").hiz.fresh is not None
        assert renderers[False].pass_named("ssr").hiz.fresh is None
        still = Camera.from_view(scene.views[0], S.SIZE)
        moving = [Camera.from_view(orbited(scene.views[0], 0.5 * k), S.SIZE) for k in range(1, 5)]
        cameras = [still] * 3 + moving[:2] + moving[2:]
        for frame, camera in enumerate(cameras):
            images = {}
            for fresh, renderer in renderers.items():
                ssr = renderer.pass_named("ssr")
                if frame in (2, 4):  # a reset: the next frame has no history
                    ssr.reset_history()
                renderer.render(camera)
                images[fresh] = _frame_state(renderer)
                images[fresh]["key"] = np.frombuffer(ssr.reuse.keys[1 - ssr.reuse.current].read(), np.uint32)
            for name in images[True]:
                assert np.array_equal(images[False][name], images[True][name]), (frame, name)
            if frame in (1, 3, 5):  # the frames after one without history reuse its keys
                assert _reused(renderers[True]) > 0.3, frame
    finally:
        for renderer in renderers.values():
            renderer.release()
