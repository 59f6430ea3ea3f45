"""The shadow-pass base (runtime/passes/shadows/base.py): registry, declarations, registry of GL objects,
and the shadow centers computed only when the casters change."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from runtime.scene import SHADOW_METHODS
from tests.support import sv_scenes as S
from tests.support.leaks import live_gl_objects

SIZE = (64, 36)
EXTRA_OUTPUTS = {"soft": ("hard", "hard_visibility", "gradient")}


def test_registry_holds_one_class_per_scene_method():
    from runtime.passes.shadows import SHADOW_PASSES
    from runtime.passes.shadows.base import ShadowPass

    assert tuple(SHADOW_PASSES) == tuple(SHADOW_METHODS)
    for method, cls in SHADOW_PASSES.items():
        assert issubclass(cls, ShadowPass) and cls.method == method


@pytest.mark.parametrize("method", SHADOW_METHODS)
def test_declarations_textures_and_release(ctx, method):
    """name, scoped outputs, local textures, one step (soft: four), and nothing left after release."""
    from runtime.camera import Camera
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows import SHADOW_PASSES

    scene = S.SOFT_SCENES["box_over_plane"]()
    light = scene.lights[0]
    camera = Camera.from_view(scene.views[0], SIZE)
    gpu = GpuScene(ctx, scene)
    gbuffer = GBufferPass(ctx, gpu, SIZE)
    try:
        resources = gbuffer.resources
        before = live_gl_objects()
        shadow = SHADOW_PASSES[method](ctx, gpu, resources, light)
        try:
            local = ("mask", "visibility", *EXTRA_OUTPUTS.get(method, ()))
            assert shadow.name == f"shadow:lamp:{method}"
            assert set(shadow.inputs) <= set(resources)
            assert [o.name for o in shadow.outputs] == [f"{name}:lamp" for name in local]
            assert set(shadow.textures) == set(local)
            assert set(shadow.resources) == {f"{name}:lamp" for name in local}
            assert all(shadow.resources[f"{n}:lamp"] is shadow.textures[n] for n in local)
            subs = {"soft": ("volume", "wedges", "mask", "gradient"), "wedge": ("volume", "wedges", "resolve")}.get(
                method, ())
            labels = [label for label, _ in shadow.steps(camera)]
            assert labels == ([f"{shadow.name}:{s}" for s in subs] or [shadow.name])
            gbuffer.run(camera)
            for _, run in shadow.steps(camera):
                run()
            visibility = shadow.read_aov(shadow.outputs[1], camera)
            assert visibility.shape == (SIZE[1], SIZE[0]) and 0.0 <= visibility.min() <= visibility.max() <= 1.0
            assert (visibility < 1.0).any() == (method != "none")
        finally:
            shadow.release()
        assert shadow.textures == {} and shadow.resources == {}
        assert live_gl_objects() == before
        assert ctx.error == "GL_NO_ERROR"
    finally:
        gbuffer.release()
        gpu.release()


def test_missing_input_is_one_line(ctx):
    from runtime.frame import FrameError
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows.volume import ShadowVolumePass

    scene = S.SOFT_SCENES["box_over_plane"]()
    gpu = GpuScene(ctx, scene)
    gbuffer = GBufferPass(ctx, gpu, SIZE)
    try:
        resources = {k: v for k, v in gbuffer.resources.items() if k != "depth_stencil"}
        with pytest.raises(FrameError, match="reads depth_stencil") as error:
            ShadowVolumePass(ctx, gpu, resources, scene.lights[0])
        assert "\n" not in str(error.value)
    finally:
        gbuffer.release()
        gpu.release()


@pytest.mark.parametrize("method", ["soft", "pcss"])
def test_shadow_centers_are_computed_again_only_when_the_casters_change(ctx, monkeypatch, method):
    from runtime.camera import Camera
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows import SHADOW_PASSES
    from runtime.passes.shadows import soft

    calls = []
    original = soft.shadow_centers
    monkeypatch.setattr(soft, "shadow_centers", lambda casters: calls.append(1) or original(casters))
    scene = S.SOFT_SCENES["box_over_plane"]()
    camera = Camera.from_view(scene.views[0], SIZE)
    gpu = GpuScene(ctx, scene)
    gbuffer = GBufferPass(ctx, gpu, SIZE)
    shadow = None
    try:
        shadow = SHADOW_PASSES[method](ctx, gpu, gbuffer.resources, scene.lights[0])
        gbuffer.run(camera)
        for _ in range(3):
            shadow.run(camera)
        assert len(calls) == 1
        first = shadow.shadow_centers.centers.copy()
        caster = gpu.casters[0].caster
        gpu.casters[0].caster = dataclasses.replace(caster, center=np.asarray(caster.center) + 0.1)
        shadow.run(camera)
        shadow.run(camera)
        assert len(calls) == 2
        np.testing.assert_allclose(shadow.shadow_centers.centers[0, :3], first[0, :3] + 0.1, atol=1e-6)
    finally:
        if shadow is not None:
            shadow.release()
        gbuffer.release()
        gpu.release()
