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

from bake import adjacency, lod, mesh, meshio, images, render_mesh
from bake.cache import StepResult
from bake.manifest import ObjectSpec

RENDER_MESH_VERSION = 1
CASTER_VERSION = 1
TEXTURE_VERSION = 1


@contextmanager
def _stage(timings: dict | None, name: str):
    start = time.perf_counter()
    try:
        yield
    finally:
        if timings is not None:
            timings[name] = timings.get(name, 0.0) + time.perf_counter() - start


def _matrix(obj: ObjectSpec) -> np.ndarray:
    return render_mesh.object_to_world(obj.position, obj.rotation, obj.scale)


def _load(obj: ObjectSpec, label: str, timings) -> meshio.SourceMesh:
    with _stage(timings, "load"):
        source = meshio.load_mesh(obj.mesh, label)
        mesh.check_finite(source.positions, label)
    return source


def bake_render_mesh(obj: ObjectSpec, label: str, timings: dict | None = None) -> StepResult:
    """World-space render arrays of one object (see :func:`render_mesh.build_render_mesh`)."""
    source = _load(obj, label, timings)
    with _stage(timings, "render_mesh"):
        arrays = render_mesh.build_render_mesh(source.positions, source.faces, source.uvs, _matrix(obj))
    record = {"vertices": len(arrays["positions"]), "triangles": len(arrays["indices"])}
    return StepResult(arrays=arrays, record=record)


def bake_caster(obj: ObjectSpec, label: str, timings: dict | None = None, progress=None) -> StepResult:
    """Welded full and reduced-LOD casters with adjacency, their reports and the Hausdorff distance.

    Arrays: ``full_positions`` (V,3) float32 world, ``full_adjacency`` (T,6) uint32,
    ``positions`` and ``adjacency`` for the LOD; record: reports, LOD target,
    Hausdorff distances (metres), the shadow center.
    """
    source = _load(obj, label, timings)
    matrix = _matrix(obj)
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
