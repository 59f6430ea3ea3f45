"""Direct lighting: ambient clear, then one additive full-screen draw per light.

Reads: the G-buffer's ``position``, ``normal``, ``albedo``, ``material``, and
each light's ``visibility`` (R32F, from whatever shadow pass the light uses).
Writes, exposed in :attr:`textures`: ``beauty`` RGBA32F linear HDR radiance
(alpha 1 covered, 0 background), before bloom and tonemapping.

Model (a placeholder until the PBR issue): Lambert diffuse plus
energy-normalised Blinn-Phong with the exponent matched to GGX
(n = 2/α² − 2, α = roughness²), F0 = mix(0.04, albedo, metallic). A point
light of ``color`` × ``intensity`` gives irradiance ``color·intensity·cosθ / d²``.

GL state set by :meth:`run`: no depth or stencil test, no culling; blending
off for the ambient clear, ONE + ONE for the lights.
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.camera import Camera
from runtime.gl import stencil
from runtime.gl.readback import read_texture
from runtime.passes.gbuffer import GBufferPass
from runtime.scene import Light
from runtime.shaderlib import load_program

DEFAULT_AMBIENT = (0.03, 0.03, 0.035)  # linear radiance of the stand-in environment
DEFAULT_BACKGROUND = (0.05, 0.06, 0.08)

_GBUFFER_INPUTS = ("position", "normal", "albedo", "material")


class LightingPass:
    reads = tuple(f"gbuffer.{name}" for name in _GBUFFER_INPUTS) + ("visibility:<light>",)
    writes = ("beauty",)

    def __init__(self, ctx: moderngl.Context, gbuffer: GBufferPass, *, ambient=DEFAULT_AMBIENT,
                 background=DEFAULT_BACKGROUND):
        self.ctx = ctx
        self.gbuffer = gbuffer
        self.size = gbuffer.size
        self.ambient = tuple(float(c) for c in ambient)
        self.background = tuple(float(c) for c in background)
        self.ambient_program = self.direct_program = None
        self.beauty = self.fbo = None
        self._vaos: list[moderngl.VertexArray] = []
        try:
            self.ambient_program = load_program(ctx, "common/fullscreen.vert", "lighting/ambient.frag")
            self.direct_program = load_program(ctx, "common/fullscreen.vert", "lighting/direct.frag")
            self.beauty = ctx.texture(self.size, 4, dtype="f4")
            self.beauty.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self.fbo = ctx.framebuffer(color_attachments=[self.beauty])
            self._ambient_vao = ctx.vertex_array(self.ambient_program, [])
            self._direct_vao = ctx.vertex_array(self.direct_program, [])
            self._vaos = [self._ambient_vao, self._direct_vao]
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

    def run(self, camera: Camera, lights: list[tuple[Light, moderngl.Texture]]) -> None:
        """Ambient, then every (light, visibility texture) pair added on top."""
        ctx = self.ctx
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        ctx.enable_only(moderngl.NOTHING)
        self.fbo.use()
        self._bind_gbuffer(self.ambient_program)
        self.ambient_program["u_ambient"].value = self.ambient
        self.ambient_program["u_background"].value = self.background
        self._ambient_vao.render(moderngl.TRIANGLES, vertices=3)

        program = self.direct_program
        self._bind_gbuffer(program)
        program["u_eye"].value = tuple(float(c) for c in camera.eye)
        program["u_visibility"].value = len(_GBUFFER_INPUTS)
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.blend_equation = moderngl.FUNC_ADD
        for light, visibility in lights:
            visibility.use(len(_GBUFFER_INPUTS))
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
        for obj in (self.beauty, self.ambient_program, self.direct_program):
            if obj is not None:
                obj.release()
        self.fbo = self.beauty = self.ambient_program = self.direct_program = None
