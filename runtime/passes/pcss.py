"""Soft shadows of one sphere light, the shadow-map baseline: percentage-closer soft shadows (PCSS).

Fernando (2005) on the omnidirectional distance cube of
:class:`~runtime.passes.shadow_map.ShadowMapPass` (same cube, conventions,
normal offset and slope-scaled bias; shaders/pcss/mask.frag). Reads and
writes as that pass; ``mask`` R is the shadowed fraction of the filter taps
(0 lit ... 1 umbra), G the strength where R > 0, ``visibility`` = 1 - R.

Per G-buffer point at distance d from the light's centre, light radius r,
angles measured from the light's centre (one cube texel spans 2 / R rad at
a face centre):

1. blocker search: ``blocker_taps`` taps on a Vogel disk of angular radius
   r (d - d_n) / (d d_n), the cone from the point to the light at the
   nearest blocker distance allowed for, ``search_near`` = d_n (default:
   the smallest distance from the light to a caster's bounding sphere
   about its shadow center, at least 2 r);
2. d_b = the mean distance of the taps nearer than the receiver (none: lit);
3. filter radius r (d - d_b) / (d d_b): the same cone at the blockers;
4. PCF with ``taps`` taps over that disk.

Both radii are clamped to [``min_filter``, ``max_filter``] texels; taps
compare against the shadow map's biased reference minus a receiver-plane
term (``slope_bias`` x the tap's offset in metres x tan theta), so wide
filters on tilted receivers do not shadow themselves. The disks turn per
pixel by a fixed 4 x 4 table (banding becomes a stable pattern).

Defaults: ``resolution`` 1024, ``blocker_taps`` 16, ``taps`` 32,
``min_filter`` 1.5 texels (the hard map's PCF radius), ``max_filter`` 64
texels; the bias settings of the shadow map. Limits: the blocker average
mixes blockers at different distances (overlapping casters), the cube sees
only the nearest caster (penumbrae of hidden casters are lost), and the
light leaks where the bias exceeds a caster's thickness; measured in
tests/test_soft_shadow.py and docs/soft-shadows.md.
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.gpu_scene import GpuScene
from runtime.passes.gbuffer import GBufferPass
from runtime.passes.shadow_map import ShadowMapPass
from runtime.passes.soft_shadow import shadow_centers
from runtime.scene import Light
from runtime.shaderlib import load_program


def default_search_near(gpu_scene: GpuScene, light: Light) -> float:
    """Metres: the nearest distance from the light's centre to a caster's bounding sphere (>= 2 r, >= 1 mm)."""
    centers, _ = shadow_centers(c.caster for c in gpu_scene.casters)
    floor = max(2.0 * float(light.radius), 1e-3)
    if not len(centers):
        return floor
    gaps = np.linalg.norm(centers[:, :3].astype(np.float64) - np.asarray(light.position, np.float64), axis=1)
    return float(max((gaps - centers[:, 3]).min(), floor))


class PCSSPass(ShadowMapPass):
    """PCSS mask of the sphere ``light`` (``light`` and the parameters may change between runs)."""

    def __init__(
        self,
        ctx: moderngl.Context,
        gpu_scene: GpuScene,
        gbuffer: GBufferPass,
        light: Light,
        *,
        blocker_taps: int = 16,
        taps: int = 32,
        search_near: float | None = None,
        min_filter: float = 1.5,
        max_filter: float = 64.0,
        **map_options,
    ):
        blocker_taps = int(blocker_taps)
        if not 1 <= blocker_taps <= 256:
            raise ValueError(f"blocker_taps must be in [1, 256], got {blocker_taps}")
        self.pcss_program = self._pcss_vao = None
        super().__init__(ctx, gpu_scene, gbuffer, light, taps=taps, **map_options)
        self.blocker_taps = blocker_taps
        self.search_near = search_near
        self.min_filter = float(min_filter)
        self.max_filter = float(max_filter)
        try:
            self.pcss_program = load_program(ctx, "common/fullscreen.vert", "pcss/mask.frag",
                                             defines={"PCF_TAPS": self.taps, "BLOCKER_TAPS": blocker_taps})
            self._pcss_vao = ctx.vertex_array(self.pcss_program, [])
        except BaseException:
            self.release()
            raise

    def resolve_mask(self) -> None:
        """Write ``mask`` and ``visibility`` by PCSS from the cube (one full-screen triangle)."""
        ctx = self.ctx
        prog = self.pcss_program
        self.fbo.color_mask = ((True,) * 4,) * len(self._targets)
        self.fbo.use()
        ctx.enable_only(moderngl.NOTHING)
        self.cube.use(0)
        self.gbuffer.textures["position"].use(1)
        self.gbuffer.textures["normal"].use(2)
        near = default_search_near(self.scene, self.light) if self.search_near is None else float(self.search_near)
        values = {
            "u_cube": 0,
            "u_position": 1,
            "u_normal": 2,
            "u_light": tuple(float(x) for x in self.light.position),
            "u_radius": float(max(self.light.radius, 0.0)),
            "u_falloff": self.falloff,
            "u_resolution": float(self.resolution),
            "u_normal_offset": self.normal_offset,
            "u_constant_bias": self.constant_bias,
            "u_slope_bias": self.slope_bias,
            "u_max_slope": self.max_slope,
            "u_search_near": near,
            "u_min_filter": self.min_filter,
            "u_max_filter": max(self.max_filter, self.min_filter),
        }
        for name, value in values.items():
            if name in prog:
                prog[name].value = value
        self._pcss_vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        for obj in (self._pcss_vao, self.pcss_program):
            if obj is not None:
                obj.release()
        self._pcss_vao = self.pcss_program = None
        super().release()
