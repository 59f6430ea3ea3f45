"""The multi pass of the glossy rays (docs/ssr.md, "Several rays where the surface turns fast").

A glossy pixel whose surface turns by more than ``multi_turn`` · α radians per pixel (class
:data:`~runtime.passes.ssr.classes.MULTI`, decided with the others by the Hi-Z level-0 pass) sends
``rays`` GGX lobe rays instead of one (``shaders/ssr/trace.frag`` with ``MULTI`` 1, drawn over that class's
pixels after the full-resolution trace, into the same targets): on such a surface the 4 × 4 block's rays
sample lobes turned away from the pixel's own, so its resolve (``shaders/ssr/composite.frag``,
``resolve_multi``) takes its own rays at full weight and the block's at ``neighbour_weight``. Its first
ray is the one a glossy pixel sends (``pixel_sample``: written to ``ssr``, ``ssr_hit``, ``ray``,
``sample_ray``, ``sample_value``, so that the neighbours' resolve is unchanged); ray k is ``pixel_sample_k``
(``shaders/ssr/lobe.glsl``: a stratified subset of the 16-point set).

Textures (nearest, written with imageStore every frame on every MULTI pixel, read only there):
``ray`` and ``value`` RGBA32F of (W, ``rays`` · H), ray k of pixel (x, y) at (x, y + k·H) (GL rows), as the
pass's ``sample_ray`` / ``sample_value``: (hit point, density) or (direction, −density), and
(A·(``lit`` at the hit − env along the ray), A).
"""

from __future__ import annotations

import moderngl

from runtime.frame import Output, create_texture
from runtime.passes.ssr import classes

RAYS = 4  # lobe rays a MULTI pixel sends (1, 2, 4, 8 or 16: pixel_sample_k's stratified subsets)
TURN = 0.5  # glossy pixels whose surface turns by more than this × alpha radians per pixel are MULTI
NEIGHBOUR_WEIGHT = 1.0  # the resolve's weight of the 4 × 4 block's rays against the pixel's own
_RAY = Output("ssr_multi_ray", 4, "f4", aov=False)
_VALUE = Output("ssr_multi_value", 4, "f4", aov=False)


class MultiTrace:
    """The program and targets of the multi pass for a frame of ``size`` = (W, H); ``defines`` the
    full-resolution trace's (``MULTI`` and ``MULTI_RAYS`` are added)."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], defines: dict, rays: int = RAYS):
        if rays not in (1, 2, 4, 8, 16):
            raise ValueError(f"ssr multi_rays {rays!r}: expected 1, 2, 4, 8 or 16 (pixel_sample_k's subsets)")
        self.ctx = ctx
        self.rays = int(rays)
        self.size = (int(size[0]), int(size[1]))
        self.program = self.vao = self.ray = self.value = None
        try:
            self.program = classes.fullscreen_at(ctx, "ssr/trace.frag", {**defines, "MULTI": 1, "MULTI_RAYS": self.rays})
            self.vao = ctx.vertex_array(self.program, [])
            layout = (self.size[0], self.size[1] * self.rays)
            self.ray = create_texture(ctx, _RAY, layout)
            self.value = create_texture(ctx, _VALUE, layout)
        except BaseException:
            self.release()
            raise

    def draw(self, fbo: moderngl.Framebuffer) -> None:
        """Trace the MULTI pixels into ``fbo`` (the full-resolution trace's, class buffer attached; the
        program's uniforms set) and the two images."""
        self.ray.bind_to_image(0, read=False, write=True)
        self.value.bind_to_image(1, read=False, write=True)
        classes.draw_class(self.ctx, fbo, self.vao, classes.MULTI, "==")
        self.ctx.memory_barrier()

    def release(self) -> None:
        if self.vao is not None:
            self.vao.release()
        for obj in (self.ray, self.value, self.program):
            if obj is not None:
                obj.release()
        self.program = self.vao = self.ray = self.value = None
