"""Hard shadows of one light, the shadow-map baseline: an omnidirectional distance cube + PCF (point and
sphere lights, wide spots); a directional light's orthographic cascades and a spot's perspective map are
the planar maps of runtime/passes/shadows/planar.py (same bias and PCF, in texels of the layer).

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

Cut-outs: the casters whose material is alpha-tested (``MASK``, ``BLEND``:
:meth:`runtime.gpu_scene.GpuScene.caster_mesh`) are drawn from their render
meshes (GL_TRIANGLES with uvs; the ``ALPHA_TESTED`` variant of the same stages)
and a fragment whose coverage is below the cut-off (shaders/common/alpha_test.glsl)
writes nothing, so the light passes through the hole; PCSS's blocker search
reads the same map and so sees the same holes.

Limits (what the comparison with the volumes measures): the shadow edge is
as sharp as a cube texel seen from the camera (boundaries magnified near the
eye), light leaks where a caster is thinner along the light ray than the
bias (terminators, grazing faces), and the bias trusts the G-buffer's
*shading* normal: where render normals are smoothed across hard edges (an
8-vertex box) the slope is mis-estimated and lit faces get acne.

The map, its draw and the bias settings are :class:`DistanceMapPass`, which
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
from runtime.gpu_scene import GpuScene
from runtime.passes.shadows import planar
from runtime.passes.shadows.base import DEFAULT_FALLOFF, ShadowPass, diagonal_fraction
from runtime.scene import Light

NEAR_FRACTION = 1e-3  # default near plane of the face projections, x the casters' bounding-box diagonal
EMPTY = float("inf")  # cube value where no caster is seen
#: The vertex stage of every program that draws the casters onto the cube faces (the distance pass, the IZB).
LIGHT_RELATIVE_VERTEX = "shadows/common/light_relative.vert"


def default_near(gpu_scene: GpuScene) -> float:
    """NEAR_FRACTION x the diagonal (metres) of the bounding box of all caster vertices (>= 1e-6)."""
    return diagonal_fraction(gpu_scene, NEAR_FRACTION, 1e-3)


def _pad(values, length: int) -> np.ndarray:
    """``values`` as float32, padded with zeros (along the first axis) to ``length`` entries."""
    values = np.asarray(values, np.float32)
    out = np.zeros((length, *values.shape[1:]), np.float32)
    out[: len(values)] = values
    return out


class DistanceMapPass(ShadowPass):
    """The shadow map of ``light`` and its lookup settings (normal offset, slope-scaled bias), shared by
    :class:`ShadowMapPass` and :class:`~runtime.passes.shadows.pcss.PCSSPass`.

    The map (:attr:`projection`, fixed at construction by
    :func:`~runtime.passes.shadows.planar.projection_of`): the omnidirectional distance
    ``cube`` (point and sphere lights, spots wider than ``spot_max_cone``), a directional
    light's ``orthographic`` cascades or a spot's ``perspective`` map (the planar maps:
    runtime/passes/shadows/planar.py, a 2D array of ``max_cascades`` or 1 layers of R x R).

    Subclasses compile their resolve program for :attr:`projection` (:meth:`planar_defines`
    for the planar ones) and implement :meth:`resolve_mask` with :meth:`resolve_cube` or
    :meth:`resolve_planar`; they take ``taps`` with their own default and pass the map's
    settings through (``**map_options``: ``resolution``, ``normal_offset``, ``constant_bias``,
    ``slope_bias``, ``max_slope``, ``near``, ``falloff``, and for the planar maps
    ``max_cascades``, ``split_lambda``, ``texel_ratio``, ``cascade_blend``, ``spot_max_cone``;
    the defaults here). ``resolution``, ``taps``, ``max_cascades`` and ``spot_max_cone`` are
    fixed; the other settings are attributes that may change between runs. A light reassigned
    between runs must keep the projection (else :meth:`run` raises ``ValueError``).
    """

    inputs = ("position", "normal")
    light_types = ("point", "sphere", "spot", "directional")

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, resources: Mapping, light: Light, *,
                 taps: int, resolution: int = 1024, normal_offset: float = 0.5, constant_bias: float = 1.0,
                 slope_bias: float = 1.0, max_slope: float = 8.0, near: float | None = None,
                 falloff: float = DEFAULT_FALLOFF, max_cascades: int = planar.MAX_CASCADES,
                 split_lambda: float = 0.75, texel_ratio: float = 2.0, cascade_blend: float = 0.1,
                 spot_max_cone: float = planar.SPOT_MAX_CONE, instanced: bool = True):
        resolution, taps, max_cascades = int(resolution), int(taps), int(max_cascades)
        max_size = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 16384) or 16384)
        if not 1 <= resolution <= max_size:
            raise ValueError(f"resolution must be in [1, {max_size}], got {resolution}")
        if not 1 <= taps <= 256:
            raise ValueError(f"taps must be in [1, 256], got {taps}")
        if not 1 <= max_cascades <= planar.MAX_CASCADES:
            raise ValueError(f"max_cascades must be in [1, {planar.MAX_CASCADES}], got {max_cascades}")
        if not 0.0 <= split_lambda <= 1.0:
            raise ValueError(f"split_lambda must be in [0, 1], got {split_lambda}")
        if not 0.0 <= cascade_blend < 1.0:
            raise ValueError(f"cascade_blend must be in [0, 1), got {cascade_blend}")
        super().__init__(ctx, gpu_scene, resources, light, instanced=instanced)
        self.resolution = resolution
        self.taps = taps
        self.normal_offset = float(normal_offset)
        self.constant_bias = float(constant_bias)
        self.slope_bias = float(slope_bias)
        self.max_slope = float(max_slope)
        self.near = default_near(gpu_scene) if near is None else float(near)
        self.falloff = float(falloff)
        self.max_cascades = max_cascades
        self.split_lambda = float(split_lambda)
        self.texel_ratio = float(texel_ratio)
        self.cascade_blend = float(cascade_blend)
        self.spot_max_cone = float(spot_max_cone)
        self.projection = planar.projection_of(light, self.spot_max_cone)
        #: The planar layers of the last run (:class:`~runtime.passes.shadows.planar.PlanarLayout`), else None.
        self.layout: planar.PlanarLayout | None = None
        #: (lo, hi) metres: the box of every render mesh and caster vertex (the cascades' fit), or None.
        self.bounds = planar.point_bounds([m.mesh.positions for m in gpu_scene.meshes]
                                          + [c.caster.positions for c in gpu_scene.casters])
        gl = self.gl
        with gl.creating():
            if self.projection == planar.CUBE:
                stages = (LIGHT_RELATIVE_VERTEX, "shadows/map/distance.frag", "shadows/map/distance.geom")
                defines = {}
                self.cube = gl.texture_array((resolution, resolution, 6), 1, "f4")
                self.map_texture = self.cube
            else:
                self.layer_count = max_cascades if self.projection == planar.ORTHOGRAPHIC else 1
                stages = ("shadows/map/planar.vert", "shadows/map/planar.frag", "shadows/map/planar.geom")
                defines = self.planar_defines()
                self.map_texture = gl.texture_array((resolution, resolution, self.layer_count), 1, "f4")
            self.casters = gl.caster_arrays(gpu_scene, stages, defines=defines, instanced=self.instanced,
                                            alpha_tested=False)
            #: The alpha-tested casters' stand-ins (their render meshes, cut out: docs/hard-shadows.md), or None.
            self.alpha_casters = gl.alpha_arrays(gpu_scene, stages, defines=defines, instanced=self.instanced)
            self.map_fbo = gl.framebuffer([self.map_texture])  # layered: every layer
            self.fbo = self.create_targets()

    def planar_defines(self) -> dict:
        """The defines of the planar programs: MAX_LAYERS, and ORTHOGRAPHIC for a directional light."""
        defines = {"MAX_LAYERS": self.layer_count}
        if self.projection == planar.ORTHOGRAPHIC:
            defines["ORTHOGRAPHIC"] = 1
        return defines

    def accepts(self, light: Light) -> bool:
        """Also: ``light`` needs the projection this pass was made with."""
        return super().accepts(light) and planar.projection_of(light, self.spot_max_cone) == self.projection

    def draw(self, camera: Camera) -> None:
        """Render the map of the light, then resolve the mask per G-buffer pixel.

        ``camera``: the frame's view (the cascades are fitted to it; the cube and the spot's map
        only take the frame size from it, the G-buffer holds world positions).
        """
        if not self.accepts(self.light):
            kind = planar.projection_of(self.light, self.spot_max_cone)
            raise ValueError(f"light {self.light.name!r} now needs the {kind} map; this pass was made "
                             f"with the {self.projection} map (make a new pass)")
        if self.projection == planar.CUBE:
            self.draw_cube()
        else:
            self.draw_planar(camera)
        self.resolve_mask()

    def _draw_map(self, uniforms: dict) -> None:
        """Clear the map to +inf and MIN-blend every caster's value into it (``uniforms``: the distance program's)."""
        ctx = self.ctx
        self.casters.set_uniforms(uniforms)
        self.map_fbo.color_mask = (True, True, True, True)
        self.map_fbo.use()  # viewport = the whole layer
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        ctx.enable_only(moderngl.NOTHING)
        self.map_fbo.clear(EMPTY, EMPTY, EMPTY, EMPTY)
        ctx.enable_only(moderngl.BLEND)  # no depth test, no culling: both faces of every triangle
        ctx.blend_equation = moderngl.MIN
        ctx.blend_func = moderngl.ONE, moderngl.ONE  # ignored by MIN
        try:
            self.draw_casters(self.casters)
            self.draw_alpha_tested(self.alpha_casters, uniforms)
        finally:
            ctx.blend_equation = moderngl.FUNC_ADD
            ctx.enable_only(moderngl.NOTHING)

    def filter_texels(self) -> float:
        """How many map texels from its own a receiver's lookup may read (the filter's radius); the cull
        reach adds the normal offset and 2 texels of rounding (:meth:`cull_reach`)."""
        raise NotImplementedError

    def cull_reach(self) -> tuple[float, float]:
        """The filter's reach for the casters' culling: (filter + normal offset + 2) texels, as an angle
        (cube: a texel spans at most 2 / R rad; perspective layers: the layout's texel at 1 m) or in metres
        (orthographic cascades: the widest layer's texel)."""
        texels = self.filter_texels() + self.normal_offset + 2.0
        if self.projection == planar.CUBE:
            return 0.0, texels * 2.0 / self.resolution
        if self.layout is None:
            return 0.0, 0.0
        texel = float(np.max(self.layout.texel))
        if self.projection == planar.ORTHOGRAPHIC:
            return texels * texel, 0.0
        return 0.0, texels * texel

    def draw_cube(self) -> None:
        """Clear the cube to +inf and MIN-blend the light-to-caster distance of every caster into it."""
        if self.projection != planar.CUBE:
            raise ValueError(f"this pass draws the {self.projection} map, not a cube")
        self._draw_map({"u_light": self.light_position(), "u_near": self.near})

    def fit(self, camera: Camera) -> planar.PlanarLayout:
        """The planar layers for ``camera``: the cascades fitted to its view (directional light; one layer
        over the casters when the scene has no vertex), or the spot's perspective map."""
        if self.projection == planar.PERSPECTIVE:
            return planar.spot_layout(self.light.normalized(), self.resolution, self.near)
        bounds = self.bounds if self.bounds is not None else (np.full(3, -1.0), np.full(3, 1.0))
        return planar.fit_cascades(camera, bounds, self.light.normalized().direction, self.resolution,
                                   max_cascades=self.max_cascades, split_lambda=self.split_lambda,
                                   texel_ratio=self.texel_ratio, cascade_blend=self.cascade_blend)

    def draw_planar(self, camera: Camera) -> None:
        """Fit the layers to ``camera`` (:attr:`layout`) and draw the casters' values into them."""
        self.layout = layout = self.fit(camera)
        values = {"u_layer_clip": self._clip_bytes(layout), "u_layers": int(layout.layers)}
        if self.projection == planar.ORTHOGRAPHIC:
            values["u_depth_axis"] = tuple(float(x) for x in layout.depth_axis)
        else:
            values["u_light_position"] = self.light_position()
            values["u_near"] = self.near
        self._draw_map(values)

    def _clip_bytes(self, layout: planar.PlanarLayout) -> bytes:
        """The layers' clip matrices as a GLSL mat4[MAX_LAYERS] (column-major, zero-padded)."""
        return np.ascontiguousarray(_pad(layout.clip, self.layer_count).transpose(0, 2, 1)).tobytes()

    def resolve_mask(self) -> None:
        raise NotImplementedError

    def _bias_uniforms(self) -> dict:
        return {
            "u_falloff": self.falloff,
            "u_resolution": float(self.resolution),
            "u_normal_offset": self.normal_offset,
            "u_constant_bias": self.constant_bias,
            "u_slope_bias": self.slope_bias,
            "u_max_slope": self.max_slope,
        }

    def resolve_cube(self, vao: moderngl.VertexArray, values: dict) -> None:
        """Write ``mask`` and ``visibility`` with ``vao``'s program (one full-screen triangle) from the
        cube and the G-buffer: the lookup settings every cube resolve takes, plus ``values``."""
        common = {"u_light": self.light_position(), **self._bias_uniforms(), **self.range_uniforms()}
        self.resolve(self.fbo, vao, {**common, **values},
                     samplers={"u_cube": self.cube, "u_position": self.input["position"],
                               "u_normal": self.input["normal"]})

    def resolve_planar(self, vao: moderngl.VertexArray, values: dict) -> None:
        """Write ``mask`` and ``visibility`` with ``vao``'s program from the planar map of the last
        :meth:`draw_planar` (its :attr:`layout`) and the G-buffer (shaders/shadows/common/planar.glsl's
        uniforms and the bias settings, plus ``values``)."""
        layout = self.layout
        common = {
            "u_light": self.light_homogeneous(),
            "u_layer_clip": self._clip_bytes(layout),
            "u_layer_texel": _pad(layout.texel, self.layer_count),
            **self._bias_uniforms(),
            **self.range_uniforms(),
        }
        if self.projection == planar.ORTHOGRAPHIC:
            common.update({
                "u_layers": int(layout.layers),
                "u_depth_axis": tuple(float(x) for x in layout.depth_axis),
                "u_view_axis": tuple(float(x) for x in layout.view_axis),
                "u_split_far": _pad(np.minimum(layout.split_far, 3.0e38), self.layer_count),
                "u_split_band": _pad(layout.split_band, self.layer_count),
            })
        self.resolve(self.fbo, vao, {**common, **values},
                     samplers={"u_map": self.map_texture, "u_position": self.input["position"],
                               "u_normal": self.input["normal"]})

    def read_cube(self) -> np.ndarray:
        """(6, R, R) float32 distances (metres, +inf = no caster) as the last run left them.

        [f, row, column]: face f = +X, -X, +Y, -Y, +Z, -Z; row = floor(t R),
        column = floor(s R) in the cube-map convention of shaders/shadows/common/cube.glsl
        (row 0 is t = 0, not flipped).
        """
        if self.projection != planar.CUBE:
            raise ValueError(f"this pass draws the {self.projection} map, not a cube")
        r = self.resolution
        return np.frombuffer(self.cube.read(alignment=1), np.float32).reshape(6, r, r).copy()

    def read_map(self) -> np.ndarray:
        """(L, R, R) float32 stored values of the planar map as the last run left them (metres, +inf =
        no caster): light-view depth (orthographic) or distance to the light (perspective); [layer, row,
        column] with row = floor(v R), column = floor(u R) of planar.glsl's map coordinates."""
        r = self.resolution
        return np.frombuffer(self.map_texture.read(alignment=1), np.float32).reshape(-1, r, r).copy()


class ShadowMapPass(DistanceMapPass):
    """Hard shadow mask of ``light`` from the casters of ``gpu_scene`` by a shadow map + PCF: the cube
    (point and sphere lights: the centre; wide spots), a directional light's orthographic cascades or a
    spot's perspective map.

    ``light`` may be reassigned between runs (a moving light): every run
    rebuilds the map. Parameters are attributes and may be changed between
    runs too, except ``resolution`` and ``taps``.
    """

    method = "map"

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, resources: Mapping, light: Light, *,
                 pcf_radius: float = 1.5, taps: int = 16, **map_options):
        if pcf_radius < 0:
            raise ValueError(f"pcf_radius must be >= 0, got {pcf_radius}")
        super().__init__(ctx, gpu_scene, resources, light, taps=taps, **map_options)
        self.pcf_radius = float(pcf_radius)
        with self.gl.creating():
            if self.projection == planar.CUBE:
                self._mask_vao = self.gl.fullscreen("shadows/map/mask.frag", defines={"PCF_TAPS": self.taps})
            else:
                self._mask_vao = self.gl.fullscreen("shadows/map/planar_mask.frag",
                                                    defines={"PCF_TAPS": self.taps, **self.planar_defines()})

    def filter_texels(self) -> float:
        """The PCF disk's radius, texels."""
        return self.pcf_radius

    def resolve_mask(self) -> None:
        """Write ``mask`` and ``visibility`` from the map by PCF (one full-screen triangle)."""
        if self.projection == planar.CUBE:
            self.resolve_cube(self._mask_vao, {"u_pcf_radius": self.pcf_radius})
        else:
            self.resolve_planar(self._mask_vao, {"u_pcf_radius": self.pcf_radius})
