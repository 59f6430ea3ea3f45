"""G-buffer pass: rasterizes every render mesh once into depth-stencil + five targets.

Reads: scene render meshes, materials and textures (from a GpuScene).
Writes, all (W, H), declared in :data:`OUTPUTS` and exposed by name in
:attr:`GBufferPass.resources` (the frame's resource table takes them from there):

- ``depth_stencil``: GL_DEPTH24_STENCIL8 (:class:`runtime.gl.stencil.DepthStencil`),
  window depth of the infinite-far projection (1 = background), stencil 0;
  ``depth`` is a sampling view of it (float [0, 1]);
- ``position``: RGBA32F world xyz metres, alpha 1 covered / 0 background
  (background xyz = 0);
- ``normal``: RGBA16F world unit shading normal (normal-mapped), flipped to
  face the camera (meshes are drawn two-sided), alpha 1 covered;
- ``albedo``: RGBA16F linear base colour (maps decoded from sRGB);
- ``material``: RGBA8, r metallic, g perceptual roughness, b the occlusion of
  the image-based lighting (1 + strength × (occlusion map R − 1); 1 without a map);
- ``emission``: RGBA16F linear emitted radiance, ``emissive`` ×
  ``emissive_strength`` × the emissive map's texel (decoded from sRGB), clamped
  to the float16 maximum; 0 on the background.

Alpha (``Material.alpha_mode``): a ``MASK`` material's fragments whose coverage
(``base_alpha`` × the base colour map's alpha, level 0, bilinear) is below
``alpha_cutoff`` are discarded (the pixel shows what is behind, or background);
a ``BLEND`` material keeps a fragment where its coverage exceeds the 4×4 Bayer
threshold of its pixel ((k + 0.5) / 16), so over every aligned 4×4 block the
covered fraction is the coverage rounded to sixteenths: stochastic transparency
(docs/scene-format.md, "Alpha").

Instanced draws (``instanced=True``, the default): each shared render mesh of
the scene (``GpuScene.mesh_instances``) is drawn with one instanced draw per
material among its visible instances (program ``INSTANCED``: the model and normal
matrices per instance as per-instance attributes, common/instances.glsl), culled per
instance by the instance's world box; every other mesh as before. ``instanced=False``
draws the expanded world-space copies one by one. :attr:`draw_calls` counts the
draws of the last run.

GL state set by :meth:`run`: depth test LESS with depth writes, no culling, no
blending, stencil test and depth clamp off.
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime import culling
from runtime.camera import Camera, gl_bytes, view_depth
from runtime.gl import stencil
from runtime.gl.readback import read_texture
from runtime.gpu_scene import GpuScene, draw_instance_groups
from runtime.frame import Output, RenderPass, create_textures, read_output
from runtime.gl.uniforms import set_uniforms
from runtime.shaderlib import load_program
from penumbra_core.records import ALPHA_MODES

#: The colour targets, in attachment order.
TARGETS = (
    Output("position", 4, "f4", "world xyz (metres), alpha 1 covered / 0 background (xyz 0)"),
    Output("normal", 4, "f2", "world unit shading normal facing the camera, alpha 1 covered"),
    Output("albedo", 4, "f2", "linear base colour", channels=3),
    Output("material", 4, "f1", "metallic, perceptual roughness", channels=2),
    Output("emission", 4, "f2", "linear emitted radiance (emissive x strength x emissive map)", channels=3),
)
OUTPUTS = TARGETS + (
    Output("depth_stencil", 1, "depth24_stencil8", "depth-stencil buffer (window depth, 8-bit stencil)", aov=False),
    Output("depth", 1, "f4", "view-space depth in metres along the view axis; +inf where uncovered"),
)


class GBufferPass(RenderPass):
    name = "gbuffer"
    inputs = ()
    outputs = OUTPUTS

    #: Skip objects whose box lies wholly outside the view (runtime/culling.py box_in_view); False draws
    #: every object (the off switch the tests compare against). Set per pass instance.
    cull = True

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, size: tuple[int, int], *,
                 instanced: bool = True):
        self.ctx = ctx
        self.instanced = bool(instanced)
        self.instanced_program = None
        self._instanced_vaos = []
        self.draw_calls = 0  # draws the last run issued
        self.scene = gpu_scene
        self.size = (int(size[0]), int(size[1]))
        self.program = None
        self.fbo = None
        self.depth_stencil = None
        self._targets: dict[str, moderngl.Texture] = {}
        self._vaos = []
        self.culled = 0  # objects the last run skipped (outside the view)
        self._in_view: dict[int, bool] = {}  # id(GpuMesh) -> in view, this run
        self._listed: list | None = None
        try:
            self.program = load_program(ctx, "gbuffer/gbuffer.vert", "gbuffer/gbuffer.frag")
            self._targets = create_textures(ctx, TARGETS, self.size)
            self.depth_stencil = stencil.DepthStencil(ctx, self.size)
            self.fbo = stencil.framebuffer(ctx, list(self._targets.values()), self.depth_stencil)
            if self.instanced and gpu_scene.mesh_instances:
                self.instanced_program = load_program(ctx, "gbuffer/gbuffer.vert", "gbuffer/gbuffer.frag",
                                                      defines={"INSTANCED": 1})
            # the instances' copies stay off the GPU when they are drawn instanced
            self._vaos, self._instanced_vaos = gpu_scene.mesh_arrays(self.program, self.instanced_program)
        except BaseException:
            self.release()
            raise

    @property
    def _textures(self) -> dict[str, object]:
        return {**self._targets, "depth_stencil": self.depth_stencil, "depth": self.depth_stencil.depth_texture()}

    @property
    def textures(self) -> dict[str, object]:
        """name -> GL object: position, normal, albedo, material, emission, depth (sampling view of
        depth_stencil) and depth_stencil; the same mapping as :attr:`resources`."""
        return self.resources

    def read_aov(self, output: Output, camera) -> np.ndarray:
        if output.name == "depth":
            return view_depth(self.read("position"), camera)
        return read_output(self._targets[output.name], output)

    def run(self, camera: Camera) -> None:
        ctx = self.ctx
        if tuple(camera.size) != self.size:
            raise ValueError(f"camera size {camera.size} != G-buffer size {self.size}")
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        ctx.enable_only(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        self.fbo.color_mask = ((True,) * 4,) * len(self._targets)
        self.fbo.depth_mask = True
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        stencil.clear_stencil(self.fbo, 0)
        # The samplers are optional: a scene without any map lets the compiler keep them, but
        # their units are constant, so nothing is lost if one is ever dropped.
        self.culled = self.draw_calls = 0
        for program in (self.program, self.instanced_program):
            if program is None:
                continue
            # The samplers are optional: a scene without any map lets the compiler keep them, but
            # their units are constant, so nothing is lost if one is ever dropped.
            set_uniforms(program, {"u_view_proj": gl_bytes(camera.view_proj),
                                   "u_base_color_map": 0, "u_mr_map": 1, "u_normal_map": 2,
                                   "u_emissive_map": 3, "u_occlusion_map": 4},
                         optional=("u_base_color_map", "u_mr_map", "u_normal_map", "u_emissive_map",
                                   "u_occlusion_map"))
        if self.cull:  # every object's box against the view at once
            items = self._items()
            self._in_view = dict(zip(map(id, items), culling.boxes_in_view([m.bounds for m in items], camera)))
        for gmesh, vao in self._vaos:
            if gmesh.index_count == 0:
                continue
            if not self._visible(gmesh):
                continue
            self._set_material(self.program, gmesh.material)
            vao.render(moderngl.TRIANGLES, vertices=gmesh.index_count)
            self.draw_calls += 1
        if self._instanced_vaos:
            self.draw_calls += draw_instance_groups(self._instanced_vaos, moderngl.TRIANGLES, self._visible,
                                                    key=lambda gmesh: gmesh.material.name,
                                                    setup=lambda gmesh: self._material_values(gmesh.material))

    def _visible(self, gmesh) -> bool:
        """Whether a mesh (expanded, or an instance's copy) is drawn this run: in view, or culling off; a skipped one
        counts in :attr:`culled`."""
        if not self.cull or self._in_view[id(gmesh)]:
            return True
        self.culled += 1
        return False

    def _items(self) -> list:
        """Every GpuMesh the pass may draw: the expanded ones, then the instances' (listed once)."""
        if self._listed is None:
            self._listed = [m for m, _ in self._vaos] + [e for g, _ in self._instanced_vaos for e in g.expanded]
        return self._listed

    def _set_material(self, program, m) -> None:
        """The material uniforms of ``m`` on ``program`` (:meth:`_material_values`)."""
        set_uniforms(program, self._material_values(m))

    def _material_values(self, m) -> dict:
        """The material uniforms of ``m``; binds its maps to units 0-4."""
        values = {"u_base_color": tuple(float(c) for c in m.base_color),
                  "u_metallic": float(m.metallic), "u_roughness": float(m.roughness),
                  "u_alpha_mode": ALPHA_MODES.index(m.alpha_mode), "u_alpha_cutoff": float(m.alpha_cutoff),
                  "u_base_alpha": float(m.base_alpha),
                  "u_emission": m.emission_scale, "u_occlusion_strength": float(m.occlusion_strength)}
        for flag, key, unit in (
            ("u_has_base_color_map", m.base_color_map, 0),
            ("u_has_mr_map", m.metallic_roughness_map, 1),
            ("u_has_normal_map", m.normal_map, 2),
            ("u_has_emissive_map", m.emissive_map, 3),
            ("u_has_occlusion_map", m.occlusion_map, 4),
        ):
            tex = self.scene.textures.get(key) if key else None
            values[flag] = int(tex is not None)
            if tex is not None:
                tex.use(unit)
        return values

    def read(self, name: str) -> np.ndarray:
        """(H, W, C) numpy copy of a target, top row first (``depth``: (H, W) float32)."""
        if name == "depth":
            return stencil.read_depth(self.fbo)
        return read_texture(self._targets[name])

    def release(self) -> None:
        for _, vao in self._vaos + self._instanced_vaos:
            vao.release()
        self._vaos, self._instanced_vaos = [], []
        if self.instanced_program is not None:
            self.instanced_program.release()
            self.instanced_program = None
        stencil.release_framebuffer(self.ctx, self.fbo)
        self.fbo = None
        for tex in self._targets.values():
            tex.release()
        self._targets = {}
        if self.depth_stencil is not None:
            self.depth_stencil.release()
            self.depth_stencil = None
        if self.program is not None:
            self.program.release()
            self.program = None
