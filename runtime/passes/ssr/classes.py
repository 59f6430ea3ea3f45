"""The SSR pixel classes: which pixels need which SSR work, as the depth of a class buffer (docs/ssr.md,
"Pixel classes").

On llvmpipe a full-screen pass costs every pixel the whole fragment shader, whatever it branches on
(lanes that took ``return`` still run the rest masked; measured: the full-resolution trace with every
pixel returning at once cost 47 ms at 640×360, the same pass with its pixels rejected by the depth test
1 ms). So the SSR passes draw their full-screen triangle at the depth of the class they serve against
a depth buffer that holds each pixel's class, and the early depth test drops the other pixels before
shading (the way a GPU renderer masks a full-screen pass with stencil).

Codes (window depth, dyadic so that a triangle at the code and ``gl_FragDepth = code`` agree exactly;
``shaders/ssr/classes.glsl``): :data:`NONE` (no ray: background, roughness ≥ cutoff), :data:`MIRROR`
(the mirror ray), :data:`GLOSSY` (a lobe ray at full resolution), :data:`HALF` (a lobe ray at half
resolution). ``depth`` (frame size) is written by the Hi-Z level-0 pass
(:class:`~runtime.passes.ssr.hiz.HiZPyramid`), which also sets the mirror flag (``flags``, one uint:
1 when any pixel is :data:`MIRROR`) that the mip chain's indirect dispatch reads; ``half_depth``
(:func:`~runtime.passes.ssr.trace.half_size`) by :meth:`PixelClasses.build_half`: :data:`HALF` where
any pixel of the texel's 2 × 2 block is, else :data:`NONE`, laid out as the half-resolution trace's
fragments (sample-major within tiles: :func:`half_texel_of_fragment`).
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.shaderlib import load_program

NONE, MIRROR, GLOSSY, HALF = 0.5, 0.125, 0.25, 0.375  # shaders/ssr/classes.glsl
#: a triangle at this depth passes ``>`` exactly where the class is MIRROR or GLOSSY (the full-resolution rays)
FULL_RAYS = 0.3125
NAMES = {NONE: "none", MIRROR: "mirror", GLOSSY: "glossy", HALF: "half"}


def depth_texture(ctx: moderngl.Context, size: tuple[int, int]) -> moderngl.Texture:
    """A depth texture read with texelFetch (no comparison), nearest."""
    texture = ctx.depth_texture(tuple(int(s) for s in size))
    texture.compare_func = ""
    texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
    texture.repeat_x = texture.repeat_y = False
    return texture


def fullscreen_at(ctx: moderngl.Context, fragment: str, defines: dict | None = None) -> moderngl.Program:
    """A program of the full-screen triangle at window depth ``u_depth`` (common/fullscreen.vert with
    FULLSCREEN_DEPTH) and ``fragment``."""
    return load_program(ctx, "common/fullscreen.vert", fragment, defines={**(defines or {}), "FULLSCREEN_DEPTH": 1})


def clear_colours(fbo: moderngl.Framebuffer) -> None:
    """Clear ``fbo``'s colour attachments to 0, keeping its depth attachment (a class buffer)."""
    fbo.depth_mask = False  # moderngl's clear honours the depth mask
    fbo.clear()


def draw_class(ctx: moderngl.Context, fbo: moderngl.Framebuffer, vao: moderngl.VertexArray, code: float,
               func: str = "==") -> None:
    """Draw ``vao``'s full-screen triangle into ``fbo`` (whose depth attachment is a class buffer) at depth
    ``code``, shading only the pixels whose class passes ``code func class`` (no depth writes)."""
    ctx.enable_only(moderngl.DEPTH_TEST)
    ctx.depth_func = func
    fbo.depth_mask = False
    fbo.use()
    set_uniforms(vao.program, {"u_depth": float(code)})
    vao.render(moderngl.TRIANGLES, vertices=3)
    ctx.enable_only(moderngl.NOTHING)


def half_texel_of_fragment(f: np.ndarray, n: int, tile: int) -> np.ndarray:
    """Per axis, the texel that fragment ``f`` of the half-resolution trace (``n`` texels on that axis)
    traces: shaders/ssr/half_layout.glsl's layout, sample-major within each complete tile of ``tile``
    texels (0: the texel itself)."""
    if not tile:
        return f
    o = f % tile
    return np.where(f - o < (n // tile) * tile, f - o + 4 * (o % (tile // 4)) + o // (tile // 4), f)


class PixelClasses:
    """The class buffers of a frame of ``size`` = (W, H) and of its half-resolution targets ``half``."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], half: tuple[int, int] | None,
                 half_tile: int = 0):
        self.ctx = ctx
        self.half_tile = int(half_tile)  # the half-size buffer's layout (half_texel_of_fragment)
        self.size = (int(size[0]), int(size[1]))
        self.half = None if half is None else (int(half[0]), int(half[1]))
        self.depth = self.half_depth = self.flags = self.program = self.vao = self.fbo = None
        try:
            self.depth = depth_texture(ctx, self.size)
            self.flags = ctx.buffer(np.zeros(1, np.uint32).tobytes())
            if self.half is not None:
                self.half_depth = depth_texture(ctx, self.half)
                self.program = load_program(ctx, "common/fullscreen.vert", "ssr/classes_half.frag",
                                            defines={"HALF_TILE": self.half_tile})
                self.vao = ctx.vertex_array(self.program, [])
                self.fbo = ctx.framebuffer(depth_attachment=self.half_depth)
        except BaseException:
            self.release()
            raise

    def reset_flags(self) -> None:
        """Clear the mirror flag before the level-0 pass sets it."""
        self.flags.write(np.zeros(1, np.uint32).tobytes())

    def build_half(self) -> None:
        """``half_depth`` from ``depth`` (after the level-0 pass)."""
        ctx = self.ctx
        ctx.enable_only(moderngl.DEPTH_TEST)
        ctx.depth_func = "1"
        self.fbo.depth_mask = True
        self.fbo.use()
        self.depth.use(0)
        set_uniforms(self.program, {"u_classes": 0, "u_size": self.size, "u_half_size": self.half},
                     optional=("u_half_size",))
        self.vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.enable_only(moderngl.NOTHING)

    def read(self, half: bool = False) -> np.ndarray:
        """(H, W) float32 class codes, top row first (tests); with ``half`` the half-size buffer in the
        texels' own layout (the buffer itself is laid out as the half-resolution trace's fragments:
        :func:`half_texel_of_fragment`)."""
        texture = self.half_depth if half else self.depth
        w, h = texture.size
        codes = np.frombuffer(texture.read(alignment=1), np.float32).reshape(h, w)
        if half and self.half_tile:
            texels = np.empty_like(codes)
            y, x = np.mgrid[0:h, 0:w]
            texels[half_texel_of_fragment(y, h, self.half_tile), half_texel_of_fragment(x, w, self.half_tile)] = codes
            codes = texels
        return codes[::-1].copy()

    def release(self) -> None:
        if self.vao is not None:
            self.vao.release()
        stencil.release_framebuffer(self.ctx, self.fbo)
        for obj in (self.depth, self.half_depth, self.flags, self.program):
            if obj is not None:
                obj.release()
        self.depth = self.half_depth = self.flags = self.program = self.vao = self.fbo = None
