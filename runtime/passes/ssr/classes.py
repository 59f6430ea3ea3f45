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
resolution), :data:`MULTI` and :data:`MULTI_FAST` (several lobe rays at full resolution, more on the second:
a glossy pixel whose surface turns fast, :mod:`runtime.passes.ssr.multi`), and with reuse over frames each
of the last five's reused code (:data:`REUSED`; the pixel takes its previous result:
:mod:`runtime.passes.ssr.reuse`). ``depth`` (frame size) is written by the Hi-Z level-0 pass
(:class:`~runtime.passes.ssr.hiz.HiZPyramid`), which also sets the mirror flag (``flags``, one uint:
1 when any pixel is :data:`MIRROR`) that the mip chain's indirect dispatch reads; ``half_depth``
(:func:`~runtime.passes.ssr.trace.half_size`) by :meth:`PixelClasses.build_half`: :data:`HALF` where
any pixel of the texel's 2 × 2 block is, else REUSED[HALF] where any is that, else :data:`NONE`,
laid out as the half-resolution trace's fragments (sample-major within tiles: :func:`half_texel_of_fragment`).
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.shaderlib import load_program

NONE, MIRROR, GLOSSY, HALF, MULTI, MULTI_FAST = 0.5, 0.125, 0.25, 0.375, 0.4375, 0.46875  # shaders/ssr/classes.glsl
#: a triangle at this depth passes ``>`` exactly where the class is MIRROR or GLOSSY (the full-resolution rays)
FULL_RAYS = 0.3125
RAY_CLASSES = (MIRROR, GLOSSY, HALF, MULTI, MULTI_FAST)
#: reuse over frames (runtime/passes/ssr/reuse.py): a pixel that takes its previous result has its class's reused
#: code, all above NONE (no trace pass draws it; a triangle at NONE with depth test ``<`` draws every reused pixel,
#: one at REUSED[HALF] every reused pixel with full-resolution targets)
REUSED = dict(zip(RAY_CLASSES, (0.625, 0.75, 0.5625, 0.875, 0.9375)))
NAMES = {NONE: "none", MIRROR: "mirror", GLOSSY: "glossy", HALF: "half", MULTI: "multi", MULTI_FAST: "multi_fast"}
NAMES.update({REUSED[code]: f"{NAMES[code]} (reused)" for code in RAY_CLASSES})


def is_class(codes: np.ndarray, *wanted: float) -> np.ndarray:
    """Bool mask, the shape of ``codes`` (class codes as :meth:`PixelClasses.read` gives them), of the pixels
    whose class is any of ``wanted``. The codes are written exactly; the tolerance (well below the codes'
    spacing, 1/32) only keeps the test safe for codes that went through another format."""
    codes = np.asarray(codes)
    mask = np.zeros(codes.shape, bool)
    for code in wanted:
        mask |= np.abs(codes - code) < 1e-3
    return mask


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


def half_texel_of_fragment(f: np.ndarray, tiles: np.ndarray, tile: int) -> np.ndarray:
    """The texels (y, x), a (2, ...) int array, that the half-resolution trace's fragments ``f`` (the same,
    GL rows) trace: shaders/ssr/half_layout.glsl's layout, sample-major within the tiles of ``tile`` texels
    a side where ``tiles`` (per tile, GL rows) is true, the fragment's own texel elsewhere and with
    ``tile`` 0."""
    if not tile:
        return f
    t = f // tile
    inside = (t[0] < tiles.shape[0]) & (t[1] < tiles.shape[1])
    full = inside & tiles[np.minimum(t[0], tiles.shape[0] - 1), np.minimum(t[1], tiles.shape[1] - 1)]
    o = f % tile
    return np.where(full, f - o + 4 * (o % (tile // 4)) + o // (tile // 4), f)


class PixelClasses:
    """The class buffers of a frame of ``size`` = (W, H) and of its half-resolution targets ``half``."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], half: tuple[int, int] | None,
                 half_tile: int = 0):
        self.ctx = ctx
        self.half_tile = int(half_tile)  # the half-size buffer's layout (half_texel_of_fragment)
        self.size = (int(size[0]), int(size[1]))
        self.half = None if half is None else (int(half[0]), int(half[1]))
        self.depth = self.half_depth = self.flags = self.program = self.vao = self.fbo = None
        self.tiles = self.tiles_program = self.tiles_vao = self.tiles_fbo = None
        try:
            self.depth = depth_texture(ctx, self.size)
            self.flags = ctx.buffer(np.zeros(1, np.uint32).tobytes())
            if self.half is not None:
                self.half_depth = depth_texture(ctx, self.half)
                self.program = load_program(ctx, "common/fullscreen.vert", "ssr/classes_half.frag",
                                            defines={"HALF_TILE": self.half_tile})
                self.vao = ctx.vertex_array(self.program, [])
                self.fbo = ctx.framebuffer(depth_attachment=self.half_depth)
                # which tiles of the half-resolution trace are laid out sample-major (1 texel a tile)
                count = tuple(max(1, n // self.half_tile) for n in self.half) if self.half_tile else (1, 1)
                self.tiles = ctx.texture(count, 1, dtype="f1")
                self.tiles.filter = (moderngl.NEAREST, moderngl.NEAREST)
                self.tiles.write(np.zeros(count[0] * count[1], np.uint8).tobytes())
                if self.half_tile and all(n >= self.half_tile for n in self.half):  # a whole tile fits
                    self.tiles_program = load_program(ctx, "common/fullscreen.vert", "ssr/classes_tiles.frag",
                                                      defines={"HALF_TILE": self.half_tile})
                    self.tiles_vao = ctx.vertex_array(self.tiles_program, [])
                    self.tiles_fbo = ctx.framebuffer(color_attachments=[self.tiles])
        except BaseException:
            self.release()
            raise

    def reset_flags(self) -> None:
        """Clear the mirror flag before the level-0 pass sets it."""
        self.flags.write(np.zeros(1, np.uint32).tobytes())

    def build_half(self, tiles: bool = True) -> None:
        """``half_depth`` from ``depth`` (after the level-0 pass), and first the ``tiles`` laid out sample-major
        (False: they are the last frame's, whose classes before the reuse were this frame's)."""
        ctx = self.ctx
        ctx.enable_only(moderngl.DEPTH_TEST)
        ctx.depth_func = "1"
        self.depth.use(0)
        self.tiles.use(1)
        if self.tiles_program is not None and tiles:
            ctx.enable_only(moderngl.NOTHING)
            self.tiles_fbo.use()
            set_uniforms(self.tiles_program, {"u_classes": 0, "u_size": self.size})
            self.tiles_vao.render(moderngl.TRIANGLES, vertices=3)
            ctx.enable_only(moderngl.DEPTH_TEST)
        self.fbo.depth_mask = True
        self.fbo.use()
        set_uniforms(self.program, {"u_classes": 0, "u_size": self.size, "u_half_tiles": 1},
                     optional=("u_half_tiles",))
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
            tw, th = self.tiles.size
            tiles = np.frombuffer(self.tiles.read(alignment=1), np.uint8).reshape(th, tw) > 127
            ty, tx = half_texel_of_fragment(np.mgrid[0:h, 0:w], tiles, self.half_tile)
            texels = np.empty_like(codes)
            texels[ty, tx] = codes
            codes = texels
        return codes[::-1].copy()

    def release(self) -> None:
        for vao in (self.vao, self.tiles_vao):
            if vao is not None:
                vao.release()
        stencil.release_framebuffer(self.ctx, self.fbo)
        stencil.release_framebuffer(self.ctx, self.tiles_fbo)
        for obj in (self.depth, self.half_depth, self.flags, self.program, self.tiles, self.tiles_program):
            if obj is not None:
                obj.release()
        self.depth = self.half_depth = self.flags = self.program = self.vao = self.fbo = None
        self.tiles = self.tiles_program = self.tiles_vao = self.tiles_fbo = None
