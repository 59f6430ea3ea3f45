"""A scene's textured materials evaluated in numpy at surface points, as the G-buffer pass samples them.

Independent of the GL code: the maps come from the scene (runtime.scene.Scene, uint8 RGBA, top row first),
and what this module does is the OpenGL sampling rules the G-buffer relies on, written out
(shaders/gbuffer/gbuffer.frag, runtime/gpu_scene.py):

- the base-colour and emissive maps are decoded from sRGB to linear before filtering (the runtime decodes them
  at upload); the metallic-roughness map is linear (G roughness, B metallic, each times the material's factor);
  the normal map is tangent space, +Y up, (x, y, z) = 2 · texel − 1 about the interpolated normal and tangent;
- uploaded with image row 0 at v = 1; texel centres at (i + ½) / size;
- a mip chain by 2 × 2 box averages (what ``build_mipmaps`` gives a power-of-two map), trilinear
  (``LINEAR_MIPMAP_LINEAR``), isotropic: λ = log2 of the larger of the two screen axes' texel footprints, the
  footprint that of the pixel at the point (given by the caller, in uv per pixel along screen x and y);
- the material's wrap modes (``repeat``, ``mirrored_repeat``, ``clamp_to_edge``; repeat when not named).

Shapes: points and uvs are (N, 2) / (N, 3) float64; colours (N, 3) linear float64.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.images import srgb8_to_linear


@dataclass
class Surface:
    """What the G-buffer holds at N surface points: ``normal`` (N, 3) unit shading normal (with the normal map),
    ``base_color`` (N, 3) linear, ``metallic`` (N,), ``roughness`` (N,) perceptual."""

    normal: np.ndarray
    base_color: np.ndarray
    metallic: np.ndarray
    roughness: np.ndarray


def _wrap(coordinate: np.ndarray, size: int, mode: str) -> np.ndarray:
    """Integer texel indices (any) → indices in [0, size) under a GL wrap mode."""
    if mode == "repeat":
        return np.mod(coordinate, size)
    if mode == "clamp_to_edge":
        return np.clip(coordinate, 0, size - 1)
    if mode == "mirrored_repeat":
        period = np.mod(coordinate, 2 * size)
        return np.where(period < size, period, 2 * size - 1 - period)
    raise ValueError(f"wrap mode {mode!r}: expected repeat, mirrored_repeat or clamp_to_edge")


def bilinear(level: np.ndarray, uv: np.ndarray, wrap=("repeat", "repeat")) -> np.ndarray:
    """(N, C) float64: ``level`` (H, W, C) float, GL row order (row 0 at v = 0), bilinear between texel centres
    at uvs (N, 2) under ``wrap`` (s, t)."""
    h, w = level.shape[:2]
    x = np.asarray(uv[:, 0], np.float64) * w - 0.5
    y = np.asarray(uv[:, 1], np.float64) * h - 0.5
    i0, j0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = (x - i0)[:, None], (y - j0)[:, None]
    i1, j1 = _wrap(i0 + 1, w, wrap[0]), _wrap(j0 + 1, h, wrap[1])
    i0, j0 = _wrap(i0, w, wrap[0]), _wrap(j0, h, wrap[1])
    return ((1 - fx) * (1 - fy) * level[j0, i0] + fx * (1 - fy) * level[j0, i1]
            + (1 - fx) * fy * level[j1, i0] + fx * fy * level[j1, i1])


def mip_chain(image: np.ndarray, *, srgb: bool) -> list[np.ndarray]:
    """The map's levels in GL row order (row 0 at v = 0), float64 linear RGBA: level 0 the image (sRGB-decoded
    when ``srgb``, alpha linear), each level above the 2 × 2 mean of the one below (an odd size keeps its last
    row or column out, as GL's floor(size / 2))."""
    rows = np.asarray(image)[::-1]
    if srgb:
        level = np.concatenate([srgb8_to_linear(rows[..., :3]), rows[..., 3:] / 255.0], axis=2)
    else:
        level = rows.astype(np.float64) / 255.0
    levels = [level]
    while max(level.shape[:2]) > 1:
        h, w = max(level.shape[0] // 2, 1), max(level.shape[1] // 2, 1)
        rows_of = level[: 2 * h] if level.shape[0] > 1 else np.repeat(level, 2, axis=0)
        both = rows_of[:, : 2 * w] if level.shape[1] > 1 else np.repeat(rows_of, 2, axis=1)
        level = both.reshape(h, 2, w, 2, -1).mean(axis=(1, 3))
        levels.append(level)
    return levels


def trilinear(levels: list[np.ndarray], uv: np.ndarray, footprint: np.ndarray, wrap=("repeat", "repeat")) -> np.ndarray:
    """(N, C) float64: the chain sampled as ``LINEAR_MIPMAP_LINEAR`` at uvs (N, 2), ``footprint`` (N, 2, 2) the
    uv change per pixel along screen x ([:, 0]) and y ([:, 1]); λ = log2 max(|∂(u, v)/∂x|, |∂(u, v)/∂y|) in
    level-0 texels, clamped to the chain."""
    h, w = levels[0].shape[:2]
    texels = np.asarray(footprint, np.float64) * np.array([w, h], np.float64)
    rho = np.maximum(np.linalg.norm(texels[:, 0], axis=1), np.linalg.norm(texels[:, 1], axis=1))
    lod = np.clip(np.log2(np.maximum(rho, 1e-30)), 0.0, len(levels) - 1)
    lo = np.floor(lod).astype(np.int64)
    hi = np.minimum(lo + 1, len(levels) - 1)
    t = (lod - lo)[:, None]
    out = np.zeros((len(uv), levels[0].shape[2]))
    for k in np.unique(np.concatenate([lo, hi])):
        weight = np.where(lo == k, 1.0 - t[:, 0], 0.0) + np.where((hi == k) & (hi != lo), t[:, 0], 0.0)
        on = weight > 0
        if on.any():
            out[on] += weight[on, None] * bilinear(levels[k], uv[on], wrap)
    return out


class SurfaceTextures:
    """A scene's materials, maps included, at points on its triangles (the triangles of all ``scene.meshes`` in
    order, as :class:`tests.support.ssr_reference.Tracer` numbers them)."""

    SRGB_SLOTS = ("base_color_map", "emissive_map")

    def __init__(self, scene):
        self.scene = scene
        counts = [len(np.asarray(m.indices).reshape(-1, 3)) for m in scene.meshes]
        self.mesh_of = np.repeat(np.arange(len(scene.meshes)), counts)
        self.uvs = np.concatenate([np.asarray(m.uvs, np.float64) for m in scene.meshes]) if scene.meshes \
            else np.zeros((0, 2))
        tangents = [np.asarray(m.tangents, np.float64) if m.tangents is not None and len(m.tangents)
                    else np.tile([1.0, 0.0, 0.0, 1.0], (len(m.positions), 1)) for m in scene.meshes]
        self.tangents = np.concatenate(tangents) if tangents else np.zeros((0, 4))
        self._chains: dict[str, list[np.ndarray]] = {}
        self.materials = [scene.materials[m.material] for m in scene.meshes]  # per mesh
        self._has_map = np.array([bool(m.base_color_map or m.metallic_roughness_map or m.normal_map)
                                  for m in self.materials], bool)

    def _chain(self, key: str, slot: str) -> list[np.ndarray]:
        if key not in self._chains:
            self._chains[key] = mip_chain(self.scene.textures[key], srgb=slot in self.SRGB_SLOTS)
        return self._chains[key]

    def mapped(self, tri: np.ndarray) -> np.ndarray:
        """(N,) bool: the triangles ``tri`` (N,) whose material has a map that :meth:`surface` samples."""
        return self._has_map[self.mesh_of[tri]] if len(self.mesh_of) else np.zeros(len(tri), bool)

    def uv_at(self, faces: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """(N, 2) uvs at barycentrics (N, 3) of the triangles' vertex indices ``faces`` (N, 3)."""
        return np.einsum("nk,nkc->nc", bary, self.uvs[faces])

    def surface(self, tri: np.ndarray, faces: np.ndarray, bary: np.ndarray, normal: np.ndarray, back: np.ndarray,
                footprint: np.ndarray) -> Surface:
        """The :class:`Surface` at N points: ``tri`` (N,) their triangles, ``faces`` (N, 3) its vertex indices,
        ``bary`` (N, 3), ``normal`` (N, 3) the interpolated vertex normal (unit, as the mesh stores it), ``back``
        (N,) bool the points seen from behind (their normal negated after the normal map, as the G-buffer's
        two-sided flip), ``footprint`` (N, 2, 2) uv per pixel (:func:`trilinear`)."""
        n = len(tri)
        mesh = self.mesh_of[tri]
        base = np.zeros((n, 3))
        metallic, roughness = np.zeros(n), np.zeros(n)
        shading = np.array(normal, np.float64, copy=True)
        normal = np.asarray(normal, np.float64)
        uv = self.uv_at(faces, bary)
        for index in np.unique(mesh):
            at = mesh == index
            material = self.materials[index]
            base[at] = material.base_color[:3]
            metallic[at], roughness[at] = material.metallic, material.roughness
            if material.base_color_map:
                base[at] *= trilinear(self._chain(material.base_color_map, "base_color_map"), uv[at],
                                      footprint[at], material.wrap_of("base_color_map"))[:, :3]
            if material.metallic_roughness_map:
                mr = trilinear(self._chain(material.metallic_roughness_map, "metallic_roughness_map"), uv[at],
                               footprint[at], material.wrap_of("metallic_roughness_map"))
                roughness[at] *= mr[:, 1]
                metallic[at] *= mr[:, 2]
            if material.normal_map:
                shading[at] = self._mapped_normal(material, faces[at], bary[at], normal[at], uv[at], footprint[at])
        shading = np.where(np.asarray(back, bool)[:, None], -shading, shading)
        return Surface(shading, base, np.clip(metallic, 0.0, 1.0), np.clip(roughness, 0.0, 1.0))

    def _mapped_normal(self, material, faces, bary, normal, uv, footprint) -> np.ndarray:
        """The normal map about ``normal``: n = normalize(T m.x + B m.y + N m.z), T the interpolated tangent made
        orthogonal to N, B = N × T times the tangent's sign (gbuffer.frag)."""
        tangent = np.einsum("nk,nkc->nc", bary, self.tangents[faces][:, :, :3])
        sign = np.where(self.tangents[faces][:, 0, 3] < 0.0, -1.0, 1.0)
        t = tangent - normal * np.einsum("nc,nc->n", normal, tangent)[:, None]
        t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-30)
        b = np.cross(normal, t) * sign[:, None]
        m = trilinear(self._chain(material.normal_map, "normal_map"), uv, footprint,
                      material.wrap_of("normal_map"))[:, :3] * 2.0 - 1.0
        mapped = t * m[:, :1] + b * m[:, 1:2] + normal * m[:, 2:3]
        return mapped / np.maximum(np.linalg.norm(mapped, axis=1, keepdims=True), 1e-30)
