"""The bake pipeline: manifest → cached steps → one pack per scene.

This module owns files: it hashes inputs, looks steps up in the cache, runs
what is missing (optionally in parallel), assembles the pack and writes it
atomically. The algorithms live in the step functions and below.
"""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np

from bake import steps
from bake.cache import StepCache, StepResult, file_digest, step_key
from bake.manifest import STUDIO_MAP, SUN_LIGHT_NAME, Manifest, load_manifest
from bake.pack_writer import PackBuilder, write_pack_atomic
from bake.placed_bounds import PlacedBounds
from penumbra_core.errors import PenumbraError
from penumbra_core import schema
from penumbra_core.pack import PackError, open_pack
from penumbra_core.records import Light

#: Distributions whose versions shape the bytes of a pack; recorded in its metadata.
#: numba compiles the IBL kernels (bake/ibl/kernels.py): its version can move the prefilter's last bits.
#: DracoPy and meshoptimizer decode compressed glTF geometry (bake/gltf.py).
TOOL_DISTRIBUTIONS = ("penumbra", "numpy", "numba", "trimesh", "fast-simplification", "openimageio",
                      "DracoPy", "meshoptimizer")
PACK_LAYOUT_VERSION = 8  # bump when the assembly below changes the bytes it writes (2: scene.render;
#                          3: env/diffuse/<k> sections and the environment record's diffuse_roughness;
#                          4: the environment record's sun, and the sun light it makes;
#                          5: materials' wrap, from glTF samplers;
#                          6: materials' emission and occlusion, imported from glTF and MTL;
#                          7: instances: shared object-space mesh and caster sections, records' transform;
#                          8: instances' records hold only their own fields, their mesh's and caster's in scene.shared)


def tool_versions() -> dict[str, str]:
    """Installed versions of :data:`TOOL_DISTRIBUTIONS` (``"missing"`` when absent)."""
    versions = {}
    for name in TOOL_DISTRIBUTIONS:
        try:
            versions[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            versions[name] = "missing"
    return versions


class Progress:
    """Prints one line per step to a stream (stderr by default); silent when ``quiet``."""

    def __init__(self, total: int = 0, stream=None, quiet: bool = False):
        self.total = total
        self.done = 0
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet

    def step(self, message: str) -> None:
        self.done += 1
        self.say(f"[{self.done}/{self.total}] {message}")

    def say(self, message: str) -> None:
        if not self.quiet:
            print(message, file=self.stream, flush=True)


@dataclass(frozen=True)
class _Job:
    """One step to run: what it is called, its cache key and how to run it."""

    step: str  # cache folder: "render_mesh", "caster", "texture", "environment", "brdf_lut"
    label: str  # what progress and errors call it
    key: str
    function: object
    args: tuple
    reports_progress: bool = False  # the function takes progress=callable(message)


@dataclass
class BakeReport:
    pack: Path
    up_to_date: bool
    ran: list[str] = field(default_factory=list)  # labels of steps that ran
    cached: list[str] = field(default_factory=list)  # labels of steps taken from the cache
    timings: dict[str, float] = field(default_factory=dict)  # stage → seconds (steps that ran)
    step_seconds: dict[str, float] = field(default_factory=dict)  # step label → wall seconds
    seconds: float = 0.0
    warnings: list[str] = field(default_factory=list)  # one line each, also printed as "warning: ..."
    notes: list[str] = field(default_factory=list)  # the defaults added, one line each, printed as "info: ..."


def _object_label(manifest: Manifest, index: int, what: str) -> str:
    obj = manifest.objects[index]
    return f"{manifest.path}: objects[{index}].{what} ({manifest.relative(obj.mesh)})"


IDENTITY16 = tuple(float(v) for v in np.eye(4).reshape(-1))


def object_matrix(obj) -> np.ndarray:
    """(4, 4) float64 object-to-world matrix of a manifest object (its ``matrix``, or T · R · S)."""
    return steps.object_matrix(obj)


def _source_key(manifest: Manifest, digests: dict[str, str], obj) -> dict:
    """What a mesh step reads of an object's source: the file's digest, and the part of it with its inputs."""
    key = {"mesh": digests[manifest.relative(obj.mesh)]}
    if obj.part is not None:
        key.update(part=obj.part.key(), inputs=[digests[manifest.relative(p)] for p in obj.part.inputs])
    return key


def _source_keys(manifest: Manifest, digests: dict[str, str]) -> dict[str, dict]:
    """Object name → :func:`_source_key`, made once per distinct source (file and part)."""
    made: dict[tuple, dict] = {}  # (mesh path, part) → its key: objects of one source share the dict
    keys = {}
    for obj in manifest.objects:
        source = (obj.mesh, obj.part)
        if source not in made:
            made[source] = _source_key(manifest, digests, obj)
        keys[obj.name] = made[source]
    return keys


def _caster_settings(obj) -> dict:
    return {"lod": obj.caster.lod_fraction, "lod_triangles": obj.caster.lod_triangles}


@dataclass(frozen=True)
class _Instance:
    """How one object's mesh steps are shared (docs/bake.md, "Instances").

    ``mesh``: the render-mesh group (pack section prefix ``mesh/<mesh>``); ``caster``: the caster
    group (``caster/<caster>``, None: no caster); ``shared``: the steps run in object space and the
    object keeps its matrix (False: one object's world-space steps, as before instancing)."""

    mesh: str
    caster: str | None
    shared: bool


@dataclass(frozen=True)
class InstancePlan:
    """What the plan and the assembly read of a scene's instances, worked out once per bake.

    ``groups``: object name → :class:`_Instance` (:func:`instance_groups`); ``matrices``: object name →
    (4, 4) float64 object-to-world matrix (:func:`object_matrix`); ``sources``: object name →
    :func:`_source_key`."""

    groups: dict[str, _Instance]
    matrices: dict[str, np.ndarray]
    sources: dict[str, dict]


def plan_instances(manifest: Manifest, digests: dict[str, str], *, instances: bool = True) -> InstancePlan:
    """The :class:`InstancePlan` of ``manifest``; ``instances=False``: no object shares its steps."""
    matrices = {obj.name: object_matrix(obj) for obj in manifest.objects}
    sources = _source_keys(manifest, digests)
    return InstancePlan(groups=instance_groups(manifest, matrices, sources, instances=instances),
                        matrices=matrices, sources=sources)


def instance_groups(manifest: Manifest, matrices: dict[str, np.ndarray], sources: dict[str, dict], *,
                    instances: bool = True) -> dict[str, _Instance]:
    """Object name → :class:`_Instance`. Objects are instances of one mesh when they read the same source
    (file digest, and part of it) and their matrix keeps orientation (det > 0); two or more of them share the
    render-mesh step, and those with the same LOD settings the caster step. ``instances=False``: none shared.
    ``matrices``, ``sources``: object name → matrix (:func:`object_matrix`), :func:`_source_key`."""
    by_mesh: dict[str, list] = {}
    if instances:
        keys: dict[int, str] = {}  # id of a source key → its step key, hashed once per shared dict
        for obj in manifest.objects:
            if np.linalg.det(matrices[obj.name][:3, :3]) > 0.0:
                source = sources[obj.name]
                if id(source) not in keys:
                    keys[id(source)] = step_key("instance", 1, **source)
                by_mesh.setdefault(keys[id(source)], []).append(obj)
    groups: dict[str, _Instance] = {}
    for members in by_mesh.values():
        if len(members) < 2:
            continue
        casters: dict[tuple, str] = {}
        for obj in members:
            caster = None
            if obj.caster is not None:
                settings = _caster_settings(obj)
                caster = casters.setdefault((settings["lod"], settings["lod_triangles"]), obj.name)
            groups[obj.name] = _Instance(mesh=members[0].name, caster=caster, shared=True)
    for obj in manifest.objects:
        groups.setdefault(obj.name, _Instance(mesh=obj.name, caster=None if obj.caster is None else obj.name,
                                              shared=False))
    return groups


def _object_space(obj):
    """``obj`` as its shared steps read it: identity matrix, automatic center (each instance's comes later)."""
    caster = None if obj.caster is None else replace(obj.caster, center=None)
    return replace(obj, matrix=IDENTITY16, caster=caster)


def _plan(manifest: Manifest, digests: dict[str, str], *, layout: InstancePlan | None = None) -> list[_Job]:
    """The steps of ``manifest``, each once; ``layout``: its :func:`plan_instances` (made here when None)."""
    jobs: dict[str, _Job] = {}

    def add(job: _Job) -> None:
        jobs.setdefault(job.key, job)

    layout = layout if layout is not None else plan_instances(manifest, digests)
    planned: set[tuple[str, str]] = set()  # the shared steps added: ("render_mesh" | "caster", group)
    for index, obj in enumerate(manifest.objects):
        group = layout.groups[obj.name]
        source = layout.sources[obj.name]
        if group.shared:  # object space: no matrix, no name in the key; the first member plans the group's
            if ("render_mesh", group.mesh) not in planned:
                planned.add(("render_mesh", group.mesh))
                add(_Job("render_mesh", f"render mesh {group.mesh}",
                         step_key("render_mesh", steps.RENDER_MESH_VERSION, space="object", **source),
                         steps.bake_render_mesh, (_object_space(obj), _object_label(manifest, index, "mesh"))))
            if obj.caster is not None and ("caster", group.caster) not in planned:
                planned.add(("caster", group.caster))
                add(_Job("caster", f"caster {group.caster}",
                         step_key("caster", steps.CASTER_VERSION, space="object", **source, **_caster_settings(obj)),
                         steps.bake_caster, (_object_space(obj), _object_label(manifest, index, "mesh"))))
            continue
        label = _object_label(manifest, index, "mesh")
        transform = {"position": obj.position, "rotation": obj.rotation, "scale": obj.scale}
        if obj.part is not None:  # an imported object: which part of the file, its matrix, its other files
            transform = {"matrix": obj.matrix, "part": obj.part.key(), "inputs": source["inputs"]}
        add(_Job("render_mesh", f"render mesh {obj.name}",
                 step_key("render_mesh", steps.RENDER_MESH_VERSION, mesh=source["mesh"], **transform),
                 steps.bake_render_mesh, (obj, label)))
        if obj.caster is not None:
            settings = {**_caster_settings(obj), "center": obj.caster.center}
            add(_Job("caster", f"caster {obj.name}",
                     step_key("caster", steps.CASTER_VERSION, mesh=source["mesh"], **transform, **settings),
                     steps.bake_caster, (obj, label)))
    jobs = list(jobs.values())
    for material in manifest.materials.values():
        for slot, path in sorted(material.maps.items()):
            if not isinstance(path, Path):  # a texture inside a glTF, or MTL maps combined
                jobs.append(_imported_texture_job(manifest, digests, material.name, slot, path))
                continue
            relative = manifest.relative(path)
            jobs.append(_Job("texture", f"texture {material.name}/{slot}",
                             step_key("texture", steps.TEXTURE_VERSION, image=digests[relative]),
                             steps.bake_texture,
                             (path, f"{manifest.path}: materials.{material.name}.{slot} ({relative})")))
    if manifest.environment is not None:
        env = manifest.environment
        settings = steps.ibl_settings(env)
        if env.is_studio:  # made by code: its version stands for the file's digest
            relative, source = STUDIO_MAP, {"studio": steps.studio_key()}
        else:
            relative = manifest.relative(env.map)
            source = {"map": digests[relative]}
        jobs.append(_Job("environment", "environment",
                         step_key("environment", steps.ENVIRONMENT_VERSION, **source,
                                  cube_size=env.cube_size, settings=settings.as_dict()),
                         steps.bake_environment, (env, f"{manifest.path}: environment.map ({relative})", settings),
                         reports_progress=True))
        lut_settings = {"lut_size": settings.lut_size, "lut_samples": settings.lut_samples}
        jobs.append(_Job("brdf_lut", "brdf lut", step_key("brdf_lut", steps.BRDF_LUT_VERSION, **lut_settings),
                         steps.bake_brdf_lut, (settings,)))
    return jobs


def _imported_texture_job(manifest: Manifest, digests: dict[str, str], material: str, slot: str, source) -> _Job:
    """The texture step of a glTF texture (bake/gltf.py TextureRef) or combined MTL maps (bake/obj_mtl.py)."""
    from bake import gltf, obj_mtl

    inputs = [digests[manifest.relative(p)] for p in source.inputs]
    if isinstance(source, gltf.TextureRef):
        inputs.insert(0, digests[manifest.relative(source.file)])
        function, label = gltf.bake_texture_ref, f"{source.file}: {source.where}"
    else:
        function, label = obj_mtl.bake_combined_texture, source.where
    return _Job("texture", f"texture {material}/{slot}",
                step_key("texture", steps.TEXTURE_VERSION, inputs=inputs, source=source.key()),
                function, (source, label))


def input_digests(manifest: Manifest) -> dict[str, str]:
    """SHA-256 of every input file, by path relative to the source folder."""
    paths = {manifest.path}
    paths.update(obj.mesh for obj in manifest.objects)
    for obj in manifest.objects:
        if obj.part is not None:
            paths.update(obj.part.inputs)
    for material in manifest.materials.values():
        for source in material.maps.values():
            if isinstance(source, Path):
                paths.add(source)
            else:
                paths.update(source.inputs)
                if getattr(source, "file", None) is not None:
                    paths.add(source.file)
    if manifest.environment is not None and not manifest.environment.is_studio:
        paths.add(manifest.environment.map)
    return {manifest.relative(p): file_digest(p) for p in sorted(paths)}


def _say_stderr(message: str) -> None:
    """Progress from a worker process: straight to its (inherited) stderr."""
    print(f"      {message}", file=sys.stderr, flush=True)


def _run_job(job: _Job, say=None) -> tuple[StepResult, dict[str, float]]:
    timings: dict[str, float] = {}
    kwargs = {"progress": say} if job.reports_progress and say is not None else {}
    return job.function(*job.args, timings=timings, **kwargs), timings


def _run_jobs(jobs: list[_Job], cache: StepCache, jobs_count: int, progress: Progress,
              report: BakeReport) -> dict[str, StepResult]:
    results: dict[str, StepResult] = {}
    missing = []
    for job in jobs:
        cached = cache.load(job.step, job.key)
        if cached is None:
            missing.append(job)
        else:
            results[job.key] = cached
            report.cached.append(job.label)
    progress.total = len(missing)

    def finished(job: _Job, result: StepResult, timings: dict[str, float], seconds: float) -> None:
        cache.store(job.step, job.key, result)
        results[job.key] = result
        report.ran.append(job.label)
        report.step_seconds[job.label] = seconds
        for stage, value in timings.items():
            report.timings[stage] = report.timings.get(stage, 0.0) + value
        progress.step(f"{job.label}: {_summary(result)} ({seconds:.2f} s)")

    if jobs_count > 1 and len(missing) > 1:
        with ProcessPoolExecutor(max_workers=jobs_count) as pool:
            started = time.perf_counter()
            say = None if progress.quiet else _say_stderr
            futures = [(job, pool.submit(_run_job, job, say)) for job in missing]
            for job, future in futures:
                result, timings = future.result()
                finished(job, result, timings, time.perf_counter() - started)
    else:
        for job in missing:
            progress.say(f"      {job.label} ...")
            started = time.perf_counter()
            result, timings = _run_job(job, lambda message: progress.say(f"      {message}"))
            finished(job, result, timings, time.perf_counter() - started)
    return results


def _summary(result: StepResult) -> str:
    record = result.record
    if "summary" in record:
        return record["summary"]
    if "lod" in record:
        return (f"{record['full']['triangles']} → {record['lod']['triangles']} triangles, "
                f"{record['full']['open_edges']} open / {record['full']['non_manifold_edges']} non-manifold edges, "
                f"Hausdorff {record['hausdorff']['symmetric']:.4g} m")
    if "triangles" in record:
        return f"{record['triangles']} triangles"
    return f"{record.get('width')}×{record.get('height')}"


def instance_centers(manifest: Manifest, layout: InstancePlan, casters: dict[str, StepResult]) -> dict[str, dict]:
    """Object name → ``{"center", "center_mode"}`` of every instance with a caster (world, float32 values):
    the manifest's ``center``, or the centre of the world bounds of its placed full caster, as a non-instanced
    bake finds it (:class:`bake.placed_bounds.PlacedBounds`: the bounds of placing every vertex, bit for bit,
    from the few that can be extreme). ``casters``: caster group → its object-space step result."""
    centers: dict[str, dict] = {}
    automatic: dict[str, list[str]] = {}  # caster group → its instances with an automatic center
    for obj in manifest.objects:
        group = layout.groups[obj.name]
        if not group.shared or obj.caster is None:
            continue
        if obj.caster.center is not None:
            centers[obj.name] = {"center": np.asarray(obj.caster.center, np.float32).tolist(), "center_mode": "manual"}
        else:
            automatic.setdefault(group.caster, []).append(obj.name)
    for caster, names in automatic.items():
        bounds = PlacedBounds(casters[caster].arrays["full_positions"]).bounds(
            np.stack([layout.matrices[name] for name in names]))
        middle = ((bounds[:, 0].astype(np.float64) + bounds[:, 1]) * 0.5).astype(np.float32)
        for name, center in zip(names, middle.tolist()):
            centers[name] = {"center": center, "center_mode": "auto"}
    return centers


def _mesh_record(manifest: Manifest, obj, render: StepResult) -> dict:
    """What a pack records of the mesh an object's render-mesh step made: its source file (and part), its size."""
    record = {"source": manifest.relative(obj.mesh), "triangles": render.record["triangles"],
              "vertices": render.record["vertices"]}
    if obj.part is not None:
        record["part"] = obj.part.where
    return record


#: The keys of a caster step's record that describe its geometry (shared by its instances, scene.shared).
_GEOMETRY_KEYS = tuple(schema.CASTER_FIELDS)


def assemble(manifest: Manifest, digests: dict[str, str], jobs: list[_Job],
             results: dict[str, StepResult], build_key: str, *, layout: InstancePlan | None = None) -> bytes:
    """The pack bytes: sections in manifest order, JSON with sorted keys; no times, no absolute paths.

    Instances (:func:`instance_groups`; ``layout``: the bake's :func:`plan_instances`, made here when None)
    share one copy of their mesh and caster sections and one record of each (``scene.shared``); each keeps
    an object record (name, material, mesh, ``transform``) and a caster record (name, object, geometry,
    its world shadow center) of its own (docs/pack-format.md, "Instances")."""
    builder = PackBuilder()
    by_label = {job.label: results[job.key] for job in jobs}
    scene_objects, scene_casters, centers = [], [], []
    texture_keys: dict[tuple[str, str], str] = {}
    for material in manifest.materials.values():
        for slot in sorted(material.maps):
            name = f"texture/{material.name}/{slot}"
            builder.add_array(name, by_label[f"texture {material.name}/{slot}"].arrays["pixels"])
            texture_keys[(material.name, slot)] = name
    layout = layout if layout is not None else plan_instances(manifest, digests)
    groups = layout.groups
    shared_casters = {group.caster: by_label[f"caster {group.caster}"] for group in groups.values()
                      if group.shared and group.caster is not None}
    instance_center = instance_centers(manifest, layout, shared_casters)
    shared: dict[str, dict] = {"meshes": {}, "casters": {}}  # the records instances share, by prefix / geometry
    stored: set[str] = set()  # section prefixes written (an instanced mesh or caster is stored once)
    for obj in manifest.objects:
        group = groups[obj.name]
        render = by_label[f"render mesh {group.mesh}"]
        prefix = f"mesh/{group.mesh}"
        if prefix not in stored:
            stored.add(prefix)
            for attribute in ("positions", "normals", "tangents", "uvs"):
                builder.add_array(f"{prefix}/{attribute}", render.arrays[attribute])
            builder.add_array(f"{prefix}/indices", render.arrays["indices"], kind="index", ref=f"{prefix}/positions")
        if group.shared:  # the mesh is in object space: the runtime applies the matrix (row-major, float64 as JSON)
            if prefix not in shared["meshes"]:
                shared["meshes"][prefix] = _mesh_record(manifest, obj, render)
            entry = {"name": obj.name, "material": obj.material, "mesh": prefix,
                     "transform": layout.matrices[obj.name].reshape(-1).tolist()}
        else:
            entry = {"name": obj.name, "material": obj.material, "mesh": prefix, **_mesh_record(manifest, obj, render)}
            if obj.part is None:
                entry.update(position=list(obj.position), rotation=list(obj.rotation), scale=list(obj.scale))
            elif obj.matrix is not None:  # imported: the part of the file and its world matrix replace the TRS
                entry["matrix"] = list(obj.matrix)
        scene_objects.append(entry)
        if obj.caster is None:
            continue
        caster = by_label[f"caster {group.caster}"]
        for group_name, stem in (("caster", ""), ("caster_full", "full_")):
            name = f"{group_name}/{group.caster}"
            if name not in stored:
                stored.add(name)
                builder.add_array(f"{name}/positions", caster.arrays[f"{stem}positions"])
                builder.add_array(f"{name}/adjacency", caster.arrays[f"{stem}adjacency"],
                                  kind="index", ref=f"{name}/positions")
        if group.shared:  # its geometry's report once, in scene.shared; its own center here
            if group.caster not in shared["casters"]:
                shared["casters"][group.caster] = {key: caster.record[key] for key in _GEOMETRY_KEYS}
            record = {"geometry": group.caster, **instance_center[obj.name]}
        else:
            record = dict(caster.record)
        centers.append(record["center"])
        scene_casters.append({"name": obj.name, "object": obj.name, **record})
    builder.add_array("shadow_centers", np.asarray(centers, dtype=np.float32).reshape(-1, 3))
    environment = None
    if manifest.environment is not None:
        env, lut = by_label["environment"], by_label["brdf lut"]
        builder.add_array("env/skybox", env.arrays["skybox"])
        builder.add_array("env/irradiance_sh", env.arrays["irradiance_sh"])
        builder.add_array("env/irradiance", env.arrays["irradiance"])
        for k in range(len(env.record["diffuse_roughness"])):
            builder.add_array(f"env/diffuse/{k}", env.arrays[f"diffuse/{k}"])
        for m in range(env.record["levels"]):
            builder.add_array(f"env/specular/{m}", env.arrays[f"specular/{m}"])
        builder.add_array("env/brdf_lut", lut.arrays["brdf_lut"])
        environment = {
            "map": STUDIO_MAP if manifest.environment.is_studio else manifest.relative(manifest.environment.map),
            "cube_size": manifest.environment.cube_size,
            "intensity": manifest.environment.intensity,
            "levels": env.record["levels"],
            "roughness": env.record["roughness"],
            "samples": env.record["samples"],
            "irradiance_size": env.record["irradiance_size"],
            "diffuse_roughness": env.record["diffuse_roughness"],
            "lut_size": lut.record["size"],
            "bright_texels": env.record["bright_texels"],
            "bright_threshold": env.record["bright_threshold"],
            "float16_clamped_texels": env.record["float16_clamped_texels"],
            "source": env.record["source"],
            "settings": env.record["settings"],
            "sun": env.record["sun"],
        }

    # The records go in as the shared dataclasses read them back (penumbra_core.records).
    materials = {}
    for spec in manifest.materials.values():
        keys = {slot: texture_keys[(spec.name, slot)] for slot in sorted(spec.maps)}
        materials[spec.name] = replace(spec.material, **keys).record()
    scene = {
        "name": manifest.name,
        "materials": materials,
        "objects": scene_objects,
        "casters": scene_casters,
        "lights": [asdict(light) for light in manifest.lights + sun_lights(manifest, results, jobs)],
        "views": [asdict(view) for view in manifest.views],
        "environment": environment,
        "render": manifest.render.record(),
    }
    if shared["meshes"]:  # only a scene with instances has the key (docs/pack-format.md, "Instances")
        scene["shared"] = shared
    builder.add_json("scene", scene)
    builder.add_json("metadata", {
        "format": "penumbra-pack",
        "build_key": build_key,
        "inputs": digests,
        "settings": {"layout_version": PACK_LAYOUT_VERSION,
                     "steps": {"render_mesh": steps.RENDER_MESH_VERSION, "caster": steps.CASTER_VERSION,
                               "texture": steps.TEXTURE_VERSION, "environment": steps.ENVIRONMENT_VERSION,
                               "brdf_lut": steps.BRDF_LUT_VERSION}},
        "tools": tool_versions(),
    })
    return builder.to_bytes()


def sun_lights(manifest: Manifest, results: dict[str, StepResult], jobs: list[_Job]) -> tuple[Light, ...]:
    """The directional light ``sun`` of an extracted sun (``[environment] sun``, bake/ibl/sun.py), with the
    manifest's shadow method; none when extraction is off or found no sun. Its intensity is scaled by the
    environment's ``intensity``, as the runtime scales the maps it was taken from."""
    if manifest.environment is None or manifest.environment.sun is None:
        return ()
    found = results[next(job.key for job in jobs if job.label == "environment")].record["sun"]
    if found is None:
        return ()
    return (Light(name=SUN_LIGHT_NAME, type="directional", direction=tuple(found["direction"]),
                  color=tuple(found["color"]), intensity=found["intensity"] * manifest.environment.intensity,
                  angular_radius=found["angular_radius"], shadow=manifest.environment.sun.method).normalized(),)


def pack_build_key(manifest: Manifest, digests: dict[str, str], jobs: list[_Job]) -> str:
    """The pack's build key: its layout version, every step key, input digest, tool version and scene record."""
    return step_key("pack", PACK_LAYOUT_VERSION, steps=[job.key for job in jobs], inputs=digests,
                    tools=tool_versions(), records=_record_key(manifest))


def _record_key(manifest: Manifest) -> dict:
    """The scene records that are not step outputs, for the build key: lights, views, material scalars and
    the environment's intensity. A manifest's own are covered by its digest already; the defaults an
    imported scene gets (bake/scene_defaults.py) come from code and must move the key when it changes."""
    return {"lights": [asdict(light) for light in manifest.lights], "views": [asdict(view) for view in manifest.views],
            "materials": {name: spec.material.record() for name, spec in sorted(manifest.materials.items())},
            "environment": None if manifest.environment is None else manifest.environment.intensity}


def _existing_build_key(path: Path) -> str | None:
    if not path.is_file():
        return None
    try:
        with open_pack(path) as pack:
            return pack.metadata.get("build_key")
    except PackError:
        return None  # a damaged pack is simply rebuilt


def bake(source: str | Path = "assets_src", out: str | Path = "assets_built", *, jobs: int = 1,
         use_cache: bool = True, progress: Progress | None = None, ground: bool = True,
         addressed: bool = False, instances: bool = True) -> BakeReport:
    """Bake ``source``'s scene into ``out/<scene>.pack``; incremental unless ``use_cache`` is False.

    ``ground=False`` (``--no-ground``): no default ground plane (bake/scene_defaults.py).
    ``addressed`` (``penumbra view``'s cache): the pack is ``out/<scene>-<build key>.pack``, so packs of
    different inputs live side by side and a pack whose name matches is up to date.
    ``instances=False`` (``--no-instances``): every object bakes its own world-space mesh steps, as packs
    before instancing did (docs/bake.md, "Instances").
    Raises :class:`PenumbraError` on bad input; the previous pack is then untouched.
    """
    started = time.perf_counter()
    progress = progress or Progress()
    manifest = load_manifest(source, ground=ground)
    for warning in manifest.warnings:
        progress.say(f"warning: {warning}")
    for note in manifest.notes:
        progress.say(f"info: {note}")
    out = Path(out)
    digests = input_digests(manifest)
    layout = plan_instances(manifest, digests, instances=instances)
    jobs_list = _plan(manifest, digests, layout=layout)
    build_key = pack_build_key(manifest, digests, jobs_list)
    pack_path = out / (f"{manifest.name}-{build_key[:16]}.pack" if addressed else f"{manifest.name}.pack")
    report = BakeReport(pack=pack_path, up_to_date=False, notes=list(manifest.notes))
    if use_cache and _existing_build_key(pack_path) == build_key:
        report.up_to_date = True
        report.seconds = time.perf_counter() - started
        return report

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PenumbraError(f"{out}: cannot create output folder: {exc.strerror}") from exc
    cache = StepCache(out / ".cache" if use_cache else None)
    results = _run_jobs(jobs_list, cache, max(1, jobs), progress, report)
    for job in jobs_list:  # a step's warnings, whether it ran or came from the cache
        for warning in results[job.key].record.get("warnings", ()):
            report.warnings.append(warning)
            progress.say(f"warning: {warning}")
    assembly_start = time.perf_counter()
    data = assemble(manifest, digests, jobs_list, results, build_key, layout=layout)
    write_pack_atomic(pack_path, data)
    report.timings["assemble"] = time.perf_counter() - assembly_start
    report.seconds = time.perf_counter() - started
    return report


def default_jobs() -> int:
    return max(1, min(4, os.cpu_count() or 1))
