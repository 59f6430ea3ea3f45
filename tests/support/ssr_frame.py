"""The SSR frame built pass by pass for the tests and scripts (G-buffer → lighting → skybox → SSR → composite).

Moved here from tests/test_ssr.py so that tests/support/ssr_measure.py, tests/test_ssr_glossy.py and
scripts/ssr_glossy.py build the same frame. Shadows are left out (visibility 1): they do not matter
to the reflection (``visibility`` gives a light another visibility image).
"""

from __future__ import annotations

import numpy as np

from penumbra_core.render_settings import SSRSettings
from runtime.camera import Camera
from runtime.frame import Output, read_output
from runtime.gpu_environment import GpuEnvironment
from runtime.gpu_scene import GpuScene
from runtime.passes.gbuffer import GBufferPass
from runtime.passes.lighting import DEFAULT_AMBIENT, LightingPass, visibility_name
from runtime.passes.skybox import SkyboxPass
from runtime.passes.ssr import ReflectionCompositePass, SSRPass
from runtime.passes.ssr.still import StillAccumulator, run_averaged
from tests.support import ssr_reference as R
from tests.support import ssr_scenes as S

CUTOFF = SSRSettings().roughness_cutoff
from runtime.passes.ssr.trace import LOBE_ROUGHNESS  # below it a pixel sends the mirror ray (above: a lobe ray)
_RGBA = Output("rgba", 4, "f4")


class Frame:
    """G-buffer + lighting + skybox of one view, with the AOVs the references read.

    ``ambient``: the uniform environment's radiance without an environment (the lighting's and the SSR's);
    ``visibility``: light name → (H, W) float32 visibility in [0, 1], top row first, that light's
    ``visibility:<light>`` (default 1 everywhere)."""

    def __init__(self, ctx, scene, view, size=S.SIZE, *, ambient=DEFAULT_AMBIENT, visibility: dict | None = None):
        self.ctx, self.scene = ctx, scene
        self.ambient = tuple(float(c) for c in ambient)
        self.visibility = dict(visibility or {})
        self.camera = Camera.from_view(scene.view(view), size)
        self._objects = []
        self.gpu_scene = self._keep(GpuScene(ctx, scene))
        self.environment = self._keep(GpuEnvironment(ctx, scene.environment)) if scene.environment else None
        self.gbuffer = self._keep(GBufferPass(ctx, self.gpu_scene, size))
        self.resources = dict(self.gbuffer.resources)
        for light in scene.lights:
            image = self.visibility.get(light.name)
            image = np.ones((size[1], size[0]), np.float32) if image is None else np.asarray(image, np.float32)
            data = np.ascontiguousarray(image[::-1]).tobytes()  # GL: bottom row first
            self.resources[visibility_name(light)] = self._keep(ctx.texture(size, 1, data, dtype="f4"))
        self.lighting = self._keep(LightingPass(ctx, self.resources, scene.lights, self.environment,
                                                ambient=self.ambient, direct=bool(scene.lights)))
        self.resources.update(self.lighting.resources)
        self.skybox = self._keep(SkyboxPass(ctx, self.resources, self.environment))
        for frame_pass in (self.gbuffer, self.lighting, self.skybox):
            frame_pass.run(self.camera)
        outputs = {o.name: o for o in self.gbuffer.outputs + self.lighting.outputs}
        self.aov = {name: read_output(self.resources[name], outputs[name])
                    for name in ("position", "normal", "material", "albedo", "lit", "env_specular")}
        self.covered = self.aov["position"][..., 3] > 0.5
        self.roughness = self.aov["material"][..., 1]
        self.traced = self.covered & (self.roughness < CUTOFF)
        # the pixels whose ssr / ssr_hit hold the mirror ray (the glossy ones hold their lobe ray)
        self.mirror_traced = self.covered & (self.roughness < LOBE_ROUGHNESS)

    def _pass_options(self, settings: SSRSettings, pass_options):
        """SSRPass keywords as the renderer gives them (the scene's meshes for the second depth layer when
        ``settings.back_layer``, the scene's lights), then ``pass_options``."""
        return {"gpu_scene": self.gpu_scene if settings.back_layer else None, "lights": self.scene.lights,
                **(pass_options or {})}

    def _keep(self, obj):
        self._objects.append(obj)
        return obj

    def ssr(self, pass_options=None, **settings):
        """(ssr, ssr_hit, ray length) of an SSR pass with these settings; the pass is released."""
        settings = SSRSettings(**settings)
        ssr = SSRPass(self.ctx, self.resources, settings, **self._pass_options(settings, pass_options))
        try:
            ssr.use_environment(self.environment, self.ambient)  # as the composite hands it (the hits' re-shading reads it)
            ssr.run(self.camera)
            return (ssr.read_aov(ssr.outputs[0], self.camera), ssr.read_aov(ssr.outputs[1], self.camera),
                    ssr.read_ray())
        finally:
            ssr.release()

    def hit_points(self, pass_options=None, **settings) -> np.ndarray:
        """(N, 3) world points of every hit (confidence > 0.5) of an SSR pass with these settings: the
        full-resolution rays' (``ssr_hit``) and the half-resolution pass's; the pass is released."""
        settings = SSRSettings(**settings)
        ssr = SSRPass(self.ctx, self.resources, settings, **self._pass_options(settings, pass_options))
        try:
            ssr.use_environment(self.environment, self.ambient)
            ssr.run(self.camera)
            a, hit = ssr.read_aov(ssr.outputs[0], self.camera), ssr.read_aov(ssr.outputs[1], self.camera)
            _, ray, value = ssr.read_half()
        finally:
            ssr.release()
        half = (ray[..., 3] > 0.0) & (value[..., 3] > 0.5)
        return np.concatenate([hit[a[..., 3] > 0.5][:, :3], ray[half][:, :3]])

    def composite(self, ssr_settings: SSRSettings | None, pass_options=None, ssr_frames: int = 1, **options):
        """(beauty, reflection RGBA: alpha = the SSR mask used) of the composite, with SSR or without; with
        ``ssr_frames`` > 1 the mean of that many frames of moved lobe samples (runtime/passes/ssr/still.py).

        Built in the renderer's order: the composite before the first frame (it hands the SSR pass
        the environment its missed lobe rays see)."""
        ssr = SSRPass(self.ctx, self.resources, ssr_settings, **self._pass_options(ssr_settings, pass_options)) \
            if ssr_settings is not None else None
        composite = None
        try:
            resources = {**self.resources, **(ssr.resources if ssr else {})}
            composite = ReflectionCompositePass(self.ctx, resources, self.environment, ssr=ssr,
                                                **{"ambient": self.ambient, **options})
            if ssr is not None and ssr_frames > 1:
                accumulator = StillAccumulator(self.ctx, composite)
                try:
                    run_averaged(ssr, accumulator, lambda: (ssr.run(self.camera), composite.run(self.camera)),
                                 ssr_frames)
                finally:
                    accumulator.release()
            else:
                if ssr is not None:
                    ssr.run(self.camera)
                composite.run(self.camera)
            return (read_output(composite.resources["beauty"], _RGBA),
                    read_output(composite.resources["reflection"], _RGBA))
        finally:
            for frame_pass in (composite, ssr):
                if frame_pass is not None:
                    frame_pass.release()

    def mirror_reference(self):
        return R.mirror_reference(self.aov["position"], self.aov["normal"], self.camera, self.scene,
                                  covered=self.mirror_traced)

    def tracer(self) -> R.Tracer:
        """The Embree tracer of the frame's scene, built once (the glossy reference and the hit shading share it)."""
        if not hasattr(self, "_tracer"):
            self._tracer = R.Tracer(self.scene)
        return self._tracer

    def hit_shading(self) -> R.HitShading:
        """What an on-screen hit sends back along its ray (ssr_reference.HitShading), cached: the SSR re-shades
        its hits toward the ray (runtime.passes.ssr.trace.TOWARD_RAY)."""
        if not hasattr(self, "_hit_shading"):
            self._hit_shading = R.HitShading(self.scene, self.aov["lit"], self.aov["env_specular"], self.camera,
                                             self.tracer(), gbuffer=self.aov, visibility=self.visibility)
        return self._hit_shading

    def metrics(self, ssr, ssr_hit, reference):
        return R.mirror_metrics(ssr, ssr_hit, self.aov["lit"], reference, self.camera, pixels_mask=self.mirror_traced,
                                position=self.aov["position"], hit_radiance=self.hit_shading())

    def release(self):
        for obj in reversed(self._objects):
            obj.release()
