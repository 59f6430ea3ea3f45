"""``penumbra bench scale``: how bake time, pack size and each shadow method's frame time grow with the scene.

The scene is generated here, so the bench needs no file: a closed (p, q) torus
knot tube of about 30k triangles (:func:`knot_mesh`, written as a binary PLY),
N copies of it on a floor in a fixed 8 m × 8 m square in front of the camera
(each copy scaled to its grid cell, so the pixels they cover stay about the
same while their triangles grow with N), optionally 4N more copies *behind* the
camera (whose shadows fall away from the view), and L sphere lights of small
radius above the square (the total intensity is split between them). The
manifest and the mesh go into a temporary folder and are baked through the
normal bake (:func:`bake.pipeline.bake`, no cache; one untimed warm-up bake
first, so that no run pays for the imports), then every method is timed on
that pack with every light drawn by it.

Runs (:func:`plan_runs`): ``counts`` copies in view; each of ``behind``
counts N in view plus 4N behind; each of ``lights`` light counts at N =
``lights_at``. Per run: bake seconds, pack bytes, render and caster triangles,
silhouette edges of the LOD casters seen from each light, and per method the
median frame wall time (``ctx.finish()`` before and after, perf_counter),
after warm-up frames; overall, each in-view N's bake time over that of N = 1
(:func:`bake_ratios`). Compare ratios from one run on one machine.

This module joins the bake and the runtime (as :mod:`penumbra_cli` does), so
that neither package imports the other.
"""

from __future__ import annotations

import math
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

METHODS = ("volume", "map", "izb", "wedge", "soft", "pcss")
FULL = {"counts": (1, 4, 16, 64, 256), "behind": (1, 4, 16, 64, 256), "lights": (1, 2, 4, 8), "lights_at": 16}
QUICK = {"counts": (1, 4), "behind": (1,), "lights": (1, 2), "lights_at": 1}
QUICK_SIZE = (160, 90)  # --quick's frames, unless --size says otherwise
SQUARE_M = 8.0  # side of the square the in-view copies fill, metres
EYE = (0.0, 6.0, 9.0)
TARGET = (0.0, 0.0, -0.5)


def knot_mesh(rings: int = 250, sides: int = 60, p: int = 2, q: int = 3, tube: float = 0.18
              ) -> tuple[np.ndarray, np.ndarray]:
    """A closed, 2-manifold (p, q) torus knot tube of 2·rings·sides triangles, about 1.6 m across at scale 1.

    Returns positions (rings·sides, 3) float32 metres (+Y up, resting on y = 0 after :func:`write_ply`'s
    lift) and faces (2·rings·sides, 3) int32, counter-clockwise seen from outside.
    """
    t = np.linspace(0.0, 2.0 * np.pi, rings, endpoint=False)

    def curve(s):
        r = 0.5 * (2.0 + np.cos(q * s))
        return np.stack([r * np.cos(p * s), 0.5 * np.sin(q * s), r * np.sin(p * s)], -1) * 0.5

    centre = curve(t)
    tangent = curve(t + 1e-4) - curve(t - 1e-4)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.cross(tangent, np.array([0.0, 1.0, 0.0]))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    binormal = np.cross(tangent, normal)
    a = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    ring = np.cos(a)[None, :, None] * normal[:, None, :] + np.sin(a)[None, :, None] * binormal[:, None, :]
    positions = (centre[:, None, :] + tube * ring).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(rings), np.arange(sides), indexing="ij")
    v00 = i * sides + j
    v10 = ((i + 1) % rings) * sides + j
    v01 = i * sides + (j + 1) % sides
    v11 = ((i + 1) % rings) * sides + (j + 1) % sides
    faces = np.concatenate([np.stack([v00, v10, v11], -1).reshape(-1, 3),
                            np.stack([v00, v11, v01], -1).reshape(-1, 3)])
    # orient outward: the first triangle's normal must point away from its ring's centre
    tri = positions[faces[0]]
    if np.dot(np.cross(tri[1] - tri[0], tri[2] - tri[0]), tri[0] - centre[0]) < 0:
        faces = faces[:, ::-1]
    positions -= [0.0, positions[:, 1].min(), 0.0]  # rest on the floor
    return positions.astype(np.float32), np.ascontiguousarray(faces, dtype=np.int32)


def knot_for(triangles: int = 30000) -> tuple[np.ndarray, np.ndarray]:
    """:func:`knot_mesh` with about ``triangles`` triangles (rings : sides = 25 : 6, at least 8 sides)."""
    sides = max(8, round(math.sqrt(triangles / 2 / (25 / 6))))
    return knot_mesh(rings=max(12, round(triangles / 2 / sides)), sides=sides)


def write_ply(path: Path, positions: np.ndarray, faces: np.ndarray) -> Path:
    """Binary little-endian PLY: positions (V, 3) float32, faces (F, 3) int32 (as uchar count + 3 int)."""
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(positions)}\n"
              "property float x\nproperty float y\nproperty float z\n"
              f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    rows = np.zeros(len(faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    rows["n"], rows["v"] = 3, faces
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(np.ascontiguousarray(positions, dtype="<f4").tobytes())
        f.write(rows.tobytes())
    return path


def _grid(count: int, side: float, z0: float) -> list[tuple[float, float, float]]:
    """``count`` cell centres (x, z) in a square of ``side`` metres starting at z0, and the cell size."""
    per_row = max(1, math.ceil(math.sqrt(count)))
    cell = side / per_row
    cells = []
    for k in range(count):
        r, c = divmod(k, per_row)
        cells.append((-side / 2 + (c + 0.5) * cell, z0 + (r + 0.5) * cell, cell))
    return cells


def scene_toml(n_view: int, n_behind: int, lights: int, *, lod: float = 0.25) -> str:
    """The manifest: a floor, ``n_view`` knots in the square in view, ``n_behind`` behind the camera, ``lights``
    sphere lights (radius 0.25 m) on a 3 m circle 8 m above the square's centre."""
    lines = ['[scene]', f'name = "scale_{n_view}_{n_behind}_{lights}"', '',
             '[materials.floor]', 'base_color = [0.7, 0.7, 0.7]', 'roughness = 0.9', '',
             '[materials.knot]', 'base_color = [0.8, 0.35, 0.2]', 'roughness = 0.5', '',
             '[[objects]]', 'name = "floor"', 'mesh = "meshes/floor.obj"', 'material = "floor"', '']
    placed = [("v", x, z, cell) for x, z, cell in _grid(n_view, SQUARE_M, -SQUARE_M / 2)]
    if n_behind:
        placed += [("b", x, z, cell) for x, z, cell in _grid(n_behind, 2 * SQUARE_M, EYE[2] + 2.0)]
    for k, (tag, x, z, cell) in enumerate(placed):
        scale = 0.55 * cell
        lines += ['[[objects]]', f'name = "knot_{tag}{k}"', 'mesh = "meshes/knot.ply"', 'material = "knot"',
                  f'position = [{x:.4f}, 0.0, {z:.4f}]', f'rotation = [0.0, {(37 * k) % 360}.0, 0.0]',
                  f'scale = {scale:.4f}', '[objects.caster]', f'lod = {lod}', '']
    for k in range(lights):
        angle = 2 * math.pi * k / lights
        x, z = (3.0 * math.cos(angle), 3.0 * math.sin(angle)) if lights > 1 else (0.5, 0.5)
        lines += ['[[lights]]', f'name = "light{k}"', 'type = "sphere"', f'position = [{x:.3f}, 8.0, {z:.3f}]',
                  f'intensity = {160.0 / lights:.3f}', 'radius = 0.25', 'shadow = "volume"', '']
    lines += ['[[views]]', 'name = "main"', f'eye = {list(EYE)}', f'target = {list(TARGET)}', 'fov = 55.0', '']
    return "\n".join(lines)


def write_scene(folder: Path, n_view: int, n_behind: int, lights: int, triangles: int = 30000) -> Path:
    """The source folder of one run: scene.toml, meshes/knot.ply (:func:`knot_mesh`), meshes/floor.obj."""
    folder.mkdir(parents=True, exist_ok=True)
    write_ply(folder / "meshes" / "knot.ply", *knot_for(triangles))
    h = 3 * SQUARE_M
    (folder / "meshes" / "floor.obj").write_text(
        f"v {-h} 0 {-h}\nv {h} 0 {-h}\nv {h} 0 {h}\nv {-h} 0 {h}\nf 1 3 2\nf 1 4 3\n")
    (folder / "scene.toml").write_text(scene_toml(n_view, n_behind, lights))
    return folder


def silhouette_edges(casters, light_position) -> int:
    """Edges of ``casters`` (runtime Caster list) between a triangle facing the point ``light_position``
    (3,) metres and one facing away (open edges count once: they are always silhouettes)."""
    total = 0
    light = np.asarray(light_position, np.float64)
    for caster in casters:
        p = caster.positions.astype(np.float64)
        adj = caster.adjacency.astype(np.int64)
        v0, v1, v2 = p[adj[:, 0]], p[adj[:, 2]], p[adj[:, 4]]
        facing = np.einsum("ij,ij->i", np.cross(v1 - v0, v2 - v0), light - v0) > 0
        flips = 0
        for a, b, opposite in ((0, 2, 1), (2, 4, 3), (4, 0, 5)):
            pa, pb, po = p[adj[:, a]], p[adj[:, b]], p[adj[:, opposite]]
            neighbour = np.einsum("ij,ij->i", np.cross(pa - pb, po - pb), light - pb) > 0
            flips += int(np.count_nonzero(neighbour != facing))
        total += flips // 2
    return total


def plan_runs(counts=FULL["counts"], behind=FULL["behind"], lights=FULL["lights"],
              lights_at: int = FULL["lights_at"]) -> list[dict]:
    """The runs, ``{"series", "n_view", "n_behind", "lights"}`` each (each series whole, so a run can repeat)."""
    runs = [{"series": "in view", "n_view": n, "n_behind": 0, "lights": 1} for n in counts]
    runs += [{"series": "behind", "n_view": n, "n_behind": 4 * n, "lights": 1} for n in behind]
    runs += [{"series": "lights", "n_view": lights_at, "n_behind": 0, "lights": k} for k in lights]
    return runs


def _time_methods(pack: Path, methods, size, frames: int, warmup: int) -> dict:
    from runtime.bench import time_frames
    from runtime.gl.context import create_context
    from runtime.pack import open_pack
    from runtime.renderer import Renderer
    from runtime.scene import load_scene

    ctx = create_context()
    try:
        with open_pack(pack) as opened:
            scene = load_scene(opened)
        out = {"render_triangles": int(sum(m.indices.size // 3 for m in scene.meshes)),
               "caster_triangles": int(sum(len(c.adjacency) for c in scene.casters)),
               "silhouette_edges": [silhouette_edges(scene.casters, light.position) for light in scene.lights],
               "frame_ms": {}, "gl_renderer": ctx.info.get("GL_RENDERER")}
        for method in methods:
            shadows = {light.name: method for light in scene.lights}
            renderer = Renderer(ctx, scene, size, shadows=shadows, casters="lod")
            try:
                camera = renderer.camera("main")
                for _ in range(warmup):
                    renderer.render(camera)
                frame_ms, _ = time_frames(ctx, renderer, camera, frames, "wall")
                out["frame_ms"][method] = statistics.median(frame_ms)
            finally:
                renderer.release()
        return out
    finally:
        ctx.release()


def bench_scale(runs: list[dict], *, methods=METHODS, size=(640, 360), frames: int = 3, warmup: int = 1,
                jobs: int = 1, triangles: int = 30000, say=print) -> dict:
    """Every run of ``runs`` (:func:`plan_runs`): a clean bake of its generated scene, then each method timed."""
    from bake.pipeline import Progress, bake

    results = []
    renderer_name = None
    with tempfile.TemporaryDirectory(prefix="penumbra-scale-") as scratch:
        if runs:  # untimed: the first bake of a process also imports the bake's libraries and loads its kernels
            first = runs[0]
            warm = write_scene(Path(scratch) / "warm", first["n_view"], first["n_behind"], first["lights"], triangles)
            bake(warm, Path(scratch) / "warm-out", use_cache=False, jobs=jobs, progress=Progress(quiet=True))
        for index, run in enumerate(runs):
            folder = write_scene(Path(scratch) / f"run{index}", run["n_view"], run["n_behind"], run["lights"],
                                  triangles)
            started = time.perf_counter()
            report = bake(folder, Path(scratch) / f"out{index}", use_cache=False, jobs=jobs,
                          progress=Progress(quiet=True))
            bake_s = time.perf_counter() - started
            timed = _time_methods(report.pack, methods, size, frames, warmup)
            renderer_name = timed.pop("gl_renderer")
            entry = {**run, "instances": run["n_view"] + run["n_behind"], "bake_s": bake_s,
                     "pack_bytes": report.pack.stat().st_size, "steps": len(report.ran), **timed}
            results.append(entry)
            say(f"[{index + 1}/{len(runs)}] {run['series']}: N={run['n_view']} +{run['n_behind']} behind, "
                f"{run['lights']} light(s): bake {bake_s:.1f} s, pack {entry['pack_bytes'] / 2**20:.1f} MiB, "
                + ", ".join(f"{m} {ms:.0f} ms" for m, ms in entry["frame_ms"].items()))
            report.pack.unlink()
    return {
        "benchmark": "scale",
        "bake_ratio": bake_ratios(results),
        "mesh": {"kind": "(2, 3) torus knot tube", "triangles": int(len(knot_for(triangles)[1])), "caster_lod": 0.25},
        "size": list(size),
        "frames": frames,
        "warmup": warmup,
        "frame_clock": "wall time bracketed by ctx.finish()",
        "bake_clock": "wall (time.perf_counter), clean bake (no cache), one process" if jobs == 1
                      else f"wall (time.perf_counter), clean bake (no cache), {jobs} jobs",
        "gl_renderer": renderer_name,
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "python": platform.python_version()},
        "methods": list(methods),
        "results": results,
    }


def bake_ratios(results: list[dict]) -> dict[str, float]:
    """N → bake seconds of the "in view" run of N copies over those of its run of 1 copy (issue 21's target:
    256 copies ≤ 1.5×); empty without that run of 1."""
    in_view = {e["n_view"]: e["bake_s"] for e in results if e["series"] == "in view"}
    if 1 not in in_view:
        return {}
    return {str(n): seconds / in_view[1] for n, seconds in sorted(in_view.items())}


def format_table(result: dict) -> str:
    w, h = result["size"]
    methods = result["methods"]
    lines = [f"scale bench: {result['mesh']['triangles']}-triangle {result['mesh']['kind']} copies, {w}×{h}, "
             f"{result['gl_renderer']}; frame: median of {result['frames']} ({result['frame_clock']})", "",
             f"{'series':<8}{'view':>6}{'behind':>7}{'lights':>7}{'bake s':>8}{'pack MiB':>9}{'casters':>9}"
             f"{'sil.':>8}" + "".join(f"{m:>8}" for m in methods)]
    for e in result["results"]:
        lines.append(f"{e['series']:<8}{e['n_view']:>6}{e['n_behind']:>7}{e['lights']:>7}{e['bake_s']:>8.1f}"
                     f"{e['pack_bytes'] / 2**20:>9.1f}{e['caster_triangles']:>9}{sum(e['silhouette_edges']):>8}"
                     + "".join(f"{e['frame_ms'].get(m, float('nan')):>8.0f}" for m in methods))
    lines.append("(frame columns in ms; sil. = silhouette edges of the LOD casters, summed over the lights)")
    if result.get("bake_ratio"):
        lines.append("bake time against 1 copy (in view): "
                     + ", ".join(f"N={n} {ratio:.2f}×" for n, ratio in result["bake_ratio"].items()))
    return "\n".join(lines)


def run(*, quick: bool = False, counts=None, behind=None, lights=None, lights_at=None, methods=METHODS,
        size=(640, 360), frames: int | None = None, jobs: int = 1, triangles: int = 30000,
        json_path: Path | None = None) -> int:
    """``penumbra bench scale``: each subset given replaces the full (or ``--quick``) one."""
    base = QUICK if quick else FULL
    runs = plan_runs(base["counts"] if counts is None else counts, base["behind"] if behind is None else behind,
                     base["lights"] if lights is None else lights,
                     base["lights_at"] if lights_at is None else lights_at)
    frames = frames if frames is not None else (1 if quick else 3)
    result = bench_scale(runs, methods=methods, size=size, frames=frames, warmup=0 if quick else 1, jobs=jobs,
                         triangles=triangles)
    print(format_table(result))
    if json_path is not None:
        from runtime.bench import write_json_and_plots

        write_json_and_plots(result, json_path, "scale_plots", json_path.with_suffix(".png"))
    return 0
