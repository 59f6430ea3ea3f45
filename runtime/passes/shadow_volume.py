"""Hard shadows of one point light: stencil shadow volumes, z-fail, then a full-screen mask.

Reads: the G-buffer's depth (depth test LESS, no depth writes) and its
``position`` target; the scene's casters (positions + adjacency).
Writes: the G-buffer's stencil (cleared at the start of every :meth:`run`,
left holding the counts afterwards) and, exposed in :attr:`textures`:

- ``mask`` RG16F (W, H): R = 1 in shadow else 0; G = strength in shadow
  (``falloff / (falloff + d)``, d = distance from the shaded point to the
  light in metres: darker near the light, paler far from it) else 0;
- ``visibility`` R32F (W, H): 1 - R (1 lit, 0 shadowed; background 1).

Volumes (shaders/shadow_volume/volume.geom has the derivation): every caster
is drawn once with GL_TRIANGLES_ADJACENCY; a geometry shader emits its caps
and silhouette quads, extruded to infinity (w = 0). Closed casters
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

import moderngl
import numpy as np

from runtime.camera import Camera, gl_bytes
from runtime.gl import stencil
from runtime.gpu_scene import GpuScene, caster_diagonal
from runtime.passes.gbuffer import GBufferPass
from runtime.passes.targets import SHADOW_TARGETS, ShadowOutputs, screen_targets
from runtime.scene import Light
from runtime.shaderlib import load_program

DEFAULT_FALLOFF = 10.0  # metres: strength 0.5 at this distance from the light
BIAS_FRACTION = 2e-3  # default bias as a fraction of the casters' bounding-box diagonal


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


def default_bias(gpu_scene: GpuScene) -> float:
    """BIAS_FRACTION x the diagonal (metres) of the bounding box of all caster vertices."""
    diagonal = caster_diagonal(gpu_scene.casters)
    return 1e-4 if diagonal is None else max(BIAS_FRACTION * diagonal, 1e-6)


class ShadowVolumePass(ShadowOutputs):
    """Shadow mask of ``light`` from the casters of ``gpu_scene`` (a sphere light: of its centre).

    ``light`` may be reassigned between runs (a moving light); the stencil is
    cleared by every run, so one pass instance serves one light per frame.
    """

    reads = ("gbuffer.depth", "gbuffer.position", "scene.casters")
    writes = ("gbuffer.stencil", "mask", "visibility")

    def __init__(
        self,
        ctx: moderngl.Context,
        gpu_scene: GpuScene,
        gbuffer: GBufferPass,
        light: Light,
        *,
        bias: float | None = None,
        falloff: float = DEFAULT_FALLOFF,
    ):
        self.ctx = ctx
        self.scene = gpu_scene
        self.gbuffer = gbuffer
        self.light = light
        self.bias = default_bias(gpu_scene) if bias is None else float(bias)
        self.falloff = float(falloff)
        self.size = gbuffer.size
        self.volume_program = self.mask_program = None
        self.fbo = self._mask_vao = None
        self._targets: dict[str, moderngl.Texture] = {}
        self._vaos = []
        self._enclosure: dict = {}
        try:
            self.volume_program = load_program(
                ctx, "shadow_volume/volume.vert", "shadow_volume/volume.frag", "shadow_volume/volume.geom"
            )
            self.mask_program = load_program(ctx, "common/fullscreen.vert", "shadow_volume/mask.frag")
            self._targets = screen_targets(ctx, self.size, SHADOW_TARGETS)
            # Colour targets + the G-buffer's depth-stencil: the volumes are drawn
            # with colour writes off, the mask with the stencil test on.
            self.fbo = stencil.framebuffer(ctx, list(self._targets.values()), gbuffer.depth_stencil)
            self._vaos = gpu_scene.caster_vaos(self.volume_program)
            self._mask_vao = ctx.vertex_array(self.mask_program, [])
        except BaseException:
            self.release()
            raise

    def run(self, camera: Camera) -> None:
        """Clear the stencil, count the volumes of every caster, resolve the mask."""
        self.check_size(camera)
        self.fbo.use()
        stencil.clear_stencil(self.fbo, 0)
        self.draw_volumes(camera)
        self.resolve_mask()

    def draw_volumes(self, camera: Camera) -> None:
        """Stencil += winding number of the volumes around each pixel's G-buffer point."""
        ctx = self.ctx
        light = tuple(float(x) for x in self.light.position)
        prog = self.volume_program
        prog["u_view_proj"].write(gl_bytes(camera.view_proj))
        prog["u_light"].value = light
        prog["u_bias"].value = self.bias
        self.fbo.color_mask = ((False,) * 4,) * len(self._targets)
        self.fbo.depth_mask = False
        self.fbo.use()  # moderngl applies the framebuffer's masks when binding it
        ctx.enable_only(moderngl.DEPTH_TEST)  # no culling: both faces count
        ctx.depth_func = "<"
        stencil.set_depth_clamp(True)
        stencil.zfail_two_sided()
        try:
            for gcaster, vao in self._vaos:
                if gcaster.index_count == 0:
                    continue
                prog["u_open"].value = 1 if self.uses_open_rule(gcaster) else 0
                vao.render(moderngl.TRIANGLES_ADJACENCY, vertices=gcaster.index_count)
        finally:
            stencil.set_stencil_test(False)
            stencil.set_depth_clamp(False)
            self.fbo.color_mask = ((True,) * 4,) * len(self._targets)
            self.fbo.depth_mask = True

    def uses_open_rule(self, gcaster) -> bool:
        """Open casters, and closed ones enclosing the light (the classic rule sees no
        light-facing triangle there and would cast nothing), use the open-caster rule."""
        if not gcaster.closed:
            return True
        key = (id(gcaster), tuple(float(x) for x in self.light.position))
        if key not in self._enclosure:
            c = gcaster.caster
            self._enclosure[key] = encloses(c.positions, c.triangles, key[1])
            if len(self._enclosure) > 4 * max(len(self._vaos), 1):  # a moving light: keep the cache small
                self._enclosure = {key: self._enclosure[key]}
        return self._enclosure[key]

    def resolve_mask(self) -> None:
        """Write ``mask`` and ``visibility`` from the stencil (test only; the stencil is kept)."""
        ctx = self.ctx
        prog = self.mask_program
        self.fbo.color_mask = ((True,) * 4,) * len(self._targets)
        self.fbo.depth_mask = False
        self.fbo.use()
        ctx.enable_only(moderngl.NOTHING)
        self.gbuffer.textures["position"].use(0)
        prog["u_position"].value = 0
        prog["u_light"].value = tuple(float(x) for x in self.light.position)
        prog["u_falloff"].value = self.falloff

        def draw(shadowed: int) -> None:
            prog["u_shadowed"].value = shadowed
            self._mask_vao.render(moderngl.TRIANGLES, vertices=3)

        try:
            stencil.draw_split_by_stencil(draw)
        finally:
            self.fbo.depth_mask = True

    def read_stencil(self) -> np.ndarray:
        """(H, W) uint8 stencil counts (top row first) as the last run left them."""
        return stencil.read_stencil(self.fbo)

    def release(self) -> None:
        for _, vao in self._vaos:
            vao.release()
        self._vaos = []
        stencil.release_framebuffer(self.ctx, self.fbo)
        for obj in (self._mask_vao, self.volume_program, self.mask_program):
            if obj is not None:
                obj.release()
        self._mask_vao = self.fbo = self.volume_program = self.mask_program = None
        for tex in self._targets.values():
            tex.release()
        self._targets = {}
