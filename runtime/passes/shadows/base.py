"""What every shadow method shares: :class:`ShadowPass`, the one base of the passes in this package.

A shadow pass turns the G-buffer of a frame and the scene's casters into the
shadow of one light, declared as two per-light outputs (:data:`SHADOW_OUTPUTS`,
scoped to the light: ``mask:<light>``, ``visibility:<light>``):

- ``mask`` RG16F (W, H): R = in shadow (1 umbra ... 0 lit; what lies between
  is the method's: 0.5 penumbra for ``soft``, the shadowed fraction of the
  filter taps for ``map`` and ``pcss``); G = strength ``falloff / (falloff +
  d)`` (d = distance from the shaded point to the light, metres) where R > 0,
  else 0 (shaders/shadows/common/shadow_strength.glsl);
- ``visibility`` R32F (W, H): 1 lit ... 0 shadowed; background 1.

A method may declare more outputs (``soft``: ``hard``, ``hard_visibility``,
``gradient``); buffers that only serve the method itself (the shadow map's
distance cube, the irregular z-buffer's storage) are not outputs.

The base gives each method:

- construction from ``(ctx, gpu_scene, resources, light, **params)``:
  ``resources`` maps G-buffer resource names to GL objects (a
  ``GBufferPass.resources`` or a frame's ``ResourceTable``); the pass keeps
  those it declares in ``inputs`` as :attr:`ShadowPass.input` and takes its
  size from ``resources["position"]``;
- ``name`` = ``shadow:<light>:<method>``, ``outputs`` scoped to the light,
  :attr:`ShadowPass.textures` by local name (``textures["visibility"]``) next
  to ``resources`` by scoped name (``resources["visibility:key"]``);
- one registry of GL objects (:class:`GLObjects`, ``self.gl``): everything
  made through it is released by :meth:`ShadowPass.release`, and by
  :meth:`GLObjects.creating` when construction fails half-way;
- the casters' vertex arrays (:meth:`GLObjects.caster_arrays`,
  :meth:`GLObjects.alpha_arrays`: a :class:`CasterArrays` of the expanded
  world-space casters and, with ``instanced``, of the shared geometries of the
  scene's instances, drawn by an ``INSTANCED`` variant of the same stages);
- the draws the methods have in common: :meth:`ShadowPass.draw_casters`
  (every caster once: the expanded ones one draw each, each instance group in
  instanced runs, both culled per caster or instance by :meth:`ShadowPass.reaches_view`),
  :meth:`ShadowPass.draw_alpha_tested` (the alpha-tested stand-ins, likewise),
  :meth:`ShadowPass.zfail_counting` (the two-sided
  z-fail stencil state of shadow volumes and penumbra wedges) and
  :meth:`ShadowPass.resolve` (the full-screen mask resolve, optionally split
  by the stencil);
- the range limit (:meth:`ShadowPass.range_rect`, :meth:`ShadowPass.screen_framebuffer`): every
  screen-space framebuffer of the pass is scissored to the screen rectangle of the light's range
  sphere (:func:`runtime.culling.range_scissor`, the lighting pass's own rectangle), the compute
  passes dispatch only its groups (:meth:`ShadowPass.dispatch_rect`), the outputs hold their lit
  value (:data:`OUTSIDE_VALUES`) outside it, and a light whose rectangle is empty runs no step at all
  (:meth:`ShadowPass.out_of_range`). Inside the rectangle the screen-space shaders also skip the
  points beyond the range sphere (:meth:`ShadowPass.range_uniforms`, shaders/shadows/common/range.glsl;
  the stand-in for depth bounds, which llvmpipe lacks). Light-space targets (maps, the light screen)
  are never limited. The lit image is the same bit for bit (tests/test_range_limit.py).

Subclasses set ``method`` and ``inputs``, extend ``local_outputs`` where they
have more, build their GL objects inside ``with self.gl.creating():`` and
implement :meth:`ShadowPass.draw` (one frame after the size check of
:meth:`ShadowPass.run`). ``light`` may be reassigned between runs (a moving
light); the pass's name and outputs keep the light it was made for.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import moderngl
import numpy as np

from runtime import culling
from runtime.frame import FrameError, Output, RenderPass, create_textures
from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.gpu_scene import GpuScene, caster_diagonal, draw_instance_groups
from runtime.scene import Light
from runtime.shaderlib import load_compute, load_program

DEFAULT_FALLOFF = 10.0  # metres: shadow strength 0.5 at this distance from the light

MASK = Output("mask", 2, "f2", "R in shadow (1 umbra ... 0 lit; soft: 0.5 penumbra; map/pcss: shadowed fraction "
                               "of the taps), G strength falloff / (falloff + d) where R > 0")
VISIBILITY = Output("visibility", 1, "f4", "visibility of the light: 1 lit ... 0 shadowed (background 1)")
#: The outputs of every shadow method, unscoped (a pass declares them as ``name:<light>``).
SHADOW_OUTPUTS = (MASK, VISIBILITY)
#: What an output holds outside the light's range, beyond its rectangle and inside it beyond the range sphere
#: (local name -> value of every channel; 0 when not listed; docs/aovs.md): the value where the light is
#: unshadowed, that of ``shadow = "none"`` (mask 0, visibility 1).
OUTSIDE_VALUES = {"visibility": 1.0, "hard_visibility": 1.0}

#: The range test's slack on the squared range (shaders/shadows/common/range.glsl).
RANGE_TEST_SLACK = 1e-3

#: A scissor box (x, y, width, height) pixels, origin bottom left; None = the whole image.
Rect = tuple[int, int, int, int]

FULLSCREEN_VERTEX = "common/fullscreen.vert"
#: The clamping planes lie this fraction of the receivers' bounding-box diagonal outside the receivers and the
#: view (float32 positions, 24-bit depth: a far cap must stay behind every receiver point it must not count).
CLAMP_MARGIN_FRACTION = 2e-3
#: No clamping: the ``u_clamp`` of a volume extruded to infinity.
NO_CLAMP = (0.0, 0.0, 0.0, 0.0)

_PARITY_DIRECTION = np.array([0.5773491, 0.5773553, 0.5773459])  # any direction unlikely to graze an edge


def encloses(positions: np.ndarray, triangles: np.ndarray, point) -> bool:
    """Whether ``point`` (3,) metres lies inside the closed mesh (positions (V, 3), triangles (T, 3)).

    Parity of the crossings of one ray (Moller-Trumbore in float64, numpy);
    answers False at once when the point is outside the bounding box.
    """
    p = np.asarray(point, np.float64)
    v = np.asarray(positions, np.float64)
    if not len(v) or np.any(p < v.min(0)) or np.any(p > v.max(0)):
        return False
    tri = v[np.asarray(triangles, np.int64)]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    pv = np.cross(_PARITY_DIRECTION, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-300
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = p - tri[:, 0]
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    w = (qv @ _PARITY_DIRECTION) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    hits = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 0)
    return bool(int(hits.sum()) % 2)


def diagonal_fraction(gpu_scene: GpuScene, fraction: float, without_casters: float) -> float:
    """``fraction`` x the diagonal (metres) of the bounding box of all caster vertices, at least 1e-6
    (``without_casters`` when there are none): the scale of the methods' default biases and near planes."""
    diagonal = caster_diagonal(gpu_scene.casters)
    return without_casters if diagonal is None else max(fraction * diagonal, 1e-6)


def set_color_mask(fbo: moderngl.Framebuffer, enabled: bool) -> None:
    """Colour writes of every attachment of ``fbo`` on or off (applied when it is next used)."""
    mask = (bool(enabled),) * 4
    count = len(fbo.color_attachments)
    fbo.color_mask = mask if count == 1 else (mask,) * count


def _answer(cache: dict, boxes, evaluate: Callable[[list], list]) -> None:
    """Store ``(box, answer)`` in ``cache`` under ``id(box)`` for every box of ``boxes`` (world boxes or None) not
    answered yet, ``evaluate`` giving the answers of all of them in one call (a frame's culling and clamping
    tests, one numpy evaluation for every box of a pass)."""
    missing = list({id(b): b for b in boxes if id(b) not in cache}.values())
    if missing:
        for box, answer in zip(missing, evaluate(missing)):
            cache[id(box)] = (box, answer)


def _answered(cache: dict, box, prime: Callable[[list], None]):
    """The answer :func:`_answer` stored in ``cache`` for ``box``, ``prime([box])`` computing it first if needed."""
    if id(box) not in cache:
        prime([box])
    return cache[id(box)][1]


def grow_rect(rect: Rect | None, pixels: int, size: tuple[int, int]) -> Rect | None:
    """``rect`` grown by ``pixels`` on every side and clamped to the image ``size`` (W, H); None stays None
    (the whole image) and an empty rect stays empty."""
    if rect is None or culling.rect_is_empty(rect):
        return rect
    x0, y0 = max(rect[0] - pixels, 0), max(rect[1] - pixels, 0)
    x1, y1 = min(rect[0] + rect[2] + pixels, size[0]), min(rect[1] + rect[3] + pixels, size[1])
    return x0, y0, x1 - x0, y1 - y0


def rect_contains(outer: Rect | None, inner: Rect | None) -> bool:
    """Whether every pixel of ``inner`` lies in ``outer`` (None: the whole image; an empty ``inner`` lies
    in anything)."""
    if culling.rect_is_empty(inner):
        return True
    if outer is None:
        return True
    if inner is None:
        return False
    return (outer[0] <= inner[0] and outer[1] <= inner[1] and inner[0] + inner[2] <= outer[0] + outer[2]
            and inner[1] + inner[3] <= outer[1] + outer[3])


@dataclass
class CasterArrays:
    """The vertex arrays one shadow program draws the casters from (:meth:`GLObjects.caster_arrays`,
    :meth:`GLObjects.alpha_arrays`), drawn by :meth:`ShadowPass.draw_casters` / :meth:`ShadowPass.draw_alpha_tested`.

    ``expanded``: (GpuCaster or GpuMesh, VertexArray of ``program``) per world-space item, one draw each;
    ``instanced``: (GpuInstances, VertexArray of ``instanced_program``, the same stages compiled with
    ``INSTANCED``) per shared geometry, whose members are drawn instanced (none when the pass is not
    instanced or the scene has no instances); ``members``: the ids of the groups' members this program
    draws (None: every member; the opaque casters of a caster group, the alpha-tested stand-ins of a mesh
    group). A member is never also in ``expanded``, so its world-space copy is never uploaded for it.
    """

    program: moderngl.Program
    expanded: list
    instanced_program: moderngl.Program | None = None
    instanced: list = field(default_factory=list)
    members: frozenset | None = None
    _boxes: list | None = field(default=None, repr=False)

    @property
    def programs(self) -> list[moderngl.Program]:
        """The programs the arrays draw with (the instanced variant second, when there is one)."""
        return [p for p in (self.program, self.instanced_program) if p is not None]

    def set_uniforms(self, values: dict, optional: Iterable[str] = ()) -> None:
        """``values`` on every program of :attr:`programs` (strict: see runtime/gl/uniforms.py)."""
        for program in self.programs:
            set_uniforms(program, values, optional)

    def drawn(self, e) -> bool:
        """Whether the group member ``e`` (an expanded GpuCaster / GpuMesh) is one this program draws."""
        return self.members is None or id(e) in self.members

    def items(self) -> list:
        """Every caster (or stand-in mesh) drawn: the expanded ones, then the groups' members."""
        return [e for e, _ in self.expanded] + [e for g, _ in self.instanced for e in g.expanded if self.drawn(e)]

    @property
    def boxes(self) -> list:
        """The world boxes ((2, 3) float64 or None) of :meth:`items`, listed once (the culling tests them all at
        once: :meth:`ShadowPass.prime_reach`)."""
        if self._boxes is None:
            self._boxes = [e.bounds for e in self.items()]
        return self._boxes


class GLObjects:
    """The GL objects one pass creates, made through here and released together.

    Every factory method registers what it makes; :meth:`release` frees it
    all, newest first (framebuffers through
    :func:`runtime.gl.stencil.release_framebuffer`); :meth:`own` registers
    anything else with a ``release()`` (a nested pass, a buffer).
    """

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._owned: list = []

    def own(self, obj):
        """Register ``obj`` (anything with ``release()``); returns it."""
        self._owned.append(obj)
        return obj

    @contextmanager
    def creating(self) -> Iterator[None]:
        """Construction: when the block raises, everything registered so far is released."""
        try:
            yield
        except BaseException:
            self.release()
            raise

    def program(self, vertex: str, fragment: str, geometry: str | None = None, *,
                defines: dict | None = None) -> moderngl.Program:
        return self.own(load_program(self.ctx, vertex, fragment, geometry, defines=defines))

    def compute(self, path: str, *, defines: dict | None = None) -> moderngl.ComputeShader:
        return self.own(load_compute(self.ctx, path, defines=defines))

    def fullscreen(self, fragment: str, *, defines: dict | None = None) -> moderngl.VertexArray:
        """The vertex array of one full-screen triangle with ``fragment`` (its program: ``.program``)."""
        program = self.program(FULLSCREEN_VERTEX, fragment, defines=defines)
        return self.own(self.ctx.vertex_array(program, []))

    def framebuffer(self, colors: Sequence[moderngl.Texture],
                    depth_stencil: stencil.DepthStencil | None = None) -> moderngl.Framebuffer:
        """A framebuffer of ``colors`` (with ``depth_stencil`` as its DEPTH_STENCIL attachment when given)."""
        if depth_stencil is None:
            return self.own(self.ctx.framebuffer(color_attachments=list(colors)))
        return self.own(stencil.framebuffer(self.ctx, list(colors), depth_stencil))

    def textures(self, outputs: Iterable[Output], size: tuple[int, int]) -> dict[str, moderngl.Texture]:
        """One screen texture per output (:func:`runtime.frame.create_textures`), by output name."""
        textures = create_textures(self.ctx, outputs, size)
        for texture in textures.values():
            self.own(texture)
        return textures

    def texture_array(self, size: tuple[int, int, int], components: int, dtype: str) -> moderngl.TextureArray:
        """A nearest-filtered, clamped 2D array texture (W, H, layers)."""
        array = self.own(self.ctx.texture_array(size, components, dtype=dtype))
        array.filter = (moderngl.NEAREST, moderngl.NEAREST)
        array.repeat_x = array.repeat_y = False
        return array

    def buffer(self, data: bytes | None = None, *, reserve: int = 0) -> moderngl.Buffer:
        return self.own(self.ctx.buffer(data, reserve=reserve))

    def caster_vaos(self, gpu_scene: GpuScene, program: moderngl.Program, *, alpha_tested: bool = True,
                    exclude: frozenset[int] = frozenset()) -> list:
        """``gpu_scene.caster_vaos(program, alpha_tested=..., exclude=...)``: one (GpuCaster, VertexArray) per
        caster, the arrays registered."""
        return self.own_arrays(gpu_scene.caster_vaos(program, alpha_tested=alpha_tested, exclude=exclude))

    def caster_arrays(self, gpu_scene: GpuScene, stages: Sequence[str], *, defines: dict | None = None,
                      instanced: bool = False, alpha_tested: bool = True) -> CasterArrays:
        """The casters for the program of ``stages`` (vertex, fragment[, geometry]) with ``defines``:
        with ``instanced`` (and instances in the scene) each shared caster of ``gpu_scene.caster_instances``
        through the ``INSTANCED`` variant of the stages, every other caster expanded (:meth:`caster_vaos`).
        ``alpha_tested=False`` leaves out the casters an alpha-tested render mesh stands in for (expanded or
        group members). Programs and arrays registered."""
        program = self.program(*stages, defines=defines)
        arrays = CasterArrays(program, [])
        covered = frozenset()
        if instanced and gpu_scene.caster_instances:
            arrays.instanced_program = self.program(*stages, defines={**(defines or {}), "INSTANCED": 1})
            arrays.instanced = self.own_arrays(gpu_scene.instanced_caster_vaos(arrays.instanced_program))
            covered = gpu_scene.instance_members(gpu_scene.caster_instances)
            if not alpha_tested:
                arrays.members = frozenset(id(c) for g in gpu_scene.caster_instances for c in g.expanded
                                           if gpu_scene.caster_mesh(c) is None)
        arrays.expanded = self.caster_vaos(gpu_scene, program, alpha_tested=alpha_tested, exclude=covered)
        return arrays

    def alpha_arrays(self, gpu_scene: GpuScene, stages: Sequence[str], *, defines: dict | None = None,
                     instanced: bool = False) -> CasterArrays | None:
        """The alpha-tested casters' stand-in render meshes (:meth:`GpuScene.alpha_tested_casters`) for the
        ``ALPHA_TESTED`` variant of ``stages``; None when the scene has none. With ``instanced``, the stand-ins
        that are members of a shared render mesh (``gpu_scene.mesh_instances``) are drawn from it through the
        ``ALPHA_TESTED`` + ``INSTANCED`` variant, the others expanded (:meth:`GpuScene.alpha_mesh_vaos`)."""
        stand_ins = {id(m) for m in gpu_scene.alpha_tested_casters()}
        if not stand_ins:
            return None
        defines = {**(defines or {}), "ALPHA_TESTED": 1}
        arrays = CasterArrays(self.program(*stages, defines=defines), [])
        groups = [g for g in gpu_scene.mesh_instances
                  if instanced and any(id(e) in stand_ins for e in g.expanded)]
        covered = frozenset()
        if groups:
            arrays.instanced_program = self.program(*stages, defines={**defines, "INSTANCED": 1})
            arrays.instanced = self.own_arrays(gpu_scene.instanced_mesh_vaos(arrays.instanced_program, groups))
            covered = gpu_scene.instance_members(groups)
            arrays.members = frozenset(stand_ins & covered)
        arrays.expanded = self.own_arrays(gpu_scene.alpha_mesh_vaos(arrays.program, exclude=covered))
        return arrays

    def own_arrays(self, vaos: list) -> list:
        """Register the vertex array of every (item, VertexArray) pair of ``vaos``; returns ``vaos``."""
        for _, vao in vaos:
            self.own(vao)
        return vaos

    def release(self) -> None:
        while self._owned:
            obj = self._owned.pop()
            if isinstance(obj, moderngl.Framebuffer):
                stencil.release_framebuffer(self.ctx, obj)
            else:
                obj.release()


class ShadowPass(RenderPass):
    """The shadow of ``light`` from the casters of ``gpu_scene`` on the G-buffer in ``resources``."""

    #: The method's name (runtime.scene.SHADOW_METHODS; the key in SHADOW_PASSES).
    method: str = ""
    #: Resource names the pass reads, besides the scene's casters.
    inputs: tuple[str, ...] = ()
    #: Declared outputs, unscoped; :attr:`outputs` has them scoped to the light.
    local_outputs: tuple[Output, ...] = SHADOW_OUTPUTS
    #: The light types (runtime.scene.LIGHT_TYPES) the method can shadow.
    light_types: tuple[str, ...] = ("point", "sphere", "spot")
    #: Cull casters whose shadow cannot reach the view (runtime/culling.py); False draws every caster
    #: (the off switch the tests compare against). Set per pass instance.
    cull: bool = True
    #: Clamp the shadow volumes (and wedges) of the methods that draw them to the receivers: each caster's
    #: volume ends at one plane of the receivers' box, of the view or of the light's range box
    #: (:meth:`clamp_plane`, docs/hard-shadows.md "Clamping"); False extrudes every volume to infinity.
    clamp: bool = True
    #: Whether the faces of the light's range box are clamping planes too (off by default: measured, it did not
    #: pay beyond the receivers' box and the view, docs/hard-shadows.md "Clamping", and it turns the
    #: ``visibility`` and ``mask`` AOVs lit beyond the range, where the light adds nothing). Only for a method whose
    #: result at a pixel beyond the range feeds no other pixel: not ``soft``, whose gradient searches the hard
    #: umbra across the screen.
    clamp_to_range: bool = False
    #: Limit the screen-space steps to the screen rectangle of the light's range sphere (:meth:`range_rect`);
    #: False: the whole image for every light (the switch tests/test_range_limit.py and
    #: scripts/range_bench.py compare against; the lit image is the same either way). Set per pass instance.
    range_limit: bool = True
    #: Inside the rectangle, also skip the pixels whose G-buffer point lies beyond the range sphere
    #: (:meth:`range_uniforms`; with :attr:`range_limit` only). Set per pass instance.
    range_test: bool = True
    #: Pixels the range rectangle is grown by on every side (soft's hard volume step: its gradient's reach).
    margin_px: int = 0

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, resources: Mapping[str, object], light: Light, *,
                 instanced: bool = True):
        missing = [name for name in (*self.inputs, "position") if name not in resources]
        if missing:
            raise FrameError(f"frame: shadow pass {self.method!r} of light {light.name!r} reads "
                             f"{', '.join(missing)}, missing from its resources ({', '.join(resources)})")
        if light.type not in self.light_types:
            raise FrameError(f"frame: shadow method {self.method!r} cannot shadow the {light.type} light "
                             f"{light.name!r} (it takes {', '.join(self.light_types)} lights)")
        self.ctx = ctx
        self.scene = gpu_scene
        self.light = light
        self.size = tuple(int(s) for s in resources["position"].size)
        self.input = {name: resources[name] for name in self.inputs}
        self.name = f"shadow:{light.name}:{self.method}"
        self.outputs = tuple(output.scoped(light.name) for output in self.local_outputs)
        self.gl = GLObjects(ctx)
        #: Draw the shared geometries of the scene's instances instanced (:class:`CasterArrays`); False: their
        #: expanded world-space copies (what the equivalence tests compare against). Fixed at construction.
        self.instanced = bool(instanced)
        #: Caster draws issued by the last run (an instanced run counts one).
        self.draw_calls = 0
        self._reach: dict[int, tuple] = {}  # id(box) -> (box, answer) of this frame's culling tests
        self._targets: dict[str, object] = {}
        self._camera = None  # the camera of the frame being drawn (set by check_size), for culling
        #: Caster draws skipped this frame by the culling (a caster drawn twice, skipped twice, counts 2).
        self.culled = 0
        self._enclosure: dict = {}  # (id(caster), light position) -> whether the closed caster encloses it
        self._clamps: dict[int, tuple] = {}  # id(box) -> (box, plane) of this frame's clamping choices
        self._receivers: np.ndarray | None = None
        #: This frame's range rectangle (:meth:`range_rect`): None = the whole image, zero area = no step runs.
        self.rect: Rect | None = None
        self._screen_fbos: list[tuple[moderngl.Framebuffer, bool]] = []  # (framebuffer, limited to the reach)
        self._written: dict[str, Rect | None] = {}  # output -> where it may differ from OUTSIDE_VALUES
        self._clear_fbos: dict[str, moderngl.Framebuffer] = {}  # output -> a framebuffer of it alone

    @property
    def textures(self) -> dict[str, object]:
        """Local output name (``mask``, ``visibility``, ...) -> texture; {} once released."""
        return dict(self._targets)

    @property
    def _textures(self) -> dict[str, object]:
        """Scoped output name (``mask:<light>``, ...) -> texture: what :attr:`resources` publishes."""
        if not self._targets:
            return {}
        return {scoped.name: self._targets[local.name] for local, scoped in zip(self.local_outputs, self.outputs)}

    def create_targets(self, depth_stencil: stencil.DepthStencil | None = None) -> moderngl.Framebuffer:
        """The declared outputs as screen textures (:attr:`textures`) and one framebuffer writing all of
        them in declaration order (``depth_stencil`` attached when given); all in the registry."""
        self._targets = self.gl.textures(self.local_outputs, self.size)
        return self.screen_framebuffer(list(self._targets.values()), depth_stencil)

    def screen_framebuffer(self, colors: Sequence[moderngl.Texture], depth_stencil: stencil.DepthStencil | None = None,
                           *, reach: bool = False) -> moderngl.Framebuffer:
        """A framebuffer of screen-sized ``colors`` (:meth:`GLObjects.framebuffer`) scissored every frame to the
        range rectangle (:meth:`range_rect`; with ``reach``, that rectangle grown by :meth:`reach_px`): its draws
        and clears touch only those pixels. Never for a light-space target (a map, the light screen)."""
        fbo = self.gl.framebuffer(colors, depth_stencil)
        self._screen_fbos.append((fbo, bool(reach)))
        return fbo

    def range_rect(self, camera) -> Rect | None:
        """The scissor box (x, y, width, height) of the light's range sphere for ``camera``
        (:func:`runtime.culling.range_scissor`, the lighting pass's rectangle, outside which the light adds
        exactly nothing) grown by :attr:`margin_px`; None (the whole image) with :attr:`range_limit` off or for
        a light without a range; zero width or height when the sphere is off screen."""
        if not self.range_limit:
            return None
        return grow_rect(culling.range_scissor(self.light, camera), int(self.margin_px), self.size)

    def reach_px(self) -> int:
        """How far (pixels) a screen-space step reads the results of the steps before it around a pixel: those
        steps run on the range rectangle grown by it (framebuffers made with ``reach=True``). 0: every step is
        per pixel."""
        return 0

    def range_uniforms(self) -> dict:
        """``u_range_sphere`` of shaders/shadows/common/range.glsl: (the light's centre, its squared range x
        (1 + :data:`RANGE_TEST_SLACK`)), w = 0 (no test) without a range or with :attr:`range_limit` or
        :attr:`range_test` off."""
        r = 0.0 if self.light.is_directional else float(self.light.range)
        on = self.range_limit and self.range_test and r > 0.0
        return {"u_range_sphere": (*self.light_position(), r * r * (1.0 + RANGE_TEST_SLACK) if on else 0.0)}

    @property
    def out_of_range(self) -> bool:
        """Whether this frame's range rectangle is empty: the light adds nothing on screen, no step runs."""
        return culling.rect_is_empty(self.rect)

    def dispatch_rect(self, local_size: tuple[int, int]) -> tuple[tuple[int, int, int, int], tuple[int, int]]:
        """For a compute pass over screen pixels (compute ignores the scissor): this frame's range rectangle as
        ``u_rect`` (x0, y0, x1, y1) pixels, the end exclusive (the whole image without one), and the (x, y) work
        groups of ``local_size`` pixels that cover it."""
        w, h = self.size
        x, y, rw, rh = self.rect if self.rect is not None else (0, 0, w, h)
        groups = (-(-rw // local_size[0]), -(-rh // local_size[1]))
        return (x, y, x + rw, y + rh), groups

    def _limit(self) -> None:
        """Scissor the screen framebuffers to this frame's rectangles and clear each output to its
        :data:`OUTSIDE_VALUES` entry wherever an earlier frame may have written outside them."""
        reach = grow_rect(self.rect, self.reach_px(), self.size)
        regions: dict[int, Rect | None] = {}
        for fbo, grown in self._screen_fbos:
            region = reach if grown else self.rect
            fbo.scissor = region
            for texture in fbo.color_attachments:
                regions[id(texture)] = region
        for name, texture in self._targets.items():
            if id(texture) not in regions:
                continue  # written by a nested pass, which limits it itself
            region = regions[id(texture)]
            if not rect_contains(region, self._written.get(name)):
                self.clear_output(name)
            self._written[name] = region

    def clear_output(self, name: str) -> None:
        """Set every pixel of the output ``name`` (local) to its :data:`OUTSIDE_VALUES` entry (0 if none)."""
        fbo = self._clear_fbos.get(name)
        if fbo is None:
            fbo = self._clear_fbos[name] = self.gl.framebuffer([self._targets[name]])
        value = float(OUTSIDE_VALUES.get(name, 0.0))
        fbo.scissor = None
        fbo.use()
        fbo.clear(value, value, value, value)

    def check_size(self, camera) -> None:
        """Refuse a camera whose image size is not the one the pass's targets were made for; keep
        ``camera`` as the frame's camera (the casters' culling tests against it)."""
        if tuple(camera.size) != tuple(self.size):
            raise ValueError(f"camera size {camera.size} != pass size {self.size}")
        self._camera = camera
        self._reach = {}
        self._clamps = {}
        self.culled = 0
        self.draw_calls = 0
        self.rect = self.range_rect(camera)
        self._limit()

    def cull_reach(self) -> tuple[float, float]:
        """How far beyond the exact shadow ray the method reads, for the culling: (metres, radians)
        (runtime/culling.py). Exact methods: (0, 0); the shadow maps widen it by their filter taps."""
        return 0.0, 0.0

    def shadow_reaches_view(self, box) -> bool:
        """The culling test itself, whatever :attr:`cull` says: whether a caster with world box ``box``
        ((2, 3) float64 or None) can shadow what the frame's camera sees (:func:`runtime.culling.caster_reaches_view`
        for :attr:`light`); True before the first frame. Answered once per box and frame."""
        if self._camera is None:
            return True
        return _answered(self._reach, box, self.prime_reach)

    def prime_reach(self, boxes) -> None:
        """Answer :meth:`shadow_reaches_view` for every box of ``boxes`` not answered yet this frame, with one
        :func:`runtime.culling.casters_reach_view` (one numpy evaluation for them all, not one per caster)."""
        if self._camera is None:
            return
        metres, radians = self.cull_reach()
        _answer(self._reach, boxes, lambda missing: [bool(a) for a in culling.casters_reach_view(
            missing, self.light, self._camera, metres=metres, radians=radians)])

    def reaches_view(self, box) -> bool:
        """Whether a caster with world box ``box`` ((2, 3) float64 or None) must be drawn this frame:
        :meth:`shadow_reaches_view`; always True with :attr:`cull` off or before the first frame; a False
        counts in :attr:`culled`. The one culling call of every caster draw (expanded or an instance)."""
        if not self.cull or self._camera is None:
            return True
        if self.shadow_reaches_view(box):
            return True
        self.culled += 1
        return False

    def uses_open_rule(self, gcaster) -> bool:
        """Whether the volumes (and wedges) of ``gcaster`` use the open-caster rule: open casters, and closed ones
        enclosing the light (the classic rule sees no light-facing triangle there and would cast nothing;
        a ray-parity test on the CPU, cached per caster and light position)."""
        if not gcaster.closed:
            return True
        if self.light.is_directional:  # a light at infinity is outside every caster
            return False
        key = (id(gcaster), self.light_position())
        if key not in self._enclosure:
            c = gcaster.caster
            if len(self._enclosure) > 4 * max(len(self.scene.casters), 1):  # a moving light: keep the cache small
                self._enclosure = {}
            self._enclosure[key] = encloses(c.positions, c.triangles, key[1])
        return self._enclosure[key]

    def caster_uniforms(self, gcaster) -> dict:
        """The per-caster uniforms of the volume and wedge programs: ``u_open`` (:meth:`uses_open_rule`) and
        ``u_clamp`` (:meth:`clamp_plane` of the caster's box)."""
        return {"u_open": 1 if self.uses_open_rule(gcaster) else 0, "u_clamp": self.clamp_plane(gcaster.bounds)}

    def receiver_box(self) -> np.ndarray | None:
        """(2, 3) float64 world box of every render mesh (what the G-buffer can hold), None without meshes."""
        if self._receivers is None:
            boxes = [m.bounds for m in self.scene.meshes if m.bounds is not None]
            self._receivers = np.stack([np.min([b[0] for b in boxes], 0), np.max([b[1] for b in boxes], 0)]) \
                if boxes else np.zeros((0, 3))
        return self._receivers if len(self._receivers) else None

    def clamp_candidates(self) -> np.ndarray:
        """(P, 4) float64 planes inside which every point the pass counts lies, grown by
        CLAMP_MARGIN_FRACTION x the receivers' diagonal: the faces of the receivers' box, the side and eye
        planes of the frame's view and, with :attr:`clamp_to_range`, the faces of the light's range box."""
        box = self.receiver_box()
        if box is None or self._camera is None:
            return np.zeros((0, 4))
        margin = max(CLAMP_MARGIN_FRACTION * float(np.linalg.norm(box[1] - box[0])), 1e-4)
        view = np.array(self._camera.view_planes, np.float64)
        view[:, 3] += margin  # unit normals: grown by margin metres
        planes = [culling.box_planes(box, margin), view]
        light_range = float(self.light.range)
        if self.clamp_to_range and light_range > 0.0 and not self.light.is_directional:
            center = np.asarray(self.light.position, np.float64)
            reach = light_range * (1.0 + 1e-3) + margin  # the window is 0 from d = range on (float32)
            planes.append(culling.box_planes(np.stack([center, center]), reach))
        return np.concatenate(planes)

    def clamp_plane(self, box) -> tuple[float, float, float, float]:
        """``u_clamp`` of a caster with world box ``box``: the plane (a, b, c, d) its volume ends at
        (:func:`runtime.culling.clamp_planes` among :meth:`clamp_candidates`), NO_CLAMP with :attr:`clamp` off,
        before the first frame or where no plane qualifies. Answered once per box and frame."""
        if not self.clamp or self._camera is None or box is None:
            return NO_CLAMP
        return _answered(self._clamps, box, self.prime_clamp)

    def prime_clamp(self, boxes) -> None:
        """Answer :meth:`clamp_plane` for every box of ``boxes`` not answered yet this frame, in one evaluation."""
        if not self.clamp or self._camera is None:
            return
        clearance = 2.0 * float(getattr(self, "bias", 0.0) or 0.0) + 1e-6  # the volumes start bias behind
        _answer(self._clamps, boxes, lambda missing: [tuple(float(x) for x in plane) for plane in culling.clamp_planes(
            missing, self.light, self.clamp_candidates(), clearance)])

    def run(self, camera) -> None:
        """One frame: the size check (and the range limit), then :meth:`draw` unless the light is
        :attr:`out_of_range`."""
        self.check_size(camera)
        if not self.out_of_range:
            self.draw(camera)

    def limited_steps(self, camera, sub_steps: Callable[[object], list]) -> list[tuple[str, Callable]]:
        """The frame's steps of a pass with sub-steps: the size check and the range limit, then
        ``sub_steps(camera)`` ((sub-label, run) pairs) as ``<name>:<sub>``; none when :attr:`out_of_range`."""
        self.check_size(camera)
        if self.out_of_range:
            return []
        return [(f"{self.name}:{sub}", step) for sub, step in sub_steps(camera)]

    def draw(self, camera) -> None:
        raise NotImplementedError

    def light_position(self) -> tuple[float, float, float]:
        """The light's position (a sphere light's centre), world metres, as a uniform value."""
        return tuple(float(x) for x in self.light.position)

    def accepts(self, light: Light) -> bool:
        """Whether :attr:`light` may become ``light`` between runs (a moved or re-aimed light). A pass whose
        GL objects depend on the light's kind (a map's projection, an irregular z-buffer's screen) says
        no when that would change; the renderer then builds a new pass."""
        return light.type in self.light_types

    def light_homogeneous(self) -> tuple[float, float, float, float]:
        """The light as the homogeneous ``u_light`` (vec4) of ``shaders/common/light.glsl``: (position, 1),
        or (−direction, 0) for a directional light."""
        return self.light.homogeneous()

    def draw_casters(self, arrays: CasterArrays, uniforms: Callable[[object], dict] | None = None,
                     mode: int = moderngl.TRIANGLES_ADJACENCY, *, keep: Callable[[object], bool] | None = None,
                     key: Callable[[object], object] | None = None, optional: Iterable[str] = ()) -> int:
        """Draw every caster of ``arrays`` once as ``mode``: skipping empty ones, those ``keep(caster)`` refuses
        (when given) and those whose shadow cannot reach the view (:meth:`reaches_view`). An expanded caster is
        one draw with ``uniforms(gcaster)`` (per-caster uniforms of its program); the members of an instance
        group are chosen one by one the same way and drawn in instanced runs of equal ``key(caster)`` (default:
        equal ``uniforms(caster)``), each run with the ``uniforms`` of its first member
        (:func:`runtime.gpu_scene.draw_instance_groups`). Adds the draws issued to :attr:`draw_calls`; returns them."""
        optional = tuple(optional)
        if self.cull:
            self.prime_reach(arrays.boxes)
        draws = 0
        for gcaster, vao in arrays.expanded:
            if gcaster.index_count == 0 or (keep is not None and not keep(gcaster)) \
                    or not self.reaches_view(gcaster.bounds):
                continue
            if uniforms is not None:
                set_uniforms(vao.program, uniforms(gcaster), optional)
            vao.render(mode, vertices=gcaster.index_count)
            draws += 1
        if arrays.instanced:
            if key is None and uniforms is not None:
                key = lambda e: tuple(sorted(uniforms(e).items()))  # noqa: E731 (runs of equal uniforms)

            def chosen(e) -> bool:
                return arrays.drawn(e) and (keep is None or keep(e)) and self.reaches_view(e.bounds)

            draws += draw_instance_groups(arrays.instanced, mode, chosen, key, uniforms, optional)
        self.draw_calls += draws
        return draws

    def draw_alpha_tested(self, arrays: CasterArrays | None, uniforms: dict | None = None, unit: int = 7) -> int:
        """Draw the alpha-tested casters' render meshes of ``arrays`` (:meth:`GLObjects.alpha_arrays`; None:
        nothing) as GL_TRIANGLES, each with its alpha uniforms (``u_alpha_map`` on texture ``unit``) and
        ``uniforms``; culled as :meth:`draw_casters` (by the render mesh's box); instanced runs per material."""
        if arrays is None:
            return 0

        def values(gmesh) -> dict:
            alpha, tex = self.scene.mesh_alpha(gmesh)
            if tex is not None:
                tex.use(unit)
            return {**(uniforms or {}), **alpha, "u_alpha_map": unit}

        return self.draw_casters(arrays, values, moderngl.TRIANGLES, key=lambda gmesh: gmesh.material.name,
                                 optional=("u_alpha_map",))

    @contextmanager
    def zfail_counting(self, fbo: moderngl.Framebuffer) -> Iterator[None]:
        """The state of z-fail stencil counting into ``fbo``'s stencil for the draws of the block.

        Colour and depth writes off, depth test LESS, no culling (both faces
        count), GL_DEPTH_CLAMP on (far caps at depth 1 are never clipped),
        back faces INCR_WRAP / front faces DECR_WRAP on depth fail
        (:func:`runtime.gl.stencil.zfail_two_sided`). Afterwards stencil test
        and depth clamp are off and ``fbo``'s colour and depth writes on again.
        """
        set_color_mask(fbo, False)
        fbo.depth_mask = False
        fbo.use()  # moderngl applies the framebuffer's masks when binding it
        self.ctx.enable_only(moderngl.DEPTH_TEST)
        self.ctx.depth_func = "<"
        stencil.set_depth_clamp(True)
        stencil.zfail_two_sided()
        try:
            yield
        finally:
            stencil.set_stencil_test(False)
            stencil.set_depth_clamp(False)
            set_color_mask(fbo, True)
            fbo.depth_mask = True

    def resolve(self, fbo: moderngl.Framebuffer, vao: moderngl.VertexArray, values: dict, *,
                samplers: Mapping[str, object] = (), optional: Iterable[str] = (),
                split_by_stencil: str | None = None) -> None:
        """A mask resolve: one full-screen triangle (``vao``) into every colour target of ``fbo``.

        ``samplers``: uniform name -> texture, bound to units 0, 1, ... in
        order (the uniform set to its unit); ``values``: the other uniforms
        (``optional``: those the compiler may drop; see
        :func:`runtime.gl.uniforms.set_uniforms`). No depth test, culling or
        blending. ``split_by_stencil`` names an int uniform: the triangle is
        drawn twice, 0 where ``fbo``'s stencil is 0 and 1 elsewhere
        (:func:`runtime.gl.stencil.draw_split_by_stencil`; depth writes off
        meanwhile, the stencil kept); else the stencil test is off.
        """
        program = vao.program
        set_color_mask(fbo, True)
        if split_by_stencil is not None:
            fbo.depth_mask = False
        fbo.use()
        self.ctx.enable_only(moderngl.NOTHING)
        units = {}
        for unit, (name, texture) in enumerate(dict(samplers).items()):
            texture.use(unit)
            units[name] = unit
        set_uniforms(program, {**units, **values}, optional)
        if split_by_stencil is None:
            stencil.set_stencil_test(False)
            vao.render(moderngl.TRIANGLES, vertices=3)
            return

        def draw(flag: int) -> None:
            set_uniforms(program, {split_by_stencil: flag})
            vao.render(moderngl.TRIANGLES, vertices=3)

        try:
            stencil.draw_split_by_stencil(draw)
        finally:
            fbo.depth_mask = True

    def release(self) -> None:
        """Free every GL object the pass made (its registry); ``textures`` is {} afterwards."""
        self.gl.release()
        self._targets = {}
