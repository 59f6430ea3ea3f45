"""Soft shadows of one sphere light, the shadow-map baseline: percentage-closer soft shadows (PCSS).

Directional lights (the disc of ``angular_radius``) and spots use the planar maps of
runtime/passes/shadows/planar.py and shaders/shadows/pcss/planar_mask.frag (its header gives the
penumbra widths); what follows is the cube.

Fernando (2005) on the omnidirectional distance cube of
:class:`~runtime.passes.shadows.map.ShadowMapPass` (the same cube,
conventions, normal offset and slope-scaled bias: both are
:class:`~runtime.passes.shadows.map.DistanceMapPass`, and PCSS compiles only
its own resolve, shaders/shadows/pcss/mask.frag). Reads and writes as that
pass; ``mask`` R is the shadowed fraction of the filter taps
(0 lit ... 1 umbra), G the strength where R > 0, ``visibility`` = 1 - R.

Per G-buffer point at distance d from the light's centre, light radius r,
angles measured from the light's centre (one cube texel spans 2 / R rad at
a face centre):

1. blocker search: ``blocker_taps`` taps on a Vogel disk of angular radius
   r (d - d_n) / (d d_n), the cone from the point to the light at the
   nearest blocker distance allowed for, ``search_near`` = d_n (default:
   the smallest distance from the light to a caster's bounding sphere
   about its shadow center, at least 2 r; the centers are those of
   runtime/passes/shadows/soft.py, computed again only when the casters
   change);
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

from collections.abc import Mapping

import math

import moderngl
import numpy as np

from runtime.gpu_scene import GpuScene
from runtime.passes.shadows import planar
from runtime.passes.shadows.map import DistanceMapPass
from runtime.passes.shadows.soft import ShadowCenters
from runtime.scene import Light


def default_search_near(centers: np.ndarray, light: Light) -> float:
    """Metres: the nearest distance from the light's centre to a caster's bounding sphere (>= 2 r, >= 1 mm),
    from the (C, 4) shadow centers of :func:`~runtime.passes.shadows.soft.shadow_centers`."""
    floor = max(2.0 * float(light.radius), 1e-3)
    if not len(centers):
        return floor
    gaps = np.linalg.norm(centers[:, :3].astype(np.float64) - np.asarray(light.position, np.float64), axis=1)
    return float(max((gaps - centers[:, 3]).min(), floor))


def default_search_depth(centers: np.ndarray, depth_axis: np.ndarray) -> float:
    """Metres: the smallest light-view depth (dot(p, axis[:3]) + axis[3]) of a caster's bounding sphere,
    from the (C, 4) shadow centers; -inf when there are none (no blocker: every pixel is lit anyway)."""
    if not len(centers):
        return -np.inf
    c = centers.astype(np.float64)
    return float((c[:, :3] @ depth_axis[:3] + depth_axis[3] - c[:, 3]).min())


class PCSSPass(DistanceMapPass):
    """PCSS mask of ``light``: a sphere light (or a spot) on the cube or a spot's perspective map, a
    directional light's disc on its orthographic cascades (``light`` and the parameters may change
    between runs)."""

    method = "pcss"

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, resources: Mapping, light: Light, *,
                 blocker_taps: int = 16, taps: int = 32, search_near: float | None = None,
                 min_filter: float = 1.5, max_filter: float = 64.0, **map_options):
        blocker_taps = int(blocker_taps)
        if not 1 <= blocker_taps <= 256:
            raise ValueError(f"blocker_taps must be in [1, 256], got {blocker_taps}")
        super().__init__(ctx, gpu_scene, resources, light, taps=taps, **map_options)
        self.blocker_taps = blocker_taps
        self.search_near = search_near
        self.min_filter = float(min_filter)
        self.max_filter = float(max_filter)
        self.shadow_centers = ShadowCenters()
        defines = {"PCF_TAPS": self.taps, "BLOCKER_TAPS": blocker_taps}
        with self.gl.creating():
            if self.projection == planar.CUBE:
                self._mask_vao = self.gl.fullscreen("shadows/pcss/mask.frag", defines=defines)
            else:
                self._mask_vao = self.gl.fullscreen("shadows/pcss/planar_mask.frag",
                                                    defines={**defines, **self.planar_defines()})

    def filter_texels(self) -> float:
        """The widest blocker search or filter disk, texels (both are clamped to ``max_filter``)."""
        return max(self.max_filter, self.min_filter)

    def resolve_mask(self) -> None:
        """Write ``mask`` and ``visibility`` by PCSS from the map (one full-screen triangle)."""
        filters = {"u_min_filter": self.min_filter, "u_max_filter": max(self.max_filter, self.min_filter)}
        if self.search_near is None:
            self.shadow_centers.update(self.scene.casters)
        if self.projection == planar.ORTHOGRAPHIC:
            near = (default_search_depth(self.shadow_centers.centers, self.layout.depth_axis)
                    if self.search_near is None else float(self.search_near))
            size = math.tan(math.radians(max(float(self.light.angular_radius), 0.0)))
            self.resolve_planar(self._mask_vao, {"u_light_size": size, "u_search_near": max(near, -3.0e38),
                                                 **filters})
            return
        near = (default_search_near(self.shadow_centers.centers, self.light)
                if self.search_near is None else float(self.search_near))
        radius = float(max(self.light.radius, 0.0))
        if self.projection == planar.CUBE:
            self.resolve_cube(self._mask_vao, {"u_radius": radius, "u_search_near": near, **filters})
        else:
            self.resolve_planar(self._mask_vao, {"u_light_size": radius, "u_search_near": near, **filters})
