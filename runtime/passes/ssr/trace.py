"""The SSR pass: Hi-Z pyramid, one reflection ray per glossy pixel, reflection mip chains.

Reads: ``position``, ``normal``, ``material``, ``depth`` (declared for the
frame's ordering; the trace takes its exact linear depth from ``position``,
see :mod:`runtime.passes.ssr.hiz`) and ``lit`` (the lit frame, the AOV
``ssr_source``). Writes (RGBA32F, frame size):

- ``ssr``: RGB the raw colour of ``lit`` at the hit pixel (mip 0, not
  multiplied by the confidence), A the confidence in [0, 1] (0 = miss;
  > 0.5 counts as a hit); 0 on background pixels and where roughness ≥ cutoff;
- ``ssr_hit``: RGB the world position at the hit pixel, A the same confidence.

Internal (held here for :class:`~runtime.passes.ssr.composite.ReflectionCompositePass`):
``ray`` R32F hit distance in metres (0 on a miss), ``hiz``
(:class:`~runtime.passes.ssr.hiz.HiZPyramid`) and ``mips``
(:class:`~runtime.passes.ssr.mips.ReflectionMips`).

Steps, timed apart: ``ssr:hiz`` (pyramid), ``ssr:trace`` (the rays,
``shaders/ssr/trace.frag``; ``settings.trace`` = ``"hiz"`` or ``"linear"``),
``ssr:mips`` (the chains). GL state set by each step: no depth, stencil,
culling or blending.
"""

from __future__ import annotations

from collections.abc import Mapping

import moderngl
import numpy as np

from penumbra_core.render_settings import SSR_TRACES, SSRSettings
from runtime.camera import Camera, gl_bytes
from runtime.frame import Output, RenderPass, create_texture, create_textures
from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.passes.ssr.hiz import HiZPyramid
from runtime.passes.ssr.mips import ReflectionMips
from runtime.shaderlib import load_program

OUTPUTS = (
    Output("ssr", 4, "f4", "SSR: lit colour at the reflection hit (RGB), confidence (A; 0 = miss, > 0.5 hit)"),
    Output("ssr_hit", 4, "f4", "SSR: world xyz of the reflection hit (metres), confidence (A)"),
)
_RAY = Output("ssr_ray", 1, "f4", aov=False)
_LOBE = Output("ssr_lobe", 4, "f4", aov=False)

EDGE_FADE = 0.03  # fraction of W / H over which the confidence fades to 0 at the frame border
SELF_PX = 1.5  # hits closer than this many pixels to the ray's start are self-hits
PLANE_PX = 1.0  # a crossing before the hit pixel may lie this many pixels from it (on the same surface)
EDGE_PX = 0.25  # a crossing up to this far outside the hit pixel's square counts (the surface's edge is sub-pixel)
MIN_TURN = 0.01  # a surface whose normal turns more than this per pixel (radians) is curved: sphere model
SAME_NORMAL_COS = 0.9  # a neighbour shows the same surface: on the tangent plane and normals within ~25°
LEVEL_PER_ROUGHNESS = 0.0  # the Hi-Z trace's finest level is floor(roughness × this)
LOBE_RAYS = 0  # GGX lobe rays per pixel at roughness ≥ LOBE_ROUGHNESS (0: the mirror ray alone)
LOBE_ROUGHNESS = 0.15


class SSRPass(RenderPass):
    name = "ssr"
    inputs = ("position", "normal", "material", "depth", "lit")
    outputs = OUTPUTS

    def __init__(self, ctx: moderngl.Context, resources: Mapping, settings: SSRSettings = SSRSettings(), *,
                 lobe_rays: int = LOBE_RAYS, lobe_roughness: float = LOBE_ROUGHNESS,
                 level_per_roughness: float = LEVEL_PER_ROUGHNESS):
        if settings.trace not in SSR_TRACES:
            raise ValueError(f"ssr trace {settings.trace!r}: expected one of {', '.join(SSR_TRACES)}")
        if not 0.0 < settings.roughness_cutoff <= 1.0 or settings.max_distance <= 0 or settings.thickness < 0 \
                or settings.steps < 1:
            raise ValueError(f"ssr settings out of range: {settings}")
        self.ctx = ctx
        self.settings = settings
        self.lobe_rays = int(lobe_rays)
        self.lobe_roughness = float(lobe_roughness)
        self.level_per_roughness = float(level_per_roughness)
        self._inputs = {name: resources[name] for name in self.inputs}
        self.size = tuple(int(s) for s in self._inputs["position"].size)
        self.program = self.fbo = self._vao = self.ray = self.lobe = self.hiz = self.mips = self.sampler = None
        self._textures = {}
        try:
            self.program = load_program(ctx, "common/fullscreen.vert", "ssr/trace.frag",
                                        defines={"TRACE_HIZ": int(settings.trace == "hiz"),
                                                 "LOBE": int(self.lobe_rays > 0)})
            self._textures = create_textures(ctx, OUTPUTS, self.size)
            self.ray = create_texture(ctx, _RAY, self.size)
            self.lobe = create_texture(ctx, _LOBE, self.size)
            self.fbo = ctx.framebuffer(color_attachments=[self._textures["ssr"], self._textures["ssr_hit"],
                                                          self.ray, self.lobe])
            self._vao = ctx.vertex_array(self.program, [])
            self.sampler = ctx.sampler(filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False, repeat_y=False)
            self.hiz = HiZPyramid(ctx, self.size)
            self.mips = ReflectionMips(ctx, self.size, settings.mip_filter, settings.roughness_cutoff)
        except BaseException:
            self.release()
            raise

    def steps(self, camera: Camera):
        return [("ssr:hiz", lambda: self.run_hiz(camera)),
                ("ssr:trace", lambda: self.run_trace(camera)),
                ("ssr:mips", self.run_mips)]

    def run(self, camera: Camera) -> None:
        for _, step in self.steps(camera):
            step()

    def _state(self) -> None:
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        self.ctx.enable_only(moderngl.NOTHING)

    def run_hiz(self, camera: Camera) -> None:
        if tuple(camera.size) != self.size:
            raise ValueError(f"camera size {camera.size} != SSR size {self.size}")
        self._state()
        self.hiz.build(self._inputs["position"], self._inputs["normal"], camera)

    def run_trace(self, camera: Camera) -> None:
        self._state()
        s = self.settings
        units = {"u_position": "position", "u_normal": "normal", "u_material": "material", "u_lit": "lit"}
        for unit, (uniform, name) in enumerate(units.items()):
            self._inputs[name].use(unit)
        self.sampler.use(list(units).index("u_lit"))  # bilinear colour fetch; texelFetch ignores it
        self.hiz.texture.use(len(units))
        values = {uniform: unit for unit, uniform in enumerate(units)}
        values.update({
            "u_hiz": len(units), "u_hiz_levels": self.hiz.levels,
            "u_view": gl_bytes(camera.view), "u_proj": gl_bytes(camera.proj),
            "u_eye": tuple(float(c) for c in camera.eye), "u_size": tuple(float(c) for c in self.size),
            "u_near": float(camera.near), "u_cutoff": float(s.roughness_cutoff),
            "u_max_distance": float(s.max_distance), "u_thickness": float(s.thickness),
            "u_steps": int(s.steps), "u_edge_fade": EDGE_FADE, "u_self_px": SELF_PX, "u_plane_px": PLANE_PX,
            "u_level_per_roughness": self.level_per_roughness,
            "u_same_normal_cos": SAME_NORMAL_COS, "u_edge_px": EDGE_PX, "u_min_turn": MIN_TURN,
        })
        if self.lobe_rays > 0:
            values.update({"u_lobe_rays": self.lobe_rays, "u_lobe_roughness": self.lobe_roughness})
        set_uniforms(self.program, values, optional=("u_hiz_levels", "u_level_per_roughness"))
        self.fbo.use()
        self._vao.render(moderngl.TRIANGLES, vertices=3)
        self.sampler.clear(list(units).index("u_lit"))  # leave the unit to the texture's own filter

    def run_mips(self) -> None:
        self._state()
        self.mips.build(self.lobe, self._textures["ssr"], self.ray, self._inputs["position"], self._inputs["material"])

    def read_ray(self) -> np.ndarray:
        """(H, W) float32 hit distance in metres (0 on a miss), top row first."""
        from runtime.frame import read_output
        return read_output(self.ray, _RAY)

    def read_lobe(self) -> np.ndarray:
        """(H, W, 4) float32: (lobe colour × on-screen share, on-screen share), top row first."""
        from runtime.frame import read_output
        return read_output(self.lobe, _LOBE)

    def release(self) -> None:
        if self._vao is not None:
            self._vao.release()
        stencil.release_framebuffer(self.ctx, self.fbo)
        for tex in self._textures.values():
            tex.release()
        self._textures = {}
        for obj in (self.ray, self.lobe, self.program, self.hiz, self.mips, self.sampler):
            if obj is not None:
                obj.release()
        self._vao = self.fbo = self.ray = self.lobe = self.program = self.hiz = self.mips = self.sampler = None
