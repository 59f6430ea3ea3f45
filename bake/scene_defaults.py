"""What the bake adds to an imported scene that says nothing (docs/scene-format.md, "What is added when absent").

``penumbra bake model.glb`` and a manifest with ``scene = "model.glb"`` both go through
:func:`add_defaults`: it adds, each with one info line,

- **views** ``three_quarter`` and ``front`` framing the scene's bounds (:func:`framing_views`) when
  neither the file nor the manifest has a view;
- the **studio environment** (bake/ibl/studio.py) when there is no ``[environment]`` (the manifest
  builds its :class:`~bake.manifest.EnvironmentSpec`; this module only says so);
- a **key light** (:func:`key_light`) when there is no light (and no extracted sun);
- a **ground plane** (:func:`ground_plane`) under a single object or one connected cluster of objects
  (:func:`clusters`) that has no floor of its own (:func:`has_floor`).

A manifest's ``[defaults]`` table turns each off (:class:`DefaultsSpec`); ``--no-ground`` on
``penumbra bake`` / ``penumbra view`` turns the ground off. Everything here is world space, metres,
y up, glTF's front (+Z) facing the front view.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from bake.ibl.studio import studio_irradiance
from bake.scene_records import MaterialSpec, ObjectShape, ObjectSpec, object_shape, unique_name
from penumbra_core import schema
from penumbra_core.errors import PenumbraError
from penumbra_core.records import Light, Material, View

#: Vertical field of view of the default views, degrees, and the aspect they frame for (the window's).
VIEW_FOV = 40.0
VIEW_ASPECT = 16.0 / 9.0
#: The bounding sphere's radius × this is what the frame's inscribed cone holds (a margin round the bounds).
FRAME_MARGIN = 1.1
#: (name, azimuth from +Z towards +X, elevation), degrees, of the default views' eyes round the centre.
VIEW_DIRECTIONS = (("three_quarter", 45.0, 25.0), ("front", 0.0, 10.0))
#: Near plane = this × the eye's distance to the centre, never beyond half-way to the bounding sphere.
NEAR_FRACTION = 1e-3

KEY_LIGHT_NAME = "key"
#: The way the key light travels: from the upper front-left (−X, +Y, +Z) towards the scene.
KEY_DIRECTION = (1.0, -2.0, -1.0)
#: A white Lambert surface facing the key light gets this many times the studio sky's irradiance on it.
KEY_TO_SKY = 2.0

GROUND_NAME = "ground"
#: The ground lies this fraction of the bounds' diagonal below their lowest point ...
GROUND_GAP = 1e-3
#: ... and is a square of half-side this × the bounding sphere's radius, centred under the bounds.
GROUND_HALF_SIDE = 4.0
GROUND_MATERIAL = Material(name=GROUND_NAME, base_color=(0.4, 0.4, 0.4), metallic=0.0, roughness=0.8)
#: Objects whose bounding boxes, grown by this fraction of the scene's diagonal, overlap are connected.
CLUSTER_TOLERANCE = 0.01
#: A planar object at the bottom of the bounds whose normal is within this many degrees of vertical is
#: a floor: the scene then gets no ground.
FLOOR_TILT = 10.0


@dataclass(frozen=True)
class DefaultsSpec:
    """Which defaults may be added (``[defaults]`` of a manifest; all true when absent)."""

    views: bool = True
    environment: bool = True
    light: bool = True
    ground: bool = True

    KEYS = ("views", "environment", "light", "ground")


def bounds_of(shapes) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) (3,) float64 of the union of the :class:`ObjectShape` bounds in ``shapes``."""
    shapes = list(shapes)
    low = np.min([s.low for s in shapes], axis=0)
    high = np.max([s.high for s in shapes], axis=0)
    return low.astype(np.float64), high.astype(np.float64)


def bounding_sphere(low, high) -> tuple[np.ndarray, float]:
    """(centre, radius) of the sphere through the corners of the box [low, high] (radius ≥ 1 mm)."""
    low, high = np.asarray(low, np.float64), np.asarray(high, np.float64)
    return (low + high) * 0.5, max(float(np.linalg.norm(high - low)) * 0.5, 1e-3)


def framing_views(low, high, fov: float = VIEW_FOV) -> list[View]:
    """The default views: from :data:`VIEW_DIRECTIONS`, looking at the bounds' centre, at the distance
    where the bounding sphere (× :data:`FRAME_MARGIN`) fills the inscribed cone of the frame.

    At a vertical fov φ and an aspect a ≥ 1 the frame's inscribed cone has half-angle φ/2 (the
    horizontal half-angle atan(a·tan(φ/2)) is larger), and a sphere of radius r seen from distance d
    subtends a cone of half-angle asin(r/d): d = r·margin / sin(φ/2) puts it inside. The near plane is
    :data:`NEAR_FRACTION` × d, never beyond half the gap d − r to the sphere.
    """
    center, radius = bounding_sphere(low, high)
    distance = radius * FRAME_MARGIN / math.sin(math.radians(fov) * 0.5)
    near = min(NEAR_FRACTION * distance, 0.5 * (distance - radius))
    views = []
    for name, azimuth, elevation in VIEW_DIRECTIONS:
        a, e = math.radians(azimuth), math.radians(elevation)
        direction = np.array([math.sin(a) * math.cos(e), math.sin(e), math.cos(a) * math.cos(e)])
        eye = center + distance * direction
        views.append(View(name=name, eye=tuple(float(v) for v in eye), target=tuple(float(v) for v in center),
                          up=(0.0, 1.0, 0.0), fov=fov, near=float(near)))
    return views


def key_light(environment_intensity: float = 1.0) -> Light:
    """The default key light: directional along :data:`KEY_DIRECTION`, hard (angular radius 0), shadow
    ``volume``; its irradiance is :data:`KEY_TO_SKY` × the studio's irradiance on a surface facing it
    (bake/ibl/studio.py, × the environment's intensity), so a white Lambert surface facing it is lit
    twice as brightly by the key as by the sky."""
    direction = np.asarray(KEY_DIRECTION, dtype=np.float64)
    direction /= np.linalg.norm(direction)
    intensity = KEY_TO_SKY * studio_irradiance(-direction) * environment_intensity
    return Light(name=KEY_LIGHT_NAME, type="directional", direction=tuple(float(v) for v in direction),
                 color=(1.0, 1.0, 1.0), intensity=float(intensity), angular_radius=0.0, shadow="volume")


def clusters(shapes: dict[str, ObjectShape]) -> list[list[str]]:
    """The connected clusters of objects: two objects are connected when their bounding boxes, each grown
    by :data:`CLUSTER_TOLERANCE` × the scene's diagonal, overlap; clusters are the connected components."""
    names = list(shapes)
    if not names:
        return []
    low, high = bounds_of(shapes.values())
    grow = CLUSTER_TOLERANCE * float(np.linalg.norm(high - low))
    lows = np.array([shapes[n].low for n in names]) - grow
    highs = np.array([shapes[n].high for n in names]) + grow
    parent = list(range(len(names)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(names)):
        touching = np.all((lows[i] <= highs) & (lows <= highs[i]), axis=1)
        for j in np.flatnonzero(touching):
            parent[root(int(j))] = root(i)
    groups: dict[int, list[str]] = {}
    for i, name in enumerate(names):
        groups.setdefault(root(i), []).append(name)
    return list(groups.values())


def has_floor(shapes: dict[str, ObjectShape]) -> bool:
    """Whether an object is a floor already: planar, its normal within :data:`FLOOR_TILT` of vertical, its
    top within :data:`CLUSTER_TOLERANCE` × the diagonal of the scene's lowest point."""
    low, high = bounds_of(shapes.values())
    tolerance = CLUSTER_TOLERANCE * float(np.linalg.norm(high - low))
    cos_tilt = math.cos(math.radians(FLOOR_TILT))
    return any(s.planar and abs(s.normal[1]) >= cos_tilt and s.high[1] <= low[1] + tolerance
               for s in shapes.values())


@dataclass(frozen=True)
class GroundPart:
    """The ground's mesh, made by code (an ``ObjectSpec.part``, as a glTF primitive is one): a square in
    the plane y = ``y`` of half-side ``half`` centred at (``x``, ``z``), facing +Y, uv 0…1 across it."""

    x: float
    y: float
    z: float
    half: float
    inputs: tuple[Path, ...] = ()

    @property
    def where(self) -> str:
        return "ground plane (added: docs/scene-format.md)"

    def key(self) -> dict:
        return {"ground": [self.x, self.y, self.z, self.half]}

    def load(self, label: str | None = None):
        from bake.meshio import SourceMesh

        h = self.half
        corners = np.array([[-h, 0.0, -h], [-h, 0.0, h], [h, 0.0, h], [h, 0.0, -h]], dtype=np.float64)
        positions = corners + [self.x, self.y, self.z]
        faces = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)  # counter-clockwise seen from +Y
        uvs = (corners[:, [0, 2]] + h) / (2.0 * h)
        return SourceMesh(positions=positions, faces=faces, uvs=uvs)


def ground_plane(source: Path, shapes: dict[str, ObjectShape], material_names: set[str],
                 object_names: set[str]) -> tuple[MaterialSpec, ObjectSpec]:
    """The ground's material and object (no caster: it is planar), under the bounds of ``shapes``:
    :data:`GROUND_GAP` × the diagonal below their lowest point, :data:`GROUND_HALF_SIDE` × the bounding
    sphere's radius in half-side. ``source`` (the imported file) stands as its mesh file."""
    low, high = bounds_of(shapes.values())
    center, radius = bounding_sphere(low, high)
    y = float(low[1] - GROUND_GAP * np.linalg.norm(high - low))
    material = unique_name(GROUND_MATERIAL.name, material_names)
    name = unique_name(GROUND_NAME, object_names)
    part = GroundPart(x=float(center[0]), y=y, z=float(center[2]), half=GROUND_HALF_SIDE * radius)
    identity = tuple(float(v) for v in np.eye(4).reshape(-1))
    obj = ObjectSpec(name=name, mesh=source, material=material, position=(0.0, 0.0, 0.0),
                     rotation=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0), caster=None, matrix=identity, part=part)
    spec = MaterialSpec(material=Material(name=material, base_color=GROUND_MATERIAL.base_color,
                                          metallic=GROUND_MATERIAL.metallic, roughness=GROUND_MATERIAL.roughness),
                        maps={})
    return spec, obj


def shape_of(obj: ObjectSpec, label: str) -> ObjectShape:
    """The :class:`ObjectShape` of a manifest's own object (its mesh file read, its placement applied)."""
    from bake import meshio, render_mesh

    source = meshio.load_object_mesh(obj, label)
    if obj.matrix is not None:
        matrix = np.asarray(obj.matrix, dtype=np.float64).reshape(4, 4)
    else:
        matrix = render_mesh.object_to_world(obj.position, obj.rotation, obj.scale)
    world = source.positions @ matrix[:3, :3].T + matrix[:3, 3]
    return object_shape(world[np.unique(source.faces)])


@dataclass
class Defaulted:
    """What :func:`add_defaults` gives: the records with the defaults added, whether to add the studio
    environment, and one info line per default added."""

    materials: dict
    objects: tuple
    lights: tuple
    views: tuple
    studio: bool
    notes: list


def add_defaults(source: Path, shapes: dict[str, ObjectShape], materials: dict, objects: tuple, lights: tuple,
                 views: tuple, *, has_environment: bool, has_sun: bool, defaults: DefaultsSpec,
                 environment_intensity: float = 1.0) -> Defaulted:
    """The defaults (module docstring) added to a scene's records; ``shapes`` holds every object's."""
    notes = []
    materials, objects, lights, views = dict(materials), tuple(objects), tuple(lights), tuple(views)
    missing = [obj.name for obj in objects if obj.name not in shapes]
    if missing:
        raise PenumbraError(f"{source}: no shape for objects {', '.join(missing)} (a bake bug)")
    low, high = bounds_of(shapes[obj.name] for obj in objects)
    what = source.name
    if not views and defaults.views:
        views = tuple(framing_views(low, high))
        center, radius = bounding_sphere(low, high)
        notes.append(f"{what}: no views: added {', '.join(v.name for v in views)} framing the bounds "
                     f"(centre {np.round(center, 4).tolist()}, radius {radius:.4g} m, fov {VIEW_FOV:g}°, "
                     f"near {views[0].near:.3g} m)")
    studio = not has_environment and defaults.environment
    if studio:
        notes.append(f"{what}: no [environment]: added the studio environment (soft top light, horizon, "
                     f"darker ground; made by code)")
    if not lights and not has_sun and defaults.light:
        light = key_light(environment_intensity)
        lights = (light,)
        notes.append(f"{what}: no lights: added {light.name!r}, directional from the upper front-left "
                     f"(direction {np.round(light.direction, 4).tolist()}, irradiance {light.intensity:.4g}, "
                     f"shadow volume)")
    if defaults.ground:
        by_name = {obj.name: shapes[obj.name] for obj in objects}
        groups = clusters(by_name)
        if len(groups) == 1 and not has_floor(by_name):
            spec, ground = ground_plane(source, by_name, set(materials), {obj.name for obj in objects})
            materials[spec.name] = spec
            objects = objects + (ground,)
            notes.append(f"{what}: one object cluster and no floor: added the ground plane {ground.name!r} at "
                         f"y = {ground.part.y:.4g} m, {2 * ground.part.half:.4g} m square (--no-ground or "
                         f"[defaults] ground = false turns it off)")
    for view in views:
        try:
            schema.check(asdict(view), schema.VIEW, "")
        except schema.SchemaError as exc:
            raise PenumbraError(f"{source}: the default view {view.name!r}: {exc}") from None
    return Defaulted(materials=materials, objects=objects, lights=lights, views=views, studio=studio, notes=notes)
