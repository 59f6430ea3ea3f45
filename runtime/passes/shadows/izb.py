"""Hard shadows of one light, exact per pixel: an irregular z-buffer (IZB).

Lights: point (a sphere light: its centre), spot, directional. The light
"screen" (``screen``, default :func:`default_screen`): "cube" (below), "spot"
(one perspective face over a spot's outer cone, shaders/shadows/izb/faces.glsl:
the cube's projection with the spot's direction as axis and the side axes
divided by tan(outer cone); samples outside its pyramid are left lit), or
"ortho" for a directional light (one orthographic grid, ortho.glsl, fitted
each frame to the light-space (u, v) bounds of the covered G-buffer points by
a compute reduction, fit.comp, whose result stays on the GPU; ``fit =
"readback"`` reduces a read-back with numpy instead; casters are projected
with w = 1 and clipped only to the grid's u, v range, never in depth; the test
is the ray p + t (-direction), t > bias, and light_depth keeps t, the
distance from the receiver to its nearest occluder; mask strength 1).
docs/hard-shadows.md has the figures.

After Johnson, Mark & Burns (2004) on OpenGL 4.5 SSBOs and atomics, with the
list walk in the fragment stage behind a conservative rasterization (the
fast variant docs/techniques.md suggests, after Wyman et al. 2015); docs/hard-
shadows.md has the measurements.

Reads (``inputs``): the G-buffer's ``position`` (alpha = covered); the
scene's casters (positions + the even slots of the adjacency buffer, i.e.
``Caster.triangles``: the triangles the shadow volumes extrude). Writes its
own storage buffers (internal, not outputs) and the outputs of every shadow
pass (runtime/passes/shadows/base.py), in :attr:`textures` as:

- ``mask`` RG16F (W, H): R = 1 in shadow else 0; G = strength
  ``falloff / (falloff + d)`` in shadow (d = distance from the shaded point to
  the light, metres) else 0;
- ``visibility`` R32F (W, H): 1 - R (1 lit, 0 shadowed; background 1).

Light "screen": the 6 faces of a cube around the light, ``resolution`` ^ 2
texels each, in the shadow map's conventions (shaders/shadows/common/cube.glsl).
A cube needs no fitting to the receivers (no read-back, any receiver around
the light is covered) and its texels only bucket the eye samples: the
shadow test itself uses each sample's exact world point, so the resolution
changes the speed (list lengths vs. fragments per triangle), never the
result.

Storage (shaders/shadows/izb/izb.glsl): ``data`` = counters[CLUST] +
head_data[6 R^2] + nodes[CLUST x ceil(W H / CLUST)], node = {uint link;
uvec2 vp_pos; vec2 lp_pos} (24 bytes, std430); ``light_depth`` = one uint
per eye pixel. Every run:

0. clear (compute): counters and heads 0, light_depth 0xFFFFFFFF;
1. build (compute, one invocation per eye pixel of the light's range rectangle,
   base.py ``ShadowPass.dispatch_rect``; a point beyond the range is skipped,
   shaders/shadows/common/range.glsl): a covered pixel takes a
   node from counter bank ``pixel % CLUST`` (bank b owns nodes [b B, (b+1)
   B), B = ceil(W H / CLUST), so a bank never overflows) and links it into
   the list of the light texel its point projects into (atomicExchange on
   the head; link 0 = end, else 1 + node);
2. irregular rasterization (one draw per caster from the light, no depth
   test, no culling: both faces of every triangle): a geometry shader sends
   each triangle to every cube face whose pyramid it may touch (trivial
   reject on the face's 4 side planes), clips it to ``ma >= near`` there and
   emits its texel bounding box as a quad (``gl_Layer`` = face; every texel
   the triangle touches, any part of it, gets a fragment); the fragment
   shader drops texels the projected triangle misses (2D edge test,
   conservative) and walks the texel's list: per node, the G-buffer point p
   (at vp_pos) is shadowed when the segment light -> p crosses the triangle
   (p - light inside the triangle's cone, 3D edge functions of either
   winding; hit at distance h from the light with 0 < h < |p - light| -
   ``bias``); h is atomicMin'd into light_depth[eye pixel] as float bits
   (positive floats order as their bits: exact, no 10^9 d scaling).
   ``walk="geometry"`` runs the same walk in the geometry shader instead
   (a loop over the box's texels, nothing rasterized): the paper's variant,
   kept to measure against;
3. resolve (full-screen triangle): shadowed where light_depth != 0xFFFFFFFF.

Cut-outs: an alpha-tested caster (``MASK``, ``BLEND``:
:meth:`runtime.gpu_scene.GpuScene.caster_mesh`) is rasterized from its render
mesh (GL_TRIANGLES with uvs, the ``ALPHA_TESTED`` variant) and a hit counts
only where the triangle is not cut out at the hit point: the uv interpolated
with the hit's barycentrics (the walk's edge functions, normalized), tested as
the G-buffer tests it (shaders/common/alpha_test.glsl).

Exact: the test is per eye pixel on its G-buffer point, against the caster
triangles themselves, with the volumes' ``bias`` convention (occluders
closer than ``bias`` to the receiver do not count; default
:func:`~runtime.passes.shadows.volume.default_bias`), so it matches a ray
cast from the position AOV (``lp_pos`` is stored as the layout has it,
but the test reads the exact world point). Limits: caster parts closer than ``near`` to the
light along a face's axis are ignored (default: the shadow map's
``default_near``); the cost grows with the triangles' light-space area x the
samples per texel (a large triangle near the light visits a whole face).

GL state set by :meth:`run`: stencil test, depth clamp, depth test,
culling, blending off.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import moderngl
import numpy as np

from runtime.camera import Camera
from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.gpu_scene import GpuScene
from runtime.passes.shadows.base import DEFAULT_FALLOFF, ShadowPass
from runtime.passes.shadows.map import LIGHT_RELATIVE_VERTEX, default_near
from runtime.passes.shadows.planar import light_basis
from runtime.passes.shadows.volume import default_bias
from runtime.scene import Light

NODE_BYTES = 24  # std430 struct node {uint link; uvec2 vp_pos; vec2 lp_pos;}: alignment 8
EMPTY = 0xFFFFFFFF  # light_depth where no occluder counts
WALKS = ("fragment", "geometry")  # where the list walk of step 2 runs
SCREENS = ("cube", "spot", "ortho")  # the light screen: 6 cube faces, one perspective face over a spot's cone, one ortho grid
#: Widest spot outer cone (half-angle, degrees) shadowed through the one perspective face by default;
#: wider spots use the cube (the face's edge texels stretch as 1 / cos^2 of the angle off its axis).
SPOT_MAX_CONE = 75.0
FITS = ("gpu", "readback")
FIT_BLOCK = 8  # fit.comp: pixels per invocation along x and y (reduced in registers)  # a directional light's grid: bounds reduced on the GPU, or by numpy on a read-back


class IrregularZBufferPass(ShadowPass):
    """Shadow mask of ``light`` from the casters of ``gpu_scene`` by an irregular z-buffer (a sphere light: its centre).

    ``light``, ``bias`` and ``near`` may change between runs (every run
    rebuilds the lists); ``resolution``, ``clust`` and ``walk`` are fixed.
    """

    method = "izb"
    inputs = ("position",)
    light_types = ("point", "sphere", "spot", "directional")

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, resources: Mapping, light: Light, *,
                 resolution: int = 256, clust: int = 32, walk: str = "fragment",
                 bias: float | None = None, near: float | None = None, falloff: float = DEFAULT_FALLOFF,
                 fit: str = "gpu", screen: str | None = None, instanced: bool = True):
        resolution, clust = int(resolution), int(clust)
        if not 1 <= resolution <= 4096:
            raise ValueError(f"resolution must be in [1, 4096], got {resolution}")
        if not 1 <= clust <= 1024:
            raise ValueError(f"clust must be in [1, 1024], got {clust}")
        if walk not in WALKS:
            raise ValueError(f"walk must be one of {WALKS}, got {walk!r}")
        if fit not in FITS:
            raise ValueError(f"fit must be one of {FITS}, got {fit!r}")
        if screen is None:
            screen = default_screen(light)
        if screen not in SCREENS:
            raise ValueError(f"screen must be one of {SCREENS}, got {screen!r}")
        if (screen == "ortho") != light.is_directional or (screen == "spot" and not light.is_spot):
            raise ValueError(f"screen {screen!r} cannot shadow the {light.type} light {light.name!r}")
        super().__init__(ctx, gpu_scene, resources, light, instanced=instanced)
        self.resolution = resolution
        self.clust = clust
        self.walk = walk
        self.fit = fit
        #: The light screen (SCREENS): "cube", "spot" (one perspective face over a spot's cone) or
        #: "ortho" (a directional light: one orthographic grid fitted to the receivers).
        self.screen = screen
        self.bias = default_bias(gpu_scene) if bias is None else float(bias)
        self.near = default_near(gpu_scene) if near is None else float(near)
        self.falloff = float(falloff)
        w, h = self.size
        self.bank = math.ceil(w * h / clust)
        layers = 6 if self.screen == "cube" else 1
        heads = layers * resolution * resolution
        nodes_offset = (4 * (clust + heads) + 7) // 8 * 8
        defines = {"LIGHT_RES": resolution, "CLUST": clust,
                   **{"cube": {}, "spot": {"IZB_SPOT": 1}, "ortho": {"IZB_ORTHO": 1}}[self.screen]}
        raster_defines = dict(defines, **({"WALK_IN_GEOMETRY": 1} if walk == "geometry" else {}))
        gl = self.gl
        with gl.creating():
            self.clear_program = gl.compute("shadows/izb/clear.comp", defines=defines)
            self.build_program = gl.compute("shadows/izb/build.comp", defines=defines)
            stages = (LIGHT_RELATIVE_VERTEX, "shadows/izb/raster.frag", "shadows/izb/raster.geom")
            self.casters = gl.caster_arrays(gpu_scene, stages, defines=raster_defines, instanced=self.instanced,
                                            alpha_tested=False)
            #: The alpha-tested casters' stand-ins (their render meshes, each hit alpha-tested), or None.
            self.alpha_casters = gl.alpha_arrays(gpu_scene, stages, defines=raster_defines, instanced=self.instanced)
            self._mask_vao = gl.fullscreen("shadows/izb/mask.frag", defines=defines)
            self.data = gl.buffer(reserve=nodes_offset + NODE_BYTES * clust * self.bank)
            self.light_depth = gl.buffer(reserve=4 * w * h)
            if self.screen == "ortho":
                self.fit_program = gl.compute("shadows/izb/fit.comp", defines=dict(defines, FIT_BLOCK=FIT_BLOCK))
                self.bounds = gl.buffer(reserve=16)  # ortho.glsl's ortho_bounds: 4 ordered uints
            # The rasterization's target: only its size and layers matter (colour writes off).
            self.layers = gl.texture_array((resolution, resolution, layers), 1, "f1")
            self.layers_fbo = gl.framebuffer([self.layers])
            self.fbo = self.create_targets()

    def accepts(self, light: Light) -> bool:
        """Also: ``light`` fits the light screen this pass was made with (the cube takes any light at a
        position; the orthographic and the spot screens only the lights :func:`default_screen` gives them)."""
        if self.screen == "cube":
            return super().accepts(light) and not light.is_directional
        return super().accepts(light) and default_screen(light) == self.screen

    def draw(self, camera: Camera) -> None:
        """Steps 0 to 3: clear, build the lists from the G-buffer's world positions (``camera`` only
        sets the frame size), rasterize the casters against them, resolve the mask."""
        if not self.accepts(self.light):
            raise ValueError(f"izb: light {self.light.name!r} is now {self.light.type}, the pass's screen "
                             f"{self.screen!r} cannot shadow it")
        self.build_lists()
        self.rasterize()
        self.resolve_mask()

    def _bind(self) -> None:
        self.data.bind_to_storage_buffer(2)
        self.light_depth.bind_to_storage_buffer(3)
        if self.screen == "ortho":
            self.bounds.bind_to_storage_buffer(4)

    def light_axes(self) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
        """A directional light's frame: (u, v, direction), orthonormal unit 3-tuples (direction = the
        way the light travels; u, v span the grid's plane; :func:`_frame`)."""
        return _frame(self.light)

    def _ortho_uniforms(self) -> dict:
        u, v, _ = self.light_axes()
        return {"u_axis_u": u, "u_axis_v": v}

    def _spot_uniforms(self) -> dict:
        """The spot face's basis (faces.glsl): A = the spot's direction, U, V perpendicular / tan(outer cone)."""
        if self.screen != "spot":
            return {}
        u, v, a = _frame(self.light)
        k = 1.0 / math.tan(math.radians(self.light.outer_cone))
        return {"u_spot_axes": np.array([a, np.multiply(u, k), np.multiply(v, k)], np.float32)}

    def fit_bounds(self) -> None:
        """A directional light's grid: the (x, y) light-space bounds of the covered G-buffer points into
        ``bounds``. ``fit="gpu"``: a compute reduction (no read-back: the later stages read the bounds
        from the buffer); ``fit="readback"``: the position texture read back and reduced by numpy (a stall)."""
        w, h = self.size
        if self.fit == "readback":
            u, v, _ = self.light_axes()
            pos = np.frombuffer(self.input["position"].read(), np.float32).reshape(-1, 4)
            p = pos[pos[:, 3] != 0.0, :3]
            if len(p):
                xy = p @ np.array([u, v], np.float32).T
                lo, hi = xy.min(axis=0), xy.max(axis=0)
            else:
                lo, hi = np.full(2, np.inf, np.float32), np.full(2, -np.inf, np.float32)
            self.bounds.write(_ordered_bits(np.r_[lo, hi].astype(np.float32)).tobytes())
            return
        fit = self.fit_program
        self.input["position"].use(0)
        set_uniforms(fit, {"u_position": 0, "u_size": (w, h), **self._ortho_uniforms()})
        fit.run(math.ceil(w / (8 * FIT_BLOCK)), math.ceil(h / (8 * FIT_BLOCK)))
        self.ctx.memory_barrier()

    def read_bounds(self) -> np.ndarray | None:
        """A directional light's fitted bounds: (4,) float32 (min x, min y, max x, max y) in metres along
        :meth:`light_axes` u, v (before the grid's padding); None when nothing was covered or not ortho."""
        if self.screen != "ortho":
            return None
        o = np.frombuffer(self.bounds.read(), np.uint32)
        bits = np.where(o & 0x80000000, o & 0x7FFFFFFF, ~o).astype(np.uint32)
        b = bits.view(np.float32)
        return None if not (b[0] <= b[2] and b[1] <= b[3]) else b.copy()

    def build_lists(self) -> None:
        """Steps 0 and 1: empty storage (a directional light: then its grid fitted), then one node per
        covered eye pixel in its light texel's list."""
        w, h = self.size
        self._bind()
        clear = self.clear_program
        set_uniforms(clear, {"u_pixels": w * h})
        heads = (6 if self.screen == "cube" else 1) * self.resolution ** 2
        clear.run(math.ceil(max(heads, w * h, self.clust) / 256))
        self.ctx.memory_barrier()
        if self.screen == "ortho":
            self.fit_bounds()
            light = self._ortho_uniforms()
        else:
            light = {"u_light": self.light_position(), **self._spot_uniforms()}
        build = self.build_program
        self.input["position"].use(0)
        rect, groups = self.dispatch_rect((8, 8))  # only the pixels of the range rectangle become nodes
        # u_bank and u_size (only the bank's pixel index reads it) are optimized out when CLUST = 1 (every
        # pixel in bank 0).
        set_uniforms(build, {"u_position": 0, **light, "u_size": (w, h), "u_rect": rect, "u_bank": self.bank,
                             **self.range_uniforms()},
                     optional=("u_bank", "u_size"))
        build.run(*groups)
        self.ctx.memory_barrier()

    def rasterize(self) -> None:
        """Step 2: every caster triangle against the lists of the light texels it touches."""
        ctx = self.ctx
        self._bind()
        self.input["position"].use(0)
        common = {"u_position": 0, "u_bias": self.bias, "u_width": self.size[0]}
        if self.screen == "ortho":  # world vertices (u_light = 0 in the vertex stage), no near plane
            uniforms = {**common, "u_light": (0.0, 0.0, 0.0), "u_direction": self.light_axes()[2],
                        **self._ortho_uniforms()}
        else:
            uniforms = {**common, "u_light": self.light_position(), "u_near": self.near, **self._spot_uniforms()}
        self.casters.set_uniforms(uniforms)
        self.layers_fbo.color_mask = (False, False, False, False)
        self.layers_fbo.use()  # viewport = one face
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        ctx.enable_only(moderngl.NOTHING)  # no depth test, no culling: both faces of every triangle
        try:
            self.draw_casters(self.casters)
            self.draw_alpha_tested(self.alpha_casters, uniforms)
        finally:
            self.layers_fbo.color_mask = (True, True, True, True)
        ctx.memory_barrier()

    def resolve_mask(self) -> None:
        """Step 3: ``mask`` and ``visibility`` from light_depth (one full-screen triangle)."""
        self._bind()
        values = {"u_falloff": self.falloff, "u_width": self.size[0]}
        if self.screen != "ortho":
            values["u_light"] = self.light_position()
        self.resolve(self.fbo, self._mask_vao, values, samplers={"u_position": self.input["position"]})

    def read_light_depth(self) -> np.ndarray:
        """(H, W) float32, top row first: distance (metres) from the light to each pixel's nearest
        counted occluder (a directional light: from the pixel's point to its nearest occluder), +inf = lit."""
        w, h = self.size
        bits = np.frombuffer(self.light_depth.read(), np.uint32).reshape(h, w)
        return np.where(bits == EMPTY, np.float32(np.inf), bits.view(np.float32))[::-1].copy()


def _ordered_bits(x: np.ndarray) -> np.ndarray:
    """float32 array -> uint32 with the same order (ortho.glsl's ordered_bits)."""
    u = np.ascontiguousarray(x, np.float32).view(np.uint32)
    return np.where(u & 0x80000000, ~u, u | 0x80000000).astype(np.uint32)


def default_screen(light: Light) -> str:
    """The light screen the pass uses for ``light`` unless told: "ortho" for a directional light,
    "spot" for a spot whose outer cone is at most :data:`SPOT_MAX_CONE` degrees, else "cube"."""
    if light.is_directional:
        return "ortho"
    if light.is_spot and light.outer_cone <= SPOT_MAX_CONE:
        return "spot"
    return "cube"


def _frame(light: Light) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """(u, v, d): the orthonormal frame of the shadow maps' :func:`~runtime.passes.shadows.planar.light_basis`
    around the light's unit direction d, as uniform values (v = d x u)."""
    return tuple(tuple(float(c) for c in row) for row in light_basis(light.direction))
