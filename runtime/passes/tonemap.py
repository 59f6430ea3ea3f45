"""Tonemapping: linear HDR ``beauty`` (+ ``bloom``) → display-referred ``ldr``.

Inputs: ``beauty`` and ``bloom`` (RGBA float linear radiance; without
``bloom`` the beauty alone is tonemapped). Output: ``ldr`` RGBA8 holding
sRGB-encoded values:
``srgb(aces(exposure · lerp(beauty, bloom, bloom_strength)))``, with the
ACES filmic fit of Narkowicz 2015, ``aces(x) = clamp(x(2.51x + 0.03) /
(x(2.43x + 0.59) + 0.14), 0, 1)`` per channel, and the exact sRGB transfer
curve. ``lerp(beauty, bloom, s) = beauty + s·(bloom − beauty)``: a fraction
s of the light is moved into the blur, the total is kept.
GL state set by :meth:`run`: no depth, stencil, culling or blending.
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.frame import Output, RenderPass, create_texture
from runtime.gl import stencil
from runtime.gl.readback import read_texture
from runtime.gl.uniforms import set_uniforms
from runtime.passes.bloom import DEFAULT_STRENGTH
from runtime.shaderlib import load_program

DEFAULT_EXPOSURE = 1.0
OUTPUT = Output("ldr", 4, "f1", "the display image: tonemapped, sRGB-encoded 8-bit", channels=3)


class TonemapPass(RenderPass):
    name = "tonemap"
    outputs = (OUTPUT,)

    def __init__(self, ctx: moderngl.Context, resources, *, exposure: float = DEFAULT_EXPOSURE,
                 bloom_strength: float = DEFAULT_STRENGTH):
        self.ctx = ctx
        self.beauty = resources["beauty"]
        self.bloom = resources.get("bloom")
        self.inputs = ("beauty",) if self.bloom is None else ("beauty", "bloom")
        self.size = tuple(self.beauty.size)
        self.exposure = float(exposure)
        self.bloom_strength = float(bloom_strength)
        self.program = self.ldr = self.fbo = self._vao = None
        try:
            self.program = load_program(ctx, "common/fullscreen.vert", "tonemap/tonemap.frag")
            self.ldr = create_texture(ctx, OUTPUT, self.size)
            self.fbo = ctx.framebuffer(color_attachments=[self.ldr])
            self._vao = ctx.vertex_array(self.program, [])
        except BaseException:
            self.release()
            raise

    @property
    def _textures(self) -> dict[str, moderngl.Texture]:
        return {"ldr": self.ldr}

    @property
    def textures(self) -> dict[str, moderngl.Texture]:
        return self.resources

    def run(self, camera=None) -> None:
        stencil.set_stencil_test(False)
        self.ctx.enable_only(moderngl.NOTHING)
        self.fbo.use()
        self.beauty.use(0)
        (self.bloom or self.beauty).use(1)
        set_uniforms(self.program, {"u_beauty": 0, "u_bloom": 1, "u_exposure": self.exposure,
                                    "u_bloom_strength": self.bloom_strength if self.bloom is not None else 0.0})
        self._vao.render(moderngl.TRIANGLES, vertices=3)

    def read_aov(self, output, camera) -> np.ndarray:
        """(H, W, 3) uint8 sRGB, as written to PNG."""
        return self.read()[:, :, :3]

    def read(self) -> np.ndarray:
        """(H, W, 4) uint8 sRGB-encoded, top row first."""
        return read_texture(self.ldr)

    def release(self) -> None:
        if self._vao is not None:
            self._vao.release()
        stencil.release_framebuffer(self.ctx, self.fbo)
        for obj in (self.ldr, self.program):
            if obj is not None:
                obj.release()
        self._vao = self.fbo = self.ldr = self.program = None
