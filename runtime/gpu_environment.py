"""An :class:`~runtime.scene.Environment` uploaded to GL textures (context passed in).

- ``skybox``: cube RGBA16F, one level, linear filtering (the background);
- ``irradiance``: cube RGBA16F, one level, linear filtering, holding E/π;
- ``diffuse``: K cubes like ``irradiance``, cube k the environment through the BRDF's
  diffuse kernel at roughness ``diffuse_roughness[k]`` (:mod:`bake.ibl.diffuse`); an
  environment without them gets the irradiance cube alone at roughness 0 (the cosine kernel
  for every roughness);
- ``specular``: cube RGBA16F with the whole prefiltered mip chain (mip m of
  size N >> m, perceptual roughness 1 − √(1 − m / (levels − 1)), see runtime/ibl.py),
  trilinear filtering, ``GL_TEXTURE_MAX_LEVEL`` = levels − 1;
- ``brdf_lut``: 2D RG32F (A, B), x = NdotV, y = perceptual roughness,
  texel centres at (j + 0.5)/S, row 0 at roughness 0, bilinear, clamped;
- ``radiance`` (built on first use, :meth:`GpuEnvironment.radiance_cube`): cube
  RGBA16F, the skybox radiance with its whole box-filtered mip chain (W² down
  to 1², each level the solid-angle-weighted 2 × 2 mean of the one above,
  :func:`penumbra_core.ibl.box_mip_chain`), trilinear: what the
  importance-sampled environment specular reads (``lighting/ibl_importance.glsl``);
- ``brdf_moments``: 2D RG32F 1 × S, row r the cosine-weighted means
  (A_avg, B_avg) of the LUT's row r (:func:`penumbra_core.ibl.brdf_lut_moments`),
  bilinear, clamped: the hemispherical albedos of the energy compensation.

Faces go up in GL order +X −X +Y −Y +Z −Z with the array's row 0 as the
face's t = 0 row, which is the layout of :func:`runtime.ibl.face_directions`.
moderngl writes only level 0 of a cube map, so the mips of ``specular`` (and ``radiance``) are
copied from a buffer by a small compute shader (``shaders/environment/upload_cube.comp``)
through ``imageStore``; the levels are allocated by ``build_mipmaps(0, levels − 1)``
first. Seamless cube filtering (``GL_TEXTURE_CUBE_MAP_SEAMLESS``) is enabled
by :meth:`GpuEnvironment.enable_seamless`, which the passes sampling these
cubes call before drawing (moderngl turns it on at context creation; the call
makes it explicit and survives anyone turning it off).
"""

from __future__ import annotations

import moderngl
import numpy as np

from penumbra_core.ibl import box_mip_chain, brdf_lut_moments, diffuse_roughness_problem
from runtime.errors import PenumbraError
from runtime.scene import Environment
from runtime.shaderlib import load_compute

GL_TEXTURE_CUBE_MAP_SEAMLESS = 0x884F


def _faces(array: np.ndarray, what: str, size: int | None = None) -> np.ndarray:
    a = np.asarray(array)
    if a.ndim != 4 or a.shape[0] != 6 or a.shape[1] != a.shape[2] or a.shape[3] != 4 or a.shape[1] < 1:
        raise PenumbraError(f"environment {what} must be (6, N, N, 4), got {a.shape}")
    if size is not None and a.shape[1] != size:
        raise PenumbraError(f"environment {what} must be (6, {size}, {size}, 4), got {a.shape}")
    if not np.issubdtype(a.dtype, np.floating):
        raise PenumbraError(f"environment {what} must be float16 or float32, got {a.dtype}")
    return np.ascontiguousarray(a, dtype=np.float16)


class GpuEnvironment:
    """GL copies of an environment's skybox, irradiance and specular cubes and BRDF LUT."""

    def __init__(self, ctx: moderngl.Context, environment: Environment):
        self.ctx = ctx
        self.environment = environment
        self.skybox = self.irradiance = self.specular = self.brdf_lut = self.brdf_moments = None
        self.radiance = None
        self.diffuse: list[moderngl.TextureCube] = []
        self.diffuse_roughness: tuple[float, ...] = ()
        self.levels = len(environment.specular)
        self.radiance_levels = 0
        try:
            self.skybox = self._single_level_cube(_faces(environment.skybox, "skybox"))
            self.irradiance = self._single_level_cube(_faces(environment.irradiance, "irradiance"))
            self._upload_diffuse(environment)
            self.specular = self._mip_cube(environment.specular)
            self.brdf_lut = lut_texture(ctx, environment.brdf_lut)
            self.brdf_moments = moments_texture(ctx, environment.brdf_lut)
        except BaseException:
            self.release()
            raise

    def _upload_diffuse(self, environment: Environment) -> None:
        roughness = tuple(float(r) for r in environment.diffuse_roughness)
        if len(roughness) != len(environment.diffuse):
            raise PenumbraError(f"environment has {len(environment.diffuse)} diffuse cubes but "
                                f"{len(roughness)} diffuse_roughness values")
        if not roughness:
            self.diffuse_roughness = (0.0,)
            return
        problem = diffuse_roughness_problem(roughness)
        if problem:
            raise PenumbraError(f"environment diffuse_roughness {problem}")
        size = self.irradiance.size[0]
        for k, cube in enumerate(environment.diffuse):
            self.diffuse.append(self._single_level_cube(_faces(cube, f"diffuse cube {k}", size)))
        self.diffuse_roughness = roughness

    @property
    def diffuse_cubes(self) -> list[moderngl.TextureCube]:
        """One cube per :attr:`diffuse_roughness` node (the irradiance cube when the environment has none)."""
        return self.diffuse or [self.irradiance]

    def radiance_cube(self) -> moderngl.TextureCube:
        """The ``radiance`` cube (skybox radiance + box mip chain), built on the first call, then kept.

        The chain is computed in float32 from the skybox (``environment.skybox``, (6, W, W, 4),
        W a power of two) and stored as float16; :attr:`radiance_levels` = log2(W) + 1.
        """
        if self.radiance is None:
            skybox = np.asarray(self.environment.skybox, dtype=np.float32)
            try:
                mips = box_mip_chain(skybox)
            except ValueError as exc:
                raise PenumbraError(f"environment skybox: {exc} (the importance-sampled specular needs "
                                    "a power-of-two cube)") from None
            self.radiance = self._mip_cube(mips, "radiance")
            self.radiance_levels = len(mips)
        return self.radiance

    def enable_seamless(self) -> None:
        self.ctx.enable_direct(GL_TEXTURE_CUBE_MAP_SEAMLESS)

    def _single_level_cube(self, faces: np.ndarray) -> moderngl.TextureCube:
        n = faces.shape[1]
        tex = self.ctx.texture_cube((n, n), 4, dtype="f2")
        for face in range(6):
            tex.write(face, faces[face].tobytes())
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        return tex

    def _mip_cube(self, mips, what: str = "specular") -> moderngl.TextureCube:
        if not mips:
            raise PenumbraError(f"environment {what} has no mips")
        base = _faces(mips[0], f"{what} mip 0").shape[1]
        if base >> (len(mips) - 1) < 1:
            raise PenumbraError(f"environment {what}: {len(mips)} mips do not fit a {base}² cube")
        levels = [_faces(mip, f"{what} mip {m}", base >> m) for m, mip in enumerate(mips)]
        tex = self.ctx.texture_cube((base, base), 4, dtype="f2")
        tex.build_mipmaps(0, len(levels) - 1)  # allocates levels 0 .. levels-1 and sets MAX_LEVEL
        program = load_compute(self.ctx, "environment/upload_cube.comp")
        try:
            for m, faces in enumerate(levels):
                n = faces.shape[1]
                buffer = self.ctx.buffer(faces.tobytes())
                try:
                    buffer.bind_to_storage_buffer(0)
                    tex.bind_to_image(0, read=False, write=True, level=m)
                    program["u_size"].value = n
                    program.run((n + 7) // 8, (n + 7) // 8, 6)
                    self.ctx.memory_barrier()
                finally:
                    buffer.release()
        finally:
            program.release()
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        return tex

    def release(self) -> None:
        for tex in self.diffuse:
            tex.release()
        self.diffuse = []
        for name in ("skybox", "irradiance", "specular", "radiance", "brdf_lut", "brdf_moments"):
            tex = getattr(self, name)
            if tex is not None:
                tex.release()
                setattr(self, name, None)


def _check_lut(lut) -> np.ndarray:
    lut = np.asarray(lut)
    if lut.ndim != 3 or lut.shape[2] != 2 or lut.shape[0] < 2 or lut.shape[1] < 2:
        raise PenumbraError(f"environment brdf_lut must be (S, S, 2), got {lut.shape}")
    return lut


def lut_texture(ctx: moderngl.Context, lut: np.ndarray) -> moderngl.Texture:
    """The split-sum LUT (S, S, 2) as an RG32F texture: row 0 (roughness 0) at t = 0, bilinear, clamped."""
    lut = _check_lut(lut)
    h, w = lut.shape[:2]
    tex = ctx.texture((w, h), 2, np.ascontiguousarray(lut, dtype=np.float32).tobytes(), dtype="f4")
    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = False
    return tex


def moments_texture(ctx: moderngl.Context, lut: np.ndarray) -> moderngl.Texture:
    """The LUT's per-roughness moments (A_avg, B_avg) as a 1 × S RG32F texture, bilinear, clamped."""
    moments = brdf_lut_moments(_check_lut(lut))
    tex = ctx.texture((1, len(moments)), 2, np.ascontiguousarray(moments, dtype=np.float32).tobytes(), dtype="f4")
    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = False
    return tex
