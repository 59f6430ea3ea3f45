"""Hard shadows of one point light: stencil shadow volumes, z-fail, then a full-screen mask.

Reads (``inputs``): the G-buffer's ``depth_stencil`` (depth test LESS, no
depth writes) and ``position``; the scene's casters (positions + adjacency).
Writes: the G-buffer's stencil (cleared at the start of every :meth:`run`,
left holding the counts afterwards) and the outputs of every shadow pass
(runtime/passes/shadows/base.py), ``mask:<light>`` and ``visibility:<light>``
(in :attr:`textures` as ``mask`` and ``visibility``):

- ``mask`` RG16F (W, H): R = 1 in shadow else 0; G = strength in shadow
  (``falloff / (falloff + d)``, d = distance from the shaded point to the
  light in metres: darker near the light, paler far from it) else 0;
- ``visibility`` R32F (W, H): 1 - R (1 lit, 0 shadowed; background 1).

Volumes (shaders/shadows/volume/volume.geom has the derivation): every caster
is drawn once with GL_TRIANGLES_ADJACENCY; a geometry shader emits its caps
and silhouette quads, extruded to infinity (w = 0) or, clamped (``clamp``, the
default: base.py ``ShadowPass.clamp_plane``), to the plane of the receivers' box
or the view (with ``clamp_to_range``, off by default: also the light's range box)
that its light rays leave through soonest,
where its far cap then lies (docs/hard-shadows.md, "Clamping"). Closed casters
(``Caster.closed``) use the classic rule: light-facing triangles give caps, a
side quad on each edge toward a non-light-facing neighbour; the stencil
counts entries into the caster along the ray from the point to the light.
Open casters use the rule "every triangle is an occluder oriented toward the
light": caps for all triangles; a side quad once on an open edge, twice (once
from each side) on an edge whose two triangles face differently, none
between equally facing triangles; the stencil counts the surfaces crossed
between the point and the light. In both, stencil != 0 means shadowed.
A closed caster that encloses the light has no light-facing triangle, so the
classic rule would cast nothing: it uses the open rule, which is valid for
any mesh (checked per caster and light position on the CPU with a ray-parity
test, only when the light is inside the caster's bounding box).

Instanced draws (``instanced=True``, the default; every shadow method the same way,
runtime/passes/shadows/base.py ``CasterArrays``): each shared caster
(``GpuScene.caster_instances``) is drawn with one instanced adjacency draw per
rule (closed / open) among its instances whose shadow reaches the view (culled
per instance by its world box); the vertex stage (``INSTANCED``) moves every
vertex to world space first, so the facing test and the extrusion are those of a
world-space caster. Instances never mirror (det > 0), so the winding holds.
``instanced=False`` draws the expanded world-space copies. :attr:`draw_calls`
counts the volume draws of the last run.

z-fail in one draw per caster with two-sided stencil: back faces INCR_WRAP
and front faces DECR_WRAP where the depth test fails; colour and depth
writes off; GL_DEPTH_CLAMP on, and the projection has an infinite far plane,
so far caps (depth exactly 1) are never clipped. Counting the faces behind
the point makes the result independent of where the camera is (inside a
volume, or with casters crossing the near plane: what the near plane clips is
in front of every G-buffer point and never counted).

``bias`` (metres): each volume starts that far behind its caster along the
light rays, which leaves the shadow's outline unchanged and stops a caster
from shadowing itself through depth-precision noise (self-shadow acne);
receivers closer than ``bias`` behind a caster are lit. The bias is applied
at the vertices, so for a point between them the ignored slab is only
roughly ``bias`` deep. Default: 2e-3 x the diagonal of the casters' bounding
box (smaller values bring back acne where light grazes a caster: measured
on random scenes with 5e-4).
"""

from __future__ import annotations

from collections.abc import Mapping

import moderngl
import numpy as np

from runtime.camera import Camera, gl_bytes
from runtime.gl import stencil
from runtime.gpu_scene import GpuScene
from runtime.passes.shadows.base import DEFAULT_FALLOFF, ShadowPass, diagonal_fraction
from runtime.scene import Light

BIAS_FRACTION = 2e-3  # default bias as a fraction of the casters' bounding-box diagonal
#: The vertex and fragment stages of the volume program (the penumbra wedges of soft.py share them).
VOLUME_VERTEX, VOLUME_FRAGMENT = "shadows/volume/volume.vert", "shadows/volume/volume.frag"
VOLUME_STAGES = (VOLUME_VERTEX, VOLUME_FRAGMENT, "shadows/volume/volume.geom")

def default_bias(gpu_scene: GpuScene) -> float:
    """BIAS_FRACTION x the diagonal (metres) of the bounding box of all caster vertices (>= 1e-6)."""
    return diagonal_fraction(gpu_scene, BIAS_FRACTION, 1e-4)


class ShadowVolumePass(ShadowPass):
    """Shadow mask of ``light`` from the casters of ``gpu_scene`` (a sphere light: of its centre).

    ``light`` may be reassigned between runs (a moving light); the stencil is
    cleared by every run, so one pass instance serves one light per frame.
    """

    method = "volume"
    inputs = ("depth_stencil", "position")
    light_types = ("point", "sphere", "spot", "directional")

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, resources: Mapping, light: Light, *,
                 bias: float | None = None, falloff: float = DEFAULT_FALLOFF, instanced: bool = True):
        super().__init__(ctx, gpu_scene, resources, light, instanced=instanced)
        self.bias = default_bias(gpu_scene) if bias is None else float(bias)
        self.falloff = float(falloff)
        gl = self.gl
        with gl.creating():
            self.casters = gl.caster_arrays(gpu_scene, VOLUME_STAGES, instanced=self.instanced)
            self._mask_vao = gl.fullscreen("shadows/volume/mask.frag")
            # Colour targets + the G-buffer's depth-stencil: the volumes are drawn
            # with colour writes off, the mask with the stencil test on.
            self.fbo = self.create_targets(self.input["depth_stencil"])

    def draw(self, camera: Camera) -> None:
        """Clear the stencil, count the volumes of every caster, resolve the mask."""
        self.fbo.use()
        stencil.clear_stencil(self.fbo, 0)
        self.draw_volumes(camera)
        self.resolve_mask()

    def draw_volumes(self, camera: Camera) -> None:
        """Stencil += winding number of the volumes around each pixel's G-buffer point."""
        self.casters.set_uniforms({"u_view_proj": gl_bytes(camera.view_proj), "u_light": self.light_homogeneous(),
                                   "u_bias": self.bias})
        with self.zfail_counting(self.fbo):
            self.prime_clamp(self.casters.boxes)
            self.draw_casters(self.casters, self.caster_uniforms)

    def resolve_mask(self) -> None:
        """Write ``mask`` and ``visibility`` from the stencil (test only; the stencil is kept)."""
        self.resolve(self.fbo, self._mask_vao, {"u_light": self.light_homogeneous(), "u_falloff": self.falloff,
                                                **self.range_uniforms()},
                     samplers={"u_position": self.input["position"]}, split_by_stencil="u_shadowed")

    def read_stencil(self) -> np.ndarray:
        """(H, W) uint8 stencil counts (top row first) as the last run left them."""
        return stencil.read_stencil(self.fbo)
