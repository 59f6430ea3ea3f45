"""The reflection mip chains: SSR colour and mask blurred together, level by level.

Two RGBA16F textures of the frame size with ``levels`` mips (GL sizes, each
level halved and rounded down):

- ``colour``: level 0 = (c · A, A) with ``mip_filter="premultiplied"``
  (mask-weighted), (c, A) with ``"original"``; c the colour at the mirror ray's
  hit, A its confidence (the composite reads the chain on the pixels below the
  glossy rays' roughness);
- ``aux``: level 0 = (s, L · A, A, A · s), s = 1 where the pixel sent a ray
  (covered and roughness < cutoff: the reflecting surface), L the mirror ray's
  length.

Level 0 comes from a fragment pass into both chains' level 0 as colour targets
(``shaders/ssr/mips_level0.frag``: llvmpipe writes colour outputs a SIMD group at a
time, where a compute shader's image stores go lane by lane; docs/ssr-measurements.md, "The fixed
overhead"). Level k is a separable [1 3 3 1]/8 blur of level k − 1 at half resolution
(``shaders/ssr/mips_reduce.comp``: a compute shader, since moderngl framebuffers cannot
target a mip level; as fragment passes into level framebuffers it measured no cheaper).
``premultiplied`` blurs every texel and the composite divides (colour = C/M, mask = M/S): misses and non-reflecting pixels
weigh nothing, so colour never darkens at a mask edge and the mask falls off
smoothly across it. ``original`` copies a texel whose 2×2 block has mask 0 as
it is and blurs the others as they are (the rule of the first SSR version:
rough reflections stop sharply where the hits end, and darken inside the
edge). Composite sampling is trilinear (``textureLod``).

Only the pixels of class MIRROR read the chains (runtime/passes/ssr/classes.py). With the classes'
``flags`` buffer (1 when any pixel is MIRROR, set on the GPU by the Hi-Z level-0 pass) every level is
drawn (level 0: 0 instances) or dispatched (the others: 0 work groups) indirectly on a frame without such
pixels: the chains are then left as they were, and nothing reads them.
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.shaderlib import load_compute, load_program

DEFAULT_LEVELS = 6
MIP_FILTERS = ("premultiplied", "original")


def chain_levels(size: tuple[int, int], levels: int = DEFAULT_LEVELS) -> int:
    w, h = int(size[0]), int(size[1])
    n = 1
    while n < levels and min(w >> n, h >> n) >= 1:
        n += 1
    return n


class ReflectionMips:
    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], mip_filter: str, cutoff: float,
                 levels: int = DEFAULT_LEVELS):
        if mip_filter not in MIP_FILTERS:
            raise ValueError(f"ssr mip_filter {mip_filter!r}: expected one of {', '.join(MIP_FILTERS)}")
        self.ctx = ctx
        self.size = (int(size[0]), int(size[1]))
        self.mip_filter = mip_filter
        self.premultiplied = mip_filter == "premultiplied"
        self.cutoff = float(cutoff)
        self.levels = chain_levels(self.size, levels)
        self.colour = self.aux = self.level0 = self.reduce = self.dispatch = None
        self.level0_fbo = self.level0_vao = self.draw = None
        try:
            defines = {"PREMULTIPLIED": int(self.premultiplied)}
            self.level0 = load_program(ctx, "common/fullscreen.vert", "ssr/mips_level0.frag", defines=defines)
            self.reduce = load_compute(ctx, "ssr/mips_reduce.comp", defines=defines)
            self.colour = self._chain()
            self.aux = self._chain()
            self.level0_fbo = ctx.framebuffer(color_attachments=[self.colour, self.aux])
            self.level0_vao = ctx.vertex_array(self.level0, [])
            # the level-0 draw, indirect (count, instances, first, base instance): instances = the mirror flag
            self.draw = ctx.buffer(np.array([3, 1, 0, 0], np.uint32).tobytes())
            # per level above 0 (work groups x, y, z); z is set to the mirror flag (0 or 1) on each build
            groups = [(-(-w // 8), -(-h // 8), 1) for w, h in map(self.level_size, range(self.levels))]
            self.dispatch = ctx.buffer(np.array(groups, np.uint32).tobytes())
        except BaseException:
            self.release()
            raise

    def _chain(self) -> moderngl.Texture:
        tex = self.ctx.texture(self.size, 4, dtype="f2")
        tex.build_mipmaps(0, self.levels - 1)
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = False
        return tex

    def level_size(self, level: int) -> tuple[int, int]:
        return (max(1, self.size[0] >> level), max(1, self.size[1] >> level))

    @property
    def max_lod(self) -> float:
        return float(self.levels - 1)

    def build(self, ssr: moderngl.Texture, ray: moderngl.Texture, position: moderngl.Texture,
              material: moderngl.Texture, flags: moderngl.Buffer | None = None) -> None:
        """The chains from the trace's ``ssr`` and ``ray``; with ``flags`` (uint: any mirror-ray pixel) only
        when that is 1."""
        ctx = self.ctx
        for level in range(1, self.levels):
            if flags is not None:
                ctx.copy_buffer(self.dispatch, flags, 4, 0, 12 * level + 8)
            else:
                self.dispatch.write(np.uint32(1).tobytes(), offset=12 * level + 8)
        if flags is not None:
            ctx.copy_buffer(self.draw, flags, 4, 0, 4)
        else:
            self.draw.write(np.uint32(1).tobytes(), offset=4)
        for unit, tex in enumerate((ssr, ray, position, material)):
            tex.use(unit)
        set_uniforms(self.level0, {"u_ssr": 0, "u_ray": 1, "u_position": 2, "u_material": 3, "u_cutoff": self.cutoff})
        ctx.enable_only(moderngl.NOTHING)
        self.level0_fbo.use()
        self.level0_vao.render_indirect(self.draw, moderngl.TRIANGLES, count=1)
        ctx.memory_barrier()
        for level in range(1, self.levels):
            w, h = self.level_size(level)
            self.colour.bind_to_image(0, read=False, write=True, level=level)
            self.aux.bind_to_image(1, read=False, write=True, level=level)
            self.colour.bind_to_image(2, read=True, write=False, level=level - 1)
            self.aux.bind_to_image(3, read=True, write=False, level=level - 1)
            set_uniforms(self.reduce, {"u_out_size": (w, h), "u_in_size": self.level_size(level - 1)})
            self.reduce.run_indirect(self.dispatch, 12 * level)
            ctx.memory_barrier()

    def release(self) -> None:
        if self.level0_vao is not None:
            self.level0_vao.release()
        stencil.release_framebuffer(self.ctx, self.level0_fbo)
        for obj in (self.colour, self.aux, self.level0, self.reduce, self.dispatch, self.draw):
            if obj is not None:
                obj.release()
        self.colour = self.aux = self.level0 = self.reduce = self.dispatch = None
        self.level0_fbo = self.level0_vao = self.draw = None
