"""OBJ with its MTL materials → Penumbra materials and one object per material used.

The OBJ is read here (``v``, ``vt``, ``f`` with polygons fanned into
triangles, negative indices, ``usemtl``, ``mtllib``; normals are recomputed
by the bake), the MTL too. The mapping of MTL statements (docs/scene-format.md,
"OBJ with MTL"):

- ``Kd`` → ``base_color`` (clamped to [0, 1]); ``map_Kd`` → ``base_color_map`` (``Kd`` multiplies it, as in MTL);
- ``norm`` → ``normal_map``; ``map_Bump``/``bump`` → ``normal_map`` when the image is a normal map
  (coloured, blue-dominant), otherwise (a grey height map) a warning;
- ``Pr`` → ``roughness``; else ``Ns`` → ``roughness = 1 − sqrt(Ns / 1000)`` (the inverse of Blender's
  exporter, Ns clamped to [0, 1000]); neither → 0.5;
- ``Pm`` → ``metallic`` (else 0);
- ``map_Pr`` / ``map_Pm`` → one ``metallic_roughness_map`` (G from ``map_Pr``, B from ``map_Pm``, the other
  channel 255), so that the factors multiply them as in glTF;
- ``Ke`` → ``emissive`` (linear RGB; a component above 1 moves the largest into
  ``emissive_strength``, which keeps the radiance); ``map_Ke`` → ``emissive_map`` (sRGB; ``Ke``
  multiplies it, 1 without ``Ke``);
- transparency (``d`` < 1, ``Tr`` > 0, ``map_d``) and any other statement are named in one warning line each.

Texture paths are relative to the MTL and must stay inside the source folder.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from bake.scene_records import (ImportedScene, MaterialSpec, ObjectSpec, default_caster, object_shape, safe_name,
                                unique_name)
from penumbra_core.errors import PenumbraError
from penumbra_core.records import Material
from penumbra_core.schema import MAX_SCALAR

TEXTURE_SUFFIXES = (".png", ".jpg", ".jpeg", ".exr", ".tif", ".tiff")
_KNOWN = {"newmtl", "Kd", "Ka", "Ks", "Ns", "Ni", "illum", "map_Kd", "map_Bump", "bump", "norm", "Pr", "Pm",
          "map_Pr", "map_Pm", "d", "Tr", "map_d", "Ke", "map_Ke", "map_Ka", "map_Ks", "map_Ns"}
_IGNORED_QUIETLY = {"Ka", "Ks", "Ni", "illum", "map_Ka", "map_Ks"}  # no Penumbra meaning; documented


class ObjError(PenumbraError):
    """An OBJ or MTL that cannot be imported; one line naming the file, the line and the reason."""


@dataclass(frozen=True)
class ObjPart:
    """The faces of one OBJ that use one material (``ObjectSpec.part``)."""

    file: Path
    material: str | None  # the usemtl name; None for faces before any usemtl
    inputs: tuple[Path, ...] = ()

    @property
    def where(self) -> str:
        return f"usemtl {self.material}" if self.material is not None else "faces without usemtl"

    def key(self) -> dict:
        return {"usemtl": self.material}

    def load(self, label: str | None = None):
        parsed = _parse_obj_cached(str(self.file), self.file.stat().st_mtime_ns, self.file.stat().st_size)
        positions, uvs, groups = parsed
        corners = groups.get(self.material)
        if corners is None or len(corners) == 0:
            raise ObjError(f"{self.file}: {self.where}: no faces")
        return _split(positions, uvs, corners)


def _split(positions: np.ndarray, uvs: np.ndarray | None, corners: np.ndarray):
    """(T, 3, 2) corner (v, vt) index pairs → SourceMesh with a vertex per distinct pair."""
    from bake.meshio import SourceMesh

    pairs = corners.reshape(-1, 2)
    unique, inverse = np.unique(pairs, axis=0, return_inverse=True)
    faces = inverse.reshape(-1, 3).astype(np.int64)
    out_uvs = None
    if uvs is not None and len(uvs) and np.all(unique[:, 1] >= 0):
        out_uvs = uvs[unique[:, 1]]
    return SourceMesh(positions=positions[unique[:, 0]], faces=faces, uvs=out_uvs)


@lru_cache(maxsize=8)
def _parse_obj_cached(path: str, mtime: int, size: int):
    positions, uvs, groups, _ = parse_obj(Path(path))
    return positions, uvs, groups


def parse_obj(path: Path):
    """(positions (N,3), uvs (M,2) or None, {usemtl name: (T,3,2) int64 corners}, [mtllib names])."""
    positions, uvs, mtllibs = [], [], []
    groups: dict[str | None, list] = {}
    current: list = groups.setdefault(None, [])
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise ObjError(f"{path}: cannot read: {exc.strerror}") from exc
    for number, line in enumerate(text.splitlines(), start=1):
        parts = line.split("#", 1)[0].split()
        if not parts:
            continue
        keyword, args = parts[0], parts[1:]
        try:
            if keyword == "v":
                positions.append([float(a) for a in args[:3]])
            elif keyword == "vt":
                uvs.append([float(a) for a in (args + ["0"])[:2]])
            elif keyword == "f":
                corners = []
                for token in args:
                    fields = token.split("/")
                    v = int(fields[0])
                    v = v - 1 if v > 0 else len(positions) + v
                    t = -1
                    if len(fields) > 1 and fields[1]:
                        t = int(fields[1])
                        t = t - 1 if t > 0 else len(uvs) + t
                    if not 0 <= v < len(positions) or (t != -1 and not 0 <= t < len(uvs)):
                        raise ObjError(f"{path}: line {number}: face index {token!r} out of range")
                    corners.append((v, t))
                for k in range(1, len(corners) - 1):
                    current.append((corners[0], corners[k], corners[k + 1]))
            elif keyword == "usemtl":
                current = groups.setdefault(" ".join(args), [])
            elif keyword == "mtllib":
                mtllibs.append(" ".join(args))
        except ValueError as exc:
            raise ObjError(f"{path}: line {number}: cannot parse {line.strip()!r}") from exc
    arrays = {name: np.asarray(faces, dtype=np.int64).reshape(-1, 3, 2) for name, faces in groups.items() if faces}
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    uv = np.asarray(uvs, dtype=np.float64).reshape(-1, 2) if uvs else None
    return pos, uv, arrays, mtllibs


def _texture(mtl: Path, root: Path, value: str, number: int) -> Path:
    """A map statement's file (the last argument after options such as ``-bm 1``), resolved against the MTL."""
    args = value.split()
    name = args[-1] if args else ""
    relative = Path(name)
    if not name or relative.is_absolute():
        raise ObjError(f"{mtl}: line {number}: {name!r}: texture paths must be relative to the MTL")
    resolved = (mtl.parent / relative).resolve()
    if not resolved.is_relative_to(root):
        raise ObjError(f"{mtl}: line {number}: {name!r} leaves the source folder {root}")
    if resolved.suffix.lower() not in TEXTURE_SUFFIXES:
        raise ObjError(f"{mtl}: line {number}: {name!r}: unsupported file type; expected one of "
                       f"{', '.join(TEXTURE_SUFFIXES)}")
    if not resolved.is_file():
        raise ObjError(f"{mtl}: line {number}: {name!r}: no such file")
    return resolved


def parse_mtl(path: Path, root: Path) -> dict[str, dict]:
    """``newmtl`` name → {statement: (value, line number)}; map paths resolved and checked."""
    materials: dict[str, dict] = {}
    current = None
    for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), start=1):
        parts = line.split("#", 1)[0].split(None, 1)
        if not parts:
            continue
        keyword, value = parts[0], (parts[1].strip() if len(parts) > 1 else "")
        if keyword == "newmtl":
            current = materials.setdefault(value, {})
            continue
        if current is None:
            raise ObjError(f"{path}: line {number}: {keyword} before any newmtl")
        if keyword.startswith("map_") or keyword in ("bump", "norm"):
            current[keyword] = (_texture(path, root, value, number), number)
        else:
            current[keyword] = (value, number)
    return materials


@dataclass(frozen=True)
class MetallicRoughnessSource:
    """``map_Pr`` and ``map_Pm`` combined into one glTF-packed map (G roughness, B metallic)."""

    roughness: Path | None
    metallic: Path | None
    where: str

    @property
    def inputs(self) -> tuple[Path, ...]:
        return tuple(p for p in (self.roughness, self.metallic) if p is not None)

    def key(self) -> dict:
        return {"combine": "metallic_roughness", "roughness": self.roughness is not None,
                "metallic": self.metallic is not None}


def bake_combined_texture(source: MetallicRoughnessSource, label: str, timings: dict | None = None):
    """(H, W, 4) uint8: R 255, G the roughness map's grey, B the metallic map's (nearest-resampled to the first)."""
    from bake import images
    from bake.cache import StepResult

    start = time.perf_counter()
    grey = {}
    for channel, path in (("roughness", source.roughness), ("metallic", source.metallic)):
        if path is not None:
            grey[channel] = images.read_texture(path, f"{label} map_{'Pr' if channel == 'roughness' else 'Pm'}")[..., 0]
    first = next(iter(grey.values()))
    height, width = first.shape
    out = np.full((height, width, 4), 255, np.uint8)
    for channel, index in (("roughness", 1), ("metallic", 2)):
        if channel in grey:
            image = grey[channel]
            rows = np.arange(height) * image.shape[0] // height
            cols = np.arange(width) * image.shape[1] // width
            out[..., index] = image[rows][:, cols]
    if timings is not None:
        timings["textures"] = timings.get("textures", 0.0) + time.perf_counter() - start
    return StepResult(arrays={"pixels": out}, record={"width": width, "height": height})


def is_normal_map(path: Path, what: str) -> bool:
    """A tangent-space normal map: coloured (not grey) and blue-dominant; a grey image is a height map."""
    from bake import images

    pixels = images.read_texture(path, what)[..., :3].astype(np.int16)
    grey = np.all(np.abs(pixels[..., 0] - pixels[..., 1]) <= 2) and np.all(np.abs(pixels[..., 1] - pixels[..., 2]) <= 2)
    return (not grey) and float(pixels[..., 2].mean()) > 0.6 * 255


def roughness_from_ns(ns: float) -> float:
    """``Ns`` → perceptual roughness: 1 − sqrt(Ns / 1000), Ns clamped to [0, 1000] (inverse of Blender's exporter)."""
    return 1.0 - (min(max(ns, 0.0), 1000.0) / 1000.0) ** 0.5


def _material(name: str, statements: dict, mtl: Path, warn) -> tuple[Material, dict]:
    def number(key, default):
        if key not in statements:
            return default
        value, line = statements[key]
        try:
            return float(value.split()[0])
        except (ValueError, IndexError) as exc:
            raise ObjError(f"{mtl}: line {line}: {key}: not a number: {value!r}") from exc

    kd = statements.get("Kd")
    base = (0.8, 0.8, 0.8)
    if kd is not None:
        try:
            values = [float(v) for v in kd[0].split()[:3]]
            base = tuple(min(max(v, 0.0), 1.0) for v in (values * 3 if len(values) == 1 else values))
        except ValueError as exc:
            raise ObjError(f"{mtl}: line {kd[1]}: Kd: not a colour: {kd[0]!r}") from exc
    if "Pr" in statements:
        roughness = number("Pr", 0.5)
    elif "Ns" in statements:
        roughness = roughness_from_ns(number("Ns", 0.0))
    else:
        roughness = 0.5
    metallic = number("Pm", 0.0)
    maps = {}
    if "map_Kd" in statements:
        maps["base_color_map"] = statements["map_Kd"][0]
    normal = statements.get("norm")
    for key in ("map_Bump", "bump"):
        if normal is None and key in statements:
            path, line = statements[key]
            if is_normal_map(path, f"{mtl}: line {line}: {key}"):
                normal = statements[key]
            else:
                warn(f"{mtl}: newmtl {name}: {key} {path.name} is a height (bump) map, not a normal map: not used")
    if normal is not None:
        maps["normal_map"] = normal[0]
    if "map_Pr" in statements or "map_Pm" in statements:
        maps["metallic_roughness_map"] = MetallicRoughnessSource(
            roughness=statements.get("map_Pr", (None,))[0], metallic=statements.get("map_Pm", (None,))[0],
            where=f"{mtl}: newmtl {name}: map_Pr/map_Pm")
        # The map carries the value; the factors multiply it (1.0 unless the MTL also gives Pr / Pm).
        if "Pr" not in statements and "map_Pr" in statements:
            roughness = 1.0
        if "Pm" not in statements and "map_Pm" in statements:
            metallic = 1.0
    transparent = ("d" in statements and number("d", 1.0) < 1.0) or ("Tr" in statements and number("Tr", 0.0) > 0.0)
    if transparent or "map_d" in statements:
        warn(f"{mtl}: newmtl {name}: transparency (d / Tr / map_d) is not supported: rendered opaque")
    emission = _emission(statements, mtl)
    if "map_Ke" in statements:
        maps["emissive_map"] = statements["map_Ke"][0]
    unknown = sorted(set(statements) - _KNOWN)
    if unknown:
        warn(f"{mtl}: newmtl {name}: statements {', '.join(unknown)} are not supported: ignored")
    material = Material(name=name, base_color=base, metallic=min(max(metallic, 0.0), 1.0),
                        roughness=min(max(roughness, 0.0), 1.0), **emission)
    return material, maps


def _emission(statements: dict, mtl: Path) -> dict:
    """The :class:`Material` emission fields of ``Ke`` (and ``map_Ke``): ``emissive`` in [0, 1] and
    ``emissive_strength`` with ``emissive`` × ``emissive_strength`` = Ke; Ke (1, 1, 1) under a
    ``map_Ke`` without ``Ke``; {} when there is no emission."""
    if "Ke" in statements:
        value, line = statements["Ke"]
        try:
            ke = [float(v) for v in value.split()[:3]]
        except ValueError as exc:
            raise ObjError(f"{mtl}: line {line}: Ke: not a colour: {value!r}") from exc
        ke = ke * 3 if len(ke) == 1 else ke
        if len(ke) != 3 or not all(math.isfinite(v) and v >= 0.0 for v in ke):
            raise ObjError(f"{mtl}: line {line}: Ke: must be 1 or 3 finite numbers ≥ 0, got {value!r}")
    elif "map_Ke" in statements:
        ke = [1.0, 1.0, 1.0]
    else:
        return {}
    largest = max(ke)
    if largest == 0.0:
        return {}
    if largest <= 1.0:
        return {"emissive": tuple(ke)}
    return {"emissive": tuple(v / largest for v in ke), "emissive_strength": min(largest, MAX_SCALAR)}


def import_obj(path: Path, root: Path | None = None) -> ImportedScene:
    """An OBJ and its ``mtllib`` materials (see the module docstring); raises :class:`ObjError`."""

    path = Path(path).resolve()
    root = Path(root).resolve() if root is not None else path.parent
    scene = ImportedScene(source=path, name=safe_name(path.stem, "scene"))
    positions, uvs, groups, mtllibs = parse_obj(path)
    if not groups:
        raise ObjError(f"{path}: no faces")
    mtl_statements: dict[str, dict] = {}
    mtl_files = []
    for lib in mtllibs:
        mtl = (path.parent / lib).resolve()
        if not mtl.is_relative_to(root):
            raise ObjError(f"{path}: mtllib {lib!r} leaves the source folder {root}")
        if not mtl.is_file():
            raise ObjError(f"{path}: mtllib {lib!r}: no such file")
        mtl_files.append(mtl)
        for name, statements in parse_mtl(mtl, root).items():
            mtl_statements.setdefault(name, (mtl, statements))
    material_names: set[str] = set()
    object_names: set[str] = set()
    by_usemtl: dict[str | None, str] = {}
    default_name = None
    for usemtl in groups:
        if usemtl is None or usemtl not in mtl_statements:
            if usemtl is not None:
                scene.warnings.append(f"{path}: usemtl {usemtl}: no such material in "
                                      f"{', '.join(mtllibs) or 'any mtllib'}: the default material")
            if default_name is None:
                default_name = unique_name("obj_default", material_names)
                scene.materials[default_name] = MaterialSpec(material=Material(name=default_name), maps={})
            by_usemtl[usemtl] = default_name
            continue
        mtl, statements = mtl_statements[usemtl]
        name = unique_name(safe_name(usemtl, "material"), material_names)
        material, maps = _material(name, statements, mtl, scene.warnings.append)
        scene.materials[name] = MaterialSpec(material=material, maps=maps)
        by_usemtl[usemtl] = name
    several = len(groups) > 1
    for usemtl, corners in groups.items():
        material = by_usemtl[usemtl]
        stem = safe_name(path.stem, "mesh")
        name = unique_name(f"{stem}.{safe_name(usemtl, 'default')}" if several else stem, object_names)
        part = ObjPart(file=path, material=usemtl, inputs=tuple(mtl_files))
        geometry = _split(positions, uvs, corners)
        scene.objects.append(ObjectSpec(name=name, mesh=path, material=material, position=(0.0, 0.0, 0.0),
                                        rotation=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0), caster=None,
                                        part=part))
        scene.default_casters[name] = default_caster(geometry.positions, geometry.faces,
                                                     cut_out=scene.materials[material].material.alpha_mode == "MASK")
        scene.shapes[name] = object_shape(geometry.positions[np.unique(geometry.faces)])
    return scene
