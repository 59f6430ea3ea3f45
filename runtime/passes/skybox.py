"""Skybox: the environment seen through background pixels.

Inputs: the G-buffer's ``position`` (alpha 0 = background) and the
environment's ``skybox`` cube (mip 0, linear radiance; a
:class:`~runtime.gpu_environment.GpuEnvironment`, or None).
Modifies ``lit`` (the lighting pass's RGBA32F output): its background
pixels get RGB = the skybox radiance along the view ray through the pixel
centre (bilinear, seamless), alpha 0; without an environment, the constant
``background`` radiance. Covered pixels are not touched.

GL state set by :meth:`run`: no depth or stencil test, no culling or
blending, seamless cube maps on.
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.camera import Camera
from runtime.gl import stencil
from runtime.frame import RenderPass
from runtime.gl.uniforms import set_uniforms
from runtime.gpu_environment import GpuEnvironment
from runtime.shaderlib import load_program

DEFAULT_BACKGROUND = (0.05, 0.06, 0.08)  # linear radiance where there is no environment


class SkyboxPass(RenderPass):
    name = "skybox"
    inputs = ("position",)
    modifies = ("lit",)

    def __init__(self, ctx: moderngl.Context, resources, environment: GpuEnvironment | None = None, *,
                 background=DEFAULT_BACKGROUND):
        self.ctx = ctx
        self.position = resources["position"]
        self._textures = {}
        self.environment = environment
        self.background = tuple(float(c) for c in background)
        self.program = self.fbo = self._vao = None
        try:
            self.program = load_program(ctx, "common/fullscreen.vert", "skybox/skybox.frag")
            self.fbo = ctx.framebuffer(color_attachments=[resources["lit"]])
            self._vao = ctx.vertex_array(self.program, [])
        except BaseException:
            self.release()
            raise

    def run(self, camera: Camera) -> None:
        ctx, program = self.ctx, self.program
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        ctx.enable_only(moderngl.NOTHING)
        self.fbo.use()
        self.position.use(0)
        env = self.environment
        if env is not None:
            env.enable_seamless()
            env.skybox.use(1)
        set_uniforms(program, {
            "u_position": 0, "u_skybox": 1,
            "u_has_environment": int(env is not None),
            "u_intensity": 1.0 if env is None else float(env.environment.intensity),
            "u_background": self.background,
            "u_size": tuple(float(c) for c in camera.size),
            "u_inv_focal": (1.0 / float(camera.proj[0, 0]), 1.0 / float(camera.proj[1, 1])),
            # GLSL mat3 is column-major: the bytes of the world->view rotation R (row-major) are R^T = view->world.
            "u_view_to_world": np.ascontiguousarray(camera.view[:3, :3], dtype=np.float32),
        }, optional=() if env is not None else ("u_skybox",))
        self._vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        if self._vao is not None:
            self._vao.release()
        stencil.release_framebuffer(self.ctx, self.fbo)
        if self.program is not None:
            self.program.release()
        self._vao = self.fbo = self.program = None
