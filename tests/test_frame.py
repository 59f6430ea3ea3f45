"""The frame is wired from what the passes declare: the resource table's refusals, AOVs from the
declared outputs (and docs/aovs.md listing exactly those), strict uniforms."""

from __future__ import annotations

import re

import numpy as np
import pytest

from penumbra_core.render_settings import SSRSettings
from runtime.frame import FrameError, Output, RenderPass, ResourceTable, create_textures
from runtime.gl.uniforms import UniformError, set_uniforms
from runtime.renderer import FRAME, Renderer
from runtime.scene import SHADOW_METHODS, Light, Scene, View
from runtime.shaderlib import load_program
from tests.conftest import REPO

SIZE = (32, 24)


class _Writes(RenderPass):
    """A pass that writes the given outputs (real textures) and reads ``inputs``."""

    def __init__(self, ctx, name, outputs=(), inputs=(), modifies=(), size=SIZE):
        self.name, self.inputs, self.modifies = name, tuple(inputs), tuple(modifies)
        self.outputs = tuple(outputs)
        self._textures = create_textures(ctx, self.outputs, size)

    def run(self, camera) -> None:
        pass

    def release(self) -> None:
        for texture in self._textures.values():
            texture.release()


def _table(ctx, *passes):
    table = ResourceTable(SIZE)
    try:
        for p in passes:
            table.add(p)
    finally:
        for p in passes:
            p.release()
    return table


def test_a_pass_reading_what_no_earlier_pass_writes_is_refused_in_one_line(gl_context):
    first = _Writes(gl_context, "first", [Output("lit", 4, "f4")])
    second = _Writes(gl_context, "second", [Output("beauty", 4, "f4")], inputs=["lit", "bloom"])
    with pytest.raises(FrameError) as err:
        _table(gl_context, first, second)
    message = str(err.value)
    assert "\n" not in message
    assert "'second' reads 'bloom'" in message and "lit" in message


def test_a_resource_has_one_writer_unless_the_second_declares_modifies(gl_context):
    with pytest.raises(FrameError, match="'beauty' is written by both 'a' and 'b'"):
        _table(gl_context, _Writes(gl_context, "a", [Output("beauty", 4, "f4")]),
               _Writes(gl_context, "b", [Output("beauty", 4, "f4")]))
    table = _table(gl_context, _Writes(gl_context, "a", [Output("beauty", 4, "f4")]),
                   _Writes(gl_context, "b", modifies=["beauty"]))
    assert table.writer["beauty"] == "a" and table.modifiers["beauty"] == ["b"]
    with pytest.raises(FrameError, match="'c' reads 'lit'"):
        _table(gl_context, _Writes(gl_context, "c", modifies=["lit"]))


def test_a_texture_must_match_its_declaration(gl_context):
    liar = _Writes(gl_context, "liar", [Output("lit", 4, "f4")])
    liar.outputs = (Output("lit", 4, "f2"),)  # declares float16, holds float32
    with pytest.raises(FrameError, match="output 'lit' is"):
        _table(gl_context, liar)
    wrong_size = _Writes(gl_context, "small", [Output("lit", 4, "f4")], size=(8, 8))
    with pytest.raises(FrameError, match="declared"):
        _table(gl_context, wrong_size)


def test_renderer_construction_names_the_pass_and_the_missing_input(gl_context, monkeypatch):
    import runtime.renderer as renderer_module

    def bloom_first(r, resources):
        return renderer_module.BloomPass(r.ctx, resources)

    monkeypatch.setattr(renderer_module, "FRAME", (FRAME[0], bloom_first) + FRAME[1:])
    scene = Scene("empty", views=[View("v", (0.0, 0.0, 3.0), (0.0, 0.0, 0.0))])
    with pytest.raises(FrameError, match="pass 'bloom_first' reads 'beauty', which no earlier pass writes"):
        Renderer(gl_context, scene, SIZE)


def test_strict_uniforms(gl_context):
    program = load_program(gl_context, "common/fullscreen.vert", "tonemap/tonemap.frag")
    try:
        set_uniforms(program, {"u_exposure": 2.0})
        assert program["u_exposure"].value == 2.0
        with pytest.raises(UniformError, match="tonemap/tonemap.frag.*'u_exposur'"):
            set_uniforms(program, {"u_exposur": 2.0})
        set_uniforms(program, {"u_exposur": 2.0}, optional=["u_exposur"])  # declared optional: skipped
    finally:
        program.release()


def test_no_pass_checks_uniform_names_by_hand():
    """Uniforms go through set_uniforms: no ``if "u_x" in program`` that would hide a misspelling."""
    pattern = re.compile(r"if\s+[\"'\w]+\s+in\s+(self\.)?\w*prog\w*\s*:")
    offenders = [f"{path.relative_to(REPO)}:{n}" for path in (REPO / "runtime").rglob("*.py")
                 for n, line in enumerate(path.read_text().splitlines(), 1) if pattern.search(line)]
    assert offenders == []


def _every_configuration_aovs(gl_context, demo_scene_small) -> set[str]:
    """The AOV names (per-light ones as ``name:<light>``) over every shadow method, SSR on and off."""
    scene = demo_scene_small
    names = set()
    for method in SHADOW_METHODS:
        for ssr in (True, False):
            renderer = Renderer(gl_context, scene, SIZE, shadows={light.name: method for light in scene.lights},
                                ssr=SSRSettings(enabled=ssr))
            try:
                for name in renderer.aov_names():
                    base, colon, light = name.partition(":")
                    names.add(f"{base}:<light>" if colon else name)
            finally:
                renderer.release()
    return names


@pytest.fixture(scope="module")
def demo_scene_small():
    from tests.support import sv_scenes

    scene = sv_scenes.SOFT_SCENES["box_over_plane"]()
    scene.lights = [*scene.lights, Light("key", position=(-1.0, 3.0, 1.0), shadow="volume", particles=0)]
    return scene


def test_docs_list_exactly_the_aovs_the_renderer_offers(gl_context, demo_scene_small):
    text = (REPO / "docs" / "aovs.md").read_text()
    table = text.split("| AOV |", 1)[1].split("\n\n", 1)[0]
    documented = set(re.findall(r"^\| `([^`]+)` \|", table, flags=re.M))
    offered = _every_configuration_aovs(gl_context, demo_scene_small)
    assert documented == offered, (f"documented only: {sorted(documented - offered)}; "
                                   f"offered only: {sorted(offered - documented)}")


def test_every_declared_output_reads_back_as_an_aov(gl_context, demo_scene_small):
    renderer = Renderer(gl_context, demo_scene_small, SIZE)
    try:
        renderer.render(renderer.camera())
        for name in renderer.aov_names():
            image = renderer.aov(name)
            assert image.shape[:2] == (SIZE[1], SIZE[0]), name
            assert np.isfinite(image[..., :1]).any() or name == "depth", name
    finally:
        renderer.release()
