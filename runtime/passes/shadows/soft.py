"""Soft shadows of one sphere, spot or directional light: penumbra wedges plus the screen-space penumbra gradient.

The technique of docs/techniques.md "Soft shadow volumes" (penumbra wedges after
Akenine-Möller & Assarsson 2002, run entirely on the GPU, with a screen-space
gradient instead of the paper's per-wedge visibility); docs/soft-shadows.md
has the derivation, the measurements behind the defaults and the limits.

Reads (``inputs``): the G-buffer's ``depth_stencil`` (depth test LESS, no
depth writes), ``position`` and ``normal`` (the ``light`` fallback disk); the scene's casters (positions + adjacency)
and their shadow centers (``Caster.center``). Writes: the G-buffer's
stencil, and, declared as outputs scoped to the light (``mask:<light>``,
...; in :attr:`textures` by the local names below) -- ``mask`` and
``visibility`` as every shadow pass (runtime/passes/shadows/base.py), and
``hard``, ``hard_visibility`` and ``gradient`` as AOVs of their own (the
blur baseline, ``penumbra bench`` and the ``debug4`` view read them):

- ``hard`` RG16F (W, H): the hard mask of the light's centre (the shadow
  volume pass's ``mask``); ``hard_visibility`` R32F: its ``visibility``;
- ``mask`` RG16F (W, H): R = shadow class, 1 umbra (in the hard shadow and
  in no wedge), 0.5 penumbra (inside a wedge), 0 lit; G = strength S_b =
  ``falloff / (falloff + d)`` (1 for a directional light; d = distance from the point to the light's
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
   (:class:`~runtime.passes.shadows.volume.ShadowVolumePass`, the same volumes,
   bias and rules), resolved into ``hard``.
2. ``wedges``: clear the stencil; one penumbra wedge per silhouette edge,
   built by a geometry shader from the same adjacency buffers
   (shaders/shadows/soft/wedge.geom has the planes), counted z-fail with
   two-sided stencil in one draw per caster like the volumes. Wedges are
   independent (none knows its neighbours).
3. ``mask``: stencil == 0 copies ``hard``; stencil != 0 writes R = 0.5.
4. ``gradient``: per penumbra pixel, the direction to the shadow center of
   the caster between the point and the light (``center_mode``), ``directions`` directions within ``alpha`` of it and
   as many opposite, a search along each for the nearest umbra (first
   group) and lit (second group) pixel, and f(R_light, R_shadow) by
   ``profile`` (shaders/shadows/soft/gradient.frag has the formulas); where
   no umbra is within reach, ``fallback``.

Parameters (attributes; change them between runs, except ``directions``,
``linear_steps`` and ``binary_steps``, compiled into the shader):
``directions`` N per group (3), ``alpha_deg`` half-angle of each group's
fan (45), ``linear_steps`` L (2) and ``binary_steps`` B (4) per direction
(texture reads per penumbra fragment at most 2 + 2 N (L + B), plus
``fallback_taps`` (+ 1) with the fallback), ``profile`` one of
:data:`PROFILES` (``"disc"``; ``"sin"`` is the original's form),
``center_mode`` one of :data:`CENTER_MODES` (``"between"``: the caster whose
bounding sphere the segment point -> light passes through; ``"shadow"`` the
nearest on the screen, both moved to the point's light distance; ``"object"`` is
the original's), ``fallback`` one of :data:`FALLBACKS` (``"hard_disk"``;
``"none"`` is the original's, ``"hard_disk_everywhere"`` a measurement
variant that skips the gradient), ``fallback_taps`` (48), ``fallback_disk``
one of :data:`FALLBACK_DISKS` (``"screen_bilinear"``), ``fallback_rotate``
(False: the taps' disk does not turn per pixel), ``pair_limit`` (1.25: where R_light + R_shadow exceeds
1.25 x the penumbra width of an occluder at the caster's centre, the pair is not trusted and the fallback
decides; 0 = no limit), ``search_scale`` (0.5 x the penumbra
width estimated from the nearest caster's bounding sphere),
``min_search_px`` (2) / ``max_search_px`` (default 0.2 x the frame height).
Every default is the best of a measurement against Monte-Carlo ground
truth (scripts/soft_sweep.py; docs/soft-shadows.md has the tables).

Shadow centers: one per caster, from the pack (``"auto"``, the bounding-box
centre, or manual), with the caster's bounding radius about it. A center
that is not finite (a hand-built :class:`~runtime.scene.Caster` with NaN)
falls back to the bounding-box centre of the caster's positions, with a
note in :attr:`notes`; a caster without positions has no center. The
centers are computed once and again only when the casters change
(:class:`ShadowCenters`: the caster objects, their positions or centers
replaced), not every frame. The gradient searches only the centres of the
casters whose shadow can reach the view (:meth:`SoftShadowPass.center_rows`:
the culling test of runtime/culling.py, in caster order, applied with culling
on or off alike, so the image never depends on the switch); their rows are
written to the storage buffer again only when that set changes.

A light of radius 0 draws no wedges: the result is the hard shadow.

A light with a range (base.py, the range limit): the gradient runs over the range rectangle and skips the
points beyond the range; the steps before it (volume, wedges, mask) run over that rectangle grown by
:meth:`SoftShadowPass.reach_px`, the farthest the gradient reads them, and without the per-pixel range
test, so that every value the gradient reads is the one a whole-image frame has.

Light types (:attr:`SoftShadowPass.light_types`): ``sphere`` and ``point``
(radius 0); ``spot`` exactly as a sphere (or point) light of its ``radius``
at its position -- its cone is the lighting pass's, the visibility is only
meant to be right inside it; ``directional``: a disc of angular radius
theta = ``angular_radius`` (degrees) around -direction, ``u_light`` =
(-direction, 0). The hard volume of the disc's centre is the volume pass's
(extruded to the point at infinity); the wedges are bounded by the planes
through each silhouette edge tangent to the cone of half-angle theta (the
wedge stage's sphere formulas with ``u_radius`` = sin theta, the limit of
r / distance); the gradient sizes the penumbra as tan theta x the depth of
the receiver behind the occluder along the light (``u_radius`` = tan theta,
the sphere's r / d_c), with distances from the light replaced by depths
along its direction (shaders/shadows/soft/gradient.frag). The strength G is
1 (``light_distance`` is 0). theta = 0 draws no wedges (the hard shadow).

GL state set by the steps: those of the volume pass for the volumes and
the wedges (depth test LESS without writes, no culling, depth clamp,
two-sided stencil); stencil test only for the mask; nothing for the gradient.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import moderngl
import numpy as np

from runtime.camera import Camera, gl_bytes
from runtime.frame import Output
from runtime.gl import stencil
from runtime.gl.readback import read_texture
from runtime.gpu_scene import GpuScene
from runtime.passes.shadows.base import DEFAULT_FALLOFF, SHADOW_OUTPUTS, ShadowPass
from runtime.passes.shadows.volume import VOLUME_VERTEX, ShadowVolumePass
from runtime.scene import Light

PROFILES = ("sin", "sin_half", "disc", "linear")  # index = the shader's u_profile
CENTER_MODES = ("object", "shadow", "between")  # index = the shader's u_center_mode

DEFAULT_DIRECTIONS = 3
DEFAULT_ALPHA_DEG = 45.0
DEFAULT_LINEAR_STEPS = 2
DEFAULT_BINARY_STEPS = 4
DEFAULT_PROFILE = "disc"
DEFAULT_CENTER_MODE = "between"
DEFAULT_SEARCH_SCALE = 0.5
DEFAULT_MIN_SEARCH_PX = 2.0
DEFAULT_MAX_SEARCH_FRACTION = 0.2
FALLBACKS = ("none", "hard_disk", "hard_disk_everywhere")  # index = the shader's u_fallback
DEFAULT_FALLBACK = "hard_disk"
#: the gradient is trusted while R_light + R_shadow <= PAIR_LIMIT x the penumbra width of an occluder at the
#: caster's centre; wider pairs (an umbra and a lit pixel found far apart: the wedges of a detailed caster cross
#: its own umbra) take the fallback. 0: no limit (before issue 11).
DEFAULT_PAIR_LIMIT = 1.25
FALLBACK_TAPS = 48  # default taps of the fallback's disk (the original fallback had 16)
#: index = the shader's u_fallback_disk: the fallback's disk of hard-mask taps -- ``screen`` (a screen disk,
#: nearest texel: the first fallback), ``light`` (the light's disc through the occluder, on the receiver's
#: tangent plane, bilinear), ``screen_bilinear`` (the screen disk, bilinear taps)
FALLBACK_DISKS = ("screen", "light", "screen_bilinear")
DEFAULT_FALLBACK_DISK = "screen_bilinear"


#: The outputs soft declares besides ``mask`` and ``visibility`` (each scoped to the light).
HARD = Output("hard", 2, "f2", "hard mask of the sphere light's centre (the shadow volumes' mask)")
HARD_VISIBILITY = Output("hard_visibility", 1, "f4", "hard visibility of the sphere light's centre")
GRADIENT = Output("gradient", 4, "f2", "penumbra pixels: R_light, R_shadow, search radius (px); A texture reads")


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



class _SharedSwitch:
    """A boolean switch of the soft pass that its hard volume step shares: setting it sets the step's too
    (base.py ``ShadowPass.cull`` / ``ShadowPass.clamp``)."""

    def __init__(self, name: str, what: str):
        self._name, self._slot = name, f"_{name}_switch"
        self.__doc__ = f"The {what} switch of the wedges and of the hard volume step alike (base.py ``ShadowPass.{name}``)."

    def __get__(self, owner, owner_type=None):
        return self if owner is None else getattr(owner, self._slot, True)

    def __set__(self, owner, on) -> None:
        setattr(owner, self._slot, bool(on))
        if getattr(owner, "volume", None) is not None:
            setattr(owner.volume, self._name, bool(on))

class ShadowCenters:
    """The shadow centers of a scene's casters (:func:`shadow_centers`), computed again only when the
    casters change: another list of casters, or a caster whose positions or center were replaced."""

    def __init__(self):
        self._key: tuple | None = None
        self.centers = np.zeros((0, 4), np.float32)
        #: Per row of :attr:`centers`, the index of its caster in the list ``update`` was given (casters
        #: without positions have no row, so rows and casters need not line up).
        self.caster_index: list[int] = []
        self.notes: list[str] = []

    def update(self, gpu_casters) -> bool:
        """Bring the centers up to date with ``gpu_casters`` (GpuCaster); True when they were recomputed."""
        key = tuple((g.caster, g.caster.positions, g.caster.center) for g in gpu_casters)
        if self._key is not None and len(key) == len(self._key) and all(
                a is b for new, old in zip(key, self._key) for a, b in zip(new, old)):
            return False
        self._key = key
        self.centers, self.notes = shadow_centers(caster for caster, _, _ in key)
        self.caster_index = [i for i, (_, positions, _) in enumerate(key) if len(np.asarray(positions).reshape(-1, 3))]
        return True


def texture_reads_per_fragment(directions: int, linear_steps: int, binary_steps: int, fallback: str = "none",
                               fallback_taps: int = FALLBACK_TAPS) -> int:
    """Worst-case texture reads of one penumbra fragment of the gradient: 2 + 2 N (L + B) (+ the fallback's taps,
    + 1 for the normal with the ``light`` disk)."""
    return 2 + 2 * directions * (linear_steps + binary_steps) + (fallback_taps + 1 if fallback != "none" else 0)


class SoftShadowPass(ShadowPass):
    """Soft shadow mask of the sphere, point, spot or directional ``light`` from the casters of ``gpu_scene``.

    ``light`` may be reassigned between runs; every run clears the stencil,
    so one pass instance serves one light per frame.
    """

    method = "soft"
    light_types = ("point", "sphere", "spot", "directional")
    inputs = ("depth_stencil", "position", "normal")
    local_outputs = SHADOW_OUTPUTS + (HARD, HARD_VISIBILITY, GRADIENT)

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, resources: Mapping, light: Light, *,
                 directions: int = DEFAULT_DIRECTIONS, alpha_deg: float = DEFAULT_ALPHA_DEG,
                 linear_steps: int = DEFAULT_LINEAR_STEPS, binary_steps: int = DEFAULT_BINARY_STEPS,
                 profile: str = DEFAULT_PROFILE, center_mode: str = DEFAULT_CENTER_MODE,
                 search_scale: float = DEFAULT_SEARCH_SCALE, min_search_px: float = DEFAULT_MIN_SEARCH_PX,
                 max_search_px: float | None = None, fallback: str = DEFAULT_FALLBACK,
                 fallback_taps: int = FALLBACK_TAPS, fallback_disk: str = DEFAULT_FALLBACK_DISK,
                 fallback_rotate: bool = False, pair_limit: float = DEFAULT_PAIR_LIMIT,
                 bias: float | None = None, falloff: float = DEFAULT_FALLOFF, instanced: bool = True):
        directions, linear_steps, binary_steps = int(directions), int(linear_steps), int(binary_steps)
        if not 1 <= directions <= 32:
            raise ValueError(f"directions must be in [1, 32], got {directions}")
        if not 1 <= linear_steps <= 32 or not 0 <= binary_steps <= 16:
            raise ValueError(f"linear_steps must be in [1, 32] and binary_steps in [0, 16], "
                             f"got {linear_steps}, {binary_steps}")
        self.volume = None
        super().__init__(ctx, gpu_scene, resources, light, instanced=instanced)
        self.directions, self.linear_steps, self.binary_steps = directions, linear_steps, binary_steps
        self.alpha_deg = float(alpha_deg)
        self.profile = profile
        self.center_mode = center_mode
        self.fallback = fallback
        self.fallback_taps = int(fallback_taps)
        self.fallback_disk = fallback_disk
        self.fallback_rotate = bool(fallback_rotate)
        self.pair_limit = float(pair_limit)
        self.search_scale = float(search_scale)
        self.min_search_px = float(min_search_px)
        self.max_search_px = (DEFAULT_MAX_SEARCH_FRACTION * self.size[1] if max_search_px is None
                              else float(max_search_px))
        self._check_choices()
        self.shadow_centers = ShadowCenters()
        self.shadow_centers.update(gpu_scene.casters)
        gl = self.gl
        with gl.creating():
            self.volume = gl.own(ShadowVolumePass(ctx, gpu_scene, resources, light, bias=bias, falloff=falloff,
                                                  instanced=self.instanced))
            self.volume.cull = self.cull
            self.volume.clamp = self.clamp  # never to the range box: the gradient searches the umbra across the screen
            self.wedges = gl.caster_arrays(gpu_scene, (VOLUME_VERTEX, "shadows/soft/count.frag",
                                                       "shadows/soft/wedge.geom"), instanced=self.instanced)
            self._mask_vao = gl.fullscreen("shadows/soft/mask.frag")
            self._gradient_vao = gl.fullscreen(
                "shadows/soft/gradient.frag",
                defines={"DIRECTIONS": directions, "LINEAR_STEPS": linear_steps, "BINARY_STEPS": binary_steps},
            )
            targets = gl.textures((*SHADOW_OUTPUTS, GRADIENT), self.size)
            # The gradient reads the mask around each pixel: the steps before it run on the range rectangle
            # grown by that reach (reach=True; the hard volume step by its margin_px), the gradient on the rectangle.
            self.mask_fbo = self.screen_framebuffer([targets["mask"]], reach=True)
            self._counts = gl.own(ctx.texture(self.size, 1, dtype="f4"))
            self._counts.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self.count_fbo = self.screen_framebuffer([self._counts], self.input["depth_stencil"], reach=True)
            self._count_clear_fbo = self.screen_framebuffer([self._counts], reach=True)
            self.gradient_fbo = self.screen_framebuffer([targets["visibility"], targets["gradient"]])
            self._centers = gl.buffer(reserve=16 * max(len(self.centers), 1))
            self._centers_written: tuple | None = None  # the centre rows the buffer holds, in order
        hard = self.volume.textures
        hard["mask"].filter = (moderngl.LINEAR, moderngl.LINEAR)  # the fallback's bilinear taps (texelFetch elsewhere)
        hard["mask"].repeat_x = hard["mask"].repeat_y = False
        self._targets = {**targets, "hard": hard["mask"], "hard_visibility": hard["visibility"]}

    def _check_choices(self) -> None:
        if self.profile not in PROFILES:
            raise ValueError(f"profile must be one of {', '.join(PROFILES)}, got {self.profile!r}")
        if self.center_mode not in CENTER_MODES:
            raise ValueError(f"center_mode must be one of {', '.join(CENTER_MODES)}, got {self.center_mode!r}")
        if self.fallback not in FALLBACKS:
            raise ValueError(f"fallback must be one of {', '.join(FALLBACKS)}, got {self.fallback!r}")
        if self.fallback_disk not in FALLBACK_DISKS:
            raise ValueError(f"fallback_disk must be one of {', '.join(FALLBACK_DISKS)}, got {self.fallback_disk!r}")
        if not 1 <= int(self.fallback_taps) <= 256:
            raise ValueError(f"fallback_taps must be in [1, 256], got {self.fallback_taps}")
        if not (math.isfinite(float(self.pair_limit)) and float(self.pair_limit) >= 0.0):
            raise ValueError(f"pair_limit must be a finite number >= 0 (0: no limit), got {self.pair_limit!r}")

    @property
    def light(self) -> Light:
        return self._light

    @light.setter
    def light(self, light: Light) -> None:
        self._light = light
        if self.volume is not None:
            self.volume.light = light

    cull = _SharedSwitch("cull", "culling")
    clamp = _SharedSwitch("clamp", "clamping")

    @property
    def bias(self) -> float:
        """The hard volume's bias (metres)."""
        return self.volume.bias

    @property
    def falloff(self) -> float:
        return self.volume.falloff

    @property
    def centers(self) -> np.ndarray:
        """(C, 4) float32 shadow centers of the casters (xyz, bounding radius), see :class:`ShadowCenters`."""
        return self.shadow_centers.centers

    @property
    def notes(self) -> list[str]:
        """Notes about the shadow centers (a non-finite center replaced)."""
        return self.shadow_centers.notes

    def center_rows(self) -> list[int]:
        """The rows of :attr:`centers` the gradient searches this frame: those of the casters whose shadow can
        reach the view (:meth:`ShadowPass.shadow_reaches_view`, the culling test, applied whether :attr:`cull` is
        on or off so that culling never changes the image), in caster order; every row before the first frame."""
        casters = self.scene.casters
        self.prime_reach([casters[i].bounds for i in self.shadow_centers.caster_index])
        return [row for row, i in enumerate(self.shadow_centers.caster_index)
                if self.shadow_reaches_view(casters[i].bounds)]

    def _upload_centers(self) -> int:
        """Bring the centres' storage buffer up to :meth:`center_rows` (rewritten only when those change);
        returns how many rows it holds."""
        changed = self.shadow_centers.update(self.scene.casters)
        rows = tuple(self.center_rows())
        if changed or rows != self._centers_written:
            data = self.centers[list(rows)].tobytes() if rows else np.zeros(4, np.float32).tobytes()
            if len(data) > self._centers.size:
                self._centers.orphan(len(data))
            self._centers.write(data)
            self._centers_written = rows
        return len(rows)

    @property
    def reads_per_fragment(self) -> int:
        """Worst-case texture reads of a penumbra fragment in the gradient step."""
        return texture_reads_per_fragment(self.directions, self.linear_steps, self.binary_steps, self.fallback,
                                          self.fallback_taps)

    def _sub_steps(self, camera: Camera) -> list[tuple[str, callable]]:
        return [
            ("volume", lambda: self._draw_volume(camera)),
            ("wedges", lambda: self.draw_wedges(camera)),
            ("mask", self.resolve_mask),
            ("gradient", lambda: self.resolve_gradient(camera)),
        ]

    def steps(self, camera: Camera) -> list[tuple[str, callable]]:
        """The sub-steps of :meth:`run` as (label, run) pairs, in order (the frame times each):
        ``<name>:volume``, ``<name>:wedges``, ``<name>:mask``, ``<name>:gradient``."""
        return self.limited_steps(camera, self._sub_steps)

    def draw(self, camera: Camera) -> None:
        for _, step in self._sub_steps(camera):
            step()

    def reach_px(self) -> int:
        """How far (pixels) the gradient reads ``mask`` and ``hard`` around a pixel: the search radius (at most
        ``max_search_px``) and the screen fallback disks (at most as wide), + 2 for rounding and bilinear taps;
        the whole image with the ``light`` fallback disk, whose taps are projected world points."""
        if self.fallback != "none" and self.fallback_disk == "light":
            return max(self.size)
        return int(math.ceil(max(self.max_search_px, self.min_search_px))) + 2

    def _draw_volume(self, camera: Camera) -> None:
        """Step 1: the hard volume pass, a frame of its own (its culling tests against ``camera``, its range
        rectangle this pass's grown by :meth:`reach_px`); its culled casters and draws count in this pass's
        :attr:`culled` and :attr:`draw_calls`."""
        self.volume.range_limit = self.range_limit
        self.volume.range_test = False  # the gradient reads the hard mask beyond the range sphere too
        self.volume.margin_px = self.reach_px()
        self.volume.run(camera)
        self.culled += self.volume.culled
        self.draw_calls += self.volume.draw_calls

    def angular_radius(self) -> float:
        """A directional light's disc half-angle theta, radians (0 for the other types, and a hard sun)."""
        return math.radians(max(float(self.light.angular_radius), 0.0)) if self.light.is_directional else 0.0

    def wedge_radius(self) -> float:
        """The wedges' ``u_radius``: the sphere's radius (metres) of a light at a position, sin(theta) of a
        directional light's disc (the sphere's r / distance in the limit); 0 = no wedges (a hard shadow)."""
        if self.light.is_directional:
            return math.sin(self.angular_radius())
        return float(self.light.radius)

    def gradient_radius(self) -> float:
        """The gradient's ``u_radius``: the sphere's radius (metres, >= 0), tan(theta) of a directional
        light's disc (the penumbra's half-width per metre between occluder and receiver)."""
        if self.light.is_directional:
            return math.tan(self.angular_radius())
        return float(max(self.light.radius, 0.0))

    def draw_wedges(self, camera: Camera) -> None:
        """Clear the counts, then counts += winding number of the wedges around each G-buffer point
        (additive float blending, z-fail: faces behind the point; exact, no 8-bit wrap)."""
        self._count_clear_fbo.use()
        self._count_clear_fbo.clear(0.0, 0.0, 0.0, 0.0)
        radius = self.wedge_radius()
        if radius <= 0.0:
            return
        # u_bias feeds only the volumes' caps, which the wedge geometry stage does not emit.
        self.wedges.set_uniforms({"u_view_proj": gl_bytes(camera.view_proj), "u_light": self.light_homogeneous(),
                                  "u_radius": radius, "u_bias": 0.0}, optional=("u_bias",))
        fbo = self.count_fbo
        fbo.depth_mask = False
        fbo.use()
        self.ctx.enable_only(moderngl.DEPTH_TEST | moderngl.BLEND)
        self.ctx.depth_func = ">"
        self.ctx.blend_func = moderngl.ONE, moderngl.ONE
        self.ctx.blend_equation = moderngl.FUNC_ADD
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(True)
        try:
            self.prime_clamp(self.wedges.boxes)
            self.draw_casters(self.wedges, self.caster_uniforms)
        finally:
            stencil.set_depth_clamp(False)
            self.ctx.enable_only(moderngl.NOTHING)
            fbo.depth_mask = True

    def resolve_mask(self) -> None:
        """Write ``mask`` from the wedge counts and ``hard``."""
        self.resolve(self.mask_fbo, self._mask_vao, {"u_light": self.light_homogeneous(), "u_falloff": self.falloff},
                     samplers={"u_position": self.input["position"], "u_hard": self._targets["hard"],
                               "u_counts": self._counts})

    def resolve_gradient(self, camera: Camera) -> None:
        """Write ``visibility`` and ``gradient`` from ``mask`` (one full-screen triangle)."""
        self._check_choices()
        center_count = self._upload_centers()
        self._centers.bind_to_storage_buffer(0)
        w, h = self.size
        values = {
            "u_view_proj": gl_bytes(camera.view_proj),
            "u_size": (float(w), float(h)),
            "u_px_per_metre": float(camera.proj[1, 1]) * h / 2.0,
            "u_light": self.light_homogeneous(),
            "u_radius": self.gradient_radius(),
            "u_alpha": math.radians(self.alpha_deg),
            "u_profile": PROFILES.index(self.profile),
            "u_center_mode": CENTER_MODES.index(self.center_mode),
            "u_search_scale": self.search_scale,
            "u_min_search_px": self.min_search_px,
            "u_max_search_px": max(self.max_search_px, self.min_search_px),
            "u_center_count": center_count,
            "u_fallback": FALLBACKS.index(self.fallback),
            "u_fallback_taps": int(self.fallback_taps),
            "u_fallback_disk": FALLBACK_DISKS.index(self.fallback_disk),
            "u_fallback_rotate": int(bool(self.fallback_rotate)),
            "u_pair_limit": float(self.pair_limit),
            **self.range_uniforms(),
        }
        self.resolve(self.gradient_fbo, self._gradient_vao, values,
                     samplers={"u_mask": self._targets["mask"], "u_position": self.input["position"],
                               "u_hard": self._targets["hard"], "u_normal": self.input["normal"]},
                     optional=("u_normal", "u_fallback_disk", "u_fallback_rotate", "u_pair_limit"))

    def read_counts(self) -> np.ndarray:
        """(H, W) float32 wedge counts (top row first) of the last run: exact, they cannot wrap."""
        return read_texture(self._counts)[..., 0]

    def read_stencil(self) -> np.ndarray:
        """(H, W) uint8 stencil as the hard volume step left it (the wedges no longer use it)."""
        return stencil.read_stencil(self.volume.fbo)
