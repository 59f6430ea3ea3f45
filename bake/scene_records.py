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


#: Default caster rule (no caster information): closed meshes whose world bounding box has at least
#: this diagonal cast shadow volumes (docs/scene-format.md, "Default casters").
CASTER_MIN_DIAGONAL = 0.1  # metres
#: ... at full detail up to this many triangles; above, at a quarter of them but never fewer than this.
CASTER_FULL_DETAIL = 1000


def default_caster(positions_world: np.ndarray, faces: np.ndarray):
    """The :class:`CasterSpec` the default rule gives a mesh, or None (does not cast)."""
    if len(faces) == 0:
        return None
    diagonal = float(np.linalg.norm(positions_world.max(axis=0) - positions_world.min(axis=0)))
    if diagonal < CASTER_MIN_DIAGONAL or not is_closed(positions_world, faces):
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
    lights: list = field(default_factory=list)
    views: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
