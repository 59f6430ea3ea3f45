"""``penumbra inspect``: what a pack holds, and its casters exported for outside tools."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from penumbra_core.schema import caster_report, object_report
from runtime.errors import PenumbraError
from runtime.pack import FORMAT_VERSION, Pack
from runtime.scene import Caster, instance_matrix, place_caster, validated_scene_record


def summarize(pack: Pack) -> dict:
    """A JSON-able summary: sizes, sections, objects, casters with their edge statistics, lights, views."""
    scene = validated_scene_record(pack) if "scene" in pack.sections else {}
    total = pack.path.stat().st_size
    casters = []
    for entry in scene.get("casters", []):
        entry = caster_report(scene, entry)  # an instance's statistics are its shared geometry's
        casters.append({
            "name": entry["name"],
            "triangles_full": entry["full"]["triangles"],
            "triangles_lod": entry["lod"]["triangles"],
            "open_edges": entry["full"]["open_edges"],
            "non_manifold_edges": entry["full"]["non_manifold_edges"],
            "open_edges_lod": entry["lod"]["open_edges"],
            "degenerate_triangles": entry["full"]["degenerate_index"] + entry["full"]["degenerate_area"],
            "duplicate_triangles": entry["full"]["duplicate"],
            "hausdorff_m": entry["hausdorff"]["symmetric"],
            "hausdorff_relative": entry["hausdorff"]["relative"],
            "center": entry["center"],
            "center_mode": entry["center_mode"],
            "geometry": entry.get("geometry", entry["name"]),  # instances share their caster sections
        })
    instances: dict[str, list[str]] = {}
    for obj in scene.get("objects", []):
        if "transform" in obj:
            instances.setdefault(obj["mesh"], []).append(obj["name"])
    return {
        "pack": str(pack.path),
        "bytes": total,
        "format_version": FORMAT_VERSION,  # the reader accepts no other
        "scene": scene.get("name"),
        "sections": [{"name": info.name, "kind": info.kind, "dtype": info.dtype.str,
                      "shape": list(info.shape), "bytes": info.length} for info in pack.sections.values()],
        "objects": [{"name": o["name"], "triangles": object_report(scene, o)["triangles"], "material": o["material"]}
                    for o in scene.get("objects", [])],
        "casters": casters,
        "instances": [{"mesh": mesh, "objects": names} for mesh, names in instances.items()],
        "lights": [{"name": l["name"], "type": l["type"], "shadow": l["shadow"]} for l in scene.get("lights", [])],
        "sun": _sun(scene.get("environment"), scene.get("lights", [])),
        "views": [v["name"] for v in scene.get("views", [])],
        "tools": pack.metadata.get("tools", {}),
    }


def _sun(environment: dict | None, lights: list) -> dict | None:
    """What ``[environment] sun = "extract"`` found (the environment record's ``sun``: the map's own
    intensity), with ``light_intensity`` that of the light ``sun`` (scaled by the environment's
    intensity, as the runtime scales the maps); ``{"found": False}`` when it found none, None when the
    pack's bake did not look for one."""
    if environment is None or environment.get("settings", {}).get("sun", "none") != "extract":
        return None
    sun = environment.get("sun")
    if sun is None:
        return {"found": False}
    light = next((light for light in lights if light.get("name") == "sun"), {})
    return {"found": True, **sun, "light_intensity": light.get("intensity")}


def format_summary(summary: dict) -> str:
    """The human-readable table printed by ``penumbra inspect``."""
    lines = [
        f"{summary['pack']}: scene {summary['scene']!r}, format v{summary['format_version']}, "
        f"{summary['bytes'] / 2**20:.2f} MiB in {len(summary['sections'])} sections",
        "",
        f"{'caster':<14}{'triangles':>10}{'lod':>9}{'open':>7}{'non-man.':>9}{'Hausdorff':>12}{'rel.':>9}  center",
    ]
    for c in summary["casters"]:
        center = ", ".join(f"{v:.3f}" for v in c["center"])
        lines.append(f"{c['name']:<14}{c['triangles_full']:>10}{c['triangles_lod']:>9}{c['open_edges']:>7}"
                     f"{c['non_manifold_edges']:>9}{c['hausdorff_m']:>10.4f} m{c['hausdorff_relative']:>9.2%}"
                     f"  ({center}) {c['center_mode']}")
    lines.append("")
    lines.append("objects: " + ", ".join(f"{o['name']} ({o['triangles']} tris)" for o in summary["objects"]))
    for group in summary.get("instances", []):
        lines.append(f"instances: {group['mesh']} × {len(group['objects'])} ({', '.join(group['objects'])})")
    lines.append("lights:  " + ", ".join(f"{l['name']} ({l['type']}, {l['shadow']})" for l in summary["lights"]))
    sun = summary.get("sun")
    if sun is not None:
        if sun["found"]:
            direction = ", ".join(f"{v:.4f}" for v in sun["direction"])
            colour = ", ".join(f"{v:.3f}" for v in sun["color"])
            lines.append(f"sun:     extracted: direction ({direction}), angular radius {sun['angular_radius']:.3f}°, "
                         f"intensity {sun['intensity']:.4g} × colour ({colour}) in the map"
                         + (f", {sun['light_intensity']:.4g} as the light (× the environment's intensity)"
                            if sun.get("light_intensity") is not None else ""))
        else:
            lines.append("sun:     extraction found no compact bright region (the maps keep all the light)")
    lines.append("views:   " + ", ".join(summary["views"]))
    lines.append("tools:   " + ", ".join(f"{k} {v}" for k, v in sorted(summary["tools"].items())))
    return "\n".join(lines)


def write_ply(path: Path, positions: np.ndarray, triangles: np.ndarray) -> None:
    """Binary little-endian PLY: float32 x y z per vertex, uchar-counted uint32 faces."""
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment written by penumbra inspect --export\n"
        f"element vertex {len(positions)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(triangles)}\nproperty list uchar uint vertex_indices\nend_header\n"
    )
    faces = np.zeros(len(triangles), dtype=[("n", "u1"), ("v", "<u4", (3,))])
    faces["n"] = 3
    faces["v"] = triangles
    with open(path, "wb") as handle:
        handle.write(header.encode("ascii"))
        handle.write(np.ascontiguousarray(positions, dtype="<f4").tobytes())
        handle.write(faces.tobytes())


def export(pack: Pack, folder: Path) -> list[Path]:
    """Write each LOD caster as ``<name>.ply`` (world space; an instance's placed by its transform) and
    ``<name>_adjacency.npy`` (uint32, T×6), plus ``shadow_centers.json``. Returns the files written."""
    scene = validated_scene_record(pack)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PenumbraError(f"{folder}: cannot create export folder: {exc.strerror}") from exc
    written = []
    centers = {}
    transforms = {o["name"]: o["transform"] for o in scene.get("objects", []) if "transform" in o}
    for entry in scene.get("casters", []):
        name = entry["name"]
        geometry = entry.get("geometry", name)
        positions = pack.array(f"caster/{geometry}/positions")
        adjacency = pack.array(f"caster/{geometry}/adjacency")
        if "geometry" in entry:  # an instance: its shared object-space caster, placed as the runtime places it
            placed = place_caster(Caster(name, positions, adjacency, center=np.asarray(entry["center"], np.float32)),
                                  instance_matrix(transforms[entry["object"]]))
            positions, adjacency = placed.positions, placed.adjacency
        ply = folder / f"{name}.ply"
        write_ply(ply, positions, adjacency[:, 0::2])
        npy = folder / f"{name}_adjacency.npy"
        np.save(npy, np.ascontiguousarray(adjacency, dtype=np.uint32), allow_pickle=False)
        centers[name] = {"center": entry["center"], "mode": entry["center_mode"]}
        written += [ply, npy]
    centers_path = folder / "shadow_centers.json"
    centers_path.write_text(json.dumps(centers, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    written.append(centers_path)
    if "env/skybox" in pack.sections:
        written += export_environment(pack, folder)
    return written


#: File-name spelling of the cube faces +X −X +Y −Y +Z −Z (runtime.ibl.FACE_NAMES).
FACE_FILE_NAMES = ("px", "nx", "py", "ny", "pz", "nz")


def export_environment(pack: Pack, folder: Path) -> list[Path]:
    """Write the IBL cubes as float32 RGB EXR faces (row 0 = the face's top row, docs/ibl.md):
    ``env_skybox_<face>.exr``, ``env_irradiance_<face>.exr`` (E/π), ``env_specular_<mip>_<face>.exr``,
    and ``env_brdf_lut.exr`` (R = A, G = B; top row = roughness 0)."""
    from runtime.images import exr_bytes, write_image

    written = []
    cubes = [("env_skybox", "env/skybox"), ("env_irradiance", "env/irradiance")]
    cubes += [(f"env_specular_{name.rsplit('/', 1)[1]}", name) for name in pack.names("env/specular/")]
    for stem, section in cubes:
        cube = pack.array(section)
        for face, face_name in enumerate(FACE_FILE_NAMES):
            path = folder / f"{stem}_{face_name}.exr"
            write_image(path, exr_bytes(cube[face, :, :, :3]))
            written.append(path)
    if "env/brdf_lut" in pack.sections:
        path = folder / "env_brdf_lut.exr"
        write_image(path, exr_bytes(pack.array("env/brdf_lut"), ("R", "G")))
        written.append(path)
    return written
