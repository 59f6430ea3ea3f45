"""The multi pass of the glossy rays (docs/ssr.md, "Several rays where the surface turns fast").

A glossy pixel whose surface turns by more than ``turn[0]`` · α radians per pixel against its quad neighbours
that show the same surface (class :data:`~runtime.passes.ssr.classes.MULTI`; more than ``turn[1]`` · α, or
a lobe narrower than :data:`LOBE_PX` pixels, α < LOBE_PX × one pixel's angle:
:data:`~runtime.passes.ssr.classes.MULTI_FAST`; decided with the other classes by the Hi-Z level-0 pass) sends
``rays[0]`` (``rays[1]``) GGX lobe rays instead of one (``shaders/ssr/trace.frag`` with ``MULTI`` 1, drawn
over each class's pixels after the full-resolution trace, into its targets): on such a surface the 4 × 4
block's rays sample lobes turned away from the pixel's own. Ray k's sample is ``pixel_sample_k``
(``shaders/ssr/lobe.glsl``: stratified subsets of the 16-point set); the first is the one a glossy pixel
sends (written to ``ssr``, ``ssr_hit``, ``ray``, ``sample_ray``, ``sample_value``: the neighbours' resolve
is unchanged). The pass also sums the resolve's terms over the pixel's own rays (``tap_weight`` from the
pixel), and the composite (``resolve_multi``) adds the block's other rays at ``neighbour_weight``. A pixel
none of whose first :data:`MISS_STOP` rays hit stops there (the stop after misses: its weight scaled by
rays / traced).

Textures (frame size, nearest; written on the multi classes' pixels every frame, read only there): ``sum``
RGBA32F Σ w·(A·(``lit`` at the hit − env along the ray), A) and ``weight`` R32F Σ w over the pixel's rays.
"""

from __future__ import annotations

import moderngl

from runtime.frame import Output, create_texture
from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.passes.ssr import classes

RAYS = (4, 16)  # lobe rays a pixel of class MULTI, MULTI_FAST sends (1-16; 0: no such class)
TURN = (0.5, 2.0)  # ... whose surface turns by more than this × alpha radians per pixel
#: MULTI_FAST also takes the glossy pixels whose lobe is narrower than this many pixels (alpha below it × one
#: pixel's angle: the 4 × 4 block's lobes are then offset from the pixel's own by up to about one lobe width;
#: the 0.13 strips at 256 × 144, none at 640 × 360 or more with a 55° field of view; 0: none)
LOBE_PX = 3.0
NEIGHBOUR_WEIGHT = 1.0  # the resolve's weight of the 4 × 4 block's rays against the pixel's own
#: A pixel of class MULTI (MULTI_FAST) none of whose first 3 (5) rays hit anything traces no more of them (0: never):
#: the others are taken to miss too, at the traced rays' mean weight. Those first rays are spread over the lobe
#: (``pixel_sample_k``); a lobe that all of them leave without a hit rarely holds one elsewhere, and where none
#: does the cube stands for it exactly. Measured (docs/ssr-measurements.md, "The multi pass's cost"): the multi
#: pass 0.81-0.90x on the demo views, every bin of the curved receivers and the strips within 0.07 points (256 x 144,
#: 640 x 360); after 2 rays of a MULTI pixel curved/above 0.35-0.5 goes over 5 %, after 4 of a MULTI_FAST one +0.10
#: points.
MISS_STOP = (3, 5)
#: A pixel of either multi class whose roughness is at least WIDE[0] sends at least WIDE[1] rays: a wide lobe's
#: estimate from a few rays is noisy where the block's rays, from lobes turned away, weigh little (the cylinder
#: at 0.48 seen from above). No demo view has such pixels to speak of (docs/ssr-measurements.md, "Wide
#: lobes on fast-turning surfaces"). (2.0, 0): none.
WIDE = (0.3, 8)
_SUM = Output("ssr_multi_sum", 4, "f4", aov=False)
_WEIGHT = Output("ssr_multi_weight", 1, "f4", aov=False)


class MultiTrace:
    """The program, targets and framebuffer of the multi pass. ``attachments``: the full-resolution trace's
    colour targets (``ssr``, ``ssr_hit``, ``ray``, ``sample_ray``, ``sample_value``), ``class_depth`` the
    class buffer, ``defines`` the full-resolution trace's (``MULTI`` is added); ``rays``: per class (MULTI,
    MULTI_FAST) its rays a pixel; ``miss_stop``: per class the rays after which a pixel none of whose rays
    hit stops (:data:`MISS_STOP`); ``wide``: (roughness, rays), the fewest rays a pixel of either class from that
    roughness up sends (:data:`WIDE`)."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], defines: dict, attachments: list,
                 class_depth: moderngl.Texture, rays: tuple[int, int] = RAYS,
                 miss_stop: tuple[int, int] = MISS_STOP, wide: tuple[float, int] = WIDE):
        if len(rays) != 2 or not all(0 <= int(k) <= 16 for k in rays):
            raise ValueError(f"ssr multi_rays {rays!r}: expected two counts of 0-16 (MULTI, MULTI_FAST)")
        if len(miss_stop) != 2 or not all(0 <= int(k) <= 16 for k in miss_stop):
            raise ValueError(f"ssr multi_miss_stop {miss_stop!r}: expected two counts of 0-16 (MULTI, MULTI_FAST)")
        if len(wide) != 2 or not 0 <= int(wide[1]) <= 16:
            raise ValueError(f"ssr multi_wide {wide!r}: expected a roughness and a count of 0-16")
        self.ctx = ctx
        self.rays = tuple(int(k) for k in rays)
        self.miss_stop = tuple(int(k) for k in miss_stop)
        self.wide = (float(wide[0]), int(wide[1]))
        self.program = self.vao = self.sum = self.weight = self.fbo = None
        try:
            self.program = classes.fullscreen_at(ctx, "ssr/trace.frag", {**defines, "MULTI": 1})
            self.vao = ctx.vertex_array(self.program, [])
            self.sum = create_texture(ctx, _SUM, size)
            self.weight = create_texture(ctx, _WEIGHT, size)
            self.fbo = ctx.framebuffer(color_attachments=list(attachments) + [self.sum, self.weight],
                                       depth_attachment=class_depth)
        except BaseException:
            self.release()
            raise

    def draw(self) -> None:
        """Trace each multi class's pixels with its rays (the program's other uniforms set)."""
        for code, rays, stop in zip((classes.MULTI, classes.MULTI_FAST), self.rays, self.miss_stop):
            if rays > 0:
                set_uniforms(self.program, {"u_pixel_rays": rays, "u_miss_stop": stop,
                                            "u_wide_roughness": self.wide[0], "u_wide_rays": max(rays, self.wide[1])})
                classes.draw_class(self.ctx, self.fbo, self.vao, code, "==")

    def release(self) -> None:
        if self.vao is not None:
            self.vao.release()
        stencil.release_framebuffer(self.ctx, self.fbo)
        for obj in (self.sum, self.weight, self.program):
            if obj is not None:
                obj.release()
        self.program = self.vao = self.sum = self.weight = self.fbo = None
