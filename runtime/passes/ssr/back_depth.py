"""The second depth layer: how far each visible surface extends behind itself (docs/ssr.md, "Thickness").

A depth peel of one layer (McGuire & Mara 2014 discuss it as the cheapest way for a screen-space
trace to know thickness): every render mesh drawn again, two-sided, keeping per pixel the nearest
fragment behind the G-buffer's visible surface (farther than it by more than
:data:`SEPARATION` of its depth). For a closed object that is its back: a ray that passes behind
the visible front of a ball but in front of its back runs into the ball's hidden side. Where nothing
lies behind (a floor seen from above, the background) the layer holds 0, and the trace falls back to
the ``thickness`` setting.

Instanced draws (``instanced=True``, the default): each shared render mesh (``GpuScene.mesh_instances``) is
drawn with one instanced draw of all its instances (``gpu_scene.draw_instance_groups``, program
``INSTANCED``: the vertex stage places each vertex by its instance's row, as the G-buffer does), every other
mesh as before; the instances' expanded copies are then never uploaded for this layer. ``instanced=False``
draws the expanded world-space copies. Like the expanded draw, nothing is culled. :attr:`draw_calls` counts
the draws of the last run.

Writes ``texture``: R32F (W, H), linear view depth in metres (0: nothing behind). Needs the
G-buffer's ``position`` (RGBA32F world xyz). GL state set by :meth:`run`: depth test LESS with depth
writes on its own depth buffer, no culling, no blending, stencil test and depth clamp off.
"""

from __future__ import annotations

import moderngl

from runtime.camera import Camera, gl_bytes
from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.gpu_scene import GpuScene, draw_instance_groups
from runtime.shaderlib import load_program

SEPARATION = 1e-3  # a surface behind must lie this fraction of the visible depth beyond it (float32 positions)


class BackDepthLayer:
    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, size: tuple[int, int], *, instanced: bool = True):
        self.ctx = ctx
        self.size = (int(size[0]), int(size[1]))
        self.program = self.instanced_program = self.texture = self.depth = self.fbo = None
        self._vaos, self._instanced_vaos = [], []
        #: Draws issued by the last run (an instanced draw counts one).
        self.draw_calls = 0
        try:
            self.program = load_program(ctx, "ssr/back_depth.vert", "ssr/back_depth.frag")
            if instanced and gpu_scene.mesh_instances:
                self.instanced_program = load_program(ctx, "ssr/back_depth.vert", "ssr/back_depth.frag",
                                                      defines={"INSTANCED": 1})
            self.texture = ctx.texture(self.size, 1, dtype="f4")
            self.texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self.depth = ctx.depth_renderbuffer(self.size)
            self.fbo = ctx.framebuffer(color_attachments=[self.texture], depth_attachment=self.depth)
            self._vaos, self._instanced_vaos = gpu_scene.mesh_arrays(self.program, self.instanced_program)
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
        for program in (self.program, self.instanced_program):
            if program is not None:
                set_uniforms(program, {"u_view_proj": gl_bytes(camera.view_proj), "u_view": gl_bytes(camera.view),
                                       "u_eye": tuple(float(v) for v in camera.eye), "u_position": 0,
                                       "u_separation": SEPARATION})
        self.draw_calls = 0
        for gmesh, vao in self._vaos:
            if gmesh.index_count:
                vao.render(moderngl.TRIANGLES, vertices=gmesh.index_count)
                self.draw_calls += 1
        self.draw_calls += draw_instance_groups(self._instanced_vaos, moderngl.TRIANGLES, lambda gmesh: True)

    def release(self) -> None:
        for _, vao in self._vaos + self._instanced_vaos:
            vao.release()
        self._vaos, self._instanced_vaos = [], []
        stencil.release_framebuffer(self.ctx, self.fbo)
        for obj in (self.depth, self.texture, self.program, self.instanced_program):
            if obj is not None:
                obj.release()
        self.fbo = self.depth = self.texture = self.program = self.instanced_program = None
