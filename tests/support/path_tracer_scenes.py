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
from bake.ibl import sun as sun_extraction
from penumbra_core.ibl import face_directions
from penumbra_core.render_settings import SSRSettings
from runtime.frame import Output, read_output
from runtime.renderer import Renderer
from runtime.scene import Environment, Light, Material, Scene, View
from tests.support import path_tracer as PT
from tests.support.pbr_env import sphere_mesh

SUN = np.array([0.45, 0.55, 0.70])
SUN /= np.linalg.norm(SUN)
NV_BANDS = ((0.0, 0.3), (0.3, 0.6), (0.6, 1.01))
SPHERE_RADIUS = 0.42  # metres, the grid's spheres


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


#: The outdoor probe's sun: where it is (toward it, unit) and its disc (half-angle, degrees, and radiance).
SKY_SUN = np.array([-0.35, 0.62, 0.70]) / np.linalg.norm([-0.35, 0.62, 0.70])
SKY_SUN_RADIUS = 0.8
SKY_SUN_RADIANCE = np.array([30000.0, 27000.0, 22000.0])


def sky_radiance(d: np.ndarray, sun: bool = True) -> np.ndarray:
    """(..., 3) radiance of an outdoor probe along unit directions (..., 3), +Y up: a blue sky brighter
    toward the horizon, a grey-green ground, and a sun disc of :data:`SKY_SUN_RADIUS` degrees whose
    irradiance (≈ 18) is about six times the sky's on an upward surface (≈ 3), as on a clear day.
    ``sun=False``: the sky alone."""
    y = d[..., 1]
    zenith, horizon = np.array([0.25, 0.45, 0.95]), np.array([0.85, 0.90, 1.0])
    up = np.clip(y, 0.0, 1.0)[..., None]
    sky = horizon + (zenith - horizon) * np.sqrt(up)
    ground = np.array([0.16, 0.17, 0.12]) * (1.0 + 0.3 * np.cos(5 * np.arctan2(d[..., 0], d[..., 2])))[..., None]
    out = np.where((y > 0)[..., None], sky, ground)
    if not sun:
        return out
    disc = (d @ SKY_SUN) > np.cos(np.radians(SKY_SUN_RADIUS))
    return np.where(disc[..., None], SKY_SUN_RADIANCE, out)


def room_cube(size: int, supersample: int = 4, sun: bool = True, radiance=None) -> np.ndarray:
    """(6, size, size, 3) float32: the probe box-filtered over each texel (supersample² directions);
    ``radiance``: another probe function like :func:`room_radiance` (e.g. :func:`sky_radiance`)."""
    fine = face_directions(size * supersample)
    rad = (radiance or room_radiance)(fine, sun).reshape(6, size, supersample, size, supersample, 3)
    return rad.mean(axis=(2, 4)).astype(np.float32)


def _rgba16(cube):
    return np.concatenate([cube, np.ones(cube.shape[:-1] + (1,))], axis=-1).astype(np.float16)


def bake_room(size: int = 64, settings: ibl.IBLSettings | None = None, lut: np.ndarray | None = None,
              sun: bool = True) -> Environment:
    """The probe through the IBL bake with ``settings`` (bake/steps.py: bake_environment, minus the file)."""
    return bake_cube(room_cube(size, sun=sun), settings, lut)


def bake_room_extracted(size: int = 64, settings: ibl.IBLSettings | None = None,
                        lut: np.ndarray | None = None, radiance=None) -> tuple[Environment, Light]:
    """The probe with its sun extracted (``[environment] sun = "extract"``, bake/ibl/sun.py): the IBL maps
    of the remainder (the skybox keeps the original, sun included) and the sun as a directional light
    (shadow "none": the spheres' visibility is 1). ``radiance``: another probe (:func:`sky_radiance`)."""
    cube = room_cube(size, radiance=radiance)
    found = sun_extraction.extract_sun(cube)
    assert found.sun is not None, found.problem
    s = found.sun
    light = Light("sun", type="directional", direction=tuple(float(c) for c in s.direction),
                  color=tuple(float(c) for c in s.color), intensity=float(s.intensity),
                  angular_radius=float(s.angular_radius), shadow="none")
    return bake_cube(found.remainder, settings, lut, skybox=cube), light


def bake_cube(cube: np.ndarray, settings: ibl.IBLSettings | None = None, lut: np.ndarray | None = None,
              skybox: np.ndarray | None = None) -> Environment:
    """A (6, n, n, 3) radiance cube through the IBL bake; ``skybox``: the background when it is not ``cube``
    (a sun extracted: the maps are the remainder's, specular mip 0 included)."""
    settings = settings or ibl.IBLSettings()
    mean = ibl.mean_brightness(cube)
    clamped, bright = ibl.split_bright(cube, settings.firefly_threshold * mean, settings.firefly_max_texels)
    mips = ibl.box_mip_chain(clamped)
    irradiance = ibl.irradiance_cube(mips, settings.irradiance_size, settings.irradiance_source, bright)
    diffuse = ibl.diffuse_cubes(mips, settings.diffuse_roughness, settings.irradiance_size,
                                settings.irradiance_source, bright, settings.lut_size, settings.lut_samples)
    levels = ibl.specular_levels(cube.shape[1], settings.smallest_mip)
    specular = ibl.prefilter_chain(cube, mips, levels, base_samples=settings.base_samples,
                                   max_samples=settings.max_samples, lod_offset=settings.lod_offset, bright=bright)
    mirror = _rgba16(cube)
    return Environment(skybox=mirror if skybox is None else _rgba16(skybox),
                       irradiance_sh=ibl.project_sh9(cube).astype(np.float32),
                       irradiance=_rgba16(irradiance),
                       specular=tuple(mirror if m == 0 else _rgba16(mip) for m, mip in enumerate(specular)),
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
    centres: np.ndarray | None = None  # (S, 3) float64 world metres: the sphere centres, in ``materials`` order
    radius: float = 0.42  # metres, every sphere's
    reflection: np.ndarray | None = None  # (P, 4) float32 the composite's reflection AOV (alpha: the SSR mask)
    env_specular: np.ndarray | None = None  # (P, 3) float64 the lighting's environment-specular term (in radiance)


def sphere_grid_scene(environment, metallic, roughness, base_color=(0.8, 0.8, 0.8), pixels_per_sphere=40,
                      lights=(), spacing: float = 1.0) -> tuple[Scene, tuple[int, int], list, list]:
    """The grid of :func:`sphere_grid_frame` as a scene: (scene with one view ``grid``, image size (W, H) in
    pixels, the path tracer's material per sphere (metallic and roughness rounded to the G-buffer's 8
    bits), the sphere centres (x, y, z) in metres, both in row-major grid order). ``base_color``: one
    linear RGB for every sphere, or one per row (per ``metallic`` entry)."""
    meshes, mats, pt_mats, centres = [], {}, [], []
    rows, cols = len(metallic), len(roughness)
    colours = np.broadcast_to(np.asarray(base_color, np.float64), (rows, 3))
    for i, m in enumerate(metallic):
        colour = tuple(float(c) for c in colours[i])
        for j, r in enumerate(roughness):
            name = f"m{i}r{j}"
            mats[name] = Material(name, base_color=colour, metallic=float(m), roughness=float(r))
            # the G-buffer stores metallic and roughness in 8 bits: the reference shades what the runtime shades
            pt_mats.append(PT.Material(colour, round(float(m) * 255) / 255, round(float(r) * 255) / 255))
            centre = ((j - (cols - 1) / 2) * spacing, ((rows - 1) / 2 - i) * spacing, 0.0)
            centres.append(centre)
            meshes.append(sphere_mesh(name, centre, SPHERE_RADIUS, name, subdivisions=5))
    distance = 12.0 * spacing
    fov = float(np.degrees(2 * np.arctan((rows * spacing / 2) / distance)))
    size = (int(round(cols * spacing * pixels_per_sphere)), int(round(rows * spacing * pixels_per_sphere)))
    view = View("grid", (0.0, 0.0, distance), (0.0, 0.0, 0.0), fov=fov)
    scene = Scene("grid", meshes=meshes, materials=mats, lights=list(lights), views=[view], environment=environment)
    return scene, size, pt_mats, centres


def sphere_grid_frame(ctx, environment, metallic, roughness, base_color=(0.8, 0.8, 0.8), pixels_per_sphere=40,
                      lights=(), ambient=(0.0, 0.0, 0.0), stride: int = 1, ibl_specular=None,
                      ssr: bool | SSRSettings = False, spacing: float = 1.0) -> Frame:
    """Render the grid (rows ``metallic``, columns ``roughness``, radius 0.42, ``spacing`` metres apart;
    ``base_color`` one for all or one per row, :func:`sphere_grid_scene`);
    ``ibl_specular``: a :class:`~penumbra_core.render_settings.IBLSpecularSettings` (None: the split sum).

    ``ssr``: False (default) renders with SSR off and ``radiance`` is the lighting pass's ``lit``;
    True (``SSRSettings()``) or an :class:`SSRSettings` renders with it through the Renderer and
    ``radiance`` is the composite's ``beauty`` (lit − env_specular + (F0·A + B) × reflection: the
    spheres reflect their neighbours). The frame keeps ``pixels_per_sphere`` pixels per metre of
    spacing 1 (size (cols, rows) × spacing × pixels_per_sphere), so a wider spacing makes a larger
    image with spheres of the same size in pixels."""
    scene, size, pt_mats, centres = sphere_grid_scene(environment, metallic, roughness, base_color, pixels_per_sphere,
                                                      lights, spacing)
    ssr_settings = ssr if isinstance(ssr, SSRSettings) else SSRSettings() if ssr else SSRSettings(enabled=False)
    renderer = Renderer(ctx, scene, size, ssr=ssr_settings, ambient=ambient, bloom=0.0,
                        ibl_specular=ibl_specular)
    try:
        camera = renderer.camera()
        renderer.render(camera)
        aov = {k: renderer.aov(k) for k in ("lit", "beauty", "position", "normal", "env_specular")}
        # the AOV drops the alpha (the SSR mask): read the composite's texture itself
        reflection_rgba = read_output(renderer.pass_named("composite").resources["reflection"], Output("rgba", 4, "f4"))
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
    sphere = np.argmin(np.linalg.norm(position[:, None] - np.array(centres)[None], axis=2), axis=1)
    # ``lit``: the lighting pass's own output (with SSR off the composite's beauty equals it while the
    # lighting looks the cube up along the mirror direction, as the composite does); with SSR the beauty
    beauty = aov["beauty"][..., :3].astype(np.float64)[covered]
    radiance = beauty.copy() if ssr_settings.enabled else aov["lit"][..., :3].astype(np.float64)[covered]
    return Frame(radiance, position, n, v, sphere, pt_mats, aov["lit"][..., :3], beauty,
                 np.array(centres, np.float64), SPHERE_RADIUS, reflection_rgba[covered],
                 aov["env_specular"][..., :3].astype(np.float64)[covered])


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


def first_sphere_hit(origins: np.ndarray, dirs: np.ndarray, centres: np.ndarray, radius: float,
                     exclude: int) -> tuple[np.ndarray, np.ndarray]:
    """The first sphere (other than ``exclude``) each ray meets: analytic ray-sphere tests.

    origins (P, 3), dirs (P, K, 3) unit, world metres; centres (S, 3), one ``radius``.
    Returns (index (P, K) int64, −1 where no sphere is hit; t (P, K) float64 metres, inf there).
    """
    best_t = np.full(dirs.shape[:2], np.inf)
    best = np.full(dirs.shape[:2], -1, np.int64)
    for j, centre in enumerate(centres):
        if j == exclude:
            continue
        oc = origins - centre  # (P, 3)
        b = np.einsum("pkc,pc->pk", dirs, oc)
        c = np.einsum("pc,pc->p", oc, oc)[:, None] - radius * radius
        disc = b * b - c
        with np.errstate(invalid="ignore"):
            t = -b - np.sqrt(disc)
        hit = (disc > 0) & (t > 1e-6) & (t < best_t)
        best_t = np.where(hit, t, best_t)
        best = np.where(hit, j, best)
    return best, best_t


def neighbour_aware_reference(frame: Frame, env: PT.Environment, samples: int, neighbour_samples: int = 64,
                              model: str = "v2") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sphere grid's reference when the spheres see each other (what SSR adds), depth 3.

    As :func:`reference` (the same estimator, samples and seeds: :func:`PT.render_environment`),
    except that a sample direction from a pixel that meets another sphere of the grid
    (:func:`first_sphere_hit`, the spheres ``frame.centres``, ``frame.radius``) takes that
    sphere's own outgoing radiance at the hit point toward the pixel instead of the environment:
    the same environment integral with ``neighbour_samples`` samples (its own inter-reflections
    ignored: a path of at most three segments). Directions that meet no sphere see the
    environment as in :func:`reference`, so a pixel none of whose samples meet a neighbour gets
    :func:`reference`'s value bit for bit. Point lights are not included.

    Returns (reference (P, 3) linear radiance, standard error (P, 3) — of the pixel's own estimator,
    the neighbours' noise not counted —, neighbour_hits (P,) int64: how many of the pixel's
    2 × ``samples`` directions above its horizon met a neighbour; the others leave the pixel's
    value as :func:`reference` has it).
    """
    if frame.centres is None:
        raise ValueError("the frame has no sphere centres (build it with sphere_grid_frame)")
    ref = np.zeros_like(frame.radiance)
    err = np.zeros_like(frame.radiance)
    hits = np.zeros(len(frame.radiance), np.int64)
    for k, mat in enumerate(frame.materials):
        sel = np.flatnonzero(frame.sphere == k)
        points, normals = frame.position[sel], frame.n[sel]

        def incoming(pixels, dirs, radiance, points=points, normals=normals, k=k):
            dirs = dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
            which, t = first_sphere_hit(points[pixels], dirs, frame.centres, frame.radius, exclude=k)
            above = np.einsum("pkc,pc->pk", dirs, normals[pixels]) > 0  # below: the BRDF is 0, nothing changes
            np.add.at(hits, sel[pixels], ((which >= 0) & above).sum(axis=1))
            out = radiance.copy()
            x = points[pixels][:, None, :] + dirs * np.where(which >= 0, t, 0.0)[..., None]  # the hits
            for j in np.unique(which[which >= 0]):
                on = which == j
                normal = (x[on] - frame.centres[j]) / frame.radius
                normal /= np.linalg.norm(normal, axis=1, keepdims=True)
                out[on], _ = PT.render_environment(env, frame.materials[j], normal, -dirs[on], neighbour_samples,
                                                   model, seed=1000 + j)
            return out

        ref[sel], err[sel] = PT.render_environment(env, mat, frame.n[sel], frame.v[sel], samples, model, seed=k,
                                                   incoming=incoming)
    return ref, err, hits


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
