"""The SSR pass: pixel classes and Hi-Z pyramid, the mirror ray (and a GGX lobe ray on glossy pixels, at
half resolution on rough, nearly flat ones), reflection mip chains.

Reads: ``position``, ``normal``, ``material``, ``depth`` (declared for the
frame's ordering; the trace takes its exact linear depth from ``position``,
see :mod:`runtime.passes.ssr.hiz`), ``lit`` (the lit frame, the AOV
``ssr_source``), ``env_specular`` and ``albedo`` (with ``material`` and the environment: the hit re-shaded
toward the ray, ``toward_ray``), and with ``lights`` the lighting's ``direct`` (the lights' term of ``lit``,
``LightingPass(direct=True)``) and each light's ``visibility:<light>`` (R32F, its shadow pass's): the lights'
terms re-shaded toward the ray too, ``toward_ray_lights``. Writes (RGBA32F, frame size), both from the full-resolution ray of the pixel (the
mirror ray, or the lobe ray of a pixel of class GLOSSY; 0 on the other classes):

- ``ssr``: RGB the hit's radiance toward the ray (``lit`` at the hit, bilinear, mip 0, with its
  environment terms and the lights' re-shaded for the ray's direction: docs/ssr.md "The hit's radiance toward the ray";
  ``toward_ray=False``: ``lit`` itself), not multiplied by the confidence, A the confidence in [0, 1] (0 = miss;
  > 0.5 counts as a hit); 0 on background pixels and where roughness ≥ cutoff;
- ``ssr_hit``: RGB the world position of the hit (on the hit pixel's tangent
  plane, or its osculating sphere where the surface is curved), A the same
  confidence.

Internal (held here for :class:`~runtime.passes.ssr.composite.ReflectionCompositePass`):
``ray`` R32F the mirror ray's hit distance in metres (0 on a miss); on pixels
with roughness ≥ ``lobe_roughness`` (the glossy pixels; with ``lobe_rays`` = 1)
one GGX lobe ray each, for the composite's resolve: ``sample_ray`` RGBA32F
(world hit point, density) on a hit, (unit direction, −density) on a miss, 0
elsewhere, and ``sample_value`` RGBA32F (A · (``lit`` at the hit − the
environment along the ray), A) (shaders/ssr/lobe.glsl gives the density);
``half`` (:class:`HalfTrace`, the half-resolution rays of the pixels of class HALF), ``classes``
(:class:`~runtime.passes.ssr.classes.PixelClasses`), ``hiz``
(:class:`~runtime.passes.ssr.hiz.HiZPyramid`) and ``mips``
(:class:`~runtime.passes.ssr.mips.ReflectionMips`). The composite hands the
pass the environment (:meth:`SSRPass.use_environment`).

Steps, timed apart: ``ssr:hiz`` (pyramid and pixel classes), ``ssr:trace`` (the
full-resolution rays, ``shaders/ssr/trace.frag``; ``settings.trace`` = ``"hiz"`` or
``"linear"``), ``ssr:trace (multi)`` (the multi classes' several lobe rays a pixel,
:mod:`runtime.passes.ssr.multi`; with lobe rays and ``multi_rays`` not (0, 0)),
``ssr:trace (half)`` (the half-resolution rays; with lobe rays and
``half_roughness`` < cutoff), ``ssr:mips`` (the chains; no work without mirror-ray
pixels). Each draws only its classes' pixels (depth test against the class buffer, no
depth writes); GL state otherwise: no stencil, culling or blending. With ``settings.temporal_frames`` > 1
(reuse over frames, :mod:`runtime.passes.ssr.reuse`, ``reuse``) the level-0 pass marks the pixels that take
their previous result, which no trace draws: ``ssr:reuse`` and ``ssr:reuse (half)`` copy their targets from
the history, ``ssr:history`` saves this frame's. The constants
below are documented in docs/ssr.md, their measurements in docs/ssr-measurements.md.
"""

from __future__ import annotations

from collections.abc import Mapping

import moderngl
import numpy as np

from penumbra_core.render_settings import SSR_TRACES, SSRSettings
from runtime import culling
from runtime.camera import Camera, gl_bytes
from runtime.frame import Output, RenderPass, create_texture, create_textures
from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.gpu_environment import GpuEnvironment, lut_texture, moments_texture
from runtime.gpu_scene import GpuScene
from runtime.passes.lighting import (DOMINANT_DIRECTION, FollowsLights, fallback_lut, light_uniforms,
                                     visibility_name)
from runtime.passes.ssr import classes, hiz, multi, reuse
from runtime.passes.ssr.back_depth import BackDepthLayer
from runtime.passes.ssr.hiz import HiZPyramid
from runtime.passes.ssr.mips import ReflectionMips

OUTPUTS = (
    Output("ssr", 4, "f4", "SSR: lit colour at the reflection hit (RGB), confidence (A; 0 = miss, > 0.5 hit)"),
    Output("ssr_hit", 4, "f4", "SSR: world xyz of the reflection hit (metres), confidence (A)"),
)
_RAY = Output("ssr_ray", 1, "f4", aov=False)
_SAMPLE_RAY = Output("ssr_sample_ray", 4, "f4", aov=False)
_SAMPLE_VALUE = Output("ssr_sample_value", 4, "f4", aov=False)
_HALF_KEY = Output("ssr_half_key", 4, "u4", aov=False)
_HALF_HITS = Output("ssr_half_hits", 1, "f2", aov=False)
HALF_HITS_LOD = 2  # the composite reads the half-resolution hit mask at this mip (4 x 4 texels)

EDGE_FADE = 0.03  # fraction of W / H over which the confidence fades to 0 at the frame border
SELF_PX = 1.5  # crossings on the start's own surface within this many pixels of the start are self-hits
PLANE_PX = 1.0  # a crossing before the hit pixel may lie this many pixels from it (on the same surface)
#: a crossing up to this far outside the hit pixel's square counts (the surface's edge is sub-pixel). 0 since issue
#: 18's tenth pass: the silhouette fit of visible_crossing() places an edge inside the square, and the slack beyond
#: it took rays that pass beyond a box's edge for hits (mirror_floor/high turned by -3 ... 3°: 10 of 38 views under
#: P 0.98 at 0.1, 3 at 0; recall 0.0-0.4 points lower, the glossy bins within 0.1 point; docs/ssr-measurements.md)
EDGE_PX = 0.0
MIN_TURN = 0.01  # a surface whose normal turns more than this per pixel (radians) is curved: sphere model
SAME_NORMAL_COS = hiz.SAME_NORMAL_COS  # a neighbour shows the same surface: on the tangent plane, normals within ~25°
HIZ_STRIDE_PER_ROUGHNESS = 2.0  # the Hi-Z walk's level-0 stride is 1 + roughness × this pixels (≤ 2 px: a wider one skips thin objects)
#: the most levels the Hi-Z walk climbs after a cell it passes (0 walks level 0 alone, pixel by pixel) ...
HIZ_UP_LEVELS = 2
#: ... one level after every passed cell (False), or as many as the cell's exit is a boundary of (True: the same
#: traversal; 0.81-0.92 of the trace's time when measured in "A cheaper walk", within the noise of it on the walk
#: since the sixth cost pass, the glossy bins within 0.1 point: docs/ssr-measurements.md "The demo's own views")
HIZ_ALIGNED_CLIMB = False
LOBE_RAYS = 1  # GGX lobe rays per pixel at roughness ≥ LOBE_ROUGHNESS: 1, or 0 (the mirror ray alone)
LOBE_ROUGHNESS = 0.1  # pixels at or above it send a lobe ray instead of the mirror ray
LOBE_EDGE_FADE = 0.002  # the lobe rays' edge fade (the mirror ray's: EDGE_FADE)
HALF_ROUGHNESS = 0.3  # glossy pixels at or above it send their lobe ray from the half-resolution pass ...
HALF_TURN = 0.1  # ... where their surface turns by at most this × alpha radians per pixel
HALF_STEPS = 64  # the half-resolution rays' most walk iterations (at most settings.steps)
#: the half-resolution trace's fragments laid out sample-major within the tiles of this many texels a side
#: whose pixels are all HALF (shaders/ssr/half_layout.glsl): the same rays, traced by SIMD groups of one
#: direction each (0: the texel layout)
HALF_TILE = 16
DEFAULT_AMBIENT = (0.03, 0.03, 0.035)  # as runtime.passes.lighting.DEFAULT_AMBIENT
TOWARD_RAY = True  # a hit's environment terms re-shaded toward the ray (False: lit, its radiance toward the camera)
TOWARD_RAY_LIGHTS = True  # ... and its lights' terms (False: the lights' as seen from the camera)
LIGHT_UNIT = 16  # the lights' visibility textures take the texture units from this one up (one a light)
DIRECT_UNIT = LIGHT_UNIT - 1  # the lighting's direct (the lights' term of lit), with the lights
LIGHT_CONE = 1.0  # a ray's cone, radians per alpha of its receiver, over which a light's highlight at its hit is averaged
# (1.0 measured best per bin against 0 and 0.5: docs/ssr.md "The lights toward the ray")
INPUTS = ("position", "normal", "material", "depth", "lit", "env_specular", "albedo")


class SSRPass(FollowsLights, RenderPass):
    name = "ssr"
    inputs = INPUTS  # the instance's add ``direct`` and the lights' visibility:<light> (``lights``)
    outputs = OUTPUTS

    def __init__(self, ctx: moderngl.Context, resources: Mapping, settings: SSRSettings = SSRSettings(), *,
                 lobe_rays: int = LOBE_RAYS, lobe_roughness: float = LOBE_ROUGHNESS,
                 hiz_stride_per_roughness: float = HIZ_STRIDE_PER_ROUGHNESS, dominant_direction: bool | None = None,
                 half_roughness: float = HALF_ROUGHNESS, half_turn: float = HALF_TURN, half_steps: int = HALF_STEPS, gpu_scene: GpuScene | None = None,
                 instanced: bool = True, multi_rays: tuple[int, int] = multi.RAYS,
                 multi_turn: tuple[float, float] = multi.TURN, multi_neighbour_weight: float = multi.NEIGHBOUR_WEIGHT,
                 multi_lobe_px: float = multi.LOBE_PX, multi_miss_stop: tuple[int, int] = multi.MISS_STOP,
                 multi_wide: tuple[float, int] = multi.WIDE,
                 toward_ray: bool = TOWARD_RAY, lights=(),
                 toward_ray_lights: bool = TOWARD_RAY_LIGHTS, light_cone: float = LIGHT_CONE,
                 reuse_turn: float = reuse.TURN, reuse_tile: int = reuse.PHASE_TILE,
                 reuse_bilinear: bool = reuse.BILINEAR, reuse_follow: int = reuse.FOLLOW,
                 reuse_px: float = reuse.REUSE_PX, reuse_follow_classes=reuse.FOLLOW_CLASSES):
        if settings.trace not in SSR_TRACES:
            raise ValueError(f"ssr trace {settings.trace!r}: expected one of {', '.join(SSR_TRACES)}")
        if not 0.0 < settings.roughness_cutoff <= 1.0 or settings.max_distance <= 0 or settings.thickness < 0 \
                or settings.steps < 1:
            raise ValueError(f"ssr settings out of range: {settings}")
        if lobe_rays not in (0, 1):
            raise ValueError(f"ssr lobe_rays {lobe_rays!r}: expected 0 or 1 (the resolve reuses the neighbours' rays)")
        self.ctx = ctx
        self.settings = settings
        self.lobe_rays = int(lobe_rays)
        self.lobe_roughness = float(lobe_roughness)
        self.hiz_stride_per_roughness = float(hiz_stride_per_roughness)
        # glossy pixels from half_roughness up trace at half resolution (none without lobe rays, or at 2)
        self.half_turn = float(half_turn)
        self.half_steps = int(half_steps)
        self.half_roughness = float(half_roughness) if self.lobe_rays and half_roughness < settings.roughness_cutoff \
            else 2.0
        # glossy pixels whose surface turns by more than multi_turn[i] x alpha per pixel send multi_rays[i] lobe
        # rays (classes MULTI, MULTI_FAST; none without lobe rays, or for a count of 0)
        self.multi_rays = tuple(int(k) for k in multi_rays) if self.lobe_rays else (0, 0)
        self.multi_turn = tuple(float(t) if k > 0 else 1e30 for t, k in zip(multi_turn, self.multi_rays))
        self.multi_neighbour_weight = float(multi_neighbour_weight)
        # ... and those whose lobe is narrower than multi_lobe_px pixels (alpha below multi_lobe_px x a pixel's
        # angle) send multi_rays[1] (MULTI_FAST; none for a count of 0, or at multi_lobe_px 0)
        self.multi_lobe_px = float(multi_lobe_px) if self.multi_rays[1] > 0 else 0.0
        # the lobe rays' axis follows the cube lookup the composite corrects (the lighting's choice)
        self.dominant_direction = bool(DOMINANT_DIRECTION if dominant_direction is None else dominant_direction)
        self.environment = None
        self.ambient = DEFAULT_AMBIENT
        # the lights whose terms a hit's re-shade toward its ray changes (none without the re-shade)
        self.lights = list(lights) if toward_ray and toward_ray_lights else []
        self.light_cone = float(light_cone)
        self.notes: list[str] = []  # the renderer prints them
        most = int(ctx.info["GL_MAX_TEXTURE_IMAGE_UNITS"]) - LIGHT_UNIT
        if len(self.lights) > most:
            self.notes.append(f"ssr: {len(self.lights)} lights, more than the {most} the re-shade of the hits toward "
                              f"the ray takes (one texture unit a light): the hits keep the lights' terms as the "
                              f"camera sees them")
            self.lights = []
        self.inputs = INPUTS + (("direct",) if self.lights else ()) \
            + tuple(visibility_name(light) for light in self.lights)
        self._inputs = {name: resources[name] for name in INPUTS}
        self.direct = resources["direct"] if self.lights else None
        self.visibility = [resources[visibility_name(light)] for light in self.lights]
        self.size = tuple(int(s) for s in self._inputs["position"].size)
        self.program = self.fbo = self._vao = self.ray = self.sample_ray = self.sample_value = None
        self.back = self.hiz = self.mips = self.sampler = None
        self.half = self.classes = self._clear_fbo = self.multi = self.reuse = None
        self._own_lut = self._own_moments = None
        self._textures = {}
        #: (2,) every lobe ray's sample point moved by this, mod 1 ((0, 0): the fixed per-pixel set); frames
        #: averaged with shifts spread over [0, 1)^2 integrate each lobe with more points (still images)
        self.sample_shift = (0.0, 0.0)
        try:
            defines = {"TRACE_HIZ": int(settings.trace == "hiz"), "LOBE": int(self.lobe_rays > 0), "HALF": 0,
                       "TOWARD_RAY": int(bool(toward_ray)), "LIGHTS": len(self.lights)}
            defines.update(HIZ_UP_LEVELS=int(HIZ_UP_LEVELS), HIZ_ALIGNED_CLIMB=int(HIZ_ALIGNED_CLIMB))
            if self.lights:  # the lights' albedos without an environment: the lighting pass's own LUT
                self._own_lut = lut_texture(ctx, fallback_lut())
                self._own_moments = moments_texture(ctx, fallback_lut())
            self.program = classes.fullscreen_at(ctx, "ssr/trace.frag", defines)
            self.classes = classes.PixelClasses(ctx, self.size, half_size(self.size) if self.half_roughness <= 1.0
                                                else None, half_tile=HALF_TILE)
            self._textures = create_textures(ctx, OUTPUTS, self.size)
            self.ray = create_texture(ctx, _RAY, self.size)
            attachments = [self._textures["ssr"], self._textures["ssr_hit"], self.ray]
            if self.lobe_rays:
                self.sample_ray = create_texture(ctx, _SAMPLE_RAY, self.size)
                self.sample_value = create_texture(ctx, _SAMPLE_VALUE, self.size)
                attachments += [self.sample_ray, self.sample_value]
            self.fbo = ctx.framebuffer(color_attachments=attachments, depth_attachment=self.classes.depth)
            # cleared before each trace: all but sample_value, which is read only where sample_ray holds a ray
            self._clear_fbo = ctx.framebuffer(color_attachments=attachments[:4])
            self._vao = ctx.vertex_array(self.program, [])
            self.sampler = ctx.sampler(filter=(moderngl.LINEAR, moderngl.LINEAR), repeat_x=False, repeat_y=False)
            self.hiz = HiZPyramid(ctx, self.size, classes=self.classes, reuse=settings.temporal_frames > 1,
                                  follow=int(reuse_follow) > 0)
            if gpu_scene is not None:  # the surfaces' backs; without it every surface is `thickness` thick
                self.back = BackDepthLayer(ctx, gpu_scene, self.size, instanced=instanced)
            self.mips = ReflectionMips(ctx, self.size, settings.mip_filter, settings.roughness_cutoff)
            if self.half_roughness <= 1.0:
                self.half = HalfTrace(ctx, self.size, {**defines, "HALF": 1, "HALF_TILE": HALF_TILE},
                                      self.classes.half_depth)
            if any(self.multi_rays):
                self.multi = multi.MultiTrace(ctx, self.size, defines, attachments, self.classes.depth, self.multi_rays,
                                              multi_miss_stop, multi_wide)
            if settings.temporal_frames > 1:  # reuse over frames (1: every pixel every frame, as without it)
                self.reuse = reuse.FrameReuse(ctx, self.size, settings.temporal_frames, attachments, self.fbo,
                                              self.classes, self.half, turn=reuse_turn, phase_tile=reuse_tile,
                                              bilinear=reuse_bilinear, follow=reuse_follow, reuse_px=reuse_px,
                                              follow_classes=reuse_follow_classes)
        except BaseException:
            self.release()
            raise

    def use_environment(self, environment: GpuEnvironment | None, ambient=DEFAULT_AMBIENT) -> None:
        """What a lobe ray's hit replaces: the environment's prefiltered cube along the ray
        (``ambient`` without one). The composite, which is built with the environment, calls this."""
        self.environment = environment
        self.ambient = tuple(float(c) for c in ambient)
        self.reset_history()

    def reset_history(self) -> None:
        """The next frame traces every pixel anew (with reuse over frames; the lights, their shadows or the
        environment changed: what the history holds is stale). Whoever changes the pass's inputs otherwise
        than through the camera (another scene in the G-buffer, a visibility texture rewritten) calls it too:
        with a still camera the reuse takes the frames to repeat (docs/ssr.md, "Reuse over frames")."""
        if self.reuse is not None:
            self.reuse.reset()

    def set_light(self, light) -> None:
        super().set_light(light)
        self.reset_history()  # the hits' radiance (lit) changes, whether or not the trace re-shades them

    def rebind(self, resources) -> None:
        super().rebind(resources)
        self.reset_history()

    def light_values(self, camera: Camera) -> dict:
        """The trace's light uniforms (shaders/ssr/trace.frag, ``LIGHTS``) for ``camera``, binding the lights'
        visibility textures: the lights that can reach the frame first (a light whose range sphere is off
        screen, :func:`runtime.culling.range_scissor`, adds nothing to any hit, as the lighting pass skips it),
        ``u_light_count`` of them; the arrays' other entries are padding. Binds ``direct`` too (bilinear)."""
        count = len(self.lights)
        active = [(light, visibility) for light, visibility in zip(self.lights, self.visibility)
                  if not culling.rect_is_empty(culling.range_scissor(light, camera))]
        arrays = {"u_lights": np.zeros((count, 4)), "u_light_radiance": np.zeros((count, 3)),
                  "u_spot_direction": np.zeros((count, 3)), "u_spot_cone": np.zeros((count, 2)),
                  "u_light_range": np.zeros(count)}
        for i, (light, visibility) in enumerate(active):
            one = light_uniforms(light)
            for name in arrays:
                arrays[name][i] = one["u_light" if name == "u_lights" else name]
            visibility.use(LIGHT_UNIT + i)
        for i in range(len(active), count):  # every unit of the sampler array holds a 2D texture
            self.visibility[0].use(LIGHT_UNIT + i)
        self.direct.use(DIRECT_UNIT)
        return {**arrays, "u_light_count": len(active), "u_direct": DIRECT_UNIT, "u_light_cone": self.light_cone,
                "u_light_visibility": np.arange(LIGHT_UNIT, LIGHT_UNIT + count, dtype=np.int32).tobytes()}

    def steps(self, camera: Camera):
        back = [("ssr:back", lambda: self.run_back(camera))] if self.back is not None else []
        half = [("ssr:trace (half)", lambda: self.run_trace(camera, half=True))] if self.half is not None else []
        several = [("ssr:trace (multi)", lambda: self.run_trace(camera, several=True))] if self.multi is not None \
            else []
        trace = [("ssr:trace", lambda: self.run_trace(camera))]
        history = []
        if self.reuse is not None:  # reuse over frames: the reused pixels' targets copied, the history saved
            trace.append(("ssr:reuse", self.run_reuse))
            if half:
                half.append(("ssr:reuse (half)", lambda: self.run_reuse(half=True)))
            history = [("ssr:history", self.reuse.save_trace)]
        return back + [("ssr:hiz", lambda: self.run_hiz(camera))] + trace + several + half \
            + [("ssr:mips", self.run_mips)] + history

    def run(self, camera: Camera) -> None:
        for _, step in self.steps(camera):
            step()

    def _state(self) -> None:
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        self.ctx.enable_only(moderngl.NOTHING)

    def _check_camera(self, camera: Camera) -> None:
        if tuple(camera.size) != self.size:
            raise ValueError(f"camera size {camera.size} != SSR size {self.size}")

    def run_back(self, camera: Camera) -> None:
        self._check_camera(camera)
        self.back.run(self._inputs["position"], camera)

    def run_hiz(self, camera: Camera) -> None:
        self._check_camera(camera)
        self._state()
        if self.reuse is not None:
            self.reuse.begin_camera(camera)
        if self.reuse is not None and self.reuse.shortcut:  # the frames repeat: the last frame's pyramid
            self.reuse.settled_classes()
        else:
            values = self.class_values()
            if self.reuse is not None:
                values.update(self.reuse.level0_values(camera))
            self.hiz.build(self._inputs["position"], self._inputs["normal"], camera,
                           thickness=self.settings.thickness, back=None if self.back is None else self.back.texture,
                           material=self._inputs["material"], class_values=values,
                           key=None if self.reuse is None else self.reuse.level0_key(),
                           history=self.reuse is None or self.reuse.use_history,
                           follow=self.reuse is not None and self.reuse.follows)
            if self.reuse is not None:
                self.reuse.level0_done()
        if self.classes.half is not None:  # (a settled frame's tiles are the last frame's)
            self.classes.build_half(tiles=self.reuse is None or not self.reuse.shortcut)

    def class_values(self) -> dict:
        """The pixel classes' thresholds (shaders/ssr/classes.glsl) as uniforms."""
        return {"u_cutoff": float(self.settings.roughness_cutoff),
                "u_lobe_roughness": self.lobe_roughness if self.lobe_rays else 2.0,
                "u_half_roughness": self.half_roughness, "u_half_turn": self.half_turn,
                "u_multi_turn": self.multi_turn[0], "u_fast_turn": self.multi_turn[1],
                "u_multi_lobe_px": self.multi_lobe_px}

    def run_trace(self, camera: Camera, half: bool = False, several: bool = False) -> None:
        """The full-resolution rays (the pixels of class MIRROR and GLOSSY), or with ``half`` the
        half-resolution pass's lobe rays (class HALF), or with ``several`` the multi pass (classes MULTI and
        MULTI_FAST, after the full-resolution rays, into their targets: :mod:`runtime.passes.ssr.multi`).
        Each draws only its classes' pixels (the class buffer of ``run_hiz``) into targets cleared first (by
        the full-resolution trace for the multi pass's; its own sums are written on every pixel it draws)."""
        self._state()
        program = self.half.program if half else self.multi.program if several else self.program
        s = self.settings
        units = {"u_position": "position", "u_normal": "normal", "u_material": "material", "u_lit": "lit",
                 "u_env_specular": "env_specular", "u_albedo": "albedo"}
        for unit, (uniform, name) in enumerate(units.items()):
            self._inputs[name].use(unit)
        bilinear = [list(units).index("u_lit"), list(units).index("u_env_specular")] \
            + ([DIRECT_UNIT] if self.lights else [])
        for unit in bilinear:
            self.sampler.use(unit)  # bilinear colour fetches; texelFetch ignores the sampler
        self.hiz.texture.use(len(units))
        if self.back is not None:
            self.back.texture.use(len(units) + 3)
        self.classes.depth.use(len(units) + 4)
        if half:
            self.classes.tiles.use(len(units) + 7)  # + 5 is the irradiance cube's
        values = {uniform: unit for unit, uniform in enumerate(units)}
        values.update({
            "u_hiz": len(units), "u_hiz_levels": self.hiz.levels,
            "u_view": gl_bytes(camera.view), "u_proj": gl_bytes(camera.proj),
            "u_eye": tuple(float(c) for c in camera.eye), "u_size": tuple(float(c) for c in self.size),
            "u_near": float(camera.near), "u_cutoff": float(s.roughness_cutoff),
            "u_max_distance": float(s.max_distance), "u_thickness": float(s.thickness),
            "u_back": len(units) + 3, "u_has_back": int(self.back is not None),
            "u_steps": min(int(s.steps), self.half_steps) if half else int(s.steps), "u_edge_fade": EDGE_FADE, "u_self_px": SELF_PX, "u_plane_px": PLANE_PX,
            "u_hiz_stride_per_roughness": self.hiz_stride_per_roughness,
            "u_same_normal_cos": SAME_NORMAL_COS, "u_edge_px": EDGE_PX, "u_min_turn": MIN_TURN,
            "u_classes": len(units) + 4, "u_half_tiles": len(units) + 7,
        })
        # the environment: what a lobe ray's hit replaces, and what re-shades a hit toward its ray
        env = self.environment
        unit = len(units) + 1
        if env is not None:
            env.enable_seamless()
            env.specular.use(unit)
            env.brdf_lut.use(len(units) + 2)
            env.irradiance.use(len(units) + 5)
            env.brdf_moments.use(len(units) + 6)
        elif self.lights:  # the lights' albedos: the lighting pass's own LUT and moments
            self._own_lut.use(len(units) + 2)
            self._own_moments.use(len(units) + 6)
        values.update({"u_dominant_direction": int(self.dominant_direction),
                       "u_specular": unit, "u_brdf_lut": len(units) + 2, "u_irradiance": len(units) + 5,
                       "u_brdf_moments": len(units) + 6, "u_has_environment": int(env is not None),
                       "u_specular_levels": 1 if env is None else int(env.levels),
                       "u_environment_intensity": 1.0 if env is None else float(env.environment.intensity),
                       "u_ambient": self.ambient})
        if self.lobe_rays > 0:
            values.update({"u_lobe_roughness": self.lobe_roughness, "u_lobe_edge_fade": LOBE_EDGE_FADE,
                           "u_sample_shift": tuple(float(c) for c in self.sample_shift)})
        if self.lights:
            values.update(self.light_values(camera))
        set_uniforms(program, values, optional=("u_back", "u_hiz_levels", "u_hiz_stride_per_roughness", "u_specular",
                                                "u_has_environment", "u_lobe_edge_fade", "u_lobe_roughness",
                                                "u_specular_levels", "u_environment_intensity", "u_ambient",
                                                "u_edge_fade", "u_classes", "u_cutoff", "u_brdf_lut",
                                                "u_env_specular", "u_albedo", "u_dominant_direction", "u_irradiance",
                                                "u_brdf_moments", "u_half_tiles", "u_sample_shift"))
        if several:
            self.multi.draw()
        elif half:
            if self.reuse is None or not self.reuse.keeps_targets:
                self.half.clear_fbo.clear()
            self.half.bind_images()
            classes.draw_class(self.ctx, self.half.fbo, self.half.vao, classes.HALF, "==")
            if self.reuse is None:  # (with reuse: after the reused texels' copy, run_reuse)
                self.finish_half()
        else:
            if self.reuse is None or not self.reuse.keeps_targets:
                self._clear_fbo.clear()
            classes.draw_class(self.ctx, self.fbo, self._vao, classes.FULL_RAYS, ">")
        for unit in bilinear:
            self.sampler.clear(unit)  # leave the unit to the texture's own filter

    def finish_half(self) -> None:
        """After the half-resolution targets are written: their hit mask's mips."""
        self.ctx.memory_barrier()
        self.half.hits.build_mipmaps(0, HALF_HITS_LOD)

    def run_reuse(self, half: bool = False) -> None:
        """Reuse over frames: the reused pixels' full-resolution targets from the history (after the
        full-resolution trace cleared them), or with ``half`` the reused half-resolution texels' (after the
        half trace; then the hit mask's mips, except on a settled frame: :attr:`reuse.FrameReuse.shortcut`)."""
        self._state()
        if half:
            self.reuse.copy_half(self._inputs["position"])
            if not self.reuse.shortcut:  # (a settled frame's hit mask is the last frame's: its mips too)
                self.finish_half()
        else:
            self.reuse.copy_full(self._inputs["position"])

    def run_mips(self) -> None:
        self._state()
        if self.reuse is not None:
            if self.reuse.chains_current():  # a still camera: the chains of a recent frame (reuse over frames)
                return
            self.reuse.chains_built()
        self.mips.build(self._textures["ssr"], self.ray, self._inputs["position"], self._inputs["material"],
                        self.classes.flags)

    def reused_share(self) -> dict[str, float]:
        """Per class that sends rays and has pixels in the last frame, the share of them (0-1) that took
        their previous result (reuse over frames; 0 without it)."""
        codes = self.classes.read()
        result = {}
        for code in classes.RAY_CLASSES:
            fresh = int(np.count_nonzero(classes.is_class(codes, code)))
            reused = int(np.count_nonzero(classes.is_class(codes, classes.REUSED[code])))
            if fresh + reused:
                result[classes.NAMES[code]] = reused / (fresh + reused)
        return result

    def read_ray(self) -> np.ndarray:
        """(H, W) float32 hit distance in metres (0 on a miss), top row first."""
        from runtime.frame import read_output
        return read_output(self.ray, _RAY)

    def read_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The glossy pixels' lobe rays, top row first: ``sample_ray`` and ``sample_value`` as (H, W, 4)
        float32 (see the module docstring; zeros without lobe rays)."""
        from runtime.frame import read_output
        if not self.lobe_rays:
            zeros = np.zeros((self.size[1], self.size[0], 4), np.float32)
            return zeros, zeros.copy()
        return read_output(self.sample_ray, _SAMPLE_RAY), read_output(self.sample_value, _SAMPLE_VALUE)

    def read_half(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The half-resolution pass's rays, top row first, (H/2, W/2) padded to :func:`half_size`: the
        traced pixel's world xyz (H', W', 3) float32, ``ray`` and ``value`` (H', W', 4) float32 (as
        ``sample_ray`` and ``sample_value``; ``ray`` is 0 where the texel traced nothing, and the other two
        are then left from an earlier frame). Empty without the pass."""
        if self.half is None:
            return np.zeros((0, 0, 3), np.float32), np.zeros((0, 0, 4), np.float32), np.zeros((0, 0, 4), np.float32)
        w, h = self.half.size
        key = np.frombuffer(self.half.key.read(alignment=1), np.uint32).reshape(h, w, 4)[::-1]
        origin = np.ascontiguousarray(key[..., :3]).view(np.float32)
        ray = np.frombuffer(self.half.ray.read(alignment=1), np.float32).reshape(h, w, 4)[::-1]
        value = np.frombuffer(self.half.value.read(alignment=1), np.float32).reshape(h, w, 4)[::-1]
        return origin.copy(), ray.copy(), value.copy()

    def release(self) -> None:
        if self._vao is not None:
            self._vao.release()
        stencil.release_framebuffer(self.ctx, self.fbo)
        stencil.release_framebuffer(self.ctx, self._clear_fbo)
        for tex in self._textures.values():
            tex.release()
        self._textures = {}
        for obj in (self.ray, self.sample_ray, self.sample_value, self.program, self.back, self.hiz, self.mips,
                    self.sampler, self.reuse, self.half, self.multi, self.classes, self._own_lut, self._own_moments):
            if obj is not None:
                obj.release()
        self._own_lut = self._own_moments = None
        self._vao = self.fbo = self._clear_fbo = self.ray = self.sample_ray = self.sample_value = self.back = self.program = self.hiz = self.mips = self.sampler = None
        self.half = self.classes = self.multi = self.reuse = None


def half_size(size: tuple[int, int]) -> tuple[int, int]:
    """The half-resolution targets' (W, H): one texel per 2 × 2 pixels, padded to a multiple of
    2^``HALF_HITS_LOD`` (so that each texel of the hit mask's mip ``HALF_HITS_LOD`` covers whole texels)."""
    block = 2 << HALF_HITS_LOD
    return tuple(-(-int(s) // block) * (block // 2) for s in size)


def hit_mask(ctx: moderngl.Context, size: tuple[int, int]) -> moderngl.Texture:
    """An R16F mask of ``size`` (1 where a ray hit) with box-filtered mips 0 … ``HALF_HITS_LOD``, read
    bilinearly (the resolve's test for a hit in a window)."""
    texture = create_texture(ctx, _HALF_HITS, size)
    texture.build_mipmaps(0, HALF_HITS_LOD)
    texture.filter = (moderngl.LINEAR_MIPMAP_NEAREST, moderngl.LINEAR)
    return texture


class HalfTrace:
    """The half-resolution pass of the glossy rays (``shaders/ssr/trace.frag`` with ``HALF`` 1): per texel
    of :func:`half_size`, the lobe ray of one pixel of its 2 × 2 block (roughness in [``half_roughness``,
    cutoff)). Textures (nearest-filtered): ``key`` RGBA32UI (the traced pixel's world xyz as float bits,
    ``packSnorm2x16`` of its octahedral normal), ``ray`` and ``value`` RGBA32F (as the pass's
    ``sample_ray`` and ``sample_value``), ``hits`` R16F (1 where the ray hit, else 0) with mips 0 …
    ``HALF_HITS_LOD`` (box-averaged after each trace). Texels beyond the frame, or whose block sends no
    such ray, have ``ray`` and ``hits`` 0 (cleared before each trace; ``key`` and ``value`` are read only
    where ``ray`` holds a ray). The trace's fragments are laid out sample-major within the tiles of
    ``HALF_TILE`` texels whose pixels are all HALF (shaders/ssr/half_layout.glsl: neighbouring fragments
    trace the same point of the sample set, so their walks diverge less), against the class buffer laid
    out alike, and store into the targets at the texels' own places (image units 0-3), so the targets are
    laid out as the texels."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], defines: dict, class_depth: moderngl.Texture):
        self.ctx = ctx
        self.size = half_size(size)
        self.program = self.fbo = self.clear_fbo = self.vao = self.key = self.ray = self.value = self.hits = None
        try:
            self.program = classes.fullscreen_at(ctx, "ssr/trace.frag", defines)
            self.key = create_texture(ctx, _HALF_KEY, self.size)
            self.ray = create_texture(ctx, _SAMPLE_RAY, self.size)
            self.value = create_texture(ctx, _SAMPLE_VALUE, self.size)
            self.hits = hit_mask(ctx, self.size)
            # the trace writes its targets through images (its fragments are laid out sample-major:
            # shaders/ssr/half_layout.glsl), the class buffer (laid out alike) its only attachment
            self.fbo = ctx.framebuffer(depth_attachment=class_depth)
            # cleared before each trace: ray and hits (key and value are read only where ray holds a ray)
            self.clear_fbo = ctx.framebuffer(color_attachments=[self.ray, self.hits])
            self.vao = ctx.vertex_array(self.program, [])
        except BaseException:
            self.release()
            raise

    def bind_images(self) -> None:
        """The targets as the trace's image units 0-3 (key, ray, value, hits; level 0)."""
        for unit, texture in enumerate((self.key, self.ray, self.value, self.hits)):
            texture.bind_to_image(unit, read=False, write=True, level=0)

    def release(self) -> None:
        if self.vao is not None:
            self.vao.release()
        stencil.release_framebuffer(self.ctx, self.fbo)
        stencil.release_framebuffer(self.ctx, self.clear_fbo)
        for obj in (self.key, self.ray, self.value, self.hits, self.program):
            if obj is not None:
                obj.release()
        self.program = self.fbo = self.clear_fbo = self.vao = self.key = self.ray = self.value = self.hits = None
