"""The scene loader's semantic checks (penumbra_core/schema.py; issue 13).

Every pack here is written by PackBuilder with valid checksums, so the pack
reader accepts it and only ``load_scene``'s validation can refuse it: one
``PackError`` line ``<pack>: scene: <field>: <reason>``.
"""

from __future__ import annotations

import copy
import tracemalloc

import numpy as np
import pytest

from bake import pack_writer
from penumbra_core.records import SHADOW_METHODS
from penumbra_core.schema import validate_scene_pack
from runtime.pack import PackError, open_pack
from runtime.scene import load_scene
from scripts import fuzz_pack


def write(tmp_path, edit_record=None, edit_sections=None, name="case.pack"):
    sections = fuzz_pack.base_sections()
    record = copy.deepcopy(sections["scene"].record)
    if edit_record:
        edit_record(record)
    if edit_sections:
        edit_sections(sections)
    data = fuzz_pack.build(sections, record)
    assert data is not None, "the writer refused the case"
    path = tmp_path / name
    path.write_bytes(data)
    return path


def refusal(path) -> str:
    with open_pack(path) as pack, pytest.raises(PackError) as info:
        load_scene(pack)
    message = str(info.value)
    assert "\n" not in message
    prefix = f"{path}: scene: "
    assert message.startswith(prefix), message
    return message[len(prefix):]


def setter(path, value):
    def edit(record):
        node = record
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return edit


def dropper(path):
    def edit(record):
        node = record
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
    return edit


RECORD_CASES = [
    # the crashes of the issue, each now one line
    (setter(["materials"], []), "materials: must be an object, got []"),
    (setter(["environment"], 1.5), "environment: must be an object, got 1.5"),
    (setter(["lights", 0, "intensity"], [1.0]), "lights[0].intensity: must be a number, got [1.0]"),
    (setter(["lights", 1, "shadow"], "volumex"),
     f"lights[1].shadow: must be one of {', '.join(SHADOW_METHODS)}; got 'volumex'"),
    (setter(["lights", 0, "shadow"], "caster/none"), "lights[0].shadow: must be one of"),
    (setter(["lights", 0, "type"], "torch"), "lights[0].type: must be one of point, sphere, directional, spot; got 'torch'"),
    (setter(["views", 0, "fov"], 0), "views[0].fov: must be ≥ 1, got 0"),
    (setter(["views", 0, "eye"], [0.0, 0.5, 0.0]), "views[0].target: must differ from eye"),
    (setter(["views", 0, "up"], [0, 0, 0]), "views[0].up: must not be the zero vector"),
    (setter(["lights", 0, "position"], [1, 2]), "lights[0].position: must be an array of 3 numbers, got [1, 2]"),
    # values that made no sense
    (setter(["lights", 1, "radius"], -1.0), "lights[1].radius: must be ≥ 0, got -1"),
    (setter(["lights", 1, "radius"], 0.0), "lights[1].radius: a sphere light needs radius > 0"),
    (setter(["lights", 0, "color"], [1, -1, 1]), "lights[0].color: must not be negative"),
    (setter(["lights", 0, "position"], [0, 1e30, 0]), "lights[0].position: components must be within ±1e+06"),
    (setter(["lights", 0, "particles"], 10**9), "lights[0].particles: must be ≤ 65536"),
    (setter(["lights", 0, "intensity"], 10**400), "lights[0].intensity: must be finite"),
    (setter(["materials", "grey", "roughness"], "0.5"), "materials.grey.roughness: must be a number, got '0.5'"),
    (setter(["materials", "grey", "base_color"], [2, 0, 0]), "materials.grey.base_color: components must be in [0, 1]"),
    (setter(["views", 0, "near"], 0), "views[0].near: must be > 0, got 0"),
    (setter(["render", "ssr", "steps"], 0), "render.ssr.steps: must be in [1, 1024], got 0"),
    (setter(["environment", "intensity"], -2), "environment.intensity: must be ≥ 0, got -2"),
    (dropper(["environment", "diffuse_roughness"]), "environment.diffuse_roughness: is required"),
    (setter(["environment", "diffuse_roughness"], [0.0, 0.5]),
     "environment.diffuse_roughness: must start at 0 and end at 1, got 0.0 … 0.5"),
    (setter(["environment", "diffuse_roughness"], [0.0, 1.0, 1.0]),
     "environment.diffuse_roughness: must increase strictly"),
    (setter(["environment", "diffuse_roughness"], [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 1.0]),
     "environment.diffuse_roughness: must have 1 to 6 items, got 7"),
    (setter(["environment", "diffuse_roughness"], [0.0, 0.3, 1.0]),
     "environment: section 'env/diffuse/2' is missing"),
    (setter(["environment", "cube_size"], 48), "environment.cube_size: must be a power of two from 16 to 4096"),
    # keys
    (dropper(["lights", 0, "name"]), "lights[0].name: is required"),
    (dropper(["objects"]), "objects: is required"),
    (setter(["lights", 0, "colour"], [1, 1, 1]), "lights[0]: unknown key 'colour'"),
    (setter(["lights", 1, "name"], "key"), "lights[1].name: duplicate light name 'key'"),
    (setter(["views", 0, "name"], "a b"), "views[0].name: 'a b': use letters, digits"),
    # references
    (setter(["objects", 0, "material"], "nope"), "objects[0].material: unknown material 'nope' (known: checker, grey)"),
    (setter(["objects", 1, "mesh"], "mesh/nope"), "objects[1].mesh: section 'mesh/nope/positions' is missing"),
    (setter(["casters", 0, "name"], "floor"), "casters[0]: section 'caster/floor/positions' is missing"),
    (setter(["casters", 0, "object"], "ghost"), "casters[0].object: no object named 'ghost'"),
    (setter(["materials", "checker", "normal_map"], "texture/none"),
     "materials.checker.normal_map: section 'texture/none' is missing"),
    (setter(["materials", "checker", "base_color_map"], "mesh/box/positions"),
     "materials.checker.base_color_map: section 'mesh/box/positions' must be |u1, not <f4"),
    # consistency of the record with the arrays
    (setter(["objects", 0, "vertices"], 5), "objects[0].vertices: is 5, but the mesh has 24"),
    (setter(["casters", 0, "lod", "triangles"], 11), "casters[0].lod.triangles: is 11, but caster/box has 12"),
    (setter(["environment", "cube_size"], 32),
     "environment: section 'env/skybox' must have shape (6, 32, 32, 4), got (6, 16, 16, 4)"),
    (setter(["environment", "levels"], 3), "environment.roughness: must have 3 items (levels), got 2"),
    (setter(["environment"], None), "environment: is null, but the pack has environment sections"),
]


@pytest.mark.parametrize("edit, expected", RECORD_CASES, ids=[expected.split(":")[0] for _, expected in RECORD_CASES])
def test_record_problems_are_one_line_naming_the_field(tmp_path, edit, expected):
    assert refusal(write(tmp_path, edit)).startswith(expected)


def _poison(name, index, value):
    def edit(sections):
        array = sections[name].array.astype(sections[name].array.dtype, copy=True)
        array.reshape(-1)[index] = value
        sections[name].array = array
    return edit


def _replace(name, function, kind=None):
    def edit(sections):
        sections[name].array = function(sections[name].array)
        if kind is not None:
            sections[name].kind, sections[name].ref = kind, None
    return edit


ARRAY_CASES = [
    (_poison("mesh/box/positions", 4, np.nan), "objects[1].mesh: section 'mesh/box/positions' holds NaN or infinite values"),
    (_poison("mesh/floor/normals", 0, np.inf), "objects[0].mesh: section 'mesh/floor/normals' holds NaN or infinite"),
    (_poison("mesh/floor/normals", 0, 3.0), "objects[0].mesh: section 'mesh/floor/normals' holds values outside"),
    (_poison("mesh/box/uvs", 1, -np.inf), "objects[1].mesh: section 'mesh/box/uvs' holds NaN or infinite"),
    (_poison("caster/box/positions", 2, 1e30), "casters[0]: section 'caster/box/positions' holds values outside"),
    (_poison("env/skybox", 17, np.nan), "environment: section 'env/skybox' holds NaN or infinite values"),
    (_poison("env/specular/1", 3, -1.0), "environment: section 'env/specular/1' holds values outside [0, 65504]"),
    (_poison("env/irradiance_sh", 0, np.inf), "environment: section 'env/irradiance_sh' holds NaN"),
    (_poison("env/brdf_lut", 0, np.nan), "environment: section 'env/brdf_lut' holds NaN"),
    (_poison("shadow_centers", 0, np.nan), "casters: section 'shadow_centers' holds NaN"),
    (_replace("mesh/box/normals", lambda a: a[:-1]), "objects[1].mesh: section 'mesh/box/normals' must have shape (24, 3), got (23, 3)"),
    (_replace("mesh/box/positions", lambda a: a.astype(np.float64)), "objects[1].mesh: section 'mesh/box/positions' must be <f4, not <f8"),
    (_replace("caster/box/adjacency", lambda a: a[:, :3]), "casters[0]: section 'caster/box/adjacency' must have shape (n, 6)"),
    (_replace("caster/box/adjacency", lambda a: a, kind="array"),
     "casters[0]: section 'caster/box/adjacency' must be an index section, not array"),
    (_replace("texture/checker/base_color_map", lambda a: a[..., :3]),
     "materials.checker.base_color_map: section 'texture/checker/base_color_map' must have shape (n, n, 4)"),
    (_replace("texture/checker/normal_map", lambda a: a[:0]), "materials.checker.normal_map: texture 'texture/checker/normal_map' is 4×0"),
    (_replace("env/irradiance", lambda a: a[:, :2, :2]), "environment: section 'env/irradiance' must have shape (6, 4, 4, 4)"),
    (_replace("shadow_centers", lambda a: a[:0]), "casters: section 'shadow_centers' must have shape (1, 3), got (0, 3)"),
    (lambda sections: sections.pop("env/brdf_lut"), "environment: section 'env/brdf_lut' is missing"),
    (lambda sections: sections.update({"env/specular/2": sections["env/specular/1"]}),
     "environment.levels: section 'env/specular/2' is not one of the 2 mips, the 2 diffuse cubes or the maps"),
    (_poison("env/diffuse/1", 5, np.nan), "environment: section 'env/diffuse/1' holds NaN or infinite values"),
    (_replace("env/diffuse/0", lambda a: a[:, :2, :2]), "environment: section 'env/diffuse/0' must have shape (6, 4, 4, 4)"),
]


@pytest.mark.parametrize("edit, expected", ARRAY_CASES, ids=[str(i) for i in range(len(ARRAY_CASES))])
def test_array_problems_are_one_line_naming_the_section(tmp_path, edit, expected):
    assert refusal(write(tmp_path, edit_sections=edit)).startswith(expected)


def test_an_infinite_number_in_hand_written_json_is_refused(tmp_path, monkeypatch):
    """Strict JSON refuses ``Infinity``, but ``1e400`` parses as inf: the schema refuses it."""
    original = pack_writer.canonical_json
    monkeypatch.setattr(pack_writer, "canonical_json",
                        lambda obj: original(obj).replace(b'"INFINITE"', b"1e400"))
    path = write(tmp_path, setter(["lights", 0, "intensity"], "INFINITE"))
    assert refusal(path) == "lights[0].intensity: must be finite, got inf"


def test_an_older_bare_pack_still_loads(tmp_path):
    builder = pack_writer.PackBuilder()
    builder.add_json("scene", {"name": "bare", "materials": {}, "objects": [], "casters": [], "lights": [],
                               "views": []})
    path = tmp_path / "bare.pack"
    path.write_bytes(builder.to_bytes())
    with open_pack(path) as pack:
        scene = load_scene(pack)
    assert scene.name == "bare" and scene.environment is None and not scene.meshes


def test_array_checks_read_the_mapping_without_copies(tmp_path):
    """One min and one max pass per array: validation allocates nothing near the size of the arrays."""
    rng = np.random.default_rng(3)
    count = 400_000  # 4.8 MB of positions, 4.8 MB of normals

    def big_floor(sections):
        sections["mesh/floor/positions"].array = rng.uniform(-5, 5, (count, 3)).astype(np.float32)
        normals = np.zeros((count, 3), np.float32)
        normals[:, 1] = 1.0
        sections["mesh/floor/normals"].array = normals
        sections["mesh/floor/tangents"].array = np.tile(np.float32([1, 0, 0, 1]), (count, 1))
        sections["mesh/floor/uvs"].array = np.zeros((count, 2), np.float32)
        sections["env/skybox"].array = np.ones((6, 16, 16, 4), np.float16)

    path = write(tmp_path, setter(["objects", 0, "vertices"], count), big_floor)
    with open_pack(path) as pack:
        validate_scene_pack(pack)  # warm up imports and caches
        tracemalloc.start()
        try:
            validate_scene_pack(pack)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    assert peak < 256 * 1024, peak


def test_messages_stay_short_for_huge_values(tmp_path):
    message = refusal(write(tmp_path, setter(["lights", 0, "intensity"], list(range(10_000)))))
    assert len(message) < 200, message


def test_inspect_refuses_a_hostile_record_in_one_line(tmp_path):
    """``penumbra inspect`` validates the scene record like the loader before summarising it."""
    import subprocess
    import sys

    from tests.conftest import REPO

    path = write(tmp_path, setter(["lights", 0, "radius"], -1.0))
    result = subprocess.run([sys.executable, "-m", "runtime", "inspect", str(path)], capture_output=True,
                            text=True, cwd=REPO, timeout=120)
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "scene: lights[0].radius: must be ≥ 0" in lines[0], result.stderr
