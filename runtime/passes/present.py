"""Present: draws the frame's display image into the window's framebuffer.

Reads: a display-encoded RGBA8 texture (the tonemapped ``ldr``). Writes: the
context's default framebuffer (``ctx.screen``), scaled to the viewport.
"""

from __future__ import annotations

import moderngl

from runtime.gl import stencil
from runtime.shaderlib import load_program


class PresentPass:
    reads = ("ldr",)
    writes = ("screen",)

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self.program = self._vao = None
        try:
            self.program = load_program(ctx, "common/fullscreen.vert", "present/present.frag")
            self._vao = ctx.vertex_array(self.program, [])
        except BaseException:
            self.release()
            raise

    def run(self, image: moderngl.Texture, viewport: tuple[int, int]) -> None:
        stencil.set_stencil_test(False)
        self.ctx.enable_only(moderngl.NOTHING)
        self.ctx.screen.use()
        self.ctx.screen.viewport = (0, 0, *viewport)
        image.filter = (moderngl.LINEAR, moderngl.LINEAR)
        image.use(0)
        self.program["u_image"].value = 0
        self.program["u_viewport"].value = tuple(float(v) for v in viewport)
        self._vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        for obj in (self._vao, self.program):
            if obj is not None:
                obj.release()
        self._vao = self.program = None
