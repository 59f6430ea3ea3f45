"""Scenes and error metrics for holding the lighting against the Monte-Carlo reference.

- :func:`room_radiance`: a measured-style indoor HDR probe (analytic, so that it is
  reproducible): dim walls, a warm floor, a ceiling, two bright windows (radiance
  ≈ 40) and a small sun disc (≈ 3000 over ≈ 1.2°): nearly all of the light comes
  from 1 % of the sphere, as in a real interior light probe.
- :func:`bake_room`: that probe through the real IBL bake (bake.ibl: the firefly split,
  box mips, irradiance cube, GGX prefilter, BRDF LUT: what ``bake/steps.py`` runs).
- :func:`sphere_grid_frame`: a grid of spheres (rows metallic, columns roughness)
  rendered by the runtime with SSR off, and the G-buffer of each covered pixel;
- :func:`compare`: the reference (tests/support/path_tracer.py) at those pixels and the
  relative error per sphere and per N·V band.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bake import ibl
from penumbra_core.ibl import face_directions
from penumbra_core.render_settings import SSRSettings
from runtime.renderer import Renderer
from runtime.scene import Environment, Material, Scene, View
from tests.support import path_tracer as PT
from tests.support.pbr_env import sphere_mesh

SUN = np.array([0.45, 0.55, 0.70])
SUN /= np.linalg.norm(SUN)
NV_BANDS = ((0.0, 0.3), (0.3, 0.6), (0.6, 1.01))


def room_radiance(d: np.ndarray, sun: bool = True) -> np.ndarray:
    """(..., 3) radiance of the room probe along unit directions (..., 3); +Y up, the camera looks down −Z.
    ``sun=False``: the windows alone."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    wall = np.array([0.32, 0.30, 0.27]) * (0.75 + 0.25 * np.cos(3 * np.arctan2(x, z)))[..., None]
    floor = np.array([0.20, 0.12, 0.07])
    ceiling = np.array([0.55, 0.55, 0.58])
    up = np.clip(y * 3, -1, 1)[..., None]
    base = np.where(up > 0, wall * (1 - up) + ceiling * up, wall * (1 + up) - floor * up)
    out = base.copy()
    # two windows: axis-aligned rectangles in angle around the horizon, behind-left and right of the camera
    az = np.degrees(np.arctan2(x, z))
    el = np.degrees(np.arcsin(np.clip(y, -1, 1)))
    for centre, width, colour in ((40.0, 28.0, (38.0, 40.0, 44.0)), (-115.0, 22.0, (30.0, 33.0, 40.0))):
        inside = (np.abs(((az - centre + 180) % 360) - 180) < width / 2) & (el > 5) & (el < 45)
        out = np.where(inside[..., None], np.asarray(colour), out)
    if not sun:
        return out
    disc = (d @ SUN) > np.cos(np.radians(1.2))
    return np.where(disc[..., None], np.array([3200.0, 2900.0, 2500.0]), out)


def room_cube(size: int, supersample: int = 4, sun: bool = True) -> np.ndarray:
    """(6, size, size, 3) float32: the probe box-filtered over each texel (supersample² directions)."""
    fine = face_directions(size * supersample)
    rad = room_radiance(fine, sun).reshape(6, size, supersample, size, supersample, 3)
    return rad.mean(axis=(2, 4)).astype(np.float32)


def _rgba16(cube):
    return np.concatenate([cube, np.ones(cube.shape[:-1] + (1,))], axis=-1).astype(np.float16)


def bake_room(size: int = 64, settings: ibl.IBLSettings | None = None, lut: np.ndarray | None = None,
              sun: bool = True) -> Environment:
    """The probe through the IBL bake with ``settings`` (bake/steps.py: bake_environment, minus the file)."""
    settings = settings or ibl.IBLSettings()
    cube = room_cube(size, sun=sun)
    mean = ibl.mean_brightness(cube)
    clamped, bright = ibl.split_bright(cube, settings.firefly_threshold * mean, settings.firefly_max_texels)
    mips = ibl.box_mip_chain(clamped)
    irradiance = ibl.irradiance_cube(mips, settings.irradiance_size, settings.irradiance_source, bright)
    diffuse = ibl.diffuse_cubes(mips, settings.diffuse_roughness, settings.irradiance_size,
                                settings.irradiance_source, bright, settings.lut_size, settings.lut_samples)
    levels = ibl.specular_levels(size, settings.smallest_mip)
    specular = ibl.prefilter_chain(cube, mips, levels, base_samples=settings.base_samples,
                                   max_samples=settings.max_samples, lod_offset=settings.lod_offset, bright=bright)
    skybox = _rgba16(cube)
    return Environment(skybox=skybox, irradiance_sh=ibl.project_sh9(cube).astype(np.float32),
                       irradiance=_rgba16(irradiance),
                       specular=tuple(skybox if m == 0 else _rgba16(mip) for m, mip in enumerate(specular)),
                       brdf_lut=ibl.brdf_lut(settings.lut_size, settings.lut_samples) if lut is None else lut,
                       diffuse=tuple(_rgba16(cube) for cube in diffuse),
                       diffuse_roughness=tuple(settings.diffuse_roughness))


# ----------------------------------------------------------------------------- frames

@dataclass
class Frame:
    radiance: np.ndarray  # (P, 3) the runtime's lit at covered pixels
    position: np.ndarray
    n: np.ndarray
    v: np.ndarray
    sphere: np.ndarray  # (P,) index into materials
    materials: list  # PT.Material per sphere
    image: np.ndarray  # (H, W, 3) lit
    beauty: np.ndarray  # (P, 3) the composite's beauty at covered pixels


def sphere_grid_frame(ctx, environment, metallic, roughness, base_color=(0.8, 0.8, 0.8), pixels_per_sphere=40,
                      lights=(), ambient=(0.0, 0.0, 0.0), stride: int = 1, ibl_specular=None) -> Frame:
    """Render the grid (rows ``metallic``, columns ``roughness``, radius 0.42, spacing 1) with SSR off;
    ``ibl_specular``: a :class:`~penumbra_core.render_settings.IBLSpecularSettings` (None: the split sum)."""
    meshes, mats, pt_mats = [], {}, []
    rows, cols = len(metallic), len(roughness)
    for i, m in enumerate(metallic):
        for j, r in enumerate(roughness):
            name = f"m{i}r{j}"
            mats[name] = Material(name, base_color=tuple(base_color), metallic=float(m), roughness=float(r))
            # the G-buffer stores metallic and roughness in 8 bits: the reference shades what the runtime shades
            pt_mats.append(PT.Material(tuple(base_color), round(float(m) * 255) / 255, round(float(r) * 255) / 255))
            centre = ((j - (cols - 1) / 2), ((rows - 1) / 2 - i), 0.0)
            meshes.append(sphere_mesh(name, centre, 0.42, name, subdivisions=5))
    distance = 12.0
    fov = float(np.degrees(2 * np.arctan((rows / 2) / distance)))
    size = (int(cols * pixels_per_sphere), int(rows * pixels_per_sphere))
    view = View("grid", (0.0, 0.0, distance), (0.0, 0.0, 0.0), fov=fov)
    scene = Scene("grid", meshes=meshes, materials=mats, lights=list(lights), views=[view], environment=environment)
    renderer = Renderer(ctx, scene, size, ssr=SSRSettings(enabled=False), ambient=ambient, bloom=0.0,
                        ibl_specular=ibl_specular)
    try:
        camera = renderer.camera()
        renderer.render(camera)
        aov = {k: renderer.aov(k) for k in ("lit", "beauty", "position", "normal")}
    finally:
        renderer.release()
    covered = aov["position"][..., 3] > 0.5
    if stride > 1:
        keep = np.zeros_like(covered)
        keep[::stride, ::stride] = True
        covered &= keep
    position = aov["position"][..., :3].astype(np.float64)[covered]
    n = aov["normal"][..., :3].astype(np.float64)[covered]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    v = np.asarray(camera.eye, np.float64)[None] - position
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    centres = np.array([mesh.positions.astype(np.float64).mean(axis=0) for mesh in meshes])
    sphere = np.argmin(np.linalg.norm(position[:, None] - centres[None], axis=2), axis=1)
    # ``lit``: the lighting pass's own output (with SSR off the composite's beauty equals it while the
    # lighting looks the cube up along the mirror direction, as the composite does)
    return Frame(aov["lit"][..., :3].astype(np.float64)[covered], position, n, v, sphere, pt_mats,
                 aov["lit"][..., :3], aov["beauty"][..., :3].astype(np.float64)[covered])


# ----------------------------------------------------------------------------- comparison

@dataclass
class SphereError:
    material: PT.Material
    pixels: int
    mean: float  # mean relative error of luminance
    p95: float
    bias: float  # mean signed relative error (runtime/reference − 1)
    noise: float  # mean relative standard error of the reference
    bands: dict  # (lo, hi) -> mean relative error (nan when empty)
    band_pixels: dict


def reference(frame: Frame, env: PT.Environment | None, samples: int, model: str = "v2", lights=()) -> tuple:
    """(P, 3) reference radiance and its standard error at the frame's pixels."""
    ref = np.zeros_like(frame.radiance)
    err = np.zeros_like(frame.radiance)
    for k, mat in enumerate(frame.materials):
        sel = frame.sphere == k
        if env is not None:
            ref[sel], err[sel] = PT.render_environment(env, mat, frame.n[sel], frame.v[sel], samples, model, seed=k)
        for light in lights:
            ref[sel] += PT.render_point_light(mat, frame.n[sel], frame.v[sel], frame.position[sel], light.position,
                                              np.asarray(light.color) * light.intensity, model)
    return ref, err


def compare(frame: Frame, ref: np.ndarray, err: np.ndarray) -> list[SphereError]:
    y_rt = frame.radiance.mean(axis=1)
    y_ref = ref.mean(axis=1)
    y_err = err.mean(axis=1)
    floor = 1e-3 * max(float(np.percentile(y_ref, 99)), 1e-9)
    rel = (y_rt - y_ref) / np.maximum(y_ref, floor)
    nv = np.sum(frame.n * frame.v, axis=1)
    out = []
    for k, mat in enumerate(frame.materials):
        sel = frame.sphere == k
        a = np.abs(rel[sel])
        bands, counts = {}, {}
        for lo, hi in NV_BANDS:
            b = sel & (nv >= lo) & (nv < hi)
            bands[(lo, hi)] = float(np.abs(rel[b]).mean()) if b.any() else float("nan")
            counts[(lo, hi)] = int(b.sum())
        out.append(SphereError(mat, int(sel.sum()), float(a.mean()), float(np.percentile(a, 95)),
                               float(rel[sel].mean()), float((y_err[sel] / np.maximum(y_ref[sel], floor)).mean()),
                               bands, counts))
    return out


def table(rows: list[SphereError], title: str = "") -> str:
    head = ("| metallic | roughness | px | mean | p95 | bias | ref. noise | N·V<0.3 | 0.3–0.6 | ≥0.6 |\n"
            "|---|---|---|---|---|---|---|---|---|---|")
    lines = [title, head] if title else [head]
    for r in rows:
        b = list(r.bands.values())
        lines.append(f"| {r.material.metallic:.2f} | {r.material.roughness:.2f} | {r.pixels} | {100 * r.mean:.1f} % | "
                     f"{100 * r.p95:.1f} % | {100 * r.bias:+.1f} % | {100 * r.noise:.1f} % | "
                     + " | ".join("—" if np.isnan(x) else f"{100 * x:.1f} %" for x in b) + " |")
    return "\n".join(lines)
