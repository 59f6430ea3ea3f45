"""The scene schema: one set of rules for ``scene.toml`` and for a pack's ``scene`` record.

A rule says what one value may be (type, range, finiteness) and, when it
may not, why, in one phrase worded the same everywhere (``must be ≥ 0, got
-1``). The manifest reader (``bake.manifest``) asks these rules about every
field it shares with the pack (lights, views, material scalars, the
environment's ``cube_size`` and ``intensity``, caster LOD targets and
centers, object placement, names); :func:`check_scene_record` holds the
pack's whole ``scene`` record to them, and :func:`validate_scene_pack` adds
what only a pack has: references from the record to its sections, array
dtypes and shapes against the record, and the values of every array that
reaches the GPU (finite, in range), checked once, on the mapped arrays,
without copies.

Problems are :class:`SchemaError` (a ``ValueError``) carrying the field's
path (``lights[1].radius``) and the reason; callers turn them into their own
one-line error (``ManifestError``, ``PackError``). This module needs numpy and
the standard library only, like the pack reader.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from penumbra_core import records
from penumbra_core.ibl import diffuse_roughness_problem
from penumbra_core.render_settings import IBLSpecularSettings, RenderSettings, SSRSettings, ibl_problem, ssr_problem

#: Largest coordinate, in metres, of anything placed in the world (record vectors and position arrays).
MAX_COORDINATE = 1.0e6
#: Largest magnitude of the other scalars that go to the GPU as float32 (intensities, colours).
MAX_SCALAR = 1.0e9
#: Most particles one light may ask the demo to draw.
MAX_PARTICLES = 65536
#: Largest texture side and largest render size, in pixels (the GL 4.5 guaranteed minimum is 16384).
MAX_TEXTURE_SIZE = 16384
MAX_RENDER_SIZE = 16384
#: Environment cube sides the bake may write: powers of two in this range.
CUBE_SIZE_RANGE = (16, 4096)
#: Slack allowed on unit vectors (normals, tangents) stored as float32.
UNIT_SLACK = 1.001

_FLOAT16_MAX = float(np.finfo(np.float16).max)
_NAME_CHARS = re.compile(r"[A-Za-z0-9_.-]+")
_SHOW_LIMIT = 60


class SchemaError(ValueError):
    """A value the schema refuses: ``field`` is its path (``lights[1].radius``, may be empty)."""

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}" if field else reason)
        self.field, self.reason = field, reason


def show(value: object) -> str:
    """``repr(value)``, cut to a readable length (a hostile value may be a megabyte of JSON)."""
    text = repr(value)
    return text if len(text) <= _SHOW_LIMIT else text[:_SHOW_LIMIT - 3] + "..."


def key_path(path: str, key: object) -> str:
    """``path.key`` for a plain name, ``path[<repr>]`` for anything else (newlines stay escaped)."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    if isinstance(key, str) and _NAME_CHARS.fullmatch(key) and len(key) <= 64:
        return f"{path}.{key}" if path else key
    return f"{path}[{show(key)}]"


def _as_float(value: object) -> float | None:
    """The float of a JSON/TOML number, ``None`` for an integer too large for a float."""
    try:
        return float(value)
    except OverflowError:
        return None


# ----------------------------------------------------------------------------- value rules


class Rule:
    """What one value may be. ``problem`` gives the reason it may not (or ``None``);
    ``convert`` turns an accepted value into the dataclass field's value."""

    def problem(self, value: object) -> str | None:  # pragma: no cover - interface
        raise NotImplementedError

    def convert(self, value: object) -> object:
        return value


@dataclass(frozen=True)
class Text(Rule):
    """A non-empty string, optionally one of ``choices``."""

    choices: tuple[str, ...] | None = None

    def problem(self, value):
        if not isinstance(value, str) or not value:
            return f"must be a non-empty string, got {show(value)}"
        if self.choices is not None and value not in self.choices:
            return f"must be one of {', '.join(self.choices)}; got {show(value)}"
        return None


@dataclass(frozen=True)
class Name(Rule):
    """A record's name: letters, digits, '_', '-' or '.' (it becomes part of section and pass names)."""

    def problem(self, value):
        if not isinstance(value, str) or not value:
            return f"must be a non-empty string, got {show(value)}"
        if not _NAME_CHARS.fullmatch(value):
            return f"{show(value)}: use letters, digits, '_', '-' or '.' only"
        if len(value) > 64:
            return f"{show(value)} is longer than 64 characters"
        return None


@dataclass(frozen=True)
class Boolean(Rule):
    def problem(self, value):
        return None if isinstance(value, bool) else f"must be true or false, got {show(value)}"


@dataclass(frozen=True)
class Number(Rule):
    """A finite number in [minimum, maximum] (``exclusive_minimum``: (minimum, maximum]); stored as float."""

    minimum: float | None = None
    maximum: float | None = MAX_SCALAR
    exclusive_minimum: bool = False

    def problem(self, value):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"must be a number, got {show(value)}"
        number = _as_float(value)
        if number is None or not math.isfinite(number):
            return f"must be finite, got {show(value) if number is None else number}"
        low = self.minimum
        if low is not None and (number < low or (self.exclusive_minimum and number == low)):
            return f"must be {'>' if self.exclusive_minimum else '≥'} {low:g}, got {number:g}"
        if self.maximum is not None and number > self.maximum:
            return f"must be ≤ {self.maximum:g}, got {number:g}"
        return None

    def convert(self, value):
        return float(value)


@dataclass(frozen=True)
class Integer(Rule):
    minimum: int | None = None
    maximum: int | None = None

    def problem(self, value):
        if isinstance(value, bool) or not isinstance(value, int):
            return f"must be an integer, got {show(value)}"
        if self.minimum is not None and value < self.minimum:
            return f"must be ≥ {self.minimum}, got {value}"
        if self.maximum is not None and value > self.maximum:
            return f"must be ≤ {self.maximum}, got {show(value)}"
        return None


@dataclass(frozen=True)
class PowerOfTwo(Rule):
    minimum: int
    maximum: int

    def problem(self, value):
        if isinstance(value, bool) or not isinstance(value, int):
            return f"must be an integer, got {show(value)}"
        if value < self.minimum or value > self.maximum or value & (value - 1):
            return f"must be a power of two from {self.minimum} to {self.maximum}, got {show(value)}"
        return None


@dataclass(frozen=True)
class Vec3(Rule):
    """Three finite numbers. ``low``/``high`` bound each component; ``nonzero`` refuses a zero one."""

    low: float = -MAX_COORDINATE
    high: float = MAX_COORDINATE
    nonzero: bool = False

    def problem(self, value):
        if (not isinstance(value, (list, tuple)) or len(value) != 3
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)):
            return f"must be an array of 3 numbers, got {show(value)}"
        numbers = [_as_float(v) for v in value]
        if any(v is None or not math.isfinite(v) for v in numbers):
            return f"must be finite, got {show(list(value))}"
        if any(not self.low <= v <= self.high for v in numbers):
            if (self.low, self.high) == (0.0, 1.0):
                return f"components must be in [0, 1], got {show(numbers)}"
            if self.low == 0.0:
                return f"must not be negative, got {show(numbers)}"
            return f"components must be within ±{self.high:g}, got {show(numbers)}"
        if self.nonzero and any(v == 0.0 for v in numbers):
            return f"must not be zero, got {show(list(value))}"
        return None

    def convert(self, value):
        return (float(value[0]), float(value[1]), float(value[2]))


@dataclass(frozen=True)
class Optional(Rule):
    """``None`` (JSON null), or a value ``rule`` accepts."""

    rule: Rule

    def problem(self, value):
        return None if value is None else self.rule.problem(value)

    def convert(self, value):
        return None if value is None else self.rule.convert(value)


@dataclass(frozen=True)
class ListOf(Rule):
    """A list (of exactly ``length`` items when set) whose every item ``item`` accepts."""

    item: Rule
    length: int | None = None

    def problem(self, value):
        if not isinstance(value, list):
            return f"must be an array, got {show(value)}"
        if self.length is not None and len(value) != self.length:
            return f"must have {self.length} items, got {len(value)}"
        for index, item in enumerate(value):
            reason = self.item.problem(item)
            if reason:
                return f"item {index} {reason}"
        return None


@dataclass(frozen=True)
class Table(Rule):
    """An object with any keys whose values ``values`` accepts (statistics, settings)."""

    values: Rule | None = None

    def problem(self, value):
        if not isinstance(value, dict):
            return f"must be an object, got {show(value)}"
        if self.values is not None:
            for key, item in value.items():
                reason = self.values.problem(item)
                if reason:
                    return f"{show(key)} {reason}"
        return None


@dataclass(frozen=True)
class Record(Rule):
    """An object with exactly the keys of ``fields`` (``required`` ones present).

    ``check(record) -> (key, reason) | None`` is the cross-field rule, run once
    every field is valid. :func:`check` reports a nested problem by its path.
    """

    fields: Mapping[str, Rule]
    required: tuple[str, ...] = ()
    check: Callable[[dict], tuple[str, str] | None] | None = None

    def problem(self, value):
        try:
            check(value, self, "")
        except SchemaError as exc:
            return str(exc)
        return None


@dataclass(frozen=True)
class Records(Rule):
    """A list of :class:`Record` items, unique by ``name`` when ``unique`` names what they are."""

    record: Record
    unique: str | None = None

    def problem(self, value):
        try:
            check(value, self, "")
        except SchemaError as exc:
            return str(exc)
        return None


def check(value: object, rule: Rule, path: str) -> None:
    """Hold ``value`` to ``rule``; raise :class:`SchemaError` naming the innermost bad field."""
    if isinstance(rule, Optional) and isinstance(rule.rule, (Record, Records)):
        if value is None:
            return
        rule = rule.rule
    if isinstance(rule, Record):
        if not isinstance(value, dict):
            raise SchemaError(path, f"must be an object, got {show(value)}")
        unknown = sorted((key for key in value if key not in rule.fields), key=str)
        if unknown:
            raise SchemaError(path, f"unknown key{'s' if len(unknown) > 1 else ''} "
                                    f"{', '.join(show(key) for key in unknown[:5])}")
        for key in rule.required:
            if key not in value:
                raise SchemaError(key_path(path, key), "is required")
        for key, sub in rule.fields.items():
            if key in value:
                check(value[key], sub, key_path(path, key))
        if rule.check is not None:
            found = rule.check(value)
            if found:
                raise SchemaError(key_path(path, found[0]), found[1])
        return
    if isinstance(rule, Records):
        if not isinstance(value, list):
            raise SchemaError(path, f"must be an array, got {show(value)}")
        names: set[str] = set()
        for index, item in enumerate(value):
            check(item, rule.record, key_path(path, index))
            if rule.unique is not None and "name" in item:
                if item["name"] in names:
                    raise SchemaError(key_path(key_path(path, index), "name"),
                                      f"duplicate {rule.unique} name {show(item['name'])}")
                names.add(item["name"])
        return
    reason = rule.problem(value)
    if reason:
        raise SchemaError(path, reason)


# ----------------------------------------------------------------------------- the shared records

NAME = Name()
POSITION = Vec3()
#: Largest radius of a sphere light, metres.
MAX_RADIUS = 1.0e3


def _light_check(light: dict) -> tuple[str, str] | None:
    kind = light.get("type", records.Light.type)
    if kind == "sphere" and light.get("radius", records.Light.radius) <= 0.0:
        return "radius", "a sphere light needs radius > 0"
    if all(float(c) == 0.0 for c in light.get("direction", (1.0,))):
        return "direction", "must not be the zero vector"
    inner = light.get("inner_cone", records.Light.inner_cone)
    outer = light.get("outer_cone", records.Light.outer_cone)
    if kind == "spot" and not inner < outer:
        return "inner_cone", f"must be less than outer_cone ({outer:g}), got {inner:g}"
    return None


def _view_check(view: dict) -> tuple[str, str] | None:
    if "eye" in view and "target" in view and [float(v) for v in view["eye"]] == [float(v) for v in view["target"]]:
        return "target", "must differ from eye"
    if "up" in view and all(float(v) == 0.0 for v in view["up"]):
        return "up", "must not be the zero vector"
    return None


#: A light (:class:`penumbra_core.records.Light`); the manifest requires more per type (:data:`LIGHT_REQUIRED`).
LIGHT = Record({
    "name": NAME,
    "type": Text(records.LIGHT_TYPES),
    "position": POSITION,
    "color": Vec3(0.0, MAX_SCALAR),
    "intensity": Number(0.0),
    "radius": Number(0.0, MAX_RADIUS),
    "shadow": Text(records.SHADOW_METHODS),
    "particles": Integer(0, MAX_PARTICLES),
    "direction": Vec3(),
    "angular_radius": Number(0.0, records.MAX_ANGULAR_RADIUS),
    "inner_cone": Number(0.0, 90.0),
    "outer_cone": Number(0.0, 90.0, exclusive_minimum=True),
    "range": Number(0.0, MAX_COORDINATE),
}, required=("name",), check=_light_check)

#: The light fields the manifest requires of each light type (besides ``name``).
LIGHT_REQUIRED = {"point": ("position",), "sphere": ("position",), "spot": ("position", "direction"),
                  "directional": ("direction",)}

#: A view (:class:`penumbra_core.records.View`).
VIEW = Record({
    "name": NAME,
    "eye": POSITION,
    "target": POSITION,
    "up": Vec3(),
    "fov": Number(1.0, 179.0),
    "near": Number(0.0, MAX_COORDINATE, exclusive_minimum=True),
}, required=("name", "eye", "target"), check=_view_check)

#: A material's scalars and its texture keys (the pack's ``Material.record()``; no name, it is the key).
def _wrap_slots(material: dict) -> tuple[str, str] | None:
    """A material's ``wrap`` may only name maps it has."""
    for slot in material.get("wrap") or {}:
        if material.get(slot) is None:
            return "wrap", f"{show(slot)} is not a map of this material"
    return None


MATERIAL = Record({
    "base_color": Vec3(0.0, 1.0),
    "metallic": Number(0.0, 1.0),
    "roughness": Number(0.0, 1.0),
    **{slot: Optional(Text()) for slot in records.TEXTURE_SLOTS},
    "alpha_mode": Text(records.ALPHA_MODES),
    "alpha_cutoff": Number(0.0),
    "base_alpha": Number(0.0, 1.0),
    "wrap": Optional(Table(ListOf(Text(records.WRAP_MODES), 2))),
    # emission (linear RGB factor × strength × the sRGB map) and the image-based lighting's occlusion
    "emissive": Vec3(0.0, 1.0),
    "emissive_strength": Number(0.0),
    "occlusion_strength": Number(0.0, 1.0),
}, check=_wrap_slots)


#: ``scale``: one number or three, none zero (the manifest allows the single number).
SCALE = Vec3(nonzero=True)
#: A caster's LOD target: a fraction in (0, 1] or a triangle count ≥ 4 (the manifest's ``lod`` / ``lod_triangles``).
LOD_FRACTION = Number(0.0, 1.0, exclusive_minimum=True)
LOD_TRIANGLES = Integer(4)
#: The environment's cube side and runtime intensity (manifest ``[environment]``).
CUBE_SIZE = PowerOfTwo(*CUBE_SIZE_RANGE)
ENV_INTENSITY = Number(0.0)
FIREFLY_THRESHOLD = Number(0.0)
#: ``[environment] sun = { method, max_radius }``: the extracted sun's shadow method and the largest
#: extent (degrees) a bright region may have to count as a sun (bake/ibl/sun.py).
SUN_METHOD = Text(records.SHADOW_METHODS)
SUN_MAX_RADIUS = Number(0.0, records.MAX_ANGULAR_RADIUS, exclusive_minimum=True)
#: The pack's ``environment.sun``: the sun the bake extracted (bake/ibl/sun.py ``Sun.record``).
SUN = Record({
    "direction": Vec3(-1.0, 1.0),
    "angular_radius": Number(0.0, records.MAX_ANGULAR_RADIUS),
    "color": Vec3(0.0, 1.0),
    "intensity": Number(0.0),
    "texels": Integer(1),
    "extent": Number(0.0, 180.0),
}, required=("direction", "angular_radius", "color", "intensity"))


@dataclass(frozen=True)
class SSRField(Rule):
    """One :class:`SSRSettings` field, held to :func:`ssr_problem` (the manifest's own rule)."""

    name: str

    def problem(self, value):
        if (self.name not in ("steps", "temporal_frames") and isinstance(value, int) and not isinstance(value, bool)
                and _as_float(value) is None):
            return f"must be finite, got {show(value)}"  # ssr_problem's float() would overflow
        return ssr_problem(self.name, value)


#: The pack's ``render.ssr`` object (the manifest's ``[render] ssr_*`` keys).
SSR = Record({name: SSRField(name) for name in SSRSettings.__dataclass_fields__})


@dataclass(frozen=True)
class IBLField(Rule):
    """One :class:`IBLSpecularSettings` field, held to :func:`ibl_problem` (the manifest's own rule)."""

    name: str

    def problem(self, value):
        return ibl_problem(self.name, value)


#: The pack's ``render.ibl`` object (the manifest's ``[render] ibl_*`` keys).
IBL = Record({name: IBLField(name) for name in IBLSpecularSettings.__dataclass_fields__})


_COUNT = Integer(0)
_STATISTIC = Number(0.0, None)

class _Transform(Rule):
    """An instance's object-to-world matrix: 16 numbers, row-major, affine."""

    def problem(self, value):
        reason = ListOf(Number(-MAX_SCALAR), 16).problem(value)
        if reason is None and list(value[12:]) != [0.0, 0.0, 0.0, 1.0]:
            return f"must be affine (last row [0, 0, 0, 1]), got last row {show(list(value[12:]))}"
        return reason


TRANSFORM = _Transform()

#: What an object records of its mesh; an instance's are its shared mesh's, in ``shared.meshes`` (SHARED).
MESH_FIELDS = {
    "source": Text(),
    "triangles": _COUNT,
    "vertices": _COUNT,
    # an imported object (bake/scene_import.py): the part of the source file
    "part": Text(),
}

OBJECT = Record({
    "name": NAME,
    "material": Text(),
    "mesh": Text(),
    **MESH_FIELDS,
    "position": POSITION,
    "rotation": Vec3(),
    "scale": SCALE,
    # an imported object: its world matrix (row-major)
    "matrix": ListOf(Number(-MAX_SCALAR), 16),
    # an instance (docs/pack-format.md, "Instances"): the mesh is in object space, shared; this places it
    "transform": TRANSFORM,
}, required=("name", "material", "mesh"))

#: What a caster records of its geometry (statistics, LOD target); an instance's are in ``shared.casters``.
CASTER_FIELDS = {
    "full": Table(_COUNT),
    "lod": Table(_COUNT),
    "lod_target": Record({"fraction": Optional(LOD_FRACTION), "triangles": Optional(LOD_TRIANGLES)}),
    "hausdorff": Table(_STATISTIC),
}

CASTER = Record({
    "name": NAME,
    "object": NAME,
    "center": POSITION,
    "center_mode": Text(("auto", "manual")),
    **CASTER_FIELDS,
    # an instance: the shared (object-space) sections caster/<geometry>, caster_full/<geometry>, placed by the
    # ``transform`` of its ``object``
    "geometry": NAME,
}, required=("name", "center"))

#: ``scene.shared`` (a scene with instances): the records its instances share, once each. ``meshes``: section
#: prefix (``mesh/<first>``) → the mesh's MESH_FIELDS; ``casters``: geometry name → its CASTER_FIELDS.
SHARED = Record({
    "meshes": Table(Record(MESH_FIELDS)),
    "casters": Table(Record(CASTER_FIELDS)),
}, required=("meshes", "casters"))


def object_report(record: dict, obj: dict) -> dict:
    """``obj`` (an item of ``record["objects"]``) with its mesh's fields: an instance's from ``shared.meshes``."""
    if "transform" not in obj:
        return obj
    return {**record.get("shared", {}).get("meshes", {}).get(obj["mesh"], {}), **obj}


def caster_report(record: dict, caster: dict) -> dict:
    """``caster`` (an item of ``record["casters"]``) with its geometry's fields: an instance's from
    ``shared.casters``."""
    if "geometry" not in caster:
        return caster
    return {**record.get("shared", {}).get("casters", {}).get(caster["geometry"], {}), **caster}


ENVIRONMENT = Record({
    "map": Text(),
    "cube_size": CUBE_SIZE,
    "intensity": ENV_INTENSITY,
    "levels": Integer(1, 13),
    "roughness": ListOf(Number(0.0, 1.0)),
    "samples": ListOf(_COUNT),
    "irradiance_size": Integer(1, MAX_TEXTURE_SIZE),
    "diffuse_roughness": ListOf(Number(0.0, 1.0)),
    "lut_size": Integer(2, MAX_TEXTURE_SIZE),
    "bright_texels": _COUNT,
    "bright_threshold": Optional(_STATISTIC),
    "float16_clamped_texels": _COUNT,
    "source": Record({"width": Integer(1), "height": Integer(1), "layout": Text()}),
    "settings": Table(),
    "sun": Optional(SUN),
}, required=("cube_size", "levels", "irradiance_size", "diffuse_roughness", "lut_size"),
    check=lambda env: next(((key, f"must have {env['levels']} items (levels), got {len(env[key])}")
                            for key in ("roughness", "samples") if key in env and len(env[key]) != env["levels"]),
                           None) or _diffuse_check(env))

RENDER = Record({"ssr": SSR, "ibl": IBL})

#: The pack's whole ``scene`` JSON record.
SCENE = Record({
    "name": NAME,
    "materials": Table(),  # each value is checked as MATERIAL under its own name (below)
    "objects": Records(OBJECT, "object"),
    "casters": Records(CASTER, "caster"),
    "lights": Records(LIGHT, "light"),
    "views": Records(VIEW, "view"),
    "environment": Optional(ENVIRONMENT),
    "render": RENDER,
    "shared": SHARED,
}, required=("materials", "objects", "casters", "lights", "views"))


def check_scene_record(record: object) -> None:
    """Hold a pack's ``scene`` record to :data:`SCENE`: keys, types, ranges, names and references
    within the record (an object's material, a caster's object). Raises :class:`SchemaError`."""
    check(record, SCENE, "")
    for name, material in record["materials"].items():
        where = key_path("materials", name)
        reason = NAME.problem(name)
        if reason:
            raise SchemaError(where, reason)
        check(material, MATERIAL, where)
    for index, obj in enumerate(record["objects"]):
        if obj["material"] not in record["materials"]:
            known = ", ".join(sorted(record["materials"])) or "none defined"
            raise SchemaError(f"objects[{index}].material", f"unknown material {show(obj['material'])} (known: {known})")
    shared = record.get("shared", {"meshes": {}, "casters": {}})
    for index, obj in enumerate(record["objects"]):
        if "transform" in obj and obj["mesh"] not in shared["meshes"]:
            raise SchemaError(f"objects[{index}].mesh", f"an instance's mesh {show(obj['mesh'])} has no record "
                                                       "in shared.meshes")
    objects = {obj["name"]: obj for obj in record["objects"]}
    for index, caster in enumerate(record["casters"]):
        if "object" in caster and caster["object"] not in objects:
            raise SchemaError(f"casters[{index}].object", f"no object named {show(caster['object'])}")
        if "geometry" in caster:
            if "transform" not in objects.get(caster.get("object"), {}):
                raise SchemaError(f"casters[{index}].geometry", "an instance's caster must name its object, "
                                                               "an instance (with a transform)")
            if caster["geometry"] not in shared["casters"]:
                raise SchemaError(f"casters[{index}].geometry", f"{show(caster['geometry'])} has no record in "
                                                               "shared.casters")


# ----------------------------------------------------------------------------- the pack's arrays


@dataclass
class _PackCheck:
    """Checks of the arrays a ``scene`` record names; ``fail(field, reason)`` raises SchemaError."""

    pack: object
    seconds: dict = field(default_factory=dict)

    def section(self, field_path: str, name: object, dtype: str, shape: tuple, *, kind: str = "array",
                ref: str | None = None) -> np.ndarray:
        """The array of section ``name``: of ``kind`` (and ``ref``), ``dtype``, and ``shape``,
        where ``None`` is any size and an int must match."""
        info = self.pack.sections.get(name) if isinstance(name, str) else None
        if info is None:
            raise SchemaError(field_path, f"section {show(name)} is missing")
        label = f"section {name!r}"
        if info.kind != kind:
            raise SchemaError(field_path, f"{label} must be an {kind} section, not {info.kind}")
        if ref is not None and info.ref != ref:
            raise SchemaError(field_path, f"{label} must index {ref!r}, not {info.ref!r}")
        if info.dtype.str != np.dtype(dtype).str:
            raise SchemaError(field_path, f"{label} must be {np.dtype(dtype).str}, not {info.dtype.str}")
        if len(info.shape) != len(shape) or any(want is not None and got != want
                                                for got, want in zip(info.shape, shape)):
            wanted = "(" + ", ".join("n" if want is None else str(want) for want in shape) + ")"
            raise SchemaError(field_path, f"{label} must have shape {wanted}, got {info.shape}")
        return self.pack.array(name)

    def values(self, field_path: str, name: str, array: np.ndarray, low: float, high: float) -> None:
        """Every value finite and in [low, high]: one min and one max pass over the mapped array,
        no copy (NaN propagates through both)."""
        if not array.size:
            return
        if array.dtype == np.float16 and low >= 0.0 and high >= _FLOAT16_MAX:
            # numpy reduces float16 slowly; the bits of a non-negative finite float16 are
            # 0x0000..0x7bff, so one integer max over a view of the same bytes settles it.
            if int(array.view(np.uint16).max()) <= 0x7BFF:
                return
        smallest, largest = float(array.min()), float(array.max())
        if not (math.isfinite(smallest) and math.isfinite(largest)):
            raise SchemaError(field_path, f"section {name!r} holds NaN or infinite values")
        if smallest < low or largest > high:
            raise SchemaError(field_path, f"section {name!r} holds values outside [{low:g}, {high:g}] "
                                          f"(from {smallest:g} to {largest:g})")


def validate_scene_pack(pack) -> dict:
    """The ``scene`` record of ``pack``, checked against the schema and the pack's sections.

    Raises :class:`SchemaError` whose field names the record entry (``objects[2].mesh``);
    ``runtime.scene.load_scene`` prefixes it with the pack and ``scene:``.
    """
    if "scene" not in pack.sections:
        raise SchemaError("", "the pack has no 'scene' section")
    record = pack.json("scene")
    check_scene_record(record)
    arrays = _PackCheck(pack)
    for name, material in record["materials"].items():
        for slot in records.TEXTURE_SLOTS:
            key = material.get(slot)
            if key is not None:
                where = f"{key_path('materials', name)}.{slot}"
                info = pack.sections.get(key)
                arrays.section(where, key, "|u1", (None, None, 4))
                height, width = info.shape[:2]
                if not (1 <= height <= MAX_TEXTURE_SIZE and 1 <= width <= MAX_TEXTURE_SIZE):
                    raise SchemaError(where, f"texture {key!r} is {width}×{height}; each side must be "
                                             f"1 to {MAX_TEXTURE_SIZE}")
    checked: dict[str, tuple[int, int]] = {}  # section prefix → (vertices, triangles): instances share one
    for index, obj in enumerate(record["objects"]):
        where, prefix = f"objects[{index}].mesh", obj["mesh"]
        if prefix in checked:
            for key, actual in zip(("vertices", "triangles"), checked[prefix]):
                if key in obj and obj[key] != actual:
                    raise SchemaError(f"objects[{index}].{key}", f"is {obj[key]}, but the mesh has {actual}")
            continue
        claims = object_report(record, obj)  # an instance's: its shared mesh's, checked here once
        positions = arrays.section(where, f"{prefix}/positions", "<f4", (None, 3))
        count = len(positions)
        normals = arrays.section(where, f"{prefix}/normals", "<f4", (count, 3))
        tangents = arrays.section(where, f"{prefix}/tangents", "<f4", (count, 4))
        uvs = arrays.section(where, f"{prefix}/uvs", "<f4", (count, 2))
        indices = arrays.section(where, f"{prefix}/indices", "<u4", (None, 3), kind="index",
                                 ref=f"{prefix}/positions")
        for key, actual in (("vertices", count), ("triangles", len(indices))):
            if key in claims and claims[key] != actual:
                field_path = f"objects[{index}].{key}" if key in obj else f"{key_path('shared.meshes', prefix)}.{key}"
                raise SchemaError(field_path, f"is {claims[key]}, but the mesh has {actual}")
        checked[prefix] = (count, len(indices))
        arrays.values(where, f"{prefix}/positions", positions, -MAX_COORDINATE, MAX_COORDINATE)
        arrays.values(where, f"{prefix}/normals", normals, -UNIT_SLACK, UNIT_SLACK)
        arrays.values(where, f"{prefix}/tangents", tangents, -UNIT_SLACK, UNIT_SLACK)
        arrays.values(where, f"{prefix}/uvs", uvs, -MAX_COORDINATE, MAX_COORDINATE)
    for index, caster in enumerate(record["casters"]):
        geometry = caster.get("geometry", caster["name"])
        for group, stats in (("caster", "lod"), ("caster_full", "full")):
            where, prefix = f"casters[{index}]", f"{group}/{geometry}"
            if prefix in checked:
                sizes, claims = checked[prefix], caster.get(stats, {})  # a shared geometry's claims: checked once
            else:
                positions = arrays.section(where, f"{prefix}/positions", "<f4", (None, 3))
                adjacency = arrays.section(where, f"{prefix}/adjacency", "<u4", (None, 6), kind="index",
                                           ref=f"{prefix}/positions")
                arrays.values(where, f"{prefix}/positions", positions, -MAX_COORDINATE, MAX_COORDINATE)
                sizes = checked[prefix] = (len(positions), len(adjacency))
                claims = caster_report(record, caster).get(stats, {})
            for key, actual in zip(("vertices", "triangles"), sizes):
                claimed = claims.get(key)
                if claimed is not None and claimed != actual:
                    field_path = (f"{where}.{stats}.{key}" if stats in caster
                                  else f"{key_path('shared.casters', geometry)}.{stats}.{key}")
                    raise SchemaError(field_path, f"is {claimed}, but {prefix} has {actual}")
    if "shadow_centers" in pack.sections:
        centers = arrays.section("casters", "shadow_centers", "<f4", (len(record["casters"]), 3))
        arrays.values("casters", "shadow_centers", centers, -MAX_COORDINATE, MAX_COORDINATE)
    _validate_environment(pack, record.get("environment"), arrays)
    return record


def _diffuse_check(env: dict):
    problem = diffuse_roughness_problem(env["diffuse_roughness"])
    return None if problem is None else ("diffuse_roughness", problem)


def _validate_environment(pack, env: dict | None, arrays: _PackCheck) -> None:
    sections = [name for name in pack.sections if name.startswith("env/")]
    if env is None:
        if sections:
            raise SchemaError("environment", f"is null, but the pack has environment sections ({sections[0]!r}, ...)")
        return
    n, levels = env["cube_size"], env["levels"]
    if n >> (levels - 1) < 1:
        raise SchemaError("environment.levels", f"{levels} mips do not fit a {n}² cube")
    expected = {"env/skybox", "env/irradiance_sh", "env/irradiance", "env/brdf_lut"}
    expected |= {f"env/specular/{m}" for m in range(levels)}
    expected |= {f"env/diffuse/{k}" for k in range(len(env["diffuse_roughness"]))}
    extra = sorted(set(sections) - expected)
    if extra:
        raise SchemaError("environment.levels", f"section {extra[0]!r} is not one of the {levels} mips, "
                          f"the {len(env['diffuse_roughness'])} diffuse cubes or the maps")
    largest = _FLOAT16_MAX
    cubes = [("env/skybox", n), ("env/irradiance", env["irradiance_size"])]
    cubes += [(f"env/specular/{m}", n >> m) for m in range(levels)]
    cubes += [(f"env/diffuse/{k}", env["irradiance_size"]) for k in range(len(env["diffuse_roughness"]))]
    for name, size in cubes:
        cube = arrays.section("environment", name, "<f2", (6, size, size, 4))
        arrays.values("environment", name, cube, 0.0, largest)
    sh = arrays.section("environment", "env/irradiance_sh", "<f4", (9, 3))
    arrays.values("environment", "env/irradiance_sh", sh, -MAX_SCALAR, MAX_SCALAR)
    size = env["lut_size"]
    lut = arrays.section("environment", "env/brdf_lut", "<f4", (size, size, 2))
    arrays.values("environment", "env/brdf_lut", lut, 0.0, 2.0)


def render_settings(record: dict) -> RenderSettings:
    """The :class:`RenderSettings` of a checked record (``None`` or absent: the defaults)."""
    return RenderSettings.from_record(record.get("render"))
