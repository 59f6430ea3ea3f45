"""Hard shadows of one point light, the shadow-map baseline: an omnidirectional distance cube + PCF.

Reads (``inputs``): the G-buffer's ``position`` (alpha = covered) and
``normal``; the scene's casters (positions + the even slots of the adjacency
buffer, i.e. ``Caster.triangles``: the same triangles the shadow volumes
extrude). Writes its own distance cube (internal, not an output) and the
outputs of every shadow pass (runtime/passes/shadows/base.py), in
:attr:`textures` as:

- ``mask`` RG16F (W, H): R = fraction of the PCF taps in shadow, in [0, 1]
  (1 umbra, 0 lit); G = strength ``falloff / (falloff + d)`` (d = distance
  from the shaded point to the light, metres; the volume pass's function and
  default falloff) where R > 0, else 0;
- ``visibility`` R32F (W, H): 1 - R (1 lit, 0 shadowed; background 1).

Distance cube (``cube``, shaders/shadows/common/cube.glsl has the conventions):
an R32F 2D array texture (R, R, 6), layer f = cube face +X, -X, +Y, -Y, +Z,
-Z oriented as a GL cube map, each texel the linear distance (metres) from
the light to the nearest caster seen through the texel's centre, +inf where
there is none. One layered draw per caster: a geometry shader with 6
invocations sends each triangle to every face (``gl_Layer``) with that
face's 90-degree perspective projection (near plane ``near``, far plane at
infinity); the fragment shader writes ``length(point - light)`` of the
perspective-correct interpolated point, and the target is blended with MIN
after a clear to +inf, so the nearest caster wins in any draw order and no
depth buffer is needed. Both faces of every triangle are drawn (no culling),
so open casters shadow as sheets, as in the volume pass. A 2D array rather
than a cube-map texture because moderngl attaches array textures (layered)
to framebuffers but not cube maps; lookups do the cube addressing themselves.

Lookup, per G-buffer point p with normal n (the G-buffer shading normal,
which faces the camera), light at L:

- d0 = |L - p|, cos t = n . (L - p) / d0, sin t = sqrt(1 - cos^2 t);
  tan t = min(sin t / cos t, ``max_slope``) where cos t > 0, else 0 (a
  surface facing away from the light is shadowed by another surface, or is
  the far side of a sheet: a slope term there would only leak light);
- texel(d) = 2 d / R: world size (metres) of one cube texel at distance d
  (at a face centre, where texels are largest);
- normal offset: q = p + n * ``normal_offset`` * texel(d0) * sin t (moves the
  receiver off its own surface; worth ``normal_offset`` * tan t texels of
  clearance along the light ray, without tan t's blow-up at grazing light);
- slope-scaled bias: b = texel(d) * (``constant_bias`` + ``slope_bias`` * tan t)
  with d = |q - L|; a tap is in shadow when its stored distance < d - b;
- PCF: ``taps`` fixed offsets on a Vogel disk of radius ``pcf_radius``
  texels in the plane of q's face (tap i at radius pcf_radius * sqrt((i +
  0.5) / taps), angle i x golden angle; the same pattern every frame), each
  tap re-picking its face (seams are crossed, not clamped) and comparing one
  texel (nearest). R = shadowed taps / taps.

Defaults: ``resolution`` 1024, ``pcf_radius`` 1.5 texels, ``taps`` 16,
``normal_offset`` 0.5 texel, ``constant_bias`` 1.0 texel, ``slope_bias``
1.0 texel per unit of tan t (with the normal offset: 1.5 tan t texels of
clearance, the PCF radius), ``max_slope`` 8, ``near`` = 1e-3 x the diagonal
of the casters' bounding box (caster parts closer than that to the light are
clipped). They were picked on the generated test scenes (tests/support/sv_scenes.py)
among normal_offset 0-2, constant_bias 0.5-2, slope_bias 1-4: more offset
or bias leaks light through thin and grazing caster parts, less brings back
acne on lit caster faces.

Limits (what the comparison with the volumes measures): the shadow edge is
as sharp as a cube texel seen from the camera (boundaries magnified near the
eye), light leaks where a caster is thinner along the light ray than the
bias (terminators, grazing faces), and the bias trusts the G-buffer's
*shading* normal: where render normals are smoothed across hard edges (an
8-vertex box) the slope is mis-estimated and lit faces get acne.

The cube, its draw and the bias settings are :class:`CubeShadowPass`, which
PCSS (runtime/passes/shadows/pcss.py) shares; each of the two compiles only
its own resolve program.

GL state set by :meth:`run`: stencil test, depth clamp, depth test, culling
off; blending MIN for the cube, then FUNC_ADD and off again.
"""

from __future__ import annotations

from collections.abc import Mapping

import moderngl
import numpy as np

from runtime.camera import Camera
from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.gpu_scene import GpuScene
from runtime.passes.shadows.base import DEFAULT_FALLOFF, ShadowPass, diagonal_fraction
from runtime.scene import Light

NEAR_FRACTION = 1e-3  # default near plane of the face projections, x the casters' bounding-box diagonal
EMPTY = float("inf")  # cube value where no caster is seen
#: The vertex stage of every program that draws the casters onto the cube faces (the distance pass, the IZB).
LIGHT_RELATIVE_VERTEX = "shadows/common/light_relative.vert"


def default_near(gpu_scene: GpuScene) -> float:
    """NEAR_FRACTION x the diagonal (metres) of the bounding box of all caster vertices (>= 1e-6)."""
    return diagonal_fraction(gpu_scene, NEAR_FRACTION, 1e-3)


class CubeShadowPass(ShadowPass):
    """The omnidirectional distance cube around ``light`` and its lookup settings (normal offset,
    slope-scaled bias), shared by :class:`ShadowMapPass` and :class:`~runtime.passes.shadows.pcss.PCSSPass`.

    Subclasses compile their resolve program and implement :meth:`resolve_mask` with
    :meth:`resolve_cube`; they take ``taps`` with their own default and pass the cube's
    settings through (``**cube_options``: ``resolution``, ``normal_offset``,
    ``constant_bias``, ``slope_bias``, ``max_slope``, ``near``, ``falloff``; the defaults
    here). ``resolution`` and ``taps`` are fixed; the other settings are attributes that
    may change between runs.
    """

    inputs = ("position", "normal")

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, resources: Mapping, light: Light, *,
                 taps: int, resolution: int = 1024, normal_offset: float = 0.5, constant_bias: float = 1.0,
                 slope_bias: float = 1.0, max_slope: float = 8.0, near: float | None = None,
                 falloff: float = DEFAULT_FALLOFF):
        resolution, taps = int(resolution), int(taps)
        max_size = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 16384) or 16384)
        if not 1 <= resolution <= max_size:
            raise ValueError(f"resolution must be in [1, {max_size}], got {resolution}")
        if not 1 <= taps <= 256:
            raise ValueError(f"taps must be in [1, 256], got {taps}")
        super().__init__(ctx, gpu_scene, resources, light)
        self.resolution = resolution
        self.taps = taps
        self.normal_offset = float(normal_offset)
        self.constant_bias = float(constant_bias)
        self.slope_bias = float(slope_bias)
        self.max_slope = float(max_slope)
        self.near = default_near(gpu_scene) if near is None else float(near)
        self.falloff = float(falloff)
        gl = self.gl
        with gl.creating():
            self.distance_program = gl.program(LIGHT_RELATIVE_VERTEX, "shadows/map/distance.frag",
                                               "shadows/map/distance.geom")
            self._vaos = gl.caster_vaos(gpu_scene, self.distance_program)
            self.cube = gl.texture_array((resolution, resolution, 6), 1, "f4")
            self.cube_fbo = gl.framebuffer([self.cube])  # layered: all 6 faces
            self.fbo = self.create_targets()

    def draw(self, camera: Camera) -> None:
        """Render the distance cube around the light, then resolve the mask per G-buffer pixel.

        ``camera`` only fixes the frame size (the G-buffer holds world positions).
        """
        self.draw_cube()
        self.resolve_mask()

    def draw_cube(self) -> None:
        """Clear the cube to +inf and MIN-blend the light-to-caster distance of every caster into it."""
        ctx = self.ctx
        set_uniforms(self.distance_program, {"u_light": self.light_position(), "u_near": self.near})
        self.cube_fbo.color_mask = (True, True, True, True)
        self.cube_fbo.use()  # viewport = the whole face
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        ctx.enable_only(moderngl.NOTHING)
        self.cube_fbo.clear(EMPTY, EMPTY, EMPTY, EMPTY)
        ctx.enable_only(moderngl.BLEND)  # no depth test, no culling: both faces of every triangle
        ctx.blend_equation = moderngl.MIN
        ctx.blend_func = moderngl.ONE, moderngl.ONE  # ignored by MIN
        try:
            self.draw_casters(self._vaos)
        finally:
            ctx.blend_equation = moderngl.FUNC_ADD
            ctx.enable_only(moderngl.NOTHING)

    def resolve_mask(self) -> None:
        raise NotImplementedError

    def resolve_cube(self, vao: moderngl.VertexArray, values: dict) -> None:
        """Write ``mask`` and ``visibility`` with ``vao``'s program (one full-screen triangle) from the
        cube and the G-buffer: the lookup settings every cube resolve takes, plus ``values``."""
        common = {
            "u_light": self.light_position(),
            "u_falloff": self.falloff,
            "u_resolution": float(self.resolution),
            "u_normal_offset": self.normal_offset,
            "u_constant_bias": self.constant_bias,
            "u_slope_bias": self.slope_bias,
            "u_max_slope": self.max_slope,
        }
        self.resolve(self.fbo, vao, {**common, **values},
                     samplers={"u_cube": self.cube, "u_position": self.input["position"],
                               "u_normal": self.input["normal"]})

    def read_cube(self) -> np.ndarray:
        """(6, R, R) float32 distances (metres, +inf = no caster) as the last run left them.

        [f, row, column]: face f = +X, -X, +Y, -Y, +Z, -Z; row = floor(t R),
        column = floor(s R) in the cube-map convention of shaders/shadows/common/cube.glsl
        (row 0 is t = 0, not flipped).
        """
        r = self.resolution
        return np.frombuffer(self.cube.read(alignment=1), np.float32).reshape(6, r, r).copy()


class ShadowMapPass(CubeShadowPass):
    """Shadow mask of ``light`` from the casters of ``gpu_scene`` by a cube shadow map (a sphere light: its centre).

    ``light`` may be reassigned between runs (a moving light): every run
    rebuilds the cube. Parameters are attributes and may be changed between
    runs too, except ``resolution`` and ``taps``.
    """

    method = "map"

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, resources: Mapping, light: Light, *,
                 pcf_radius: float = 1.5, taps: int = 16, **cube_options):
        if pcf_radius < 0:
            raise ValueError(f"pcf_radius must be >= 0, got {pcf_radius}")
        super().__init__(ctx, gpu_scene, resources, light, taps=taps, **cube_options)
        self.pcf_radius = float(pcf_radius)
        with self.gl.creating():
            self._mask_vao = self.gl.fullscreen("shadows/map/mask.frag", defines={"PCF_TAPS": self.taps})

    def resolve_mask(self) -> None:
        """Write ``mask`` and ``visibility`` from the cube by PCF (one full-screen triangle)."""
        self.resolve_cube(self._mask_vao, {"u_pcf_radius": self.pcf_radius})
