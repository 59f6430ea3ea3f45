"""Soft shadows of one sphere light: penumbra wedges plus the screen-space penumbra gradient.

The technique of TECHNIQUES.md "Soft shadow volumes" (penumbra wedges after
Akenine-Möller & Assarsson 2002, run entirely on the GPU, with a screen-space
gradient instead of the paper's per-wedge visibility); docs/soft-shadows.md
has the derivation, the measurements behind the defaults and the limits.

Reads: the G-buffer's depth (depth test LESS, no depth writes) and
``position``; the scene's casters (positions + adjacency) and their shadow
centers (``Caster.center``). Writes: the G-buffer's stencil, and, exposed
in :attr:`textures`:

- ``hard`` RG16F (W, H): the hard mask of the light's centre (the shadow
  volume pass's ``mask``); ``hard_visibility`` R32F: its ``visibility``;
- ``mask`` RG16F (W, H): R = shadow class, 1 umbra (in the hard shadow and
  in no wedge), 0.5 penumbra (inside a wedge), 0 lit; G = strength S_b =
  ``falloff / (falloff + d)`` (d = distance from the point to the light's
  centre, metres) where R > 0, else 0;
- ``visibility`` R32F (W, H): 1 - f, f the shadow fraction from the
  gradient (1 lit ... 0 umbra; background 1). The original's shadow value
  is S = S_b · f; the visibility keeps the geometric part so that it can be
  compared with ray-traced area-light visibility, and S_b stays in the
  mask's G as for hard shadows (``1 - S = 1 - G · (1 - visibility)``);
- ``gradient`` RGBA16F (W, H): per penumbra pixel R_light, R_shadow and the
  search radius (pixels) and the texture reads the fragment made (debug and
  benchmark; 0 elsewhere, reads in A everywhere).

Steps (each a sub-step of the frame, see :meth:`steps`):

1. ``volume``: the hard shadow volume of the light's centre
   (:class:`~runtime.passes.shadow_volume.ShadowVolumePass`, the same volumes,
   bias and rules), resolved into ``hard``.
2. ``wedges``: clear the stencil; one penumbra wedge per silhouette edge,
   built by a geometry shader from the same adjacency buffers
   (shaders/soft_shadow/wedge.geom has the planes), counted z-fail with
   two-sided stencil in one draw per caster like the volumes. Wedges are
   independent (none knows its neighbours).
3. ``mask``: stencil == 0 copies ``hard``; stencil != 0 writes R = 0.5.
4. ``gradient``: per penumbra pixel, the direction to the nearest shadow
   center on the screen, ``directions`` directions within ``alpha`` of it and
   as many opposite, a search along each for the nearest umbra (first
   group) and lit (second group) pixel, and f(R_light, R_shadow) by
   ``profile`` (shaders/soft_shadow/gradient.frag has the formulas); where
   no umbra is within reach, ``fallback``.

Parameters (attributes; change them between runs, except ``directions``,
``linear_steps`` and ``binary_steps``, compiled into the shader):
``directions`` N per group (3), ``alpha_deg`` half-angle of each group's
fan (45), ``linear_steps`` L (2) and ``binary_steps`` B (4) per direction
(texture reads per penumbra fragment at most 2 + 2 N (L + B), plus
:data:`FALLBACK_TAPS` with the fallback), ``profile`` one of
:data:`PROFILES` (``"disc"``; ``"sin"`` is the original's form),
``center_mode`` one of :data:`CENTER_MODES` (``"shadow"``; ``"object"`` is
the original's), ``fallback`` one of :data:`FALLBACKS` (``"hard_disk"``;
``"none"`` is the original's, ``"hard_disk_everywhere"`` a measurement
variant that skips the gradient), ``search_scale`` (0.5 x the penumbra
width estimated from the nearest caster's bounding sphere),
``min_search_px`` (2) / ``max_search_px`` (default 0.2 x the frame height).
Every default is the best of a measurement against Monte-Carlo ground
truth (scripts/soft_sweep.py; docs/soft-shadows.md has the tables).

Shadow centers: one per caster, from the pack (``"auto"``, the bounding-box
centre, or manual), with the caster's bounding radius about it. A center
that is not finite (a hand-built :class:`~runtime.scene.Caster` with NaN)
falls back to the bounding-box centre of the caster's positions, with a
note in :attr:`notes`; a caster without positions has no center.

A light of radius 0 draws no wedges: the result is the hard shadow.

GL state set by the steps: those of the volume pass for the volumes and
the wedges (depth test LESS without writes, no culling, depth clamp,
two-sided stencil); stencil test only for the mask; nothing for the gradient.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from runtime.camera import Camera, gl_bytes
from runtime.gl import stencil
from runtime.gpu_scene import GpuScene
from runtime.passes.gbuffer import GBufferPass
from runtime.passes.shadow_volume import DEFAULT_FALLOFF, ShadowVolumePass
from runtime.passes.targets import SHADOW_TARGETS, ShadowOutputs, screen_targets
from runtime.scene import Light
from runtime.shaderlib import load_program

PROFILES = ("sin", "sin_half", "disc", "linear")  # index = the shader's u_profile
CENTER_MODES = ("object", "shadow")  # index = the shader's u_center_mode

DEFAULT_DIRECTIONS = 3
DEFAULT_ALPHA_DEG = 45.0
DEFAULT_LINEAR_STEPS = 2
DEFAULT_BINARY_STEPS = 4
DEFAULT_PROFILE = "disc"
DEFAULT_CENTER_MODE = "shadow"
DEFAULT_SEARCH_SCALE = 0.5
DEFAULT_MIN_SEARCH_PX = 2.0
DEFAULT_MAX_SEARCH_FRACTION = 0.2
FALLBACKS = ("none", "hard_disk", "hard_disk_everywhere")  # index = the shader's u_fallback
DEFAULT_FALLBACK = "hard_disk"
FALLBACK_TAPS = 16


def shadow_centers(casters) -> tuple[np.ndarray, list[str]]:
    """(C, 4) float32 shadow centers (xyz world metres, w = bounding radius about it) and notes.

    One row per caster with positions, in order; a non-finite center falls
    back to the caster's bounding-box centre (noted).
    """
    rows, notes = [], []
    for caster in casters:
        positions = np.asarray(caster.positions, np.float64).reshape(-1, 3)
        if not len(positions):
            continue
        center = np.asarray(caster.center, np.float64).reshape(-1)
        if center.shape != (3,) or not np.all(np.isfinite(center)):
            center = 0.5 * (positions.min(0) + positions.max(0))
            notes.append(f"caster {caster.name!r}: shadow center is not finite; using its bounding-box centre "
                         f"({center[0]:.3f}, {center[1]:.3f}, {center[2]:.3f})")
        radius = float(np.sqrt(((positions - center) ** 2).sum(1).max()))
        rows.append([*center, radius])
    return np.asarray(rows, np.float32).reshape(-1, 4), notes


def texture_reads_per_fragment(directions: int, linear_steps: int, binary_steps: int, fallback: str = "none") -> int:
    """Worst-case texture reads of one penumbra fragment of the gradient: 2 + 2 N (L + B) (+ FALLBACK_TAPS)."""
    return 2 + 2 * directions * (linear_steps + binary_steps) + (FALLBACK_TAPS if fallback != "none" else 0)


class SoftShadowPass(ShadowOutputs):
    """Soft shadow mask of the sphere ``light`` from the casters of ``gpu_scene``.

    ``light`` may be reassigned between runs; every run clears the stencil,
    so one pass instance serves one light per frame.
    """

    reads = ("gbuffer.depth", "gbuffer.position", "scene.casters", "scene.centers")
    writes = ("gbuffer.stencil", "hard", "hard_visibility", "mask", "visibility", "gradient")

    def __init__(
        self,
        ctx: moderngl.Context,
        gpu_scene: GpuScene,
        gbuffer: GBufferPass,
        light: Light,
        *,
        directions: int = DEFAULT_DIRECTIONS,
        alpha_deg: float = DEFAULT_ALPHA_DEG,
        linear_steps: int = DEFAULT_LINEAR_STEPS,
        binary_steps: int = DEFAULT_BINARY_STEPS,
        profile: str = DEFAULT_PROFILE,
        center_mode: str = DEFAULT_CENTER_MODE,
        search_scale: float = DEFAULT_SEARCH_SCALE,
        min_search_px: float = DEFAULT_MIN_SEARCH_PX,
        max_search_px: float | None = None,
        fallback: str = DEFAULT_FALLBACK,
        bias: float | None = None,
        falloff: float = DEFAULT_FALLOFF,
    ):
        directions, linear_steps, binary_steps = int(directions), int(linear_steps), int(binary_steps)
        if not 1 <= directions <= 32:
            raise ValueError(f"directions must be in [1, 32], got {directions}")
        if not 1 <= linear_steps <= 32 or not 0 <= binary_steps <= 16:
            raise ValueError(f"linear_steps must be in [1, 32] and binary_steps in [0, 16], "
                             f"got {linear_steps}, {binary_steps}")
        self.ctx = ctx
        self.scene = gpu_scene
        self.gbuffer = gbuffer
        self.size = gbuffer.size
        self.directions, self.linear_steps, self.binary_steps = directions, linear_steps, binary_steps
        self.alpha_deg = float(alpha_deg)
        self.profile = profile
        self.center_mode = center_mode
        self.fallback = fallback
        self.search_scale = float(search_scale)
        self.min_search_px = float(min_search_px)
        self.max_search_px = (DEFAULT_MAX_SEARCH_FRACTION * self.size[1] if max_search_px is None
                              else float(max_search_px))
        self._check_choices()
        self.volume = None
        self.wedge_program = self.mask_program = self.gradient_program = None
        self.mask_fbo = self.gradient_fbo = self._mask_vao = self._gradient_vao = self._centers = None
        self._targets: dict[str, moderngl.Texture] = {}
        self._vaos = []
        centers, self.notes = shadow_centers(c.caster for c in gpu_scene.casters)
        self.centers = centers
        try:
            self.volume = ShadowVolumePass(ctx, gpu_scene, gbuffer, light, bias=bias, falloff=falloff)
            self.wedge_program = load_program(
                ctx, "shadow_volume/volume.vert", "shadow_volume/volume.frag", "soft_shadow/wedge.geom"
            )
            self.mask_program = load_program(ctx, "common/fullscreen.vert", "soft_shadow/mask.frag")
            self.gradient_program = load_program(
                ctx, "common/fullscreen.vert", "soft_shadow/gradient.frag",
                defines={"DIRECTIONS": directions, "LINEAR_STEPS": linear_steps, "BINARY_STEPS": binary_steps,
                         "FALLBACK_TAPS": FALLBACK_TAPS},
            )
            self._targets = screen_targets(ctx, self.size, SHADOW_TARGETS + (("gradient", 4, "f2"),))
            self.mask_fbo = stencil.framebuffer(ctx, [self._targets["mask"]], gbuffer.depth_stencil)
            self.gradient_fbo = ctx.framebuffer(color_attachments=[self._targets["visibility"],
                                                                   self._targets["gradient"]])
            self._vaos = gpu_scene.caster_vaos(self.wedge_program)
            self._mask_vao = ctx.vertex_array(self.mask_program, [])
            self._gradient_vao = ctx.vertex_array(self.gradient_program, [])
            data = centers.tobytes() if len(centers) else np.zeros(4, np.float32).tobytes()
            self._centers = ctx.buffer(data)
        except BaseException:
            self.release()
            raise

    def _check_choices(self) -> None:
        if self.profile not in PROFILES:
            raise ValueError(f"profile must be one of {', '.join(PROFILES)}, got {self.profile!r}")
        if self.center_mode not in CENTER_MODES:
            raise ValueError(f"center_mode must be one of {', '.join(CENTER_MODES)}, got {self.center_mode!r}")
        if self.fallback not in FALLBACKS:
            raise ValueError(f"fallback must be one of {', '.join(FALLBACKS)}, got {self.fallback!r}")

    @property
    def light(self) -> Light:
        return self.volume.light

    @light.setter
    def light(self, light: Light) -> None:
        self.volume.light = light

    @property
    def bias(self) -> float:
        """The hard volume's bias (metres)."""
        return self.volume.bias

    @property
    def falloff(self) -> float:
        return self.volume.falloff

    @property
    def textures(self) -> dict[str, moderngl.Texture]:
        """name -> texture: ``mask``, ``visibility``, ``gradient``, ``hard``, ``hard_visibility``."""
        hard = self.volume.textures
        return {**self._targets, "hard": hard["mask"], "hard_visibility": hard["visibility"]}

    @property
    def reads_per_fragment(self) -> int:
        """Worst-case texture reads of a penumbra fragment in the gradient step."""
        return texture_reads_per_fragment(self.directions, self.linear_steps, self.binary_steps, self.fallback)

    def steps(self, camera: Camera) -> list[tuple[str, callable]]:
        """The sub-steps of :meth:`run` as (name, run) pairs, in order (the frame times each)."""
        self._check_size(camera)
        return [
            ("volume", lambda: self.volume.run(camera)),
            ("wedges", lambda: self.draw_wedges(camera)),
            ("mask", self.resolve_mask),
            ("gradient", lambda: self.resolve_gradient(camera)),
        ]

    def run(self, camera: Camera) -> None:
        for _, step in self.steps(camera):
            step()

    def _check_size(self, camera: Camera) -> None:
        self.check_size(camera)

    def draw_wedges(self, camera: Camera) -> None:
        """Clear the stencil, then stencil += winding number of the wedges around each G-buffer point."""
        ctx = self.ctx
        self.mask_fbo.use()
        stencil.clear_stencil(self.mask_fbo, 0)
        radius = float(self.light.radius)
        if radius <= 0.0:
            return
        prog = self.wedge_program
        prog["u_view_proj"].write(gl_bytes(camera.view_proj))
        prog["u_light"].value = tuple(float(x) for x in self.light.position)
        prog["u_radius"].value = radius
        if "u_bias" in prog:
            prog["u_bias"].value = 0.0
        self.mask_fbo.color_mask = (False,) * 4
        self.mask_fbo.depth_mask = False
        self.mask_fbo.use()
        ctx.enable_only(moderngl.DEPTH_TEST)  # no culling: both faces count
        ctx.depth_func = "<"
        stencil.set_depth_clamp(True)
        stencil.zfail_two_sided()
        try:
            for gcaster, vao in self._vaos:
                if gcaster.index_count == 0:
                    continue
                prog["u_open"].value = 1 if self.volume.uses_open_rule(gcaster) else 0
                vao.render(moderngl.TRIANGLES_ADJACENCY, vertices=gcaster.index_count)
        finally:
            stencil.set_stencil_test(False)
            stencil.set_depth_clamp(False)
            self.mask_fbo.color_mask = (True,) * 4
            self.mask_fbo.depth_mask = True

    def resolve_mask(self) -> None:
        """Write ``mask`` from the wedge stencil and ``hard`` (stencil test only; the stencil is kept)."""
        ctx = self.ctx
        prog = self.mask_program
        self.mask_fbo.color_mask = (True,) * 4
        self.mask_fbo.depth_mask = False
        self.mask_fbo.use()
        ctx.enable_only(moderngl.NOTHING)
        self.gbuffer.textures["position"].use(0)
        self.volume.textures["mask"].use(1)
        prog["u_position"].value = 0
        prog["u_hard"].value = 1
        prog["u_light"].value = tuple(float(x) for x in self.light.position)
        prog["u_falloff"].value = self.falloff

        def draw(in_wedge: int) -> None:
            prog["u_in_wedge"].value = in_wedge
            self._mask_vao.render(moderngl.TRIANGLES, vertices=3)

        try:
            stencil.draw_split_by_stencil(draw)
        finally:
            self.mask_fbo.depth_mask = True

    def resolve_gradient(self, camera: Camera) -> None:
        """Write ``visibility`` and ``gradient`` from ``mask`` (one full-screen triangle)."""
        self._check_choices()
        ctx = self.ctx
        prog = self.gradient_program
        self.gradient_fbo.use()
        stencil.set_stencil_test(False)
        ctx.enable_only(moderngl.NOTHING)
        self._targets["mask"].use(0)
        self.gbuffer.textures["position"].use(1)
        self.volume.textures["mask"].use(2)
        self._centers.bind_to_storage_buffer(0)
        w, h = self.size
        values = {
            "u_mask": 0,
            "u_position": 1,
            "u_size": (float(w), float(h)),
            "u_px_per_metre": float(camera.proj[1, 1]) * h / 2.0,
            "u_light": tuple(float(x) for x in self.light.position),
            "u_radius": float(max(self.light.radius, 0.0)),
            "u_alpha": math.radians(self.alpha_deg),
            "u_profile": PROFILES.index(self.profile),
            "u_center_mode": CENTER_MODES.index(self.center_mode),
            "u_search_scale": self.search_scale,
            "u_min_search_px": self.min_search_px,
            "u_max_search_px": max(self.max_search_px, self.min_search_px),
            "u_center_count": int(len(self.centers)),
            "u_hard": 2,
            "u_fallback": FALLBACKS.index(self.fallback),
        }
        prog["u_view_proj"].write(gl_bytes(camera.view_proj))
        for name, value in values.items():
            if name in prog:
                prog[name].value = value
        self._gradient_vao.render(moderngl.TRIANGLES, vertices=3)

    def read_stencil(self) -> np.ndarray:
        """(H, W) uint8 wedge counts (top row first) as the last run left them."""
        return stencil.read_stencil(self.mask_fbo)

    def release(self) -> None:
        for _, vao in self._vaos:
            vao.release()
        self._vaos = []
        stencil.release_framebuffer(self.ctx, self.mask_fbo)
        stencil.release_framebuffer(self.ctx, self.gradient_fbo)
        self.mask_fbo = self.gradient_fbo = None
        for obj in (self._mask_vao, self._gradient_vao, self._centers, self.wedge_program, self.mask_program,
                    self.gradient_program):
            if obj is not None:
                obj.release()
        self._mask_vao = self._gradient_vao = self._centers = None
        self.wedge_program = self.mask_program = self.gradient_program = None
        for tex in self._targets.values():
            tex.release()
        self._targets = {}
        if self.volume is not None:
            self.volume.release()
            self.volume = None
