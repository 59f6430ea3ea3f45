"""Bloom: a physically based mip-chain blur of the linear radiance (no threshold).

Input: ``beauty`` (RGBA float linear HDR radiance). Output: ``bloom``
RGBA16F at full size, RGB = the blurred radiance, alpha 1.

Operator (after Jimenez 2014, "Next generation post processing in Call of
Duty: Advanced Warfare"): levels D_1 … D_n at 1/2 … 1/2ⁿ size, each the
13-tap downsample of the level above (D_0 = beauty); then, from the
smallest, U_n = D_n and U_k = D_k + tent(U_{k+1}) (3×3 tent, additive
blend), and ``bloom`` = tent(U_1) / n at full size. Every filter's weights
sum to 1, so each level keeps the mean of the image and ``bloom`` is the
equal-weight average of n blurs of radius ≈ 2ᵏ pixels: an energy-preserving
blur (its total equals the input's, up to the borders, clamped to edge). It
is linear in the input (no threshold, no Karis average). The tonemap pass
mixes it in: ``tonemap(lerp(beauty, bloom, strength))`` with strength 0.04
by default, i.e. a fraction ``strength`` of the light is scattered into the
blur and the total is kept.

``levels`` (default 6) is capped so that the smallest level is ≥ 1 pixel.
GL state set by :meth:`run`: no depth, stencil or culling; blending off for
the downsamples and the final pass, ONE + ONE for the upsamples. Sampling
goes through a sampler object (bilinear, clamp to edge), so the source's own
filter settings are not changed.
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.frame import Output, RenderPass, create_texture
from runtime.gl import stencil
from runtime.gl.readback import read_texture
from runtime.gl.uniforms import set_uniforms
from runtime.shaderlib import load_program

DEFAULT_LEVELS = 6
DEFAULT_STRENGTH = 0.04


def chain_sizes(size: tuple[int, int], levels: int) -> list[tuple[int, int]]:
    """(W, H) of levels 1..n: halved (rounded down) while the smaller side stays ≥ 1."""
    w, h = int(size[0]), int(size[1])
    sizes = []
    for k in range(1, int(levels) + 1):
        if min(w >> k, h >> k) < 1:
            break
        sizes.append((w >> k, h >> k))
    return sizes


OUTPUT = Output("bloom", 4, "f2", "the energy-preserving blur of beauty that the tonemap mixes in", channels=3)


class BloomPass(RenderPass):
    name = "bloom"
    inputs = ("beauty",)
    outputs = (OUTPUT,)

    def __init__(self, ctx: moderngl.Context, resources, *, levels: int = DEFAULT_LEVELS):
        self.ctx = ctx
        self.beauty = resources["beauty"]
        self.size = tuple(self.beauty.size)
        self.sizes = chain_sizes(self.size, levels)
        self.down_program = self.up_program = self.sampler = None
        self.bloom = self.bloom_fbo = None
        self._chain: list[moderngl.Texture] = []
        self._fbos: list[moderngl.Framebuffer] = []
        self._vaos: list[moderngl.VertexArray] = []
        try:
            self.down_program = load_program(ctx, "common/fullscreen.vert", "bloom/downsample.frag")
            self.up_program = load_program(ctx, "common/fullscreen.vert", "bloom/upsample.frag")
            self._down_vao = ctx.vertex_array(self.down_program, [])
            self._up_vao = ctx.vertex_array(self.up_program, [])
            self._vaos = [self._down_vao, self._up_vao]
            self.sampler = ctx.sampler(filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False, repeat_y=False)
            for level_size in self.sizes:
                tex = ctx.texture(level_size, 4, dtype="f2")
                self._chain.append(tex)
                self._fbos.append(ctx.framebuffer(color_attachments=[tex]))
            self.bloom = create_texture(ctx, OUTPUT, self.size)
            self.bloom_fbo = ctx.framebuffer(color_attachments=[self.bloom])
        except BaseException:
            self.release()
            raise

    @property
    def levels(self) -> int:
        return len(self.sizes)

    @property
    def _textures(self) -> dict[str, moderngl.Texture]:
        return {"bloom": self.bloom}

    @property
    def textures(self) -> dict[str, moderngl.Texture]:
        return self.resources

    def _draw(self, program, vao, fbo, source, target_size, **uniforms) -> None:
        fbo.use()
        source.use(0)
        self.sampler.use(0)
        set_uniforms(program, {"u_source": 0, "u_target_size": tuple(float(c) for c in target_size), **uniforms})
        vao.render(moderngl.TRIANGLES, vertices=3)

    def run(self, camera=None) -> None:
        ctx, beauty = self.ctx, self.beauty
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        ctx.enable_only(moderngl.NOTHING)
        try:
            if not self._chain:  # an image too small for one level: no blur
                self._draw(self.up_program, self._up_vao, self.bloom_fbo, beauty, self.size, u_scale=1.0)
                return
            source = beauty
            for tex, fbo, level_size in zip(self._chain, self._fbos, self.sizes):
                self._draw(self.down_program, self._down_vao, fbo, source, level_size)
                source = tex
            ctx.enable_only(moderngl.BLEND)
            ctx.blend_func = moderngl.ONE, moderngl.ONE
            ctx.blend_equation = moderngl.FUNC_ADD
            for k in range(len(self._chain) - 2, -1, -1):
                self._draw(self.up_program, self._up_vao, self._fbos[k], self._chain[k + 1], self.sizes[k],
                           u_scale=1.0)
            ctx.disable(moderngl.BLEND)
            self._draw(self.up_program, self._up_vao, self.bloom_fbo, self._chain[0], self.size,
                       u_scale=1.0 / len(self._chain))
        finally:
            self.sampler.clear(0)
            ctx.disable(moderngl.BLEND)

    def read(self) -> np.ndarray:
        """(H, W, 3) float32 bloom radiance, top row first."""
        return read_texture(self.bloom)[:, :, :3].astype(np.float32)

    def release(self) -> None:
        for vao in self._vaos:
            vao.release()
        self._vaos = []
        for fbo in self._fbos + [self.bloom_fbo]:
            stencil.release_framebuffer(self.ctx, fbo)
        self._fbos, self.bloom_fbo = [], None
        for obj in self._chain + [self.bloom, self.sampler, self.down_program, self.up_program]:
            if obj is not None:
                obj.release()
        self._chain = []
        self.bloom = self.sampler = self.down_program = self.up_program = None
