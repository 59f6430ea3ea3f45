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
- the draws the methods have in common: :meth:`ShadowPass.draw_casters`
  (every caster once), :meth:`ShadowPass.zfail_counting` (the two-sided
  z-fail stencil state of shadow volumes and penumbra wedges) and
  :meth:`ShadowPass.resolve` (the full-screen mask resolve, optionally split
  by the stencil).

Subclasses set ``method`` and ``inputs``, extend ``local_outputs`` where they
have more, build their GL objects inside ``with self.gl.creating():`` and
implement :meth:`ShadowPass.draw` (one frame after the size check of
:meth:`ShadowPass.run`). ``light`` may be reassigned between runs (a moving
light); the pass's name and outputs keep the light it was made for.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager

import moderngl

from runtime import culling
from runtime.frame import FrameError, Output, RenderPass, create_textures
from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.gpu_scene import GpuScene, caster_diagonal
from runtime.scene import Light
from runtime.shaderlib import load_compute, load_program

DEFAULT_FALLOFF = 10.0  # metres: shadow strength 0.5 at this distance from the light

MASK = Output("mask", 2, "f2", "R in shadow (1 umbra ... 0 lit; soft: 0.5 penumbra; map/pcss: shadowed fraction "
                               "of the taps), G strength falloff / (falloff + d) where R > 0")
VISIBILITY = Output("visibility", 1, "f4", "visibility of the light: 1 lit ... 0 shadowed (background 1)")
#: The outputs of every shadow method, unscoped (a pass declares them as ``name:<light>``).
SHADOW_OUTPUTS = (MASK, VISIBILITY)

FULLSCREEN_VERTEX = "common/fullscreen.vert"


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

    def alpha_mesh_vaos(self, gpu_scene: GpuScene, program: moderngl.Program) -> list:
        """``gpu_scene.alpha_mesh_vaos(program)``: one (GpuMesh, VertexArray) per alpha-tested caster, registered."""
        return self.own_arrays(gpu_scene.alpha_mesh_vaos(program))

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

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, resources: Mapping[str, object], light: Light):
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
        self._targets: dict[str, object] = {}
        self._camera = None  # the camera of the frame being drawn (set by check_size), for culling
        #: Caster draws skipped this frame by the culling (a caster drawn twice, skipped twice, counts 2).
        self.culled = 0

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
        return self.gl.framebuffer(list(self._targets.values()), depth_stencil)

    def check_size(self, camera) -> None:
        """Refuse a camera whose image size is not the one the pass's targets were made for; keep
        ``camera`` as the frame's camera (the casters' culling tests against it)."""
        if tuple(camera.size) != tuple(self.size):
            raise ValueError(f"camera size {camera.size} != pass size {self.size}")
        self._camera = camera
        self.culled = 0

    def cull_reach(self) -> tuple[float, float]:
        """How far beyond the exact shadow ray the method reads, for the culling: (metres, radians)
        (runtime/culling.py). Exact methods: (0, 0); the shadow maps widen it by their filter taps."""
        return 0.0, 0.0

    def reaches_view(self, box) -> bool:
        """Whether a caster with world box ``box`` ((2, 3) float64 or None) must be drawn this frame:
        :func:`runtime.culling.caster_reaches_view` for :attr:`light` and the frame's camera; always True
        with :attr:`cull` off or before the first frame. The one culling call of every caster draw."""
        if not self.cull or self._camera is None:
            return True
        metres, radians = self.cull_reach()
        if culling.caster_reaches_view(box, self.light, self._camera, metres=metres, radians=radians):
            return True
        self.culled += 1
        return False

    def run(self, camera) -> None:
        """One frame: the size check, then :meth:`draw`."""
        self.check_size(camera)
        self.draw(camera)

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

    def draw_casters(self, vaos, uniforms: Callable[[object], dict] | None = None,
                     mode: int = moderngl.TRIANGLES_ADJACENCY) -> int:
        """Draw every caster of ``vaos`` (from :meth:`GLObjects.caster_vaos`) once as ``mode``,
        skipping empty ones and those whose shadow cannot reach the view (:meth:`reaches_view`);
        ``uniforms(gcaster)`` gives per-caster uniforms of the array's program. Returns the draws issued."""
        draws = 0
        for gcaster, vao in vaos:
            if gcaster.index_count == 0 or not self.reaches_view(gcaster.bounds):
                continue
            if uniforms is not None:
                set_uniforms(vao.program, uniforms(gcaster))
            vao.render(mode, vertices=gcaster.index_count)
            draws += 1
        return draws

    def draw_alpha_tested(self, gpu_scene: GpuScene, vaos, uniforms: dict | None = None, unit: int = 7) -> None:
        """Draw the alpha-tested casters' render meshes of ``vaos`` (from :meth:`GLObjects.alpha_mesh_vaos`)
        as GL_TRIANGLES, each with its alpha uniforms (``u_alpha_map`` on texture ``unit``) and ``uniforms``;
        culled as :meth:`draw_casters` (by the render mesh's box)."""
        for gmesh, vao in vaos:
            if gmesh.index_count == 0 or not self.reaches_view(gmesh.bounds):
                continue
            values, tex = gpu_scene.mesh_alpha(gmesh)
            if tex is not None:
                tex.use(unit)
            set_uniforms(vao.program, {**(uniforms or {}), **values, "u_alpha_map": unit},
                         optional=("u_alpha_map",))
            vao.render(moderngl.TRIANGLES, vertices=gmesh.index_count)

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
