"""The second depth layer: how far each visible surface extends behind itself (docs/ssr.md, "Thickness").

A depth peel of one layer (McGuire & Mara 2014 discuss it as the cheapest way for a screen-space
trace to know thickness): every render mesh drawn again, two-sided, keeping per pixel the nearest
fragment behind the G-buffer's visible surface (farther than it by more than
:data:`SEPARATION` of its depth). For a closed object that is its back: a ray that passes behind
the visible front of a ball but in front of its back runs into the ball's hidden side. Where nothing
lies behind (a floor seen from above, the background) the layer holds 0, and the trace falls back to
the ``thickness`` setting.

Writes ``texture``: R32F (W, H), linear view depth in metres (0: nothing behind). Needs the
G-buffer's ``position`` (RGBA32F world xyz). GL state set by :meth:`run`: depth test LESS with depth
writes on its own depth buffer, no culling, no blending, stencil test and depth clamp off.
"""

from __future__ import annotations

import moderngl

from runtime.camera import Camera, gl_bytes
from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.gpu_scene import GpuScene
from runtime.shaderlib import load_program

SEPARATION = 1e-3  # a surface behind must lie this fraction of the visible depth beyond it (float32 positions)


class BackDepthLayer:
    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, size: tuple[int, int]):
        self.ctx = ctx
        self.size = (int(size[0]), int(size[1]))
        self.program = self.texture = self.depth = self.fbo = None
        self._vaos = []
        try:
            self.program = load_program(ctx, "ssr/back_depth.vert", "ssr/back_depth.frag")
            self.texture = ctx.texture(self.size, 1, dtype="f4")
            self.texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self.depth = ctx.depth_renderbuffer(self.size)
            self.fbo = ctx.framebuffer(color_attachments=[self.texture], depth_attachment=self.depth)
            self._vaos = gpu_scene.mesh_vaos(self.program)
        except BaseException:
            self.release()
            raise

    def run(self, position: moderngl.Texture, camera: Camera) -> None:
        ctx = self.ctx
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        ctx.enable_only(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        position.use(0)
        set_uniforms(self.program, {"u_view_proj": gl_bytes(camera.view_proj), "u_view": gl_bytes(camera.view),
                                    "u_position": 0, "u_separation": SEPARATION})
        for gmesh, vao in self._vaos:
            if gmesh.index_count:
                vao.render(moderngl.TRIANGLES, vertices=gmesh.index_count)

    def release(self) -> None:
        for _, vao in self._vaos:
            vao.release()
        self._vaos = []
        stencil.release_framebuffer(self.ctx, self.fbo)
        for obj in (self.depth, self.texture, self.program):
            if obj is not None:
                obj.release()
        self.fbo = self.depth = self.texture = self.program = None
