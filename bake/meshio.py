"""Reading source meshes (OBJ, PLY, STL, glTF/GLB) through trimesh.

This is the I/O edge of the mesh bake: it turns a file into plain arrays and
reports unreadable files as one-line errors. Everything after it is pure.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bake.deps import require
from penumbra_core.errors import PenumbraError


@dataclass(frozen=True)
class SourceMesh:
    """A mesh as stored in its file, in object space.

    positions (N, 3) float64 metres; faces (T, 3) int64 counter-clockwise;
    uvs (N, 2) float64 or None. Vertices are split wherever the file splits
    them (UV and normal seams), which the caster bake welds again.
    """

    positions: np.ndarray
    faces: np.ndarray
    uvs: np.ndarray | None


def load_mesh(path: Path, what: str) -> SourceMesh:
    """Load ``path``; ``what`` names it in errors (e.g. ``objects[2].mesh (meshes/box.obj)``)."""
    trimesh = require("trimesh", "loading meshes")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False, maintain_order=True)
    except Exception as exc:  # noqa: BLE001 - trimesh's parsers raise many types; we name the file
        raise PenumbraError(f"{what}: cannot read mesh: {type(exc).__name__}: {exc}") from exc
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
    positions = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64).reshape(-1, 3)
    if len(faces) == 0 or len(positions) == 0:
        raise PenumbraError(f"{what}: the mesh is empty (no triangles)")
    uvs = None
    visual = getattr(loaded, "visual", None)
    uv = getattr(visual, "uv", None) if visual is not None and visual.kind == "texture" else None
    if uv is not None and len(uv) == len(positions):
        uvs = np.asarray(uv, dtype=np.float64)
    return SourceMesh(positions=positions, faces=faces, uvs=uvs)


def load_object_mesh(obj, what: str) -> SourceMesh:
    """The source mesh of a manifest object: its whole file, or the part an importer named.

    ``obj.part`` (bake/gltf.py ``GltfPart``, bake/obj_mtl.py ``ObjPart``) reads one glTF
    primitive or the faces of one OBJ material; its errors already name the file and the part.
    """
    part = getattr(obj, "part", None)
    if part is None:
        return load_mesh(obj.mesh, what)
    source = part.load(what)
    if len(source.faces) == 0 or len(source.positions) == 0:
        raise PenumbraError(f"{what} {part.where}: the mesh is empty (no triangles)")
    return source
