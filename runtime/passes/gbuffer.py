"""G-buffer pass: rasterizes every render mesh once into depth-stencil + four targets.

Reads: scene render meshes, materials and textures (from a GpuScene).
Writes, all (W, H) and exposed in :attr:`GBufferPass.textures`:

- ``depth_stencil``: GL_DEPTH24_STENCIL8 (:class:`runtime.gl.stencil.DepthStencil`),
  window depth of the infinite-far projection (1 = background), stencil 0;
  ``depth`` is a sampling view of it (float [0, 1]);
- ``position``: RGBA32F world xyz metres, alpha 1 covered / 0 background
  (background xyz = 0);
- ``normal``: RGBA16F world unit shading normal (normal-mapped), flipped to
  face the camera (meshes are drawn two-sided), alpha 1 covered;
- ``albedo``: RGBA16F linear base colour (maps decoded from sRGB);
- ``material``: RGBA8, r metallic, g perceptual roughness.

GL state set by :meth:`run`: depth test LESS with depth writes, no culling, no
blending, stencil test and depth clamp off.
"""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.camera import Camera, gl_bytes
from runtime.gl import stencil
from runtime.gl.readback import read_texture
from runtime.gpu_scene import GpuScene
from runtime.passes.targets import screen_targets
from runtime.shaderlib import load_program


class GBufferPass:
    reads = ("scene.meshes", "scene.materials", "scene.textures")
    writes = ("depth_stencil", "position", "normal", "albedo", "material")

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene, size: tuple[int, int]):
        self.ctx = ctx
        self.scene = gpu_scene
        self.size = (int(size[0]), int(size[1]))
        self.program = None
        self.fbo = None
        self.depth_stencil = None
        self._targets: dict[str, moderngl.Texture] = {}
        self._vaos = []
        try:
            self.program = load_program(ctx, "gbuffer/gbuffer.vert", "gbuffer/gbuffer.frag")
            self._targets = screen_targets(ctx, self.size, (
                ("position", 4, "f4"), ("normal", 4, "f2"), ("albedo", 4, "f2"), ("material", 4, "f1"),
            ))
            self.depth_stencil = stencil.DepthStencil(ctx, self.size)
            self.fbo = stencil.framebuffer(ctx, list(self._targets.values()), self.depth_stencil)
            self._vaos = gpu_scene.mesh_vaos(self.program)
        except BaseException:
            self.release()
            raise

    @property
    def textures(self) -> dict[str, moderngl.Texture]:
        """name -> texture: position, normal, albedo, material, depth (sampling view of depth_stencil)."""
        return {**self._targets, "depth": self.depth_stencil.depth_texture()}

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
        self.program["u_view_proj"].write(gl_bytes(camera.view_proj))
        units = {"u_base_color_map": 0, "u_mr_map": 1, "u_normal_map": 2}
        for name, unit in units.items():
            if name in self.program:
                self.program[name].value = unit
        for gmesh, vao in self._vaos:
            if gmesh.index_count == 0:
                continue
            m = gmesh.material
            self._set("u_base_color", tuple(float(c) for c in m.base_color))
            self._set("u_metallic", float(m.metallic))
            self._set("u_roughness", float(m.roughness))
            for flag, key, unit in (
                ("u_has_base_color_map", m.base_color_map, 0),
                ("u_has_mr_map", m.metallic_roughness_map, 1),
                ("u_has_normal_map", m.normal_map, 2),
            ):
                tex = self.scene.textures.get(key) if key else None
                self._set(flag, int(tex is not None))
                if tex is not None:
                    tex.use(unit)
            vao.render(moderngl.TRIANGLES, vertices=gmesh.index_count)

    def _set(self, name, value):
        if name in self.program:
            self.program[name].value = value

    def read(self, name: str) -> np.ndarray:
        """(H, W, C) numpy copy of a target, top row first (``depth``: (H, W) float32)."""
        if name == "depth":
            return stencil.read_depth(self.fbo)
        return read_texture(self._targets[name])

    def release(self) -> None:
        for _, vao in self._vaos:
            vao.release()
        self._vaos = []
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
