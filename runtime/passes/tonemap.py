"""Tonemapping: linear HDR ``beauty`` (+ ``bloom``) → display-referred ``ldr``.

Reads: ``beauty`` and ``bloom`` (RGBA float linear radiance). Writes, in
:attr:`textures`: ``ldr`` RGBA8 holding sRGB-encoded values:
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

from runtime.gl import stencil
from runtime.gl.readback import read_texture
from runtime.passes.bloom import DEFAULT_STRENGTH
from runtime.shaderlib import load_program

DEFAULT_EXPOSURE = 1.0


class TonemapPass:
    reads = ("beauty", "bloom")
    writes = ("ldr",)

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], *, exposure: float = DEFAULT_EXPOSURE,
                 bloom_strength: float = DEFAULT_STRENGTH):
        self.ctx = ctx
        self.size = (int(size[0]), int(size[1]))
        self.exposure = float(exposure)
        self.bloom_strength = float(bloom_strength)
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

    def run(self, beauty: moderngl.Texture, bloom: moderngl.Texture | None = None) -> None:
        """``bloom`` None: no bloom (the beauty alone is tonemapped)."""
        stencil.set_stencil_test(False)
        self.ctx.enable_only(moderngl.NOTHING)
        self.fbo.use()
        beauty.use(0)
        self.program["u_beauty"].value = 0
        (bloom or beauty).use(1)
        self.program["u_bloom"].value = 1
        self.program["u_bloom_strength"].value = self.bloom_strength if bloom is not None else 0.0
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
