"""The records a scene is built from, whoever wrote them: the manifest or an importer.

One module that the manifest (``bake/manifest.py``) and every format reader
(``bake/gltf.py``, ``bake/obj_mtl.py``) import and that imports none of them:
the material, object and caster specs, the scene an importer gives
(:class:`ImportedScene`), the rules for names, and the default caster rule.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from penumbra_core.records import Material


@dataclass(frozen=True)
class MaterialSpec:
    """A material as the manifest gives it: its scalars, and the source file of each map.

    ``material`` has no texture keys yet (the pack names them when it stores
    the textures); ``maps`` is slot name → absolute path of the texture file.
    """

    material: Material
    maps: dict[str, Path]

    @property
    def name(self) -> str:
        return self.material.name


@dataclass(frozen=True)
class CasterSpec:
    lod_fraction: float | None  # exactly one of fraction / triangles is set
    lod_triangles: int | None
    center: tuple[float, float, float] | None  # None means "auto" (bounding-box centre)


@dataclass(frozen=True)
class ObjectSpec:
    name: str
    mesh: Path  # absolute
    material: str
    position: tuple[float, float, float]
    rotation: tuple[float, float, float]  # Euler XYZ, degrees
    scale: tuple[float, float, float]
    caster: CasterSpec | None
    # Imported objects (bake/scene_import.py): the object-to-world matrix (16 floats, row-major; it
    # replaces position/rotation/scale) and the part of ``mesh`` (a glTF primitive, an OBJ material group).
    matrix: tuple[float, ...] | None = None
    part: object | None = None


#: Default caster rule (no caster information): meshes, open or closed, whose world bounding box has at
#: least this diagonal and that are not planar (:func:`is_planar`) cast shadow volumes
#: (docs/scene-format.md, "Default casters"). Open meshes cast exactly (docs/hard-shadows.md).
CASTER_MIN_DIAGONAL = 0.1  # metres
#: ... at full detail up to this many triangles; above, at a quarter of them but never fewer than this.
CASTER_FULL_DETAIL = 1000
#: A mesh is planar (a floor, a wall, a card) when the smallest extent of its principal-axis box is
#: below this fraction of the largest: such meshes do not cast by default.
PLANAR_FRACTION = 0.01


@dataclass(frozen=True)
class ObjectShape:
    """What the defaults need of an object's world-space mesh (bake/scene_defaults.py).

    ``low``, ``high`` (3,) float world metres: its axis-aligned bounds; ``extents`` (3,) the sizes of its
    principal-axis (PCA) box, largest first, and ``axes`` (3, 3) those axes as rows (unit vectors);
    ``planar`` :func:`is_planar` of it.
    """

    low: tuple[float, float, float]
    high: tuple[float, float, float]
    extents: tuple[float, float, float]
    axes: tuple[tuple[float, float, float], ...]

    @property
    def planar(self) -> bool:
        return self.extents[2] < PLANAR_FRACTION * self.extents[0]

    @property
    def normal(self) -> tuple[float, float, float]:
        """The principal axis of least extent (a planar mesh's normal, up to sign)."""
        return self.axes[2]


def object_shape(positions_world: np.ndarray) -> ObjectShape:
    """The :class:`ObjectShape` of a mesh's world vertices (N, 3) (N ≥ 1)."""
    points = np.asarray(positions_world, dtype=np.float64).reshape(-1, 3)
    centered = points - points.mean(axis=0)
    _, vectors = np.linalg.eigh(centered.T @ centered)  # ascending eigenvalues: columns
    axes = vectors[:, ::-1].T  # rows, largest variance first
    projected = centered @ axes.T
    extents = projected.max(axis=0) - projected.min(axis=0)
    order = np.argsort(-extents, kind="stable")
    return ObjectShape(low=tuple(float(v) for v in points.min(axis=0)),
                       high=tuple(float(v) for v in points.max(axis=0)),
                       extents=tuple(float(v) for v in extents[order]),
                       axes=tuple(tuple(float(c) for c in axes[k]) for k in order))


def is_planar(positions_world: np.ndarray) -> bool:
    """Thickness below :data:`PLANAR_FRACTION` of the extent: the smallest extent of the principal-axis box
    of the vertices is below that fraction of the largest."""
    return object_shape(positions_world).planar


def default_caster(positions_world: np.ndarray, faces: np.ndarray, *, cut_out: bool = False):
    """The :class:`CasterSpec` the default rule gives a mesh, or None (does not cast): large enough
    (:data:`CASTER_MIN_DIAGONAL`) and not planar (:func:`is_planar`), open or closed. A planar mesh
    whose material cuts out (``cut_out``: alpha ``MASK``, a leaf card, a fence) casts all the same: its
    shadow is the shape of its alpha, not of the card. (A ``BLEND`` pane, glass, does not.)"""
    if len(faces) == 0:
        return None
    used = np.asarray(positions_world)[np.unique(np.asarray(faces).reshape(-1))]
    diagonal = float(np.linalg.norm(used.max(axis=0) - used.min(axis=0)))
    if diagonal < CASTER_MIN_DIAGONAL or (is_planar(used) and not cut_out):
        return None
    if len(faces) <= CASTER_FULL_DETAIL:
        return CasterSpec(lod_fraction=1.0, lod_triangles=None, center=None)
    return CasterSpec(lod_fraction=None, lod_triangles=max(CASTER_FULL_DETAIL, len(faces) // 4), center=None)


def is_closed(positions: np.ndarray, faces: np.ndarray) -> bool:
    """Every edge, after welding vertices at equal float32 positions, is shared by exactly two triangles."""
    _, weld = np.unique(positions.astype(np.float32), axis=0, return_inverse=True)
    tri = weld.reshape(-1)[faces]
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    if len(tri) == 0:
        return False
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def safe_name(text: str | None, fallback: str) -> str:
    """``text`` with every character a name may not hold replaced by '_' (``fallback`` when empty)."""
    name = "".join(c if c.isalnum() or c in "_-." else "_" for c in (text or "").strip())
    return name or fallback


def unique_name(name: str, taken: set[str]) -> str:
    """``name``, or ``name-2``, ``name-3``, ... the first not in ``taken``; added to ``taken``."""
    candidate, n = name, 2
    while candidate in taken:
        candidate, n = f"{name}-{n}", n + 1
    taken.add(candidate)
    return candidate


@dataclass
class ImportedScene:
    """What an importer (glTF or OBJ/MTL) gives: the manifest reads it (bake/scene_import.py)."""

    source: Path
    name: str
    materials: dict = field(default_factory=dict)  # name → MaterialSpec
    objects: list = field(default_factory=list)  # ObjectSpec (caster None)
    default_casters: dict = field(default_factory=dict)  # object name → CasterSpec | None (the default rule)
    shapes: dict = field(default_factory=dict)  # object name → ObjectShape (world bounds, planarity)
    lights: list = field(default_factory=list)
    views: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
