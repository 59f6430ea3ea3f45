"""The "blurred hard shadow" baseline: a separable two-pass Gaussian of a visibility texture.

Not a shadow method of its own: tests/test_soft_shadow.py and ``penumbra
bench render`` apply it to the hard visibility of a sphere light's centre
(:class:`~runtime.passes.shadows.soft.SoftShadowPass`'s ``hard_visibility``)
to measure the claim that the screen-space gradient beats a blur, and to
compare their costs at the same radius.

Reads: a (W, H) R32F texture. Writes, in :attr:`textures`: ``visibility``
R32F (W, H), the blurred values (and an intermediate R32F for the
horizontal pass). Kernel: weights exp(-k^2 / (2 sigma^2)) for k in
[-radius, radius] pixels, normalised; samples off the screen clamp to the
edge; 2 (2 radius + 1) texture reads per pixel over both passes.
``radius`` defaults to ceil(3 sigma).
GL objects: one :class:`~runtime.passes.shadows.base.GLObjects` registry, as the shadow passes.
GL state set by :meth:`run`: no depth, stencil, culling or blending.
"""

from __future__ import annotations

import math

import moderngl

from runtime.frame import Output
from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.passes.shadows.base import OUTSIDE_VALUES, GLObjects, Rect, grow_rect

TARGETS = (Output("horizontal", 1, "f4"), Output("visibility", 1, "f4"))


class BlurPass:
    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], *, sigma_px: float = 4.0,
                 radius_px: int | None = None):
        self.ctx = ctx
        self.size = (int(size[0]), int(size[1]))
        self.sigma_px = float(sigma_px)
        self.radius_px = radius_px
        self.gl = GLObjects(ctx)
        self._targets: dict[str, moderngl.Texture] = {}
        with self.gl.creating():
            self._vao = self.gl.fullscreen("shadows/blur/gaussian.frag")
            self._targets = self.gl.textures(TARGETS, self.size)
            self._fbos = [self.gl.framebuffer([self._targets[n]]) for n in ("horizontal", "visibility")]

    @property
    def radius(self) -> int:
        """Kernel radius in pixels."""
        if self.radius_px is not None:
            return max(int(self.radius_px), 0)
        return max(int(math.ceil(3.0 * self.sigma_px)), 0)

    @property
    def reads_per_fragment(self) -> int:
        return 2 * (2 * self.radius + 1)

    @property
    def textures(self) -> dict[str, moderngl.Texture]:
        return {"visibility": self._targets["visibility"]} if self._targets else {}

    def run(self, source: moderngl.Texture, rect: Rect | None = None) -> None:
        """Blur ``source`` (R32F, this pass's size) horizontally, then vertically, into ``visibility``.

        ``rect``: a light's range rectangle (``ShadowPass.rect``; None: the whole image): the vertical pass
        writes only its pixels, the horizontal one that rectangle grown by the radius along y (what the
        vertical taps read), and ``visibility`` is 1 outside it. Inside it the result is the whole image's
        wherever ``source`` is right over the rectangle grown by the radius."""
        if tuple(source.size) != self.size:
            raise ValueError(f"source size {source.size} != pass size {self.size}")
        stencil.set_stencil_test(False)
        self.ctx.enable_only(moderngl.NOTHING)
        if rect is not None:
            outside = float(OUTSIDE_VALUES["visibility"])
            self._fbos[1].scissor = None
            self._fbos[1].use()
            self._fbos[1].clear(outside, outside, outside, outside)
            if rect[2] <= 0 or rect[3] <= 0:
                return
            tall = grow_rect(rect, self.radius, self.size)
            self._fbos[0].scissor = (rect[0], tall[1], rect[2], tall[3])
        else:
            self._fbos[0].scissor = None
        self._fbos[1].scissor = rect
        prog = self._vao.program
        set_uniforms(prog, {"u_source": 0, "u_radius": self.radius, "u_sigma": max(self.sigma_px, 1e-3)})
        for fbo, texture, direction in ((self._fbos[0], source, (1, 0)),
                                        (self._fbos[1], self._targets["horizontal"], (0, 1))):
            fbo.use()
            texture.use(0)
            set_uniforms(prog, {"u_direction": direction})
            self._vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        self.gl.release()
        self._targets = {}
