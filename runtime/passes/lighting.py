"""PBR lighting: image based lighting clear, then one additive full-screen draw per light.

Reads: the G-buffer's ``position``, ``normal``, ``albedo``, ``material``;
each light's ``visibility`` (R32F, from whatever shadow pass the light uses);
the environment's ``irradiance`` and ``specular`` cubes and ``brdf_lut``
(a :class:`~runtime.gpu_environment.GpuEnvironment`, or None).
Writes, exposed in :attr:`textures`: ``beauty`` RGBA32F linear HDR radiance
(alpha 1 covered, 0 background; the background's RGB is left 0 for the
skybox pass), before bloom and tonemapping.

Model (formulas in docs/runtime.md, code in ``shaders/lighting/brdf.glsl``):
Cook-Torrance with the GGX NDF (α = roughness², perceptual roughness clamped
to ≥ 0.045 for lights), height-correlated Smith visibility (Heitz 2014),
Schlick Fresnel with F0 = mix(0.04, base colour, metallic), Lambert diffuse
× (1 − metallic) × (1 − F(v·h)). A point light of ``color`` × ``intensity``
gives irradiance ``color·intensity·n·l / d²`` at distance d, times its
visibility. IBL (``shaders/lighting/environment.frag``): diffuse = (1 −
metallic)(1 − E_spec) base colour × irradiance-cube(n) (which holds E/π),
specular = prefiltered(reflect(−v, n), lod = roughness·(levels − 1)) × E_spec,
E_spec = F0·A + B from the split-sum LUT. Without an environment the scene
sits in a uniform environment of radiance ``ambient`` (default
:data:`DEFAULT_AMBIENT`, dim grey-blue; (0, 0, 0) gives direct light only),
with (A, B) from Karis' analytic fit.

GL state set by :meth:`run`: no depth or stencil test, no culling, seamless
cube maps on; blending off for the environment clear, ONE + ONE for the lights.
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.camera import Camera
from runtime.gl import stencil
from runtime.gl.readback import read_texture
from runtime.gpu_environment import GpuEnvironment
from runtime.passes.gbuffer import GBufferPass
from runtime.scene import Light
from runtime.shaderlib import load_program

DEFAULT_AMBIENT = (0.03, 0.03, 0.035)  # linear radiance of the stand-in uniform environment

_GBUFFER_INPUTS = ("position", "normal", "albedo", "material")
_ENV_UNITS = {"u_irradiance": 4, "u_specular": 5, "u_brdf_lut": 6}
_VISIBILITY_UNIT = 4


class LightingPass:
    reads = tuple(f"gbuffer.{name}" for name in _GBUFFER_INPUTS) + (
        "visibility:<light>", "environment.irradiance", "environment.specular", "environment.brdf_lut")
    writes = ("beauty",)

    def __init__(self, ctx: moderngl.Context, gbuffer: GBufferPass, environment: GpuEnvironment | None = None, *,
                 ambient=DEFAULT_AMBIENT):
        self.ctx = ctx
        self.gbuffer = gbuffer
        self.environment = environment
        self.size = gbuffer.size
        self.ambient = tuple(float(c) for c in ambient)
        self.environment_program = self.direct_program = None
        self.beauty = self.fbo = None
        self._vaos: list[moderngl.VertexArray] = []
        try:
            self.environment_program = load_program(ctx, "common/fullscreen.vert", "lighting/environment.frag")
            self.direct_program = load_program(ctx, "common/fullscreen.vert", "lighting/direct.frag")
            self.beauty = ctx.texture(self.size, 4, dtype="f4")
            self.beauty.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self.beauty.repeat_x = self.beauty.repeat_y = False
            self.fbo = ctx.framebuffer(color_attachments=[self.beauty])
            self._environment_vao = ctx.vertex_array(self.environment_program, [])
            self._direct_vao = ctx.vertex_array(self.direct_program, [])
            self._vaos = [self._environment_vao, self._direct_vao]
        except BaseException:
            self.release()
            raise

    @property
    def textures(self) -> dict[str, moderngl.Texture]:
        return {"beauty": self.beauty}

    def _bind_gbuffer(self, program: moderngl.Program) -> None:
        textures = self.gbuffer.textures
        for unit, name in enumerate(_GBUFFER_INPUTS):
            uniform = f"u_{name}"
            if uniform in program:
                textures[name].use(unit)
                program[uniform].value = unit

    def _run_environment(self, camera: Camera) -> None:
        program = self.environment_program
        self._bind_gbuffer(program)
        for name, unit in _ENV_UNITS.items():
            if name in program:
                program[name].value = unit
        env = self.environment
        if env is not None:
            env.enable_seamless()
            env.irradiance.use(_ENV_UNITS["u_irradiance"])
            env.specular.use(_ENV_UNITS["u_specular"])
            env.brdf_lut.use(_ENV_UNITS["u_brdf_lut"])
            program["u_specular_levels"].value = env.levels
        program["u_environment_intensity"].value = 1.0 if env is None else float(env.environment.intensity)
        program["u_has_environment"].value = int(env is not None)
        program["u_ambient"].value = self.ambient
        program["u_eye"].value = tuple(float(c) for c in camera.eye)
        self._environment_vao.render(moderngl.TRIANGLES, vertices=3)

    def run(self, camera: Camera, lights: list[tuple[Light, moderngl.Texture]]) -> None:
        """Image based lighting, then every (light, visibility texture) pair added on top."""
        ctx = self.ctx
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        ctx.enable_only(moderngl.NOTHING)
        self.fbo.use()
        self._run_environment(camera)

        program = self.direct_program
        self._bind_gbuffer(program)
        program["u_eye"].value = tuple(float(c) for c in camera.eye)
        program["u_visibility"].value = _VISIBILITY_UNIT
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.blend_equation = moderngl.FUNC_ADD
        for light, visibility in lights:
            visibility.use(_VISIBILITY_UNIT)
            program["u_light_position"].value = tuple(float(c) for c in light.position)
            program["u_light_radiance"].value = tuple(float(c) * light.intensity for c in light.color)
            self._direct_vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.disable(moderngl.BLEND)

    def read(self) -> np.ndarray:
        """(H, W, 4) float32 beauty, top row first."""
        return read_texture(self.beauty)

    def release(self) -> None:
        for vao in self._vaos:
            vao.release()
        self._vaos = []
        stencil.release_framebuffer(self.ctx, self.fbo)
        for obj in (self.beauty, self.environment_program, self.direct_program):
            if obj is not None:
                obj.release()
        self.fbo = self.beauty = self.environment_program = self.direct_program = None
