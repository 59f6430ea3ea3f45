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
- ``radiance`` and :attr:`GpuEnvironment.bright` (built on first use,
  :meth:`GpuEnvironment.radiance_cube`): what the importance-sampled
  environment specular reads (``lighting/ibl_importance.glsl``). The skybox
  is split (:func:`penumbra_core.ibl.split_bright`) at :data:`BRIGHT_TIERS`
  × its mean brightness into a low-dynamic-range remainder and two bright
  tiers, each the excess between two thresholds (tier 0 above 64×: a sun;
  tier 1 from 4× to 64×: windows). ``radiance``: cube RGBA16F, the
  remainder with its whole box-filtered mip chain (W² down to 1², each level
  the solid-angle-weighted 2 × 2 mean of the one above,
  :func:`penumbra_core.ibl.box_mip_chain`), trilinear. Each
  :class:`BrightTier`: the same chain of its excess (zero but at its texels;
  remainder + tiers = the skybox's chain) and the excess as a list, 2D
  RGBA32F (max(B, 1) × 2), column k texel k of the finest mip with at most
  :data:`MAX_BRIGHT_TEXELS` non-zero texels, row 0 the power-weighted
  centroid direction of its excess (xyz, unit) and its solid angle (w, sr),
  row 1 its mean excess radiance (rgb, linear), nearest;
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

from dataclasses import dataclass

import moderngl
import numpy as np

from penumbra_core.ibl import (box_mip_chain, brdf_lut_moments, diffuse_roughness_problem, face_directions,
                               mean_brightness, split_bright, texel_solid_angles)
from runtime.errors import PenumbraError
from runtime.scene import Environment
from runtime.shaderlib import load_compute

GL_TEXTURE_CUBE_MAP_SEAMLESS = 0x884F
#: The importance-sampled specular's bright texels: those above this × the skybox's mean brightness
#: (solid-angle-weighted, largest channel). High enough that only a sun-like source is split off
#: (the room probe's windows, ≈ 16× the mean, stay in the sampled remainder), so the list stays short.
#: The importance-sampled specular's bright tiers: the skybox's texels above each of these × its mean
#: brightness (solid-angle-weighted, largest channel), the excess over the next threshold down. Two
#: (the shader has two): one high enough for a sun alone, so that its list stays at mip 0 where the sun is
#: sharp, and one that takes what is still far above the rest of the sky (the room probe's windows, ≈ 16×
#: the mean) into a coarser list. (inf, inf) gives the plain sampler of before.
BRIGHT_TIERS = (64.0, 4.0)
#: The most texels a tier's list holds: it is coarsened a mip at a time until it fits; every list texel is
#: evaluated at every pixel whose lobe is wide enough (bright_list_weight), so this bounds the cost.
MAX_BRIGHT_TEXELS = 512


@dataclass
class BrightTier:
    """One bright tier of the skybox (module docstring): its excess radiance as a cube chain and as a list."""

    cube: moderngl.TextureCube  # RGBA16F, the excess and its box mip chain
    texels: moderngl.Texture  # RGBA32F (max(count, 1) × 2), the list
    count: int  # texels in the list
    width: int  # face size of the mip the list's texels are from
    threshold: float  # the brightness (largest channel) above which the skybox's texels went into it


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
        self.bright: list[BrightTier] = []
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
        """The ``radiance`` cube (the skybox's remainder + box mip chain), built on the first call with
        the bright tiers (:attr:`bright`, module docstring), then kept.

        The split and the chains are computed in float64 / float32 from the specular chain's mip 0
        (``environment.specular[0]``, (6, W, W, 4), W a power of two: the skybox, or its remainder when
        the bake extracted the sun as a directional light, bake/ibl/sun.py) and the cubes stored as
        float16; :attr:`radiance_levels` = log2(W) + 1.
        """
        if self.radiance is None:
            skybox = np.asarray(self.environment.specular[0], dtype=np.float32)
            rgb = skybox[..., :3]
            if rgb.shape[1] & (rgb.shape[1] - 1):
                raise PenumbraError(f"environment skybox: cube face size {rgb.shape[1]} is not a power of two "
                                    "(the importance-sampled specular needs a power-of-two cube)")
            mean = mean_brightness(rgb)
            remainder = rgb
            alpha = skybox[..., 3:]
            for ratio in BRIGHT_TIERS:
                # no cap on the texels split off: the list is bounded by coarsening it instead
                clamped, bright = split_bright(remainder, ratio * mean, rgb.size)
                self.bright.append(self._bright_tier(remainder - clamped, bright.threshold))
                remainder = clamped
            self.radiance = self._mip_cube(box_mip_chain(np.concatenate([remainder, alpha], axis=-1)), "radiance")
            self.radiance_levels = int(np.log2(rgb.shape[1])) + 1
        return self.radiance

    def _bright_tier(self, excess: np.ndarray, threshold: float) -> BrightTier:
        """One tier: ``excess`` (6, W, W, 3) as a cube chain and as a list of the texels of the finest
        level where at most :data:`MAX_BRIGHT_TEXELS` are non-zero (each at the power-weighted centroid
        of its excess, so the list's first moment is exact)."""
        n = excess.shape[1]
        cube = self._mip_cube(box_mip_chain(np.concatenate([excess, np.zeros(excess.shape[:-1] + (1,), np.float32)],
                                                           axis=-1)), "radiance (bright part)")
        omega = texel_solid_angles(n)[None, :, :, None]
        power = excess.astype(np.float64) * omega  # (6, W, W, 3) radiance × sr of each texel
        moment = power.max(axis=-1, keepdims=True) * face_directions(n)  # for the centroids
        factor = 1  # mip-0 texels per list texel, along each axis
        while True:
            m = n // factor

            def blocks(a):  # (6, n, n, C) → (6 m², C): sums over factor × factor blocks
                return a.reshape(6, m, factor, m, factor, a.shape[-1]).sum(axis=(2, 4)).reshape(-1, a.shape[-1])

            block_power, block_moment = blocks(power), blocks(moment)
            block_omega = blocks(np.broadcast_to(omega, (6, n, n, 1)))[:, 0]
            keep = np.flatnonzero(block_power.max(axis=1) > 0)
            if len(keep) <= MAX_BRIGHT_TEXELS or m == 1:  # six 1² faces: at most 6 texels
                break
            factor *= 2
        directions = block_moment[keep] / np.linalg.norm(block_moment[keep], axis=1, keepdims=True)
        count = max(len(keep), 1)  # a texture needs a texel; count = 0 keeps it unread
        data = np.zeros((2, count, 4), np.float32)
        data[0, :len(keep), :3] = directions
        data[0, :len(keep), 3] = block_omega[keep]
        data[1, :len(keep), :3] = block_power[keep] / block_omega[keep, None]
        texels = self.ctx.texture((count, 2), 4, data.tobytes(), dtype="f4")
        texels.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return BrightTier(cube, texels, len(keep), m, threshold)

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
        for tier in self.bright:
            tier.cube.release()
            tier.texels.release()
        self.bright = []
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
