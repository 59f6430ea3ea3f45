"""Scenes from other formats: a glTF/GLB or an OBJ (with MTL) baked directly, or named by a manifest.

``penumbra bake model.glb`` (or ``.gltf``, ``.obj``) bakes the file alone:
:func:`file_scene`. A manifest with a top-level ``scene = "model.glb"``
imports it and adds only what the file cannot say (:class:`ManifestImport`):

- ``[casters]``: ``auto = true|false`` (the default caster rule for objects not named, default true),
  and ``"<object>" = { lod = 0.5 }`` (any ``[objects.caster]`` keys) or ``"<object>" = false``;
- ``[shadows]``: ``"<light>" = "soft"`` for imported lights (default ``volume``);
- ``[defaults]``: ``views``, ``environment``, ``light``, ``ground`` = ``false`` turn off what
  bake/scene_defaults.py adds when the scene has none;
- ``[environment]``, ``[render]``, extra ``[materials.*]``, ``[[objects]]``, ``[[lights]]``, ``[[views]]``
  as in any manifest (their names must not clash with imported ones).

docs/scene-format.md, "Imported scenes", documents all of it. The manifest
(bake/manifest.py) imports this module; this module imports the format
readers, which import only bake/scene_records.py: no circle.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from penumbra_core.records import SHADOW_METHODS

IMPORT_SUFFIXES = (".gltf", ".glb", ".obj")


def import_scene(path: Path, root: Path):
    """The :class:`~bake.scene_records.ImportedScene` of a glTF/GLB or OBJ file."""
    if path.suffix.lower() == ".obj":
        from bake.obj_mtl import import_obj

        return import_obj(path, root)
    from bake.gltf import import_gltf

    return import_gltf(path, root)


def _with_default_casters(imported, auto: bool = True) -> list:
    return [replace(obj, caster=imported.default_casters.get(obj.name) if auto else None)
            for obj in imported.objects]


def file_scene(path: Path):
    """A glTF/GLB/OBJ baked on its own (``penumbra bake model.glb``): the imported scene with its objects
    given their default casters, for :func:`bake.manifest.load_manifest` (which adds the defaults of
    bake/scene_defaults.py: views, environment, key light, ground)."""
    path = Path(path).resolve()
    imported = import_scene(path, path.parent)
    return replace(imported, objects=_with_default_casters(imported))


class ManifestImport:
    """The import a manifest names with ``scene = "model.glb"``; reads ``scene``, ``name``, ``casters``, ``shadows``.

    ``top`` is the manifest's reader of the top-level table and ``parse_caster`` its parser of a caster
    table (a reader -> CasterSpec): this module reads the manifest's tables through them and never
    imports the manifest module.
    """

    def __init__(self, top, root: Path, parse_caster):
        file = top.path("scene", root, IMPORT_SUFFIXES, required=True)
        self.imported = import_scene(file, root)
        self.file = file
        self.top = top
        self.name = top.string("name", self.imported.name)
        if not all(c.isalnum() or c in "_-." for c in self.name):
            raise top.error("name", f"{self.name!r}: use letters, digits, '_', '-' or '.' only")
        self.casters = top.table_of("casters")
        self.shadows = top.table_of("shadows")
        self.parse_caster = parse_caster

    @property
    def warnings(self) -> tuple[str, ...]:
        return tuple(self.imported.warnings)

    def merge(self, materials: dict, objects: tuple, lights: tuple, views: tuple):
        """Imported records first, then the manifest's own; caster and shadow settings applied."""
        top, imported = self.top, self.imported
        merged_materials = dict(imported.materials)
        for name, spec in materials.items():
            if name in merged_materials:
                raise top.error(f"materials.{name}", f"clashes with a material imported from {self.file.name}")
            merged_materials[name] = spec
        auto = True
        overrides: dict = {}
        if self.casters is not None:
            casters = top.child("casters", self.casters)
            auto = casters._get("auto", True, False)
            if not isinstance(auto, bool):
                raise casters.error("auto", f"must be true or false, got {auto!r}")
            known = {obj.name for obj in imported.objects}
            for key, value in self.casters.items():
                if key == "auto":
                    continue
                casters.used.add(key)
                if key not in known:
                    raise casters.error(key, f"no imported object {key!r} (known: {', '.join(sorted(known))})")
                if value is False:
                    overrides[key] = None
                elif isinstance(value, dict):
                    overrides[key] = self.parse_caster(casters.child(key, value))
                else:
                    raise casters.error(key, f"must be a caster table {{ lod = … }} or false, got {value!r}")
            casters.finish()
        imported_objects = []
        for obj in _with_default_casters(imported, auto):
            if obj.name in overrides:
                obj = replace(obj, caster=overrides[obj.name])
            imported_objects.append(obj)
        names = {obj.name for obj in imported_objects}
        for index, obj in enumerate(objects):
            if obj.name in names:
                raise top.error(f"objects[{index}].name", f"clashes with an object imported from {self.file.name}")
        merged_lights = list(imported.lights)
        if self.shadows is not None:
            shadows = top.child("shadows", self.shadows)
            by_name = {light.name: i for i, light in enumerate(merged_lights)}
            for key in list(self.shadows):
                if key not in by_name:
                    raise shadows.error(key, f"no imported light {key!r} "
                                             f"(known: {', '.join(sorted(by_name)) or 'none'})")
                method = shadows.string(key, choices=SHADOW_METHODS)
                merged_lights[by_name[key]] = replace(merged_lights[by_name[key]], shadow=method)
            shadows.finish()
        light_names = {light.name for light in merged_lights}
        for index, light in enumerate(lights):
            if light.name in light_names:
                raise top.error(f"lights[{index}].name", f"clashes with a light imported from {self.file.name}")
        view_names = {view.name for view in imported.views}
        for index, view in enumerate(views):
            if view.name in view_names:
                raise top.error(f"views[{index}].name", f"clashes with a view imported from {self.file.name}")
        return (merged_materials, tuple(imported_objects) + tuple(objects), tuple(merged_lights) + tuple(lights),
                tuple(imported.views) + tuple(views))
