"""Shared fixtures: small generated source scenes and paths of the demo scene."""

from __future__ import annotations

import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tests.support.geometry import box_faces

REPO = Path(__file__).resolve().parents[1]
DEMO_SOURCE = REPO / "assets_src"

SMALL_SCENE_TOML = """\
[scene]
name = "small"

[materials.grey]
base_color = [0.5, 0.5, 0.5]
roughness = 0.7

[materials.checker]
base_color_map = "textures/checker.png"

[[objects]]
name = "floor"
mesh = "meshes/floor.obj"
material = "grey"

[[objects]]
name = "ball"
mesh = "meshes/ball.ply"
material = "grey"
position = [0.0, 1.0, 0.0]
[objects.caster]
lod = 0.25

[[objects]]
name = "crate"
mesh = "meshes/crate.obj"
material = "checker"
position = [1.5, 0.5, 0.0]
rotation = [0.0, 30.0, 0.0]
scale = 0.5
[objects.caster]
lod = 1.0
center = [1.5, 0.5, 0.0]

[[objects]]
name = "sheet"
mesh = "meshes/sheet.stl"
material = "grey"
position = [-1.5, 1.0, 0.0]
[objects.caster]
lod_triangles = 16

[[lights]]
name = "key"
type = "point"
position = [1.0, 4.0, 1.0]
shadow = "volume"

[[lights]]
name = "lamp"
type = "sphere"
position = [-1.0, 3.0, 1.0]
radius = 0.2
shadow = "soft"
particles = 64

[[views]]
name = "main"
eye = [0.0, 2.0, 6.0]
target = [0.0, 0.5, 0.0]
fov = 50.0
"""


def _box_with_seams() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A unit cube with 24 vertices (4 per face, own UVs): UV seams on every edge."""
    corners, _, uvs, faces = box_faces()
    return 0.5 * corners, uvs, faces


def write_obj(path: Path, positions, faces, uvs=None) -> None:
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in positions]
    if uvs is not None:
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in uvs]
        lines += [f"f {a+1}/{a+1} {b+1}/{b+1} {c+1}/{c+1}" for a, b, c in faces]
    else:
        lines += [f"f {a+1} {b+1} {c+1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def make_small_scene(folder: Path) -> Path:
    """Write a small, fast-to-bake source scene into ``folder``; returns the folder."""
    import trimesh
    from PIL import Image

    (folder / "meshes").mkdir(parents=True)
    (folder / "textures").mkdir()
    write_obj(folder / "meshes" / "floor.obj", [(-5, 0, -5), (5, 0, -5), (5, 0, 5), (-5, 0, 5)],
              [(0, 2, 1), (0, 3, 2)])
    trimesh.creation.icosphere(subdivisions=3, radius=0.5).export(folder / "meshes" / "ball.ply")
    positions, uvs, faces = _box_with_seams()
    write_obj(folder / "meshes" / "crate.obj", positions, faces, uvs)
    sheet = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    grid = np.stack(np.meshgrid(np.linspace(0, 1, 4), np.linspace(0, 1, 4)), -1).reshape(-1, 2)
    sheet_faces = [(r * 4 + c, r * 4 + c + 1, (r + 1) * 4 + c + 1) for r in range(3) for c in range(3)]
    sheet_faces += [(r * 4 + c, (r + 1) * 4 + c + 1, (r + 1) * 4 + c) for r in range(3) for c in range(3)]
    sheet = trimesh.Trimesh(np.c_[grid[:, 0], grid[:, 1], np.zeros(len(grid))], sheet_faces, process=False)
    sheet.export(folder / "meshes" / "sheet.stl")
    checker = (np.indices((32, 32)).sum(axis=0) // 8 % 2 * 255).astype(np.uint8)
    Image.fromarray(checker).save(folder / "textures" / "checker.png")
    (folder / "scene.toml").write_text(SMALL_SCENE_TOML)
    return folder


@pytest.fixture
def small_scene(tmp_path: Path) -> Path:
    return make_small_scene(tmp_path / "src")


@pytest.fixture
def edit_manifest():
    """Rewrite a scene.toml with ``old → new`` replacements (asserting each one applies)."""

    def edit(folder: Path, *replacements: tuple[str, str]) -> None:
        path = folder / "scene.toml"
        text = path.read_text()
        for old, new in replacements:
            assert old in text, old
            text = text.replace(old, new, 1)
        path.write_text(text)

    return edit


@pytest.fixture(scope="session")
def demo_source() -> Path:
    return DEMO_SOURCE


@pytest.fixture(scope="session")
def demo_pack(tmp_path_factory) -> Path:
    """The demo scene baked once per test session (in this process)."""
    from bake.pipeline import Progress, bake

    return bake(DEMO_SOURCE, tmp_path_factory.mktemp("demo_pack"), progress=Progress(quiet=True)).pack


@pytest.fixture(scope="session")
def demo_scene(demo_pack):
    """The baked demo as the runtime loads it (its pack held open for the session: the arrays may be views of
    it). Shared read-only: a test that changes the scene works on a ``dataclasses.replace`` copy."""
    from runtime.pack import open_pack
    from runtime.scene import load_scene

    with open_pack(demo_pack) as pack:
        yield load_scene(pack)


@pytest.fixture(scope="session")
def gl_context():
    """One headless OpenGL 4.5 context for the session's render tests."""
    from runtime.gl.context import create_context

    context = create_context()
    yield context
    context.release()


@pytest.fixture(scope="session")
def ctx(gl_context):
    """Short name for :func:`gl_context` in the GL tests."""
    return gl_context


@pytest.fixture
def simulate_gl33(monkeypatch):
    """Make moderngl behave like a driver that offers only OpenGL 3.3 core."""
    from runtime.gl import context as context_module

    class FakeContext:
        version_code = 330
        info = {"GL_RENDERER": "llvmpipe (LLVM 12)", "GL_VERSION": "3.3 (Core Profile) Mesa 21",
                "GL_CONTEXT_PROFILE_MASK": 1}

        def release(self):
            pass

    def fake_create_context(standalone=True, backend=None, require=None):
        if require is not None and require > 330:
            raise Exception("requested OpenGL 4.5, got 3.3")
        return FakeContext()

    monkeypatch.setattr(context_module.moderngl, "create_context", fake_create_context)


def copy_tree(source: Path, target: Path) -> Path:
    shutil.copytree(source, target)
    return target


__all__ = ["make_small_scene", "write_obj", "copy_tree", "REPO", "textwrap"]
