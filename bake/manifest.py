"""Loading and validating ``scene.toml`` (schema: docs/scene-format.md).

The manifest is parsed into frozen dataclasses: the bake's own (``ObjectSpec``,
``MaterialSpec``, ...) and, for what the pack carries as it is, the shared
records of :mod:`penumbra_core` (:class:`~penumbra_core.records.Light`,
:class:`~penumbra_core.records.View`, :class:`~penumbra_core.records.Material`,
:class:`~penumbra_core.render_settings.RenderSettings`). Every problem is reported as a
:class:`ManifestError` whose message names the file, the field and the reason,
e.g. ``assets_src/scene.toml: objects[2].caster.lod: must be in (0, 1], got 0``.
Unknown keys are errors too: a typo must never be silently ignored.

Every field the pack carries on is held to the same rule as the pack loader
holds it to (:mod:`penumbra_core.schema`: lights, views, material scalars,
caster LOD targets and centers, placements, the environment's ``cube_size``
and ``intensity``, names), so a manifest that bakes gives a pack that loads.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from penumbra_core import schema
from penumbra_core.errors import PenumbraError
from bake import cutout_shadows
from bake.ibl.studio import STUDIO_CUBE_SIZE
from bake.scene_defaults import DefaultsSpec, add_defaults, shape_of
from bake.scene_import import IMPORT_SUFFIXES, ManifestImport, file_scene
from bake.scene_records import CasterSpec, MaterialSpec, ObjectSpec
from penumbra_core.records import TEXTURE_SLOTS, Light, Material, View
from penumbra_core.render_settings import (IBL_MANIFEST_KEYS, SSR_MANIFEST_KEYS, IBLSpecularSettings, RenderSettings,
                                           SSRSettings, ibl_problem, ssr_problem)

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".gltf", ".glb")
ENVIRONMENT_SUFFIXES = (".exr", ".hdr")
TEXTURE_SUFFIXES = (".png", ".jpg", ".jpeg", ".exr", ".tif", ".tiff")


class ManifestError(PenumbraError):
    """A scene manifest that cannot be baked; the message is one line."""


@dataclass(frozen=True)
class SunSpec:
    """``[environment] sun``: extract the sun (bake/ibl/sun.py) as a directional light named ``sun``."""

    method: str = "volume"  # its shadow method (the exact hard one: no bias, no resolution to pick)
    max_radius: float = 8.0  # degrees: the largest extent of a bright region that counts as a sun


#: The name of the directional light an extracted sun becomes.
SUN_LIGHT_NAME = "sun"


#: ``[environment] map = "studio"``: the neutral studio made by code (bake/ibl/studio.py), no file.
STUDIO_MAP = "studio"


@dataclass(frozen=True)
class EnvironmentSpec:
    map: Path | None  # absolute; None: the studio environment (bake/ibl/studio.py)
    cube_size: int  # a power of two, 16 … 4096
    firefly_threshold: float = 16.0  # × mean brightness; 0 turns the bright-texel split off (docs/ibl.md)
    intensity: float = 1.0  # runtime scale of the environment's radiance (skybox and IBL)
    sun: SunSpec | None = None  # None: the sun (if any) stays in the maps

    @property
    def is_studio(self) -> bool:
        return self.map is None


def studio_environment() -> EnvironmentSpec:
    """The environment added when a scene has none (bake/scene_defaults.py): the studio at its defaults."""
    return EnvironmentSpec(map=None, cube_size=STUDIO_CUBE_SIZE)


@dataclass(frozen=True)
class Manifest:
    path: Path  # the scene.toml
    root: Path  # the source folder every path is relative to
    name: str
    environment: EnvironmentSpec | None
    materials: dict[str, MaterialSpec]
    objects: tuple[ObjectSpec, ...]
    lights: tuple[Light, ...]
    views: tuple[View, ...]
    render: RenderSettings = RenderSettings()
    warnings: tuple[str, ...] = ()  # one line each: what an imported scene could not carry over
    notes: tuple[str, ...] = ()  # one line each: the defaults added (bake/scene_defaults.py), printed as info

    def relative(self, path: Path) -> str:
        """``path`` relative to the source folder, with forward slashes (stable in packs)."""
        return path.relative_to(self.root).as_posix()


class _Reader:
    """Typed access to one TOML table, with errors that name the field."""

    def __init__(self, file: Path, table: dict, where: str):
        self.file = file
        self.table = table
        self.where = where
        self.used: set[str] = set()

    def error(self, key: str | None, reason: str) -> ManifestError:
        field = self.where if key is None else (f"{self.where}.{key}" if self.where else key)
        if not field:
            return ManifestError(f"{self.file}: {reason}")
        return ManifestError(f"{self.file}: {field}: {reason}")

    def _get(self, key: str, default, required: bool):
        self.used.add(key)
        if key not in self.table:
            if required:
                raise self.error(key, "is required")
            return default
        return self.table[key]

    def string(self, key: str, default: str | None = None, *, required: bool = False,
               choices: tuple[str, ...] | None = None) -> str | None:
        value = self._get(key, default, required)
        if value is None:
            return None
        if not isinstance(value, str) or not value:
            raise self.error(key, f"must be a non-empty string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.error(key, f"must be one of {', '.join(choices)}; got {value!r}")
        return value

    def rule(self, key: str, rule: schema.Rule, default=None, *, required: bool = False):
        """The value of ``key`` held to a :mod:`penumbra_core.schema` rule, converted by it."""
        value = self._get(key, default, required)
        reason = rule.problem(value)
        if reason:
            raise self.error(key, reason)
        return rule.convert(value)

    def number(self, key: str, default: float | None = None, *, required: bool = False,
               minimum: float | None = None, maximum: float | None = None,
               exclusive_minimum: bool = False) -> float:
        return self.rule(key, schema.Number(minimum, maximum, exclusive_minimum), default, required=required)

    def integer(self, key: str, default: int | None = None, *, required: bool = False,
                minimum: int | None = None) -> int:
        return self.rule(key, schema.Integer(minimum), default, required=required)

    def vec3(self, key: str, default=None, *, required: bool = False, rule: schema.Vec3 = schema.POSITION):
        return self.rule(key, rule, default, required=required)

    def _as_vec3(self, key: str, value, rule: schema.Vec3 = schema.POSITION) -> tuple[float, float, float]:
        reason = rule.problem(value)
        if reason:
            raise self.error(key, reason)
        return rule.convert(value)

    def scale(self, key: str) -> tuple[float, float, float]:
        value = self._get(key, 1.0, False)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value, value, value]
        return self._as_vec3(key, value, schema.SCALE)

    def table_of(self, key: str, *, required: bool = False) -> dict | None:
        value = self._get(key, None, required)
        if value is None:
            return None
        if not isinstance(value, dict):
            raise self.error(key, f"must be a table, got {type(value).__name__}")
        return value

    def array_of_tables(self, key: str) -> list[dict]:
        value = self._get(key, [], False)
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.error(key, "must be an array of tables ([[" + key + "]])")
        return value

    def path(self, key: str, root: Path, suffixes: tuple[str, ...], *, required: bool = False,
             found: dict[str, Path] | None = None) -> Path | None:
        """A file inside ``root``: refuses absolute paths, escapes via '..' or symlinks, and missing files.
        ``found``: value → path of the values already checked (objects naming one mesh resolve it once)."""
        value = self.string(key, required=required)
        if value is None:
            return None
        if found is not None and value in found:
            return found[value]
        relative = Path(value)
        if relative.is_absolute():
            raise self.error(key, f"must be relative to the source folder, got {value!r}")
        resolved = (root / relative).resolve()
        if not resolved.is_relative_to(root):
            raise self.error(key, f"{value!r} leaves the source folder {root}")
        if resolved.suffix.lower() not in suffixes:
            raise self.error(key, f"{value!r}: unsupported file type; expected one of {', '.join(suffixes)}")
        if not resolved.is_file():
            raise self.error(key, f"{value!r}: no such file")
        if found is not None:
            found[value] = resolved
        return resolved

    def finish(self) -> None:
        """Reject keys nobody asked for (typos, fields from another version)."""
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            raise self.error(None, f"unknown key{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}")

    def child(self, key: str, table: dict) -> "_Reader":
        where = f"{self.where}.{key}" if self.where else key
        return _Reader(self.file, table, where)


def _unique_name(reader: _Reader, names: set[str], what: str) -> str:
    name = reader.rule("name", schema.NAME, required=True)
    if name in names:
        raise reader.error("name", f"duplicate {what} name {name!r}")
    names.add(name)
    return name


def load_manifest(path: str | Path, *, ground: bool = True) -> Manifest:
    """Parse and validate a scene manifest; raises :class:`ManifestError`.

    ``path`` may name the ``scene.toml`` or the source folder that holds it, or a glTF/GLB/OBJ file
    baked on its own. An imported scene gets the defaults of bake/scene_defaults.py (its manifest's
    ``[defaults]`` may turn each off); ``ground=False`` (``--no-ground``) turns the ground plane off.
    """
    path = Path(path)
    if path.suffix.lower() in IMPORT_SUFFIXES and path.is_file():  # `penumbra bake model.glb`
        imported = file_scene(path)
        defaulted = add_defaults(imported.source, imported.shapes, imported.materials, imported.objects,
                                 imported.lights, imported.views, has_environment=False, has_sun=False,
                                 defaults=DefaultsSpec(ground=ground))
        lights, cutout_warnings = cutout_shadows.apply(imported.source, defaulted.materials, defaulted.objects,
                                                       defaulted.lights, set())
        return Manifest(path=imported.source, root=imported.source.parent, name=imported.name,
                        environment=studio_environment() if defaulted.studio else None,
                        materials=defaulted.materials, objects=defaulted.objects, lights=lights,
                        views=defaulted.views, warnings=tuple(imported.warnings) + cutout_warnings,
                        notes=tuple(defaulted.notes))
    if path.is_dir():
        path = path / "scene.toml"
    if not path.is_file():
        raise ManifestError(f"{path}: no such manifest")
    path = path.resolve()
    root = path.parent
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ManifestError(f"{path}: not valid TOML: {exc}") from exc
    except OSError as exc:
        raise ManifestError(f"{path}: cannot read: {exc.strerror}") from exc

    top = _Reader(path, document, "")
    imported = None
    if isinstance(document.get("scene"), str):  # scene = "model.glb": bake/scene_import.py
        imported = ManifestImport(top, root, _caster)
        name = imported.name
    else:
        scene = top.child("scene", top.table_of("scene", required=True))
        name = _unique_name(scene, set(), "scene")
        scene.finish()
    defaults = _defaults(top, imported is not None)
    if not ground:
        defaults = DefaultsSpec(**{**{k: getattr(defaults, k) for k in DefaultsSpec.KEYS}, "ground": False})

    environment = None
    env_table = top.table_of("environment")
    if env_table is not None:
        env = top.child("environment", env_table)
        studio = env_table.get("map") == STUDIO_MAP
        if studio:
            env.used.add("map")
        cube_size = env.rule("cube_size", schema.CUBE_SIZE, STUDIO_CUBE_SIZE if studio else 256)
        environment = EnvironmentSpec(
            map=None if studio else env.path("map", root, ENVIRONMENT_SUFFIXES, required=True),
            cube_size=cube_size,
            firefly_threshold=env.rule("firefly_threshold", schema.FIREFLY_THRESHOLD, 16.0),
            intensity=env.rule("intensity", schema.ENV_INTENSITY, 1.0),
            sun=_sun(env),
        )
        env.finish()

    materials = _materials(top, root)
    objects = _objects(top, root, materials)
    lights = _lights(top)
    views = _views(top)
    render = _render(top)
    warnings = ()
    notes = ()
    if imported is not None:
        own = {obj.name for obj in objects}
        materials, objects, lights, views = imported.merge(materials, objects, lights, views)
        warnings = imported.warnings
        shapes = dict(imported.imported.shapes)
        for index, obj in enumerate(objects):
            if obj.name in own:
                shapes[obj.name] = shape_of(obj, f"{path}: objects[{index - len(objects) + len(own)}].mesh")
        defaulted = add_defaults(imported.file, shapes, materials, objects, lights, views,
                                 has_environment=environment is not None,
                                 has_sun=environment is not None and environment.sun is not None,
                                 defaults=defaults,
                                 environment_intensity=1.0 if environment is None else environment.intensity)
        materials, objects, lights, views = (defaulted.materials, defaulted.objects, defaulted.lights,
                                             defaulted.views)
        if defaulted.studio:
            environment = studio_environment()
        notes = tuple(defaulted.notes)
    if environment is not None and environment.sun is not None:
        taken = next((k for k, light in enumerate(lights) if light.name == SUN_LIGHT_NAME), None)
        if taken is not None:
            raise top.error(f"lights[{taken}].name", f"{SUN_LIGHT_NAME!r} is the light [environment] sun "
                                                     "extracts; name this one otherwise")
    top.finish()
    # The lights whose method the manifest gives (its own [[lights]] come after the imported ones).
    own = document.get("lights", [])
    explicit = {light.name for light, table in zip(lights[len(lights) - len(own):], own) if "shadow" in table}
    explicit |= set(document.get("shadows") or ())
    lights, cutout_warnings = cutout_shadows.apply(path, materials, objects, lights, explicit)
    warnings = tuple(warnings) + cutout_warnings
    return Manifest(path=path, root=root, name=name, environment=environment, materials=materials,
                    objects=objects, lights=lights, views=views, render=render, warnings=warnings, notes=notes)


def _defaults(top: _Reader, imported: bool) -> DefaultsSpec:
    """``[defaults]``: ``views``, ``environment``, ``light``, ``ground``, each true (the default: added when
    absent) or false (never added); only with ``scene = "..."`` (bake/scene_defaults.py)."""
    table = top.table_of("defaults")
    if table is None:
        return DefaultsSpec()
    reader = top.child("defaults", table)
    if not imported:
        raise reader.error(None, 'only a manifest that imports a scene (scene = "model.glb") gets defaults')
    values = {}
    for key in DefaultsSpec.KEYS:
        value = reader._get(key, True, False)
        if not isinstance(value, bool):
            raise reader.error(key, f"must be true or false, got {schema.show(value)}")
        values[key] = value
    reader.finish()
    return DefaultsSpec(**values)


def _sun(env: _Reader) -> SunSpec | None:
    """``sun = "extract"`` (the defaults of :class:`SunSpec`), ``"none"`` (the default) or
    ``{ method = ..., max_radius = ... }`` (extract, with these)."""
    value = env._get("sun", "none", False)
    if value == "none":
        return None
    if value == "extract":
        return SunSpec()
    if not isinstance(value, dict):
        raise env.error("sun", f'must be "extract", "none" or a table {{ method = ..., max_radius = ... }}, '
                               f"got {schema.show(value)}")
    table = env.child("sun", value)
    spec = SunSpec(method=table.rule("method", schema.SUN_METHOD, SunSpec.method),
                   max_radius=table.rule("max_radius", schema.SUN_MAX_RADIUS, SunSpec.max_radius))
    table.finish()
    return spec


def _materials(top: _Reader, root: Path) -> dict[str, MaterialSpec]:
    table = top.table_of("materials") or {}
    materials = {}
    for mat_name, mat_table in table.items():
        if not isinstance(mat_table, dict):
            raise top.error(f"materials.{mat_name}", "must be a table")
        mat = top.child(f"materials.{mat_name}", mat_table)
        fields = schema.MATERIAL.fields
        base_color = mat.rule("base_color", fields["base_color"], Material.base_color)
        maps = {}
        for slot in TEXTURE_SLOTS:
            texture = mat.path(slot, root, TEXTURE_SUFFIXES)
            if texture is not None:
                maps[slot] = texture
        materials[mat_name] = MaterialSpec(
            material=Material(
                name=mat_name,
                base_color=base_color,
                metallic=mat.rule("metallic", fields["metallic"], Material.metallic),
                roughness=mat.rule("roughness", fields["roughness"], Material.roughness),
                alpha_mode=mat.rule("alpha_mode", fields["alpha_mode"], Material.alpha_mode),
                alpha_cutoff=mat.rule("alpha_cutoff", fields["alpha_cutoff"], Material.alpha_cutoff),
                base_alpha=mat.rule("base_alpha", fields["base_alpha"], Material.base_alpha),
                emissive=mat.rule("emissive", fields["emissive"], Material.emissive),
                emissive_strength=mat.rule("emissive_strength", fields["emissive_strength"],
                                           Material.emissive_strength),
                occlusion_strength=mat.rule("occlusion_strength", fields["occlusion_strength"],
                                            Material.occlusion_strength),
            ),
            maps=maps,
        )
        mat.finish()
    return materials


def _objects(top: _Reader, root: Path, materials: dict[str, MaterialSpec]) -> tuple[ObjectSpec, ...]:
    objects = []
    names: set[str] = set()
    meshes: dict[str, Path] = {}  # the mesh paths checked so far
    for index, table in enumerate(top.array_of_tables("objects")):
        obj = top.child(f"objects[{index}]", table)
        name = _unique_name(obj, names, "object")
        material = obj.string("material", required=True)
        if material not in materials:
            known = ", ".join(sorted(materials)) or "none defined"
            raise obj.error("material", f"unknown material {material!r} (known: {known})")
        caster = None
        caster_table = obj.table_of("caster")
        if caster_table is not None:
            caster = _caster(obj.child("caster", caster_table))
        objects.append(ObjectSpec(
            name=name,
            mesh=obj.path("mesh", root, MESH_SUFFIXES, required=True, found=meshes),
            material=material,
            position=obj.rule("position", schema.OBJECT.fields["position"], (0.0, 0.0, 0.0)),
            rotation=obj.rule("rotation", schema.OBJECT.fields["rotation"], (0.0, 0.0, 0.0)),
            scale=obj.scale("scale"),
            caster=caster,
        ))
        obj.finish()
    return tuple(objects)


def _caster(caster: _Reader) -> CasterSpec:
    has_fraction = "lod" in caster.table
    has_count = "lod_triangles" in caster.table
    if has_fraction and has_count:
        raise caster.error("lod", "give either lod or lod_triangles, not both")
    fraction = count = None
    if has_count:
        count = caster.rule("lod_triangles", schema.LOD_TRIANGLES)
    else:
        fraction = caster.rule("lod", schema.LOD_FRACTION, 1.0)
    center_value = caster._get("center", "auto", False)
    if center_value == "auto":
        center = None
    elif isinstance(center_value, str):
        raise caster.error("center", f"must be \"auto\" or [x, y, z], got {center_value!r}")
    else:
        center = caster._as_vec3("center", center_value, schema.CASTER.fields["center"])
    caster.finish()
    return CasterSpec(lod_fraction=fraction, lod_triangles=count, center=center)


def _shared_record(reader: _Reader, rule: schema.Record, *, required: tuple[str, ...] = ()) -> dict:
    """The fields of a shared record (all but ``name``) present in ``reader``'s table, each
    held to its schema rule, then the record's cross-field rule; unknown keys refused."""
    values = {}
    for key, sub in rule.fields.items():
        if key == "name":
            continue
        if key in reader.table or key in rule.required or key in required:
            values[key] = reader.rule(key, sub, required=True)
    found = rule.check(values) if rule.check is not None else None
    if found:
        raise reader.error(*found)
    reader.finish()
    return values


def _lights(top: _Reader) -> tuple[Light, ...]:
    lights = []
    names: set[str] = set()
    for index, table in enumerate(top.array_of_tables("lights")):
        light = top.child(f"lights[{index}]", table)
        name = _unique_name(light, names, "light")
        kind = table.get("type", Light.type)
        required = schema.LIGHT_REQUIRED.get(kind, ("position",)) if isinstance(kind, str) else ("position",)
        lights.append(Light(name=name, **_shared_record(light, schema.LIGHT, required=required)).normalized())
    return tuple(lights)


def _views(top: _Reader) -> tuple[View, ...]:
    views = []
    names: set[str] = set()
    for index, table in enumerate(top.array_of_tables("views")):
        view = top.child(f"views[{index}]", table)
        name = _unique_name(view, names, "view")
        views.append(View(name=name, **_shared_record(view, schema.VIEW)))
    return tuple(views)


def _render(top: _Reader) -> RenderSettings:
    """The ``[render]`` table; absent, or any key left out, means the defaults of :class:`RenderSettings`."""
    table = top.table_of("render")
    if table is None:
        return RenderSettings()
    render = top.child("render", table)
    ssr = _render_fields(render, SSR_MANIFEST_KEYS, ssr_problem)
    ibl = _render_fields(render, IBL_MANIFEST_KEYS, ibl_problem)
    render.finish()
    return RenderSettings(ssr=SSRSettings.from_values(ssr), ibl=IBLSpecularSettings.from_values(ibl))


def _render_fields(render: _Reader, keys: dict[str, str], problem_of) -> dict:
    """``{field: value}`` of the ``[render]`` keys in ``keys`` (manifest key → field) that are present,
    each held to ``problem_of(field, value)``."""
    found = {}
    for key, field in keys.items():
        value = render._get(key, None, False)
        if value is None:
            continue
        problem = problem_of(field, value)
        if problem:
            raise render.error(key, problem)
        found[field] = value
    return found
