"""Physically based soft shadows of one area light: soft shadow volumes with per-wedge coverage.

After Assarsson & Akenine-Möller 2003, "A Geometry-Based Soft Shadow Volume
Algorithm using Graphics Hardware" (docs/techniques.md, docs/soft-shadows.md):
the hard shadow of the light's centre, corrected inside every penumbra
wedge by how much of the light the wedge's silhouette edge hides, seen from
the receiving point. Beside ``soft`` (the same wedges, a screen-space
gradient instead of the per-wedge coverage).

Reads (``inputs``): the G-buffer's ``depth_stencil`` (its depth only: test
GEQUAL, no writes; the stencil is left alone) and ``position``; the
scene's casters (positions + adjacency). Writes, scoped to the light:

- ``mask`` RG16F (W, H): R = the occluded fraction of the light (1 umbra
  ... 0 lit), G = strength ``falloff / (falloff + d)`` where R > 0;
- ``visibility`` R32F (W, H): 1 - R (background 1).

Not outputs (the method's own buffers, in :attr:`buffers` for debugging
and ``debug4``): ``coverage`` RG32F, R = the sum over the wedges of the
signed occluded fraction of each edge relative to the centre, G = the
winding number of the centre's volumes; ``counts0`` ... RGBA32F, per light
sample the winding number (12 samples per texture, packed).

Steps (:meth:`steps`, each timed by ``penumbra bench render``):

1. ``volume``: clear the buffers; the shadow volumes of the light's centre
   (the volume pass's shaders, bias and closed/open rules) counted by
   additive float blending (shaders/shadows/wedge/count.frag): the exact
   winding number w_c, no 8-bit wrap; hard shadow = w_c != 0, the same
   pixels as ``volume``'s stencil.
2. ``wedges``: one wedge per silhouette edge (shaders/shadows/wedge/wedge.geom),
   its back faces only (one fragment per covered pixel), kept where they lie
   behind the G-buffer point; per fragment the edge's coverage of the disc
   (shaders/shadows/wedge/coverage.frag), added into ``coverage`` (and, with
   ``samples`` > 0, the crossings toward each light sample into the counts).
3. ``resolve``: occluded = [w_c != 0] + coverage (+ the overlap correction
   with samples), clamped (shaders/shadows/wedge/resolve.frag).

Lights: a sphere light (its ``radius``), a spot (its ``radius``, as a sphere;
the cone is the lighting pass's) and a directional light, the disc of
``angular_radius`` degrees around −direction: seen from every point the cone
of a sphere of radius sin(angular_radius) at unit distance, so the shaders
take ``u_radius`` = sin(angular_radius) with the homogeneous ``u_light`` =
(−direction, 0) and run the sphere's formulas, the edge only not clipped at
the light (docs/soft-shadows.md). Silhouettes are those of the light's centre
(a directional light's direction). A light of radius 0 (angular radius 0)
draws no wedges: the result is the hard shadow.

Clamping (base.py ``ShadowPass.clamp``, on by default; ``clamp_to_range`` on): the volumes and the wedges of a
caster end at its clamping plane (the receivers' box, the view or the light's range box;
shaders/shadows/common/wedge_clamp.glsl cuts a wedge only where both its edge's ends and the eye lie inside
the plane and its four rays leave through it), docs/hard-shadows.md "Clamping".

Parameters: ``samples`` (0, 12, 24 or 36; compiled): light samples of the
overlap correction (0: the paper's plain sum); ``bias`` / ``falloff`` as the
volume pass.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import moderngl
import numpy as np

from runtime.camera import Camera, gl_bytes
from runtime.gl import stencil
from runtime.gl.readback import read_texture
from runtime.gpu_scene import GpuScene
from runtime.passes.shadows.base import DEFAULT_FALLOFF, ShadowPass, set_color_mask
from runtime.passes.shadows.volume import VOLUME_VERTEX, default_bias
from runtime.scene import Light

SAMPLE_CHOICES = (0, 12, 24, 36)
DEFAULT_SAMPLES = 36
SAMPLES_PER_TARGET = 12
GOLDEN_ANGLE = 2.39996322972865332


def sample_points(count: int) -> np.ndarray:
    """(count, 2) points of the unit disc, a Vogel spiral (equal area per point)."""
    k = np.arange(count, dtype=np.float64)
    radius = np.sqrt((k + 0.5) / max(count, 1))
    angle = k * GOLDEN_ANGLE
    return np.c_[radius * np.cos(angle), radius * np.sin(angle)]


def _glsl_points(points: np.ndarray) -> str:
    return ", ".join(f"vec2({x:.8f}, {y:.8f})" for x, y in points)


class WedgeShadowPass(ShadowPass):
    """Soft shadow of the sphere, spot or directional ``light``: hard volume of the centre + per-wedge
    analytic coverage."""

    method = "wedge"
    inputs = ("depth_stencil", "position")
    light_types = ("point", "sphere", "spot", "directional")
    #: The range box bounds the clamping too: measured, it pays for the wedges (docs/hard-shadows.md "Clamping").
    clamp_to_range = True

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, resources: Mapping, light: Light, *,
                 samples: int = DEFAULT_SAMPLES, bias: float | None = None, falloff: float = DEFAULT_FALLOFF,
                 instanced: bool = True):
        samples = int(samples)
        if samples not in SAMPLE_CHOICES:
            raise ValueError(f"samples must be one of {', '.join(map(str, SAMPLE_CHOICES))}, got {samples}")
        super().__init__(ctx, gpu_scene, resources, light, instanced=instanced)
        self.samples = samples
        self.targets = samples // SAMPLES_PER_TARGET
        self.bias = default_bias(gpu_scene) if bias is None else float(bias)
        self.falloff = float(falloff)
        self._spheres: dict = {}
        self.inside_casters = 0  # casters whose wedges may contain the eye, last frame (the second wedge draw)
        defines = {"TARGETS": self.targets, "SAMPLES": max(samples, 1)}
        if samples:
            defines["SAMPLE_POINTS"] = _glsl_points(sample_points(samples))
        gl = self.gl
        with gl.creating():
            self.volumes = gl.caster_arrays(gpu_scene, (VOLUME_VERTEX, "shadows/wedge/count.frag",
                                                        "shadows/volume/volume.geom"), instanced=self.instanced)
            self.wedges = gl.caster_arrays(gpu_scene, (VOLUME_VERTEX, "shadows/wedge/coverage.frag",
                                                       "shadows/wedge/wedge.geom"), defines=defines,
                                           instanced=self.instanced)
            self._resolve_vao = gl.fullscreen("shadows/wedge/resolve.frag", defines=defines)
            w, h = self.size
            coverage = gl.own(ctx.texture((w, h), 2, dtype="f4"))
            counts = [gl.own(ctx.texture((w, h), 4, dtype="f4")) for _ in range(self.targets)]
            for texture in (coverage, *counts):
                texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._buffers = [coverage, *counts]
            self.clear_fbo = self.screen_framebuffer(self._buffers)
            self.volume_fbo = self.screen_framebuffer([coverage], self.input["depth_stencil"])
            self.count_fbo = self.screen_framebuffer(self._buffers, self.input["depth_stencil"])
            self.fbo = self.create_targets()
        #: The method's own buffers (not outputs): ``coverage``, ``counts0`` ... (debug, ``debug4``).
        self.buffers = {"coverage": coverage, **{f"counts{i}": t for i, t in enumerate(counts)}}

    def _sub_steps(self, camera: Camera):
        return [("volume", lambda: self.draw_volumes(camera)),
                ("wedges", lambda: self.draw_wedges(camera)),
                ("resolve", self.resolve_visibility)]

    def steps(self, camera: Camera):
        """``<name>:volume``, ``<name>:wedges``, ``<name>:resolve`` as (label, run) pairs."""
        return self.limited_steps(camera, self._sub_steps)

    def draw(self, camera: Camera) -> None:
        for _, step in self._sub_steps(camera):
            step()

    def _additive(self, fbo: moderngl.Framebuffer, depth_func: str, cull: str | None):
        """Additive float blending into ``fbo``, depth test ``depth_func`` without writes, ``cull`` faces culled."""
        set_color_mask(fbo, True)
        fbo.depth_mask = False
        fbo.use()
        flags = moderngl.DEPTH_TEST | moderngl.BLEND | (moderngl.CULL_FACE if cull else 0)
        self.ctx.enable_only(flags)
        self.ctx.depth_func = depth_func
        self.ctx.blend_func = moderngl.ONE, moderngl.ONE
        self.ctx.blend_equation = moderngl.FUNC_ADD
        if cull:
            self.ctx.front_face = "ccw"
            self.ctx.cull_face = cull
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(True)

    def _done(self, fbo: moderngl.Framebuffer) -> None:
        stencil.set_depth_clamp(False)
        self.ctx.enable_only(moderngl.NOTHING)
        self.ctx.cull_face = "back"
        fbo.depth_mask = True

    def draw_volumes(self, camera: Camera) -> None:
        """Clear the buffers, then add the winding number of the centre's volumes (float, exact)."""
        self.clear_fbo.use()
        self.clear_fbo.clear(0.0, 0.0, 0.0, 0.0)
        self.volumes.set_uniforms({"u_view_proj": gl_bytes(camera.view_proj), "u_light": self.light_homogeneous(),
                                   "u_bias": self.bias})
        # z-fail: a face behind the point counts (">": background, depth 1, gets nothing)
        self._additive(self.volume_fbo, ">", None)
        try:
            self.prime_clamp(self.volumes.boxes)
            self.draw_casters(self.volumes, self.caster_uniforms)
        finally:
            self._done(self.volume_fbo)

    def light_radius(self) -> float:
        """``u_radius`` of the wedge shaders: the sphere's (or spot's) radius in metres; for a directional
        light sin(angular_radius), the radius of a sphere at unit distance seen in the same cone."""
        if self.light.is_directional:
            return math.sin(math.radians(float(self.light.angular_radius)))
        return float(self.light.radius)

    def draw_wedges(self, camera: Camera) -> None:
        """Add every wedge fragment's coverage (and sample crossings)."""
        radius = self.light_radius()
        if radius <= 0.0:
            return
        self.input["position"].use(0)
        self.wedges.set_uniforms({"u_view_proj": gl_bytes(camera.view_proj), "u_light": self.light_homogeneous(),
                                  "u_radius": radius, "u_position": 0, "u_bias": 0.0, "u_inside_pass": 0,
                                  "u_eye": tuple(float(x) for x in camera.eye), **self.range_uniforms()},
                                 optional=("u_bias",))
        self._additive(self.count_fbo, "<", "back")  # entries in front of the point
        try:
            self.draw_casters(self.wedges, self.caster_uniforms)
            inside = {id(g) for g in self.wedges.items() if self._may_contain(g, camera.eye, radius)}
            self.inside_casters = len(inside)
            if inside:
                self.wedges.set_uniforms({"u_inside_pass": 1})
                self._additive(self.count_fbo, ">", "front")  # wedges around the eye: exits behind the point
                self.draw_casters(self.wedges, self.caster_uniforms, keep=lambda g: id(g) in inside)
        finally:
            self._done(self.count_fbo)

    def _may_contain(self, gcaster, eye, radius: float) -> bool:
        """Whether a wedge of ``gcaster`` may contain ``eye``: the eye sees the light sphere within twice the
        caster's bounding sphere (generous; a wedge's points see its edge in front of the light). A
        directional light: its cone of half-angle asin(``radius``) around −direction, the same test."""
        key = id(gcaster.caster.positions)
        if key not in self._spheres:
            p = np.asarray(gcaster.caster.positions, np.float64).reshape(-1, 3)
            c = 0.5 * (p.min(0) + p.max(0)) if len(p) else np.zeros(3)
            self._spheres[key] = (c, float(np.sqrt(((p - c) ** 2).sum(1).max())) if len(p) else 0.0)
        center, r_c = self._spheres[key]
        eye = np.asarray(eye, np.float64)
        to_c = center - eye
        if self.light.is_directional:
            to_l = np.asarray(self.light_homogeneous()[:3], np.float64)  # unit: a sphere of `radius` at 1 m
        else:
            to_l = np.asarray(self.light_position(), np.float64) - eye
        d_c, d_l = np.linalg.norm(to_c), np.linalg.norm(to_l)
        if d_c <= 2.0 * r_c or d_l <= radius:
            return True
        angle = np.arccos(np.clip(to_c @ to_l / (d_c * d_l), -1.0, 1.0))
        return bool(angle <= np.arcsin(min(1.0, 2.0 * r_c / d_c)) + np.arcsin(min(1.0, radius / d_l)))

    def resolve_visibility(self) -> None:
        samplers = {"u_position": self.input["position"], "u_coverage": self._buffers[0]}
        for i, texture in enumerate(self._buffers[1:]):
            samplers[f"u_counts{i}"] = texture
        self.resolve(self.fbo, self._resolve_vao, {"u_light": self.light_homogeneous(), "u_falloff": self.falloff,
                                                   **self.range_uniforms()},
                     samplers=samplers)

    def read_coverage(self) -> np.ndarray:
        """(H, W, 2) float32 of the last run: R = the wedges' coverage sum, G = the centre's winding number."""
        return read_texture(self._buffers[0]).astype(np.float32)
