"""The scene as the runtime sees it: plain arrays and records, no GL.

A :class:`Scene` is built from a pack (:func:`Scene.from_pack`) or directly
from numpy arrays (tests build generated scenes this way). Everything is in
world space: right-handed, +Y up, metres, counter-clockwise front faces. A pack's
instances (one object-space mesh and caster, many ``transform`` records) are placed
in the world here, one RenderMesh and Caster each (:func:`place_mesh`,
:func:`place_caster`), so every pass draws them as it draws any object. Beside
those expanded lists the scene keeps each shared geometry once, in object space,
with its instances' matrices (:class:`InstanceGroup`, ``Scene.mesh_instances``,
``caster_instances``, ``full_caster_instances``): the G-buffer and every shadow method
draw those instanced (docs/frame.md, "Instanced draws").
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

# The records the manifest and the pack share are defined once, in penumbra_core;
# the runtime's names for them stay runtime.scene.Light, .View, .Material, .SHADOW_METHODS.
from penumbra_core.records import LIGHT_TYPES, SHADOW_METHODS, TEXTURE_SLOTS, Light, Material, View
from penumbra_core.render_settings import RenderSettings

__all__ = [
    "SHADOW_METHODS", "LIGHT_TYPES", "Material", "Light", "View", "RenderSettings",
    "RenderMesh", "Caster", "InstanceGroup", "Environment", "Scene", "count_open_slots", "load_scene",
]


@dataclass(frozen=True)
class RenderMesh:
    """A drawable mesh in world space.

    positions (V, 3) float32 metres; normals (V, 3) float32 unit;
    tangents (V, 4) float32 (xyz unit, w = ±1 bitangent sign);
    uvs (V, 2) float32; indices (T, 3) uint32, counter-clockwise.
    """

    name: str
    positions: np.ndarray
    normals: np.ndarray
    tangents: np.ndarray
    uvs: np.ndarray
    indices: np.ndarray
    material: str


@dataclass(frozen=True)
class Caster:
    """A shadow caster: welded positions and a GL_TRIANGLES_ADJACENCY buffer.

    positions (V, 3) float32 world metres; adjacency (T, 6) uint32 laid out
    (v0, adj01, v1, adj12, v2, adj20). An open edge stores the triangle's own
    opposite vertex in its adjacency slot (see docs/pack-format.md).
    center (3,) float32 world: the shadow center used by the soft-shadow gradient.
    """

    name: str
    positions: np.ndarray
    adjacency: np.ndarray
    center: np.ndarray
    open_edges: int = 0
    #: The object (render mesh) this caster is made from; None: the one of the caster's own name.
    #: Its material's alpha decides whether the shadows cut it out (runtime/gpu_scene.py).
    object: str | None = None

    @property
    def triangles(self) -> np.ndarray:
        """(T, 3) uint32 vertex indices, the even slots of the adjacency buffer."""
        return self.adjacency[:, 0::2]

    @property
    def closed(self) -> bool:
        return self.open_edges == 0


@dataclass(frozen=True)
class InstanceGroup:
    """One shared geometry placed several times (an instance group of the pack).

    geometry: the object-space :class:`RenderMesh` or :class:`Caster` (arrays as the pack stores them);
    matrices (N, 4, 4) float64 object-to-world, every one with det > 0 (the bake shares no mirroring
    matrix, bake/pipeline.py instance_groups); members (N,) the indices of the instances' expanded,
    world-space copies in the scene's list (``meshes``, ``casters`` or ``full_casters``), in the order
    of ``matrices``. A render mesh's per-instance material is its member's ``material``.
    """

    geometry: RenderMesh | Caster
    matrices: np.ndarray
    members: tuple[int, ...]


@dataclass(frozen=True)
class Environment:
    """Image-based lighting data (conventions in runtime/ibl.py and docs/ibl.md).

    skybox (6, N, N, 4) float16 linear radiance (faces +X −X +Y −Y +Z −Z);
    irradiance_sh (9, 3) float32 radiance SH coefficients L_lm (l ≤ 2, real
    basis of Ramamoorthi & Hanrahan); irradiance (6, M, M, 4) float16 holding
    E/π (the radiance a white Lambertian reflects); specular: mip chain of
    (6, n, n, 4) float16, mip m at perceptual roughness m/(levels−1);
    brdf_lut (S, S, 2) float32 split-sum (scale A, bias B), x = NdotV,
    y = perceptual roughness, row 0 at roughness 0; diffuse: K cubes (6, M, M, 4)
    float16, cube k the environment through the BRDF's diffuse kernel at perceptual
    roughness ``diffuse_roughness[k]`` (ascending, 0 first, 1 last; bake/ibl/diffuse.py),
    which the lighting interpolates in roughness. Without them (``diffuse == ()``, e.g. a
    hand-made environment) the diffuse is lit by ``irradiance`` at every roughness.
    """

    skybox: np.ndarray
    irradiance_sh: np.ndarray
    irradiance: np.ndarray
    specular: tuple[np.ndarray, ...]
    brdf_lut: np.ndarray
    intensity: float = 1.0  # scale applied to the environment's radiance at runtime (skybox and IBL)
    diffuse: tuple[np.ndarray, ...] = ()
    diffuse_roughness: tuple[float, ...] = ()


@dataclass
class Scene:
    """Everything the runtime draws; arrays may be read-only views of a pack."""

    name: str
    meshes: list[RenderMesh] = field(default_factory=list)
    materials: dict[str, Material] = field(default_factory=dict)
    textures: dict[str, np.ndarray] = field(default_factory=dict)  # (H, W, 4) uint8 RGBA
    casters: list[Caster] = field(default_factory=list)  # reduced LOD
    full_casters: list[Caster] = field(default_factory=list)  # full resolution, same names
    lights: list[Light] = field(default_factory=list)
    views: list[View] = field(default_factory=list)
    environment: Environment | None = None
    render: RenderSettings = field(default_factory=RenderSettings)  # the manifest's [render] table
    #: Shared geometries with their instances (:class:`InstanceGroup`); the members are also in the lists above.
    mesh_instances: list[InstanceGroup] = field(default_factory=list)  # members index ``meshes``
    caster_instances: list[InstanceGroup] = field(default_factory=list)  # members index ``casters``
    full_caster_instances: list[InstanceGroup] = field(default_factory=list)  # members index ``full_casters``

    def light(self, name: str) -> Light:
        for light in self.lights:
            if light.name == name:
                return light
        raise KeyError(name)

    def view(self, name: str) -> View:
        for view in self.views:
            if view.name == name:
                return view
        raise KeyError(name)


def count_open_slots(adjacency: np.ndarray) -> int:
    """Adjacency slots that name the triangle's own opposite vertex: edges the
    geometry shader treats as always-silhouette (boundaries, non-manifold
    leftovers, inconsistent winding, reversed duplicates)."""
    triangles = adjacency[:, 0::2]
    return int(np.count_nonzero(adjacency[:, 1::2] == triangles[:, [2, 0, 1]]))


def validated_scene_record(pack) -> dict:
    """The pack's ``scene`` record after the full semantic check
    (:func:`penumbra_core.schema.validate_scene_pack`); a problem is one :class:`PackError` line."""
    from penumbra_core.schema import SchemaError, validate_scene_pack
    from runtime.pack import PackError

    try:
        return validate_scene_pack(pack)
    except SchemaError as exc:
        raise PackError(f"{pack.path}: scene: {exc}") from None


def instance_matrix(values) -> np.ndarray:
    """(4, 4) float64 object-to-world matrix of a record's ``transform`` (16 numbers, row-major)."""
    return np.asarray(values, dtype=np.float64).reshape(4, 4)


def placed_points(points, matrix: np.ndarray) -> np.ndarray:
    """(N, 3) float32: ``points`` (N, 3) through the (4, 4) float64 ``matrix``, in float64, rounded once."""
    return (np.asarray(points, np.float64) @ matrix[:3, :3].T + matrix[:3, 3]).astype(np.float32)


def place_mesh(mesh: RenderMesh, matrix: np.ndarray) -> RenderMesh:
    """An object-space mesh placed in the world by ``matrix`` (4, 4) float64 (an instance, docs/pack-format.md):
    positions through the matrix, normals through its inverse transpose and tangents through it, both
    renormalised, all in float64 and rounded once to float32; a mirroring matrix (det < 0) reverses the
    winding and the tangents' handedness, as a world-space bake does."""
    linear = matrix[:3, :3]
    mirror = np.linalg.det(linear) < 0.0

    def unit(vectors: np.ndarray) -> np.ndarray:
        length = np.linalg.norm(vectors, axis=1, keepdims=True)
        return (vectors / np.where(length > 0.0, length, 1.0)).astype(np.float32)

    positions = placed_points(mesh.positions, matrix)
    normals = unit(np.asarray(mesh.normals, np.float64) @ np.linalg.inv(linear))  # (M^-T n)^T = n^T M^-1
    tangents = np.asarray(mesh.tangents, np.float64)
    if len(tangents):
        w = tangents[:, 3:4] * (-1.0 if mirror else 1.0)
        tangents = np.concatenate([unit(tangents[:, :3] @ linear.T), w.astype(np.float32)], axis=1)
    indices = np.asarray(mesh.indices)[:, ::-1] if mirror else mesh.indices
    return RenderMesh(name=mesh.name, positions=positions, normals=normals, tangents=tangents.astype(np.float32),
                      uvs=mesh.uvs, indices=np.ascontiguousarray(indices), material=mesh.material)


def place_caster(caster: Caster, matrix: np.ndarray) -> Caster:
    """An object-space caster placed by ``matrix`` (4, 4) float64: positions as :func:`place_mesh` does
    them; a mirroring matrix reverses each triangle, (v0, a01, v1, a12, v2, a20) → (v0, a20, v2, a12, v1, a01)."""
    positions = placed_points(caster.positions, matrix)
    adjacency = caster.adjacency
    if np.linalg.det(matrix[:3, :3]) < 0.0:
        adjacency = np.ascontiguousarray(np.asarray(adjacency)[:, [0, 5, 4, 3, 2, 1]])
    return Caster(name=caster.name, positions=positions, adjacency=adjacency, center=caster.center,
                  open_edges=caster.open_edges, object=caster.object)


def load_scene(pack) -> Scene:
    """Build a :class:`Scene` from an open :class:`runtime.pack.Pack`.

    The ``scene`` record and every section it names are validated first
    (:func:`penumbra_core.schema.validate_scene_pack`: keys, types, ranges,
    references, array dtypes and shapes against the record, finite values in
    every array that reaches the GPU); any problem is one
    :class:`runtime.pack.PackError` line naming the field, e.g.
    ``demo.pack: scene: lights[1].radius: must be ≥ 0, got -1``.
    Arrays are zero-copy read-only views of the mapped pack; keep the pack
    open while the scene is in use.
    """
    from runtime.pack import PackError

    record = validated_scene_record(pack)
    array = pack.array
    try:
        materials = {name: Material.from_record(name, mat) for name, mat in record["materials"].items()}
        textures = {key: array(key) for mat in materials.values()
                    for key in (getattr(mat, slot) for slot in TEXTURE_SLOTS) if key}
        meshes = []
        groups: dict[tuple, tuple[object, list, list]] = {}  # key -> (object-space geometry, matrices, members)

        def share(key, geometry, matrix, member) -> None:
            if np.linalg.det(matrix[:3, :3]) > 0.0:  # the bake shares none other; a mirror stays expanded only
                entry = groups.setdefault(key, (geometry, [], []))
                entry[1].append(matrix)
                entry[2].append(member)

        matrices: dict[str, np.ndarray] = {}  # instance name → its transform (its caster is placed by it too)
        for obj in record["objects"]:
            mesh = RenderMesh(name=obj["name"], material=obj["material"],
                              **{attr: array(f"{obj['mesh']}/{attr}")
                                 for attr in ("positions", "normals", "tangents", "uvs", "indices")})
            if "transform" in obj:
                matrix = matrices[obj["name"]] = instance_matrix(obj["transform"])
                share(("mesh", obj["mesh"]), dataclasses.replace(mesh, name=obj["mesh"]), matrix, len(meshes))
                mesh = place_mesh(mesh, matrix)
            meshes.append(mesh)
        casters, full_casters = [], []
        open_slots: dict[str, int] = {}  # instances share their geometry's count
        for entry in record["casters"]:
            geometry = entry.get("geometry", entry["name"])
            for group, target in (("caster", casters), ("caster_full", full_casters)):
                adjacency = array(f"{group}/{geometry}/adjacency")
                if f"{group}/{geometry}" not in open_slots:
                    open_slots[f"{group}/{geometry}"] = count_open_slots(adjacency)
                caster = Caster(name=entry["name"], positions=array(f"{group}/{geometry}/positions"),
                                adjacency=adjacency, center=np.asarray(entry["center"], dtype=np.float32),
                                open_edges=open_slots[f"{group}/{geometry}"], object=entry.get("object"))
                if "geometry" in entry:  # an instance's: object space, placed by its object's transform
                    matrix = matrices[entry["object"]]
                    share((group, geometry), dataclasses.replace(caster, name=geometry), matrix, len(target))
                    caster = place_caster(caster, matrix)
                target.append(caster)
        lights = [Light.from_record(light) for light in record["lights"]]
        views = [View.from_record(view) for view in record["views"]]
        render = RenderSettings.from_record(record.get("render"))
    except (KeyError, TypeError, ValueError) as exc:  # the schema above should leave nothing for this
        raise PackError(f"{pack.path}: the scene record is malformed ({type(exc).__name__}: {exc})") from exc
    environment = None
    env = record.get("environment")
    if env is not None:
        environment = Environment(
            skybox=array("env/skybox"), irradiance_sh=array("env/irradiance_sh"), irradiance=array("env/irradiance"),
            specular=tuple(array(f"env/specular/{m}") for m in range(env["levels"])), brdf_lut=array("env/brdf_lut"),
            intensity=float(env.get("intensity", 1.0)),
            diffuse=tuple(array(f"env/diffuse/{k}") for k in range(len(env["diffuse_roughness"]))),
            diffuse_roughness=tuple(float(r) for r in env["diffuse_roughness"]))
    instances: dict[str, list[InstanceGroup]] = {"mesh": [], "caster": [], "caster_full": []}
    for (kind, _), (geometry, matrices, members) in groups.items():
        instances[kind].append(InstanceGroup(geometry=geometry, matrices=np.stack(matrices), members=tuple(members)))
    return Scene(name=record.get("name", "scene"), meshes=meshes, materials=materials, textures=textures,
                 casters=casters, full_casters=full_casters, lights=lights, views=views, environment=environment,
                 render=render, mesh_instances=instances["mesh"], caster_instances=instances["caster"],
                 full_caster_instances=instances["caster_full"])
