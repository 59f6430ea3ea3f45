"""The demo's keys (runtime/demo_controls.py) and the renderer's live light updates they rely on."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from penumbra_core.render_settings import SSRSettings
from runtime.demo_controls import DemoControls
from runtime.errors import PenumbraError
from runtime.renderer import Renderer
from runtime.scene import SHADOW_METHODS, Light
from tests.support import sv_scenes

SIZE = (96, 54)


def _scene():
    scene = sv_scenes.SOFT_SCENES["box_over_plane"]()
    scene.lights = [Light("key", position=(-1.0, 3.0, 1.0), shadow="volume"), *scene.lights]
    return scene


def test_keys_change_what_they_say_and_ask_for_a_rebuild_only_when_needed():
    scene = _scene()
    controls = DemoControls.for_scene(scene, {"lamp": "pcss"}, SSRSettings(enabled=True))
    assert controls.methods == {"key": "volume", "lamp": "pcss"}
    controls.press("M")  # the selected (first) light's next method: that light's pass only, no rebuild
    assert controls.methods["key"] == SHADOW_METHODS[SHADOW_METHODS.index("volume") + 1]
    assert controls.methods_changed == ["key"] and not controls.rebuild
    controls.press("L")
    controls.press("M")
    assert controls.methods["lamp"] == SHADOW_METHODS[(SHADOW_METHODS.index("pcss") + 1) % len(SHADOW_METHODS)]
    assert controls.methods_changed == ["key", "lamp"] and not controls.rebuild
    controls.methods_changed.clear()
    controls.update_light(1, intensity=7.0, radius=0.4)
    assert controls.lights_moved and controls.changed_lights == {1}
    assert (controls.scene.lights[1].intensity, controls.scene.lights[1].radius) == (7.0, 0.4)
    for key, attribute in (("R", "ssr"), ("I", "ibl"), ("G", "ibl_specular")):
        before = getattr(controls, attribute)
        controls.press(key)
        assert getattr(controls, attribute) != before and controls.rebuild
        controls.rebuild = False
    controls.press("B")
    assert controls.bloom_strength == 0.0 and not controls.rebuild
    controls.press("2")
    assert controls.view_requested is None  # the scene has one view
    controls.press("1")
    assert controls.view_requested == 0
    controls.press("P")
    assert controls.screenshot_requested
    assert scene.lights[0].name == "key" and controls.scene.lights is not scene.lights  # the caller's scene untouched
    line = controls.status_line(12.5, {"gbuffer": 2.0, "lighting": 3.0})
    assert "12.5 ms" in line and "lighting 3.0" in line and "*lamp=" in line and "SSR off" in line
    assert controls.ibl_specular.specular == "importance" and "importance, 32 samples" in line
    assert "environment specular: importance, 32 samples" in controls.messages
    controls.set_ibl_samples(32)
    assert not controls.rebuild  # the same count: nothing to rebuild
    controls.set_ibl_samples(64)
    assert controls.rebuild and controls.ibl_specular.samples == 64
    with pytest.raises(ValueError, match="ibl.samples"):
        controls.set_ibl_samples(0)
    controls.press("G")
    assert controls.ibl_specular.specular == "split_sum" and controls.ibl_specular.samples == 64


def test_a_moved_light_renders_like_a_renderer_built_with_it(gl_context):
    """Renderer.set_light (the arrow keys) gives the same frame as a fresh renderer at the new position."""
    scene = _scene()
    controls = DemoControls.for_scene(scene)
    controls.move_selected_light(0.5, -0.4, 0.3)
    assert controls.lights_moved
    moved = controls.selected_light
    np.testing.assert_allclose(moved.position, np.add(scene.lights[0].position, (0.5, -0.4, 0.3)))
    off = SSRSettings(enabled=False)
    live = Renderer(gl_context, scene, SIZE, ssr=off)
    fresh = Renderer(gl_context, dataclasses.replace(scene, lights=[moved, *scene.lights[1:]]), SIZE, ssr=off)
    try:
        camera = live.camera()
        live.render(camera)
        before = live.aov("visibility:key")
        live.set_light(moved)
        live.render(camera)
        fresh.render(camera)
        assert np.abs(before - live.aov("visibility:key")).max() == 1.0  # the shadow moved
        for name in ("visibility:key", "beauty"):
            np.testing.assert_array_equal(live.aov(name), fresh.aov(name))
        assert scene.lights[0].position == (-1.0, 3.0, 1.0)  # set_light changes the renderer's copy only
    finally:
        live.release()
        fresh.release()


def test_a_switched_shadow_method_renders_like_a_renderer_built_with_it(gl_context):
    """Renderer.set_shadow_method (the M key, the overlay) rebuilds one light's pass only, and the frame
    is the one a renderer built with that method from the start draws."""
    scene = _scene()
    off = SSRSettings(enabled=False)
    live = Renderer(gl_context, scene, SIZE, ssr=off, shadows={"key": "volume", "lamp": "soft"})
    try:
        camera = live.camera()
        live.render(camera)
        others = {name: live.shadow_passes[name] for name in ("lamp",)}
        other_ids = [id(p) for p in live.passes if p.name != "shadow:key:volume"]
        for method in ("map", "soft", "none", "volume"):
            live.set_shadow_method("key", method)
            assert live.methods["key"] == method and live.shadow_passes["key"].name == f"shadow:key:{method}"
            assert live.shadow_passes["lamp"] is others["lamp"]
            assert [id(p) for p in live.passes if p is not live.shadow_passes["key"]] == other_ids
            assert live.resources.writer["visibility:key"] == f"shadow:key:{method}"
            assert ("hard:key" in live.resources) == (method == "soft")
            live.render(camera)
            fresh = Renderer(gl_context, scene, SIZE, ssr=off, shadows={"key": method, "lamp": "soft"})
            try:
                fresh.render(camera)
                assert live.aov_names() == fresh.aov_names()
                for name in ("visibility:key", "mask:key", "visibility:lamp", "beauty", "ldr"):
                    assert np.array_equal(live.aov(name), fresh.aov(name)), (method, name)
                assert np.array_equal(live.aov("debug4"), fresh.aov("debug4"))
            finally:
                fresh.release()
        live.set_shadow_method("key", "volume")  # the same method: nothing rebuilt
        assert [p.name for p in live.passes].count("shadow:key:volume") == 1
        with pytest.raises(PenumbraError, match="unknown method"):
            live.set_shadow_method("key", "nope")
        with pytest.raises(PenumbraError, match="no light named"):
            live.set_shadow_method("sun", "map")
    finally:
        live.release()


def test_the_overlay_is_optional_and_says_so_once(monkeypatch):
    """Without imgui-bundle (its import raises ImportError) there is no overlay, and one note."""
    import io
    import sys

    from runtime import overlay

    monkeypatch.setitem(sys.modules, "imgui_bundle", None)
    monkeypatch.setattr(overlay, "_said_missing", False)
    stream = io.StringIO()
    assert overlay.create_overlay(None, stream) is None and overlay.create_overlay(None, stream) is None
    lines = stream.getvalue().splitlines()
    assert len(lines) == 1 and "imgui-bundle" in lines[0] and "pip install 'penumbra[window]'" in lines[0]
    assert overlay.clock_label("wall", "llvmpipe (LLVM 15.0.6, 256 bits)") == "wall clock (llvmpipe)"
    assert overlay.clock_label("query", "NVIDIA H100") == "GPU timer queries"


def test_screenshot_aovs_are_the_frame_s_linear_aovs(gl_context, tmp_path):
    from runtime.window import _write_aovs

    renderer = Renderer(gl_context, _scene(), SIZE, ssr=SSRSettings(enabled=False))
    try:
        renderer.render(renderer.camera())
        _write_aovs(renderer, tmp_path / "aovs")
        names = sorted(p.name for p in (tmp_path / "aovs").iterdir())
        assert "beauty.exr" in names and "visibility_key.exr" in names and "mask_lamp.exr" in names
        assert all(name.endswith(".exr") for name in names)
    finally:
        renderer.release()


def test_progress_is_a_bar_on_a_terminal_and_quiet_elsewhere():
    import io

    from runtime.progress import progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    quiet, terminal = io.StringIO(), Terminal()
    assert list(progress(range(3), desc="demo", stream=quiet)) == [0, 1, 2] and quiet.getvalue() == ""
    assert list(progress(range(3), desc="demo", unit="frame", stream=terminal)) == [0, 1, 2]
    assert "demo" in terminal.getvalue() and "3/3" in terminal.getvalue()
