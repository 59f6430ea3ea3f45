"""The demo window's overlay: Dear ImGui through ``imgui-bundle`` (the ``window`` extra).

Drawn after the present pass, on top of the frame, with:

- each light's shadow method (a combo: :meth:`DemoControls.set_method`, which
  the window turns into :meth:`runtime.renderer.Renderer.set_shadow_method`,
  rebuilding that light's pass only), its position, intensity and radius
  (:meth:`DemoControls.update_light` → :meth:`Renderer.set_light`);
- IBL, SSR (a new frame), bloom, exposure and the four-textures view;
- the frame time and the per-pass times as bars, labelled with their clock
  (``wall clock (llvmpipe)`` on software rasterizers, ``GPU timer queries``
  elsewhere: :func:`runtime.renderer.default_clock`);
- a screenshot button (as the P key) and whether it also writes the EXR AOVs.

The overlay is optional: :func:`create_overlay` returns None, and says so once
with the install hint, when ``imgui-bundle`` cannot be imported (ImportError
only; any other failure is a bug and shows). ImGui renders with PyOpenGL
(``imgui_bundle.python_backends``, GLSL 330) on the window's EGL core context;
:mod:`runtime.gl.stencil` is imported first so PyOpenGL takes the EGL platform,
the one the rest of the runtime's raw GL calls use. The backend saves and
restores the GL state it touches. Keys and mouse go to ImGui first; the
demo's own keys act only when ImGui does not want the keyboard
(:attr:`Overlay.wants_keyboard`), the mouse look only when it does not want
the mouse.
"""

from __future__ import annotations

import sys

from penumbra_core.render_settings import IBL_MAX_SAMPLES
from penumbra_core.records import MAX_ANGULAR_RADIUS
from runtime.scene import SHADOW_METHODS

INSTALL_HINT = "pip install 'penumbra[window]'"
_said_missing = False


def clock_label(clock: str, gl_renderer: str = "") -> str:
    """How the per-pass times were measured, for the overlay's label."""
    if clock == "query":
        return "GPU timer queries"
    name = next((n for n in ("llvmpipe", "softpipe", "swrast") if n in gl_renderer.lower()), "llvmpipe")
    return f"wall clock ({name})"


def create_overlay(window, stream=None) -> "Overlay | None":
    """The overlay for the glfw ``window`` (its context current), or None without imgui-bundle."""
    global _said_missing
    import runtime.gl.stencil  # noqa: F401  -- PyOpenGL's platform (EGL) before imgui's backend imports OpenGL

    try:
        from imgui_bundle import imgui
        from imgui_bundle.python_backends.glfw_backend import GlfwRenderer
    except ImportError as exc:
        if not _said_missing:
            print(f"note: no overlay: imgui-bundle is not available ({exc}); the window runs without it "
                  f"(keys still work). Install it with: {INSTALL_HINT}", file=stream or sys.stderr)
            _said_missing = True
        return None
    return Overlay(window, imgui, GlfwRenderer)


class Overlay:
    """One ImGui context and its glfw/OpenGL backend; :meth:`draw` once per shown frame."""

    WIDTH = 330

    def __init__(self, window, imgui, backend_class):
        self.imgui = imgui
        self.context = imgui.create_context()
        imgui.get_io().set_ini_filename(None)  # no imgui.ini in the user's folder
        self.backend = backend_class(window, attach_callbacks=False)
        self.shown = False  # drawn last frame (so its capture flags mean something)

    # ---- input: the window's glfw callbacks hand every event here first
    def key(self, window, key, scancode, action, mods) -> None:
        self.backend.keyboard_callback(window, key, scancode, action, mods)

    def char(self, window, char) -> None:
        self.backend.char_callback(window, char)

    def cursor(self, window, x, y) -> None:
        self.backend.mouse_callback(window, x, y)

    def mouse_button(self, window, button, action, mods) -> None:
        self.backend.mouse_button_callback(window, button, action, mods)

    def scroll(self, window, dx, dy) -> None:
        self.backend.scroll_callback(window, dx, dy)

    @property
    def wants_keyboard(self) -> bool:
        return self.shown and bool(self.imgui.get_io().want_capture_keyboard)

    @property
    def wants_mouse(self) -> bool:
        return self.shown and bool(self.imgui.get_io().want_capture_mouse)

    # ---- one frame
    def draw(self, controls, frame_ms: float | None, pass_ms: dict[str, float] | None, clock: str) -> None:
        """Build the panel from ``controls`` (changing it where the user did) and draw it into the
        current framebuffer (the window's)."""
        imgui = self.imgui
        self.backend.process_inputs()
        imgui.new_frame()
        height = float(imgui.get_io().display_size.y)
        imgui.set_next_window_pos(imgui.ImVec2(8, 8), imgui.Cond_.first_use_ever)
        imgui.set_next_window_size(imgui.ImVec2(self.WIDTH, max(min(height - 16.0, 640.0), 60.0)),
                                   imgui.Cond_.first_use_ever)  # scrolls when the window is small
        imgui.set_next_window_bg_alpha(0.8)
        imgui.begin("Penumbra", None)
        try:
            self._panel(controls, frame_ms, pass_ms, clock)
        finally:
            imgui.end()
            imgui.render()
            self.backend.render(imgui.get_draw_data())
            self.shown = True

    def _light_widgets(self, controls, index: int, light) -> None:
        """The sliders of one light: where it is (position; a direction for directional and spot lights),
        how bright, how large (radius; a directional light's angular radius) and a spot's cone."""
        imgui = self.imgui
        if not light.is_directional:
            changed, position = imgui.drag_float3("position", [float(c) for c in light.position], 0.02)
            if changed:
                controls.update_light(index, position=tuple(float(c) for c in position))
        if light.is_directional or light.is_spot:
            changed, direction = imgui.drag_float3("direction", [float(c) for c in light.direction], 0.01)
            if changed and any(float(c) != 0.0 for c in direction):
                controls.update_light(index, direction=tuple(float(c) for c in direction))
        top = 2000.0 if light.is_directional else 200.0
        changed, intensity = imgui.slider_float("intensity", float(light.intensity), 0.0,
                                                max(top, 2.0 * light.intensity), "%.1f")
        if changed:
            controls.update_light(index, intensity=float(intensity))
        if light.is_directional:
            changed, angle = imgui.slider_float("angular radius (deg)", float(light.angular_radius), 0.0,
                                                MAX_ANGULAR_RADIUS, "%.2f")
            if changed:
                controls.update_light(index, angular_radius=float(angle))
            return
        low = 0.01 if light.type == "sphere" else 0.0
        changed, radius = imgui.slider_float("radius (m)", float(light.radius), low,
                                             max(1.0, 2.0 * light.radius), "%.3f")
        if changed:
            controls.update_light(index, radius=max(float(radius), low))
        if light.is_spot:
            changed, outer = imgui.slider_float("outer cone (deg)", float(light.outer_cone),
                                                float(light.inner_cone) + 0.5, 90.0, "%.1f")
            if changed:
                controls.update_light(index, outer_cone=float(outer))
            changed, inner = imgui.slider_float("inner cone (deg)", float(light.inner_cone), 0.0,
                                                float(light.outer_cone) - 0.5, "%.1f")
            if changed:
                controls.update_light(index, inner_cone=float(inner))

    def _panel(self, controls, frame_ms, pass_ms, clock) -> None:
        imgui = self.imgui
        if frame_ms is not None:
            imgui.text(f"frame {frame_ms:.1f} ms ({1000.0 / max(frame_ms, 1e-6):.0f} fps)")
        else:
            imgui.text("frame: measuring ...")
        if pass_ms and imgui.collapsing_header(f"passes: {clock}", imgui.TreeNodeFlags_.default_open):
            slowest = max(pass_ms.values()) or 1.0
            for name, ms in sorted(pass_ms.items(), key=lambda item: -item[1])[:8]:
                imgui.progress_bar(ms / slowest, imgui.ImVec2(-1.0, 0.0), f"{name} {ms:.1f} ms")

        if imgui.collapsing_header("lights", imgui.TreeNodeFlags_.default_open):
            for index, light in enumerate(controls.scene.lights):
                imgui.push_id(light.name)
                imgui.separator_text(f"{light.name} ({light.type})")
                method = controls.methods[light.name]
                changed, picked = imgui.combo("shadow", SHADOW_METHODS.index(method), list(SHADOW_METHODS))
                if changed:
                    controls.set_method(light.name, SHADOW_METHODS[picked])
                self._light_widgets(controls, index, light)
                imgui.pop_id()

        if imgui.collapsing_header("frame", imgui.TreeNodeFlags_.default_open):
            changed, value = imgui.checkbox("image based lighting (I)", controls.ibl)
            if changed:
                controls.press("I")
            changed, value = imgui.checkbox("importance-sampled specular (G)",
                                            controls.ibl_specular.specular == "importance")
            if changed:
                controls.press("G")
            if controls.ibl_specular.specular == "importance":
                changed, value = imgui.slider_int("samples", int(controls.ibl_specular.samples), 1,
                                                  IBL_MAX_SAMPLES)
                if changed:
                    controls.set_ibl_samples(int(value))
            changed, value = imgui.checkbox("screen-space reflections (R)", controls.ssr.enabled)
            if changed:
                controls.press("R")
            changed, value = imgui.checkbox("bloom (B)", controls.bloom)
            if changed:
                controls.press("B")
            changed, value = imgui.slider_float("exposure", float(controls.exposure), 0.1, 8.0, "%.2f",
                                                imgui.SliderFlags_.logarithmic)
            if changed:
                controls.exposure = float(value)
            changed, value = imgui.checkbox("four textures (F4)", controls.debug4)
            if changed:
                controls.press("F4")
        if imgui.button("screenshot (P)"):
            controls.press("P")
        imgui.same_line()
        _, controls.screenshot_aovs = imgui.checkbox("+ EXR AOVs", controls.screenshot_aovs)
        imgui.text_disabled("H hides this panel")

    def release(self) -> None:
        if self.backend is not None:
            self.backend.shutdown()
            self.backend = None
        if self.context is not None:
            self.imgui.destroy_context(self.context)
            self.context = None
