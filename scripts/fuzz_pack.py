"""Semantic fuzzing of scene packs: ``python -m scripts.fuzz_pack [--cases N] [--seed S] [--render K]``.

Each case starts from a small scene pack laid out as the bake lays it out
(:func:`base_sections`: textures, meshes, casters with their adjacency,
shadow centers, an environment with its mips and LUT, and the ``scene``
record), applies one to three mutations — to the ``scene`` record (a key
dropped, a value retyped, made negative, zero or huge, a list shortened or
lengthened, a name that exists nowhere, an unknown shadow method) or to the
arrays (NaN, inf or extreme values, another shape or dtype, a section
dropped, renamed, or turned from an index into a plain array) — and writes
the pack again with the project's own :class:`~bake.pack_writer.PackBuilder`,
so every checksum is valid. Then ``open_pack`` + ``load_scene``; the first
``--render`` accepted cases also build a :class:`~runtime.renderer.Renderer`
at 16×16 and draw a frame.

Every case must end in a scene or in one single-line :class:`PenumbraError`
that the schema raised (``<pack>: scene: <field>: <reason>``); anything else is
a *foreign* exception and is printed with its case number and mutations.
The suite runs a few thousand cases (tests/test_fuzz_pack.py); this script
runs as many as you ask for. Exit status 1 when any case failed.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import random
import sys
import tempfile
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bake.adjacency import build_adjacency
from bake.pack_writer import PackBuilder
from penumbra_core.errors import PenumbraError
from penumbra_core.records import SHADOW_METHODS, Light, Material, View
from penumbra_core.render_settings import RenderSettings
from tests.support.geometry import box_faces

RENDER_SIZE = (16, 16)


@dataclass
class Section:
    array: np.ndarray | None  # None for the json record
    kind: str = "array"
    ref: str | None = None


def _box(center, half) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A box: 24 render vertices (positions, normals, uvs) and 12 triangles, counter-clockwise outside."""
    corners, normals, uvs, faces = box_faces()
    return (np.asarray([np.asarray(center) + half * corner for corner in corners], np.float32),
            normals.astype(np.float32), uvs.astype(np.float32), faces.astype(np.uint32))


def _tangents(normals: np.ndarray) -> np.ndarray:
    helper = np.where(np.abs(normals[:, :1]) > 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    t = np.cross(helper, normals)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return np.concatenate([t, np.ones((len(t), 1))], axis=1).astype(np.float32)


def base_sections() -> dict[str, Section]:
    """A valid scene pack's sections (name → Section), ``scene`` record included, in the bake's order."""
    rng = np.random.default_rng(7)
    sections: dict[str, Section] = {}
    checker = (np.indices((8, 8)).sum(axis=0) % 2 * 255).astype(np.uint8)
    sections["texture/checker/base_color_map"] = Section(np.stack([checker] * 3 + [np.full_like(checker, 255)], -1))
    flat = np.zeros((4, 4, 4), np.uint8)
    flat[...] = (128, 128, 255, 255)
    sections["texture/checker/normal_map"] = Section(flat)
    objects, casters, centers = [], [], []
    for name, material, center, half, caster in (("floor", "grey", (0.0, -0.05, 0.0), 2.0, False),
                                                 ("box", "checker", (0.0, 0.5, 0.0), 0.5, True)):
        positions, normals, uvs, faces = _box(center, half if name == "box" else 1.0)
        if name == "floor":
            positions[:, 1] = positions[:, 1] * 0.05 - 0.05
        prefix = f"mesh/{name}"
        sections[f"{prefix}/positions"] = Section(positions)
        sections[f"{prefix}/normals"] = Section(normals)
        sections[f"{prefix}/tangents"] = Section(_tangents(normals.astype(np.float64)))
        sections[f"{prefix}/uvs"] = Section(uvs)
        sections[f"{prefix}/indices"] = Section(faces, "index", f"{prefix}/positions")
        objects.append({"name": name, "material": material, "mesh": prefix, "source": f"meshes/{name}.obj",
                        "position": [0.0, 0.0, 0.0], "rotation": [0.0, 0.0, 0.0], "scale": [1.0, 1.0, 1.0],
                        "triangles": len(faces), "vertices": len(positions)})
        if not caster:
            continue
        welded, inverse = np.unique(positions, axis=0, return_inverse=True)
        welded_faces = inverse.reshape(-1)[faces].astype(np.uint32)
        adjacency = build_adjacency(welded_faces).astype(np.uint32)
        stats = {"degenerate_area": 0, "degenerate_index": 0, "duplicate": 0, "non_manifold_edges": 0,
                 "open_edges": 0, "reversed_duplicate": 0, "triangles": len(adjacency), "vertices": len(welded)}
        for group in ("caster", "caster_full"):
            sections[f"{group}/{name}/positions"] = Section(welded.astype(np.float32))
            sections[f"{group}/{name}/adjacency"] = Section(adjacency, "index", f"{group}/{name}/positions")
        centers.append([float(c) for c in center])
        casters.append({"name": name, "object": name, "center": centers[-1], "center_mode": "auto",
                        "full": dict(stats), "lod": dict(stats), "lod_target": {"fraction": 1.0, "triangles": None},
                        "hausdorff": {"symmetric": 0.0, "diagonal": 1.7, "relative": 0.0}})
    sections["shadow_centers"] = Section(np.asarray(centers, np.float32))
    n, m, lut = 16, 4, 4
    sky = np.concatenate([rng.uniform(0.0, 2.0, (6, n, n, 3)), np.ones((6, n, n, 1))], -1).astype(np.float16)
    sections["env/skybox"] = Section(sky)
    sections["env/irradiance_sh"] = Section(rng.normal(0.0, 0.3, (9, 3)).astype(np.float32))
    sections["env/irradiance"] = Section(np.full((6, m, m, 4), 0.5, np.float16))
    for k in range(2):
        sections[f"env/diffuse/{k}"] = Section(np.full((6, m, m, 4), 0.4 + 0.1 * k, np.float16))
    sections["env/specular/0"] = Section(sky)
    sections["env/specular/1"] = Section(sky[:, ::2, ::2].copy())
    sections["env/brdf_lut"] = Section(rng.uniform(0.0, 1.0, (lut, lut, 2)).astype(np.float32))
    materials = {
        "grey": Material("grey", base_color=(0.5, 0.5, 0.5), roughness=0.7).record(),
        "checker": Material("checker", base_color_map="texture/checker/base_color_map",
                            normal_map="texture/checker/normal_map").record(),
    }
    record = {
        "name": "fuzz",
        "materials": materials,
        "objects": objects,
        "casters": casters,
        "lights": [dataclasses.asdict(Light("key", position=(1.0, 3.0, 1.0), shadow="volume")),
                   dataclasses.asdict(Light("lamp", type="sphere", position=(-1.0, 2.5, 1.0), radius=0.2,
                                            shadow="soft", particles=16))],
        "views": [dataclasses.asdict(View("main", eye=(0.0, 1.5, 4.0), target=(0.0, 0.5, 0.0)))],
        "environment": {"map": "env/sky.exr", "cube_size": n, "intensity": 0.5, "levels": 2,
                        "roughness": [0.0, 1.0], "samples": [0, 64], "irradiance_size": m,
                        "diffuse_roughness": [0.0, 1.0], "lut_size": lut,
                        "bright_texels": 0, "bright_threshold": None, "float16_clamped_texels": 0,
                        "source": {"width": 64, "height": 32, "layout": "equirect"},
                        "settings": {"base_samples": 64}},
        "render": RenderSettings().record(),
    }
    sections["scene"] = Section(None, "json")
    sections["scene"].record = record  # type: ignore[attr-defined]
    return sections


def build(sections: dict[str, Section], record: object) -> bytes | None:
    """The pack bytes, written by PackBuilder; ``None`` when the writer itself refuses the mutation."""
    builder = PackBuilder()
    try:
        for name, section in sections.items():
            if section.kind == "json":
                builder.add_json(name, record)
            else:
                builder.add_array(name, section.array, kind=section.kind, ref=section.ref)
        builder.add_json("metadata", {"format": "penumbra-pack"})
        return builder.to_bytes()
    except ValueError:
        return None  # a programming error to the writer (bad name, index out of range, ...): not a pack


# ----------------------------------------------------------------------------- mutations of the record

ODD_VALUES: tuple = (
    None, True, False, 0, 1, -1, 7, 0.0, -0.0, 0.5, -1.0, 2.5, 1e-320, 1e38, 3.5e38, 1e300, -1e300, 2**63, 10**400,
    "", "x", "volumex", "wedgex", "caster/none", "mesh/box", "mesh/nope", "texture/checker/base_color_map",
    "env/skybox", "sphere", "point", "grey", "none", "a\nb", "ünï", [], [0], [1, 2], [0, 0, 0], [1, 1, 1],
    [1e39, 0, 0], [float(2**70), 0, 0], ["a", "b", "c"], [None, 1, 2], {}, {"a": 1}, {"name": "x"},
)


def _paths(value, path=()):
    yield path
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _paths(item, path + (key,))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from _paths(item, path + (index,))


def _parent(record, path):
    node = record
    for key in path[:-1]:
        node = node[key]
    return node


def mutate_record(rng: random.Random, record: dict, odd: tuple = ODD_VALUES) -> tuple[dict, str]:
    """One mutation of a copy of ``record`` (a JSON/TOML-like tree); returns it and a note."""
    record = copy.deepcopy(record)
    paths = [p for p in _paths(record) if p]
    path = rng.choice(paths)
    parent, key = _parent(record, path), path[-1]
    value = parent[key]
    op = rng.choice(("drop", "retype", "retype", "negate", "huge", "zero", "shorten", "lengthen", "swap",
                     "unknown_key", "method", "rename", "nudge"))
    if op == "drop":
        del parent[key]
    elif op == "retype":
        parent[key] = copy.deepcopy(rng.choice(odd))
    elif op == "negate" and isinstance(value, (int, float)) and not isinstance(value, bool):
        parent[key] = -value if value else -1
    elif op == "negate" and isinstance(value, list) and value and isinstance(value[0], (int, float)):
        parent[key] = [-v if isinstance(v, (int, float)) else v for v in value]
    elif op == "huge":
        parent[key] = rng.choice((1e30, -1e30, 1e308, 2**64, 10**30, 3.4e38))
    elif op == "zero":
        parent[key] = [0.0] * len(value) if isinstance(value, list) else 0
    elif op == "shorten" and isinstance(value, (list, dict)) and value:
        if isinstance(value, list):
            value.pop(rng.randrange(len(value)))
        else:
            del value[rng.choice(list(value))]
    elif op == "lengthen" and isinstance(value, list):
        value.append(copy.deepcopy(value[-1]) if value and rng.random() < 0.7 else rng.choice(odd))
    elif op == "swap":
        other = rng.choice(paths)
        try:
            parent[key] = copy.deepcopy(_parent(record, other)[other[-1]])
        except (KeyError, IndexError, TypeError):
            parent[key] = None
    elif op == "unknown_key" and isinstance(value, dict):
        value[rng.choice(("colour", "extra", "shadows", "Name"))] = 1
    elif op == "method":
        parent[key] = rng.choice(SHADOW_METHODS + ("volumex", "spot", "caster/none", "wedge "))
    elif op == "rename" and isinstance(parent, dict):
        parent[f"{key}_"] = parent.pop(key)
    elif op == "nudge" and isinstance(value, (int, float)) and not isinstance(value, bool):
        parent[key] = value * rng.choice((0.5, 2.0, 10.0, 1e6)) + rng.choice((0, 1, -1))
    else:
        parent[key] = copy.deepcopy(rng.choice(odd))
        op = "retype"
    return record, f"record {op} {'.'.join(map(str, path))}"


# ----------------------------------------------------------------------------- mutations of the arrays

POISON = (np.nan, np.inf, -np.inf, 1e30, -1e30, 65504.0, -65504.0, 3e38)


def mutate_arrays(rng: random.Random, sections: dict[str, Section]) -> str:
    names = [name for name, s in sections.items() if s.kind != "json"]
    name = rng.choice(names)
    section = sections[name]
    array = section.array
    op = rng.choice(("poison", "poison", "poison", "shape", "dtype", "drop", "rename", "unindex", "extra",
                     "empty"))
    if op == "poison" and array.size:
        flat = array.copy().reshape(-1)
        value = rng.choice(POISON)
        if np.issubdtype(flat.dtype, np.integer):
            value = rng.choice((np.iinfo(flat.dtype).max, 0, 1))
        with np.errstate(over="ignore", invalid="ignore"):
            flat[rng.randrange(flat.size)] = value
        section.array = flat.reshape(array.shape)
    elif op == "shape":
        choices = [array[:-1], array[:, :-1] if array.ndim > 1 else array[:0], array.reshape(-1),
                   array.T.copy(), array[None]]
        section.array = rng.choice(choices)
    elif op == "dtype":
        with np.errstate(over="ignore", invalid="ignore"):
            section.array = array.astype(rng.choice((np.float64, np.float16, np.float32, np.int32, np.uint16,
                                                     np.uint8)))
        if section.kind == "index" and not np.issubdtype(section.array.dtype, np.unsignedinteger):
            section.kind, section.ref = "array", None
    elif op == "drop":
        del sections[name]
    elif op == "rename":
        sections[name + "x"] = sections.pop(name)
    elif op == "unindex":
        section.kind, section.ref = "array", None
        if np.issubdtype(array.dtype, np.integer) and array.size:
            flat = array.copy().reshape(-1)
            flat[rng.randrange(flat.size)] = min(rng.choice((10**6, 2**40)), int(np.iinfo(array.dtype).max))
            section.array = flat.reshape(array.shape)
    elif op == "extra":
        sections[rng.choice(("env/specular/2", "env/specular/9", "env/other"))] = Section(
            np.zeros((6, 4, 4, 4), np.float16))
    elif op == "empty":
        section.array = array[:0]
    else:
        op = "none"
    return f"array {op} {name}"


# ----------------------------------------------------------------------------- cases


def record_failure(outcome, number: int, notes: str, exc: Exception, log=None) -> None:
    """Count a foreign exception of case ``number`` by its kind (type and the line that raised it)."""
    frame = traceback.extract_tb(exc.__traceback__)[-1]
    kind = f"{type(exc).__name__} at {Path(frame.filename).name}:{frame.lineno}"
    outcome.kinds[kind] += 1
    outcome.failures.append((number, notes, f"{kind}: {str(exc)[:200]}"))
    if log:
        log(f"case {number}: {notes}: {kind}: {str(exc)[:200]}")


@dataclass
class Outcome:
    accepted: int = 0
    refused: int = 0
    writer_refused: int = 0
    rendered: int = 0
    failures: list = field(default_factory=list)
    kinds: Counter = field(default_factory=Counter)

    def summary(self) -> str:
        return (f"{self.accepted} accepted, {self.refused} refused with one PackError line, "
                f"{self.writer_refused} refused by the writer, {self.rendered} rendered, "
                f"{len(self.failures)} failures")


def make_case(rng: random.Random, base: dict[str, Section]) -> tuple[dict[str, Section], object, list[str]]:
    sections = {name: Section(s.array, s.kind, s.ref) for name, s in base.items()}
    record = base["scene"].record  # type: ignore[attr-defined]
    notes = []
    for _ in range(rng.choice((1, 1, 1, 2, 3))):
        if rng.random() < 0.6:
            record, note = mutate_record(rng, record)
        else:
            note = mutate_arrays(rng, sections)
        notes.append(note)
    if "scene" not in sections:
        sections["scene"] = Section(None, "json")
    return sections, record, notes


def check_pack(path: Path, ctx=None) -> str:
    """Open and load the pack at ``path`` (and render it when ``ctx`` is given).

    Returns ``"accepted"``, ``"rendered"`` or ``"refused"``; raises AssertionError
    for a refusal that is not one schema line, and lets foreign exceptions out.
    """
    from runtime.pack import open_pack
    from runtime.scene import load_scene

    try:
        with open_pack(path) as pack:
            scene = load_scene(pack)
            if ctx is None:
                return "accepted"
            render(ctx, scene)
            return "rendered"
    except PenumbraError as exc:
        message = str(exc)
        assert "\n" not in message, f"a multi-line error: {message!r}"
        assert message.startswith(f"{path}: scene: "), f"not a schema error: {message}"
        return "refused"


def render(ctx, scene) -> None:
    """A 16×16 frame of ``scene`` from its first view (or a default camera); the beauty must have no NaN."""
    from runtime.camera import Camera
    from runtime.renderer import Renderer

    renderer = Renderer(ctx, scene, RENDER_SIZE)
    try:
        camera = renderer.camera() if scene.views else Camera.look((0.0, 1.5, 4.0), (0.0, 0.5, 0.0), RENDER_SIZE,
                                                                   50.0)
        renderer.render(camera)
        beauty = renderer.aov("beauty")
        assert not np.isnan(beauty).any(), "NaN in the beauty of an accepted scene"
    finally:
        renderer.release()


def run(cases: int, seed: int, folder: Path, *, render_count: int = 0, ctx=None, log=None) -> Outcome:
    """``cases`` mutated packs from ``seed``; the first ``render_count`` accepted ones are rendered with ``ctx``."""
    rng = random.Random(seed)
    base = base_sections()
    outcome = Outcome()
    path = folder / "fuzz.pack"
    for number in range(cases):
        sections, record, notes = make_case(rng, base)
        data = build(sections, record)
        if data is None:
            outcome.writer_refused += 1
            continue
        path.write_bytes(data)
        use_ctx = ctx if outcome.rendered < render_count else None
        try:
            result = check_pack(path, use_ctx)
        except Exception as exc:  # noqa: BLE001 - collecting every foreign exception is the point
            record_failure(outcome, number, notes, exc, log)
            continue
        if result == "refused":
            outcome.refused += 1
        else:
            outcome.accepted += 1
            outcome.rendered += result == "rendered"
    return outcome


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m scripts.fuzz_pack", description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--render", type=int, default=50, help="accepted cases to render at 16×16 (needs GL)")
    args = parser.parse_args(argv)
    ctx = None
    if args.render:
        from runtime.gl.context import create_context

        ctx = create_context()
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        outcome = run(args.cases, args.seed, Path(folder), render_count=args.render, ctx=ctx,
                      log=lambda line: print(line, file=sys.stderr))
    print(f"{args.cases} cases in {time.perf_counter() - started:.1f} s: {outcome.summary()}")
    for kind, count in outcome.kinds.most_common():
        print(f"  {count:5d}  {kind}")
    return 1 if outcome.failures else 0


if __name__ == "__main__":
    sys.exit(main())
