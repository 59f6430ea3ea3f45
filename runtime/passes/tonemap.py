"""Tonemapping: linear HDR ``beauty`` → display-referred ``ldr``.

Reads: ``beauty`` (RGBA float linear radiance). Writes, in :attr:`textures`:
``ldr`` RGBA8 holding sRGB-encoded values (exposure × radiance through the
ACES filmic fit of Narkowicz 2015, then the sRGB transfer curve).
GL state set by :meth:`run`: no depth, stencil, culling or blending.
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.gl import stencil
from runtime.gl.readback import read_texture
from runtime.shaderlib import load_program

DEFAULT_EXPOSURE = 1.0


class TonemapPass:
    reads = ("beauty",)
    writes = ("ldr",)

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], *, exposure: float = DEFAULT_EXPOSURE):
        self.ctx = ctx
        self.size = (int(size[0]), int(size[1]))
        self.exposure = float(exposure)
        self.program = self.ldr = self.fbo = self._vao = None
        try:
            self.program = load_program(ctx, "common/fullscreen.vert", "tonemap/tonemap.frag")
            self.ldr = ctx.texture(self.size, 4, dtype="f1")
            self.fbo = ctx.framebuffer(color_attachments=[self.ldr])
            self._vao = ctx.vertex_array(self.program, [])
        except BaseException:
            self.release()
            raise

    @property
    def textures(self) -> dict[str, moderngl.Texture]:
        return {"ldr": self.ldr}

    def run(self, beauty: moderngl.Texture) -> None:
        stencil.set_stencil_test(False)
        self.ctx.enable_only(moderngl.NOTHING)
        self.fbo.use()
        beauty.use(0)
        self.program["u_beauty"].value = 0
        self.program["u_exposure"].value = self.exposure
        self._vao.render(moderngl.TRIANGLES, vertices=3)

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
