"""The bake steps: each turns one manifest entry into a :class:`StepResult`.

A step reads its source file through the thin I/O modules (``meshio``,
``images``) and otherwise calls pure array functions. Its ``VERSION`` is part
of its cache key: bump it whenever the step's output bytes would change.
Stage times are accumulated into the optional ``timings`` dict (seconds).
"""

from __future__ import annotations

import time
from contextlib import contextmanager

import numpy as np

from bake import adjacency, ibl, lod, mesh, meshio, images, render_mesh
from bake.cache import StepResult
from bake.manifest import EnvironmentSpec, ObjectSpec

RENDER_MESH_VERSION = 2  # 2: vertices split at creases so flat faces keep their exact normal
CASTER_VERSION = 2  # 2: Hausdorff distances from the float64 query (bake/lod_distance.py), not MeshLab's float32
TEXTURE_VERSION = 2  # 2: colour of non-opaque texels kept as stored (no premultiplication)
ENVIRONMENT_VERSION = 5  # 2: specular prefilter compiled (numba), float64 per texel: last-bit changes;
#                           3: diffuse irradiance cubes per roughness node; 4: sun extraction (record "sun");
#                           5: the sun's region grows through its fading edge
BRDF_LUT_VERSION = 1


@contextmanager
def _stage(timings: dict | None, name: str):
    start = time.perf_counter()
    try:
        yield
    finally:
        if timings is not None:
            timings[name] = timings.get(name, 0.0) + time.perf_counter() - start


def object_matrix(obj: ObjectSpec) -> np.ndarray:
    """(4, 4) float64 object-to-world matrix: an imported object's ``matrix`` (row-major), else T · R · S."""
    if obj.matrix is not None:  # an imported object (glTF node): its world matrix as given
        return np.asarray(obj.matrix, dtype=np.float64).reshape(4, 4)
    return render_mesh.object_to_world(obj.position, obj.rotation, obj.scale)


def _load(obj: ObjectSpec, label: str, timings) -> meshio.SourceMesh:
    with _stage(timings, "load"):
        source = meshio.load_object_mesh(obj, label)
        mesh.check_finite(source.positions, label)
    return source


def bake_render_mesh(obj: ObjectSpec, label: str, timings: dict | None = None) -> StepResult:
    """World-space render arrays of one object (see :func:`render_mesh.build_render_mesh`)."""
    source = _load(obj, label, timings)
    with _stage(timings, "render_mesh"):
        arrays = render_mesh.build_render_mesh(source.positions, source.faces, source.uvs, object_matrix(obj))
    record = {"vertices": len(arrays["positions"]), "triangles": len(arrays["indices"])}
    return StepResult(arrays=arrays, record=record)


def bake_caster(obj: ObjectSpec, label: str, timings: dict | None = None, progress=None) -> StepResult:
    """Welded full and reduced-LOD casters with adjacency, their reports and the Hausdorff distance.

    Arrays: ``full_positions`` (V,3) float32 world, ``full_adjacency`` (T,6) uint32,
    ``positions`` and ``adjacency`` for the LOD; record: reports, LOD target,
    Hausdorff distances (metres), the shadow center.
    """
    source = _load(obj, label, timings)
    matrix = object_matrix(obj)
    with _stage(timings, "weld"):
        world = render_mesh.transform_points(matrix, source.positions)
        faces = render_mesh.orient_faces(matrix, source.faces)
        # float32 first: the GPU sees float32, and welding what it sees keeps the adjacency exact.
        welded, welded_faces = mesh.weld_by_position(world.astype(np.float32), faces)
        full_faces, full_report = mesh.clean_triangles(welded_faces, welded)
    with _stage(timings, "adjacency"):
        full_adjacency = adjacency.build_adjacency(full_faces)
        adjacency.validate_adjacency(full_adjacency, len(welded))

    spec = obj.caster
    with _stage(timings, "lod"):
        lod_positions, lod_faces = lod.simplify(welded, full_faces, fraction=spec.lod_fraction,
                                                triangles=spec.lod_triangles, progress=progress)
        lod_positions = lod_positions.astype(np.float32)
        lod_faces, lod_report = mesh.clean_triangles(lod_faces, lod_positions)
    with _stage(timings, "adjacency"):
        lod_adjacency = adjacency.build_adjacency(lod_faces)
        adjacency.validate_adjacency(lod_adjacency, len(lod_positions))
    with _stage(timings, "hausdorff"):
        distance = lod.hausdorff(welded, full_faces, lod_positions, lod_faces)

    if spec.center is None:
        center = (welded.min(axis=0).astype(np.float64) + welded.max(axis=0)) * 0.5
        center_mode = "auto"
    else:
        center = np.asarray(spec.center, dtype=np.float64)
        center_mode = "manual"
    record = {
        "full": full_report.as_dict(),
        "lod": lod_report.as_dict(),
        "lod_target": {"fraction": spec.lod_fraction, "triangles": spec.lod_triangles},
        "hausdorff": {**distance.as_dict(),
                      "relative": distance.symmetric / distance.diagonal if distance.diagonal > 0 else 0.0},
        "center": [float(c) for c in center.astype(np.float32)],
        "center_mode": center_mode,
    }
    arrays = {
        "full_positions": welded.astype(np.float32),
        "full_adjacency": full_adjacency,
        "positions": lod_positions,
        "adjacency": lod_adjacency,
    }
    return StepResult(arrays=arrays, record=record)


def bake_texture(path, label: str, timings: dict | None = None) -> StepResult:
    """One texture as (H, W, 4) uint8."""
    with _stage(timings, "textures"):
        pixels = images.read_texture(path, label)
    return StepResult(arrays={"pixels": pixels}, record={"width": pixels.shape[1], "height": pixels.shape[0]})


FLOAT16_MAX = float(np.finfo(np.float16).max)


def _rgba16(cube: np.ndarray) -> np.ndarray:
    """(6, n, n, 3) float radiance → (6, n, n, 4) float16 with alpha 1 (values above the float16 maximum clamp to it)."""
    rgba = np.concatenate([np.minimum(cube, FLOAT16_MAX), np.ones(cube.shape[:-1] + (1,), cube.dtype)], axis=-1)
    return rgba.astype(np.float16)


def studio_key() -> dict:
    """What the environment step's cache key holds for the studio (``map = "studio"``) instead of a digest."""
    return {"version": ibl.STUDIO_VERSION, "height": ibl.STUDIO_HEIGHT}


def ibl_settings(spec: EnvironmentSpec) -> ibl.IBLSettings:
    """The IBL settings a manifest's ``[environment]`` asks for (the rest are the defaults)."""
    if spec.sun is None:
        return ibl.IBLSettings(firefly_threshold=spec.firefly_threshold)
    return ibl.IBLSettings(firefly_threshold=spec.firefly_threshold, sun="extract",
                           sun_max_radius=spec.sun.max_radius)


def bake_environment(spec: EnvironmentSpec, label: str, settings: ibl.IBLSettings, timings: dict | None = None,
                     progress=None) -> StepResult:
    """The environment's IBL maps (docs/ibl.md).

    Arrays: ``skybox`` (6, N, N, 4) float16 linear radiance; ``irradiance_sh`` (9, 3)
    float32 radiance SH L_lm; ``irradiance`` (6, M, M, 4) float16 E/π; ``diffuse/<k>`` (6, M, M, 4)
    float16 the environment through the diffuse kernel of roughness node k (bake/ibl/diffuse.py);
    ``specular/<m>`` (6, N>>m, N>>m, 4) float16 at roughness m/(levels − 1), mip 0 a copy of
    the skybox. ``progress(message)`` hears about each specular mip.

    With ``settings.sun == "extract"`` the sun is found and taken out first (bake/ibl/sun.py): the
    record's ``sun`` holds it (direction, angular radius, colour, intensity; the pipeline makes it a
    directional light) and every map but the skybox is the remainder's (specular mip 0 too, so a
    mirror does not see the sun twice); no sun found: ``sun`` is None and ``warnings`` says why.
    """
    say = progress or (lambda message: None)
    size = spec.cube_size
    warnings = []
    sun = None
    with _stage(timings, "ibl_cube"):
        pixels = ibl.studio_equirect() if spec.is_studio else images.read_environment(spec.map, label)
        layout = ibl.environment_layout(pixels.shape[1], pixels.shape[0])
        original = cube = ibl.environment_to_cube(pixels, size)
    if settings.sun == "extract":
        with _stage(timings, "ibl_sun"):
            found = ibl.extract_sun(original, settings.sun_max_radius)
        sun, cube = found.sun, found.remainder
        if sun is None:
            warnings.append(f"{label}: sun = \"extract\": {found.problem}; no sun light, the maps keep all of it")
        else:
            say(f"sun: direction {np.round(sun.direction, 4).tolist()}, angular radius {sun.angular_radius:.2f}°, "
                f"intensity {sun.intensity:.4g}, {sun.texels} texels")
    with _stage(timings, "ibl_cube"):
        mean = ibl.mean_brightness(cube)
        if settings.firefly_threshold > 0:
            clamped, bright = ibl.split_bright(cube, settings.firefly_threshold * mean, settings.firefly_max_texels)
        else:
            clamped, bright = cube, None
        clamped_mips = ibl.box_mip_chain(clamped)
    say(f"environment: {pixels.shape[1]}×{pixels.shape[0]} {layout} → {size}² cube, "
        f"{0 if bright is None else bright.count} bright texels split off")
    with _stage(timings, "ibl_sh"):
        sh = ibl.project_sh9(cube).astype(np.float32)
    with _stage(timings, "ibl_irradiance"):
        irradiance = ibl.irradiance_cube(clamped_mips, settings.irradiance_size, settings.irradiance_source, bright)
    with _stage(timings, "ibl_diffuse"):
        diffuse = ibl.diffuse_cubes(clamped_mips, settings.diffuse_roughness, settings.irradiance_size,
                                    settings.irradiance_source, bright, settings.lut_size, settings.lut_samples)
    levels = ibl.specular_levels(size, settings.smallest_mip)
    with _stage(timings, "ibl_specular"):
        specular = ibl.prefilter_chain(cube, clamped_mips, levels, base_samples=settings.base_samples,
                                       max_samples=settings.max_samples, lod_offset=settings.lod_offset,
                                       bright=bright, progress=say)
    skybox = _rgba16(original)
    arrays = {"skybox": skybox, "irradiance_sh": sh, "irradiance": _rgba16(irradiance)}
    for k, diffuse_cube in enumerate(diffuse):
        arrays[f"diffuse/{k}"] = _rgba16(diffuse_cube)
    for m, mip in enumerate(specular):
        arrays[f"specular/{m}"] = (skybox if sun is None else _rgba16(cube)) if m == 0 else _rgba16(mip)
    record = {
        "summary": f"{pixels.shape[1]}×{pixels.shape[0]} {layout} → {size}² cube, {levels} specular mips, "
                   f"{settings.irradiance_size}² irradiance"
                   + ("" if sun is None else f", sun extracted ({sun.angular_radius:.2f}°, intensity {sun.intensity:.4g})"),
        "source": {"width": int(pixels.shape[1]), "height": int(pixels.shape[0]), "layout": layout},
        "cube_size": size,
        "levels": levels,
        "roughness": [float(r) for r in ibl.roughness_for_mip(np.arange(levels), levels)],
        "samples": [0] + [ibl.specular_sample_count(m, settings.base_samples, settings.max_samples)
                          for m in range(1, levels)],
        "irradiance_size": settings.irradiance_size,
        "diffuse_roughness": [float(r) for r in settings.diffuse_roughness],
        "mean_radiance": mean,
        "bright_texels": 0 if bright is None else bright.count,
        "bright_threshold": None if bright is None else bright.threshold,
        "float16_clamped_texels": int(np.count_nonzero((original > FLOAT16_MAX).any(axis=-1))),
        "settings": settings.as_dict(),
        "sun": None if sun is None else sun.record(),
        "warnings": warnings,
    }
    return StepResult(arrays=arrays, record=record)


def bake_brdf_lut(settings: ibl.IBLSettings, timings: dict | None = None) -> StepResult:
    """The split-sum BRDF LUT (S, S, 2) float32 (:func:`bake.ibl.brdf_lut`); independent of the environment."""
    with _stage(timings, "ibl_lut"):
        lut = ibl.brdf_lut(settings.lut_size, settings.lut_samples)
    return StepResult(arrays={"brdf_lut": lut},
                      record={"summary": f"{settings.lut_size}² split-sum LUT, {settings.lut_samples} samples",
                              "size": settings.lut_size, "samples": settings.lut_samples})
