"""Hi-Z: a min-max pyramid of linear view depth (metres along the view axis, positive in front) and
(with :class:`~runtime.passes.ssr.classes.PixelClasses`) the pixel classes.

Level 0 is, per pixel, the nearest view depth of the pixel's tangent plane
over the pixel's square (from the G-buffer's float32 world position at the
pixel centre and its normal; not the 24-bit window depth), clamped to
[``MIN_DEPTH_FRACTION`` × the centre depth, the centre depth], and the farthest (see
``shaders/ssr/hiz_level0.frag``); background pixels hold ``BACKGROUND_DEPTH``
(1e30, never hit). A ray in front of a texel's value is in front of every tangent
plane below it, so the trace, which tests each pixel against its tangent plane, may skip
the texel. Level 0 is padded to a multiple of 2^(levels − 1) with background (written once,
at construction), so every level halves exactly and texel (x, y) of level k covers pixels
[x·2^k, (x+1)·2^k) × [y·2^k, (y+1)·2^k) (GL window coordinates, y up).
Each level holds the minimum (nearest) and maximum (farthest) depth of the 2×2 texels below it.
Level 0 and the class buffer come from one fragment pass over the frame (``hiz_level0.frag``:
level 0 as a colour output, the padded texture's level 0 attached beside the frame-size targets by
:func:`runtime.gl.stencil.framebuffer_with_larger`, and the class as its depth; an ``imageStore`` of it, as
before, cost about 2 ms more at 640×360: docs/ssr-measurements.md, "The fixed overhead"); the levels above
from a compute shader (``hiz_reduce.comp``), since moderngl framebuffers cannot target a mip level. (The surfaces'
curvature, which this pass computed for every pixel until the cost work of issue 18, is computed by
the trace at its candidates: ``shaders/ssr/curvature.glsl``.)
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.camera import gl_bytes
from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.shaderlib import load_compute, load_program

DEFAULT_LEVELS = 7
BACKGROUND_DEPTH = 1e30  # shaders/ssr/common.glsl
SAME_NORMAL_COS = 0.9  # neighbours on the same surface: normals within ~25° (as the trace's)
MIN_DEPTH_FRACTION = 0.5  # level 0 is at least this fraction of the pixel's centre depth (edge-on planes)
#: with reuse over frames, a frame without history (the first, or after a reset) runs the level-0 program without the
#: history checks (``HISTORY`` 0: the keys only; the same classes, pyramid and keys; False: the program with them)
FRESH_PROGRAM = True
#: ... whose uniforms only the checks read (reuse.FrameReuse.level0_values): that program has none of them
HISTORY_UNIFORMS = ("u_prev_key", "u_eyes", "u_has_history", "u_period", "u_key_gap", "u_phase", "u_phase_shift",
                    "u_half_phase_shift", "u_reuse_turn", "u_eye", "u_prev_view_proj")


def pyramid_levels(size: tuple[int, int], levels: int = DEFAULT_LEVELS) -> int:
    """Levels used for a (W, H) frame: at most ``levels``, and the top level at least 1 texel wide."""
    w, h = int(size[0]), int(size[1])
    n = 1
    while n < levels and (max(w, h) >> n) >= 1:
        n += 1
    return n


def padded_size(size: tuple[int, int], levels: int) -> tuple[int, int]:
    block = 1 << (levels - 1)
    return tuple(-(-int(s) // block) * block for s in size)


class HiZPyramid:
    """The pyramid texture (RG32F with ``levels`` mips: nearest, farthest depth) and its build; with
    ``classes`` the build also writes the pixel classes into it."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], levels: int = DEFAULT_LEVELS,
                 classes=None, reuse: bool = False, follow: bool = False):
        self.ctx = ctx
        self.size = (int(size[0]), int(size[1]))
        self.levels = pyramid_levels(self.size, levels)
        self.padded = padded_size(self.size, self.levels)
        self.classes = classes
        self.texture = self.depth = self.level0 = self.reduce = self.fbo = self.vao = None
        self.fresh = self.fresh_vao = None
        self.follow = self.follow_vao = None
        self._key_fbos = {}  # with reuse: the level-0 pass's framebuffer per key texture (the pair's)
        try:
            # with reuse over frames the pass also decides which pixels take their previous result
            self.level0 = load_program(ctx, "common/fullscreen.vert", "ssr/hiz_level0.frag",
                                       defines={"REUSE": int(reuse)})
            if reuse and FRESH_PROGRAM:  # ... and a frame without history only writes the keys: a program of its own
                self.fresh = load_program(ctx, "common/fullscreen.vert", "ssr/hiz_level0.frag",
                                          defines={"REUSE": 1, "HISTORY": 0})
                self.fresh_vao = ctx.vertex_array(self.fresh, [])
            if reuse and follow:  # ... and a moving camera's, whose results may follow the reflection (build's follow)
                self.follow = load_program(ctx, "common/fullscreen.vert", "ssr/hiz_level0.frag",
                                           defines={"REUSE": 1, "FOLLOW": 1})
                self.follow_vao = ctx.vertex_array(self.follow, [])
            self.reduce = load_compute(ctx, "ssr/hiz_reduce.comp")
            self.texture = ctx.texture(self.padded, 2, dtype="f4")
            self.texture.build_mipmaps(0, self.levels - 1)  # allocates the levels, MAX_LEVEL = levels - 1
            self.texture.filter = (moderngl.NEAREST_MIPMAP_NEAREST, moderngl.NEAREST)
            self.texture.repeat_x = self.texture.repeat_y = False
            background = np.zeros((self.padded[1], self.padded[0], 2), np.float32)
            background[..., 0] = BACKGROUND_DEPTH  # the padding keeps it; the frame is rewritten each build
            self.texture.write(background.tobytes(), level=0)
            if classes is None:  # the pass needs a target: a depth buffer of its own, unused
                self.depth = ctx.depth_renderbuffer(self.size)
            self.fbo = self._framebuffer([], self.depth if classes is None else classes.depth)
            self.vao = ctx.vertex_array(self.level0, [])
        except BaseException:
            self.release()
            raise

    def _framebuffer(self, colours: list, depth) -> moderngl.Framebuffer:
        """The level-0 pass's target: ``colours`` and ``depth``, and level 0 last (the padded texture)."""
        return stencil.framebuffer_with_larger(self.ctx, colours, depth, self.texture)

    def level_size(self, level: int) -> tuple[int, int]:
        return (self.padded[0] >> level, self.padded[1] >> level)

    def build(self, position: moderngl.Texture, normal: moderngl.Texture, camera, *, thickness: float = 0.0,
              back: moderngl.Texture | None = None, material: moderngl.Texture | None = None,
              class_values: dict | None = None, key: moderngl.Texture | None = None,
              history: bool = True, follow: bool = False) -> None:
        """Level 0 from the G-buffer's ``position`` and ``normal``; its far depth reaches ``back`` (the
        second depth layer, :class:`~runtime.passes.ssr.back_depth.BackDepthLayer`) where that has a
        surface behind, else ``thickness`` metres behind the plane; then the levels above. With the
        pixel classes: ``material`` and ``class_values`` (``u_cutoff``, ``u_lobe_roughness``,
        ``u_half_roughness``, ``u_half_turn``, ``u_multi_turn``, ``u_fast_turn``, ``u_multi_lobe_px``: shaders/ssr/classes.glsl) decide each pixel's class
        (and with ``reuse`` the uniforms of :meth:`runtime.passes.ssr.reuse.FrameReuse.level0_values`, and
        ``key`` the keys' texture it writes, :meth:`~runtime.passes.ssr.reuse.FrameReuse.level0_key`; ``history``
        False: a frame without history, the keys-only program where built (:data:`FRESH_PROGRAM`); ``follow``:
        the program whose results may follow the reflection, :attr:`~runtime.passes.ssr.reuse.FrameReuse.follows`,
        built with ``follow``)."""
        if follow and self.follow is None:
            raise ValueError("HiZPyramid.build(follow=True): the pyramid was built without follow")
        ctx = self.ctx
        position.use(0)
        normal.use(1)
        if back is not None:
            back.use(2)
        classify = self.classes is not None
        if classify:
            material.use(3)
            self.classes.reset_flags()
            self.classes.flags.bind_to_storage_buffer(0)
        proj = np.asarray(camera.proj, np.float64)
        values = {"u_position": 0, "u_normal": 1,
                  "u_view": gl_bytes(camera.view),
                  "u_ray_step": (2.0 / (self.size[0] * proj[0, 0]), 2.0 / (self.size[1] * proj[1, 1])),
                  "u_min_fraction": MIN_DEPTH_FRACTION, "u_back": 2,
                  "u_has_back": int(back is not None), "u_thickness": float(thickness),
                  "u_classify": int(classify), "u_material": 3,
                  "u_same_normal_cos": SAME_NORMAL_COS,
                  **(class_values or {})}
        fresh = self.fresh is not None and not history
        program, vao = (self.fresh, self.fresh_vao) if fresh else (self.follow, self.follow_vao) if follow \
            else (self.level0, self.vao)
        set_uniforms(program, values, optional=("u_back", "u_material", "u_cutoff", "u_lobe_roughness",
                                                "u_half_roughness", "u_half_turn", "u_multi_turn",
                                                "u_fast_turn", "u_multi_lobe_px",
                                                "u_same_normal_cos") + (HISTORY_UNIFORMS if fresh else ()))
        ctx.enable_only(moderngl.DEPTH_TEST if classify else moderngl.NOTHING)
        ctx.depth_func = "1"
        if key is not None and key.glo not in self._key_fbos:
            self._key_fbos[key.glo] = self._framebuffer([key], self.classes.depth)
        fbo = self.fbo if key is None else self._key_fbos[key.glo]
        fbo.depth_mask = classify
        fbo.use()
        vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.enable_only(moderngl.NOTHING)
        ctx.memory_barrier()
        for level in range(1, self.levels):
            w, h = self.level_size(level)
            self.texture.bind_to_image(1, read=True, write=False, level=level - 1)
            self.texture.bind_to_image(0, read=False, write=True, level=level)
            set_uniforms(self.reduce, {"u_out_size": (w, h)})
            self.reduce.run(-(-w // 8), -(-h // 8), 1)
            ctx.memory_barrier()

    def read(self, level: int = 0, channel: int = 0) -> np.ndarray:
        """(H_k, W_k) float32 of one level, top row first (tests): channel 0 the nearest depth, 1 the farthest."""
        w, h = self.level_size(level)
        data = np.frombuffer(self.texture.read(level=level, alignment=1), np.float32).reshape(h, w, 2)
        return data[::-1, :, channel].copy()

    def release(self) -> None:
        for vao in (self.vao, self.fresh_vao, self.follow_vao):
            if vao is not None:
                vao.release()
        for fbo in [self.fbo] + list(self._key_fbos.values()):
            stencil.release_framebuffer(self.ctx, fbo)
        self._key_fbos = {}
        for obj in (self.texture, self.depth, self.level0, self.fresh, self.follow, self.reduce):
            if obj is not None:
                obj.release()
        self.texture = self.depth = self.level0 = self.reduce = self.fbo = self.vao = None
        self.fresh = self.fresh_vao = self.follow = self.follow_vao = None
