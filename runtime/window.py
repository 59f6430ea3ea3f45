"""The demo in a window: fly through the scene with the same Renderer as headless.

glfw opens an OpenGL 4.5 core window through EGL (the same platform the
stencil helper's PyOpenGL calls use); the frame renders offscreen exactly as
in ``penumbra render`` and :class:`~runtime.passes.present.PresentPass`
draws the tonemapped image into the window.

Controls: W A S D move, Q E down/up, Shift faster, drag with the left mouse
button to look, Esc quits; the other keys (views, orbit, shadow method and
position of a light, SSR, IBL, bloom, debug view, overlay, screenshot) are
in :mod:`runtime.demo_controls`. The overlay (:mod:`runtime.overlay`, Dear
ImGui, drawn after the present pass; H shows or hides it) sets the same and
more: each light's method, position, intensity and radius, exposure, the
per-pass times. Without imgui-bundle the window runs without it. Keys and
mouse reach the demo only when ImGui does not want them. The window title
shows the frame time, the slowest passes, each light's method and the
toggles, measured every :data:`OVERLAY_PERIOD` seconds while the overlay is on.

Screenshots (P, the overlay's button) are the frame as presented, taken
before the overlay is drawn (so they equal the headless render of the same
settings): ``out/screenshots/penumbra_NNN.png``; while the overlay is shown
also ``penumbra_NNN_overlay.png`` with it; with "+ EXR AOVs" every linear AOV
of the frame in ``penumbra_NNN_aovs/`` (:func:`runtime.render.write_aov`).
"""

from __future__ import annotations

import importlib
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from penumbra_core.render_settings import IBLSpecularSettings, SSRSettings
from runtime.camera import Camera
from runtime.errors import PenumbraError
from runtime.scene import Scene, View

MOVE_SPEED = 1.5  # metres per second
LOOK_SPEED = 0.004  # radians per pixel of mouse motion


def display_available() -> bool:
    """Whether a window can be opened at all (an X11 or Wayland display)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _glfw():
    try:
        return importlib.import_module("glfw")
    except ImportError as exc:
        raise PenumbraError(f"the demo window needs glfw ({exc}); install it with: "
                            "pip install 'penumbra[window]', or run `penumbra demo --headless`") from exc


@dataclass
class FlyCamera:
    """Eye position and yaw/pitch (radians; yaw 0 looks down −Z)."""

    eye: np.ndarray
    yaw: float
    pitch: float
    fov: float
    near: float

    @classmethod
    def from_view(cls, view: View) -> "FlyCamera":
        direction = np.asarray(view.target, np.float64) - np.asarray(view.eye, np.float64)
        direction /= np.linalg.norm(direction)
        return cls(np.asarray(view.eye, np.float64), math.atan2(direction[0], -direction[2]),
                   math.asin(np.clip(direction[1], -1.0, 1.0)), view.fov, view.near)

    def forward(self) -> np.ndarray:
        return np.array([math.sin(self.yaw) * math.cos(self.pitch), math.sin(self.pitch),
                         -math.cos(self.yaw) * math.cos(self.pitch)])

    def camera(self, size: tuple[int, int]) -> Camera:
        return Camera.look(self.eye, self.eye + self.forward(), size, self.fov, self.near)

    def move(self, forward: float, right: float, up: float) -> None:
        ahead = self.forward()
        ahead[1] = 0.0
        ahead /= max(np.linalg.norm(ahead), 1e-9)
        side = np.array([-ahead[2], 0.0, ahead[0]])
        self.eye = self.eye + forward * ahead + right * side + np.array([0.0, up, 0.0])

    def look(self, dx: float, dy: float) -> None:
        self.yaw += dx * LOOK_SPEED
        self.pitch = float(np.clip(self.pitch - dy * LOOK_SPEED, -1.5, 1.5))


def _orbit_camera(scene: Scene, seconds: float) -> FlyCamera:
    center = np.mean([v.target for v in scene.views], axis=0)
    first = FlyCamera.from_view(scene.views[0])
    offset = first.eye - center
    radius, angle = math.hypot(offset[0], offset[2]), math.atan2(offset[2], offset[0]) + 0.3 * seconds
    eye = center + np.array([radius * math.cos(angle), offset[1], radius * math.sin(angle)])
    return FlyCamera.from_view(View("orbit", tuple(eye), tuple(center), fov=first.fov, near=first.near))


def run_window(scene: Scene, *, size=(1280, 720), shadows: dict[str, str] | None = None,
               max_frames: int | None = None, screenshot: Path | None = None, debug4: bool = False,
               ssr: SSRSettings | None = None, ibl: bool = True, bloom: bool = True, exposure: float = 1.0,
               overlay: bool = True, ibl_specular: IBLSpecularSettings | None = None, ssr_frames: int = 1) -> int:
    """Open the window and run until closed (or ``max_frames``, then write ``screenshot`` as PNG).

    ``debug4``: start with the four-textures view on (F4 toggles it). ``ssr``: the
    reflection settings to start with (default the scene's; R toggles them). ``ibl``,
    ``bloom``, ``exposure``: the settings to start with (the overlay changes them).
    ``overlay``: start with the ImGui overlay shown (H toggles it). ``ibl_specular``: the
    environment specular to start with (default the scene's; G toggles the method). ``ssr_frames``: while the
    camera stands still, average up to that many frames of moved lobe samples (``Renderer.still_frames``).
    """
    import moderngl

    from runtime import images
    from runtime.gl.context import check_context
    from runtime.passes.present import PresentPass
    from runtime.renderer import Renderer

    glfw = _glfw()
    if not glfw.init():
        raise PenumbraError("glfw cannot initialise a window system (is a display available?)")
    window = None
    try:
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 4)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 5)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.CONTEXT_CREATION_API, glfw.EGL_CONTEXT_API)
        window = glfw.create_window(int(size[0]), int(size[1]), f"Penumbra — {scene.name}", None, None)
        if not window:
            raise PenumbraError("glfw could not open an OpenGL 4.5 core window")
        glfw.make_context_current(window)
        glfw.swap_interval(1)
        ctx = moderngl.create_context(require=450)
        check_context(ctx)
        settings = {"ibl": ibl, "bloom": bloom, "exposure": exposure, "overlay": overlay,
                    "ibl_specular": ibl_specular}
        return _loop(glfw, window, ctx, scene, shadows, max_frames, screenshot, Renderer, PresentPass, images,
                     debug4, ssr, settings, ssr_frames)
    finally:
        if window is not None:
            glfw.destroy_window(window)
        glfw.terminate()


def _write_aovs(renderer, folder: Path) -> None:
    """Every linear AOV of the last frame as EXR (and ldr as PNG) into ``folder``."""
    from runtime.render import DISPLAY_AOVS, write_aov

    folder.mkdir(parents=True, exist_ok=True)
    names = [name for name in renderer.aov_names() if name not in DISPLAY_AOVS]
    for name in names:
        write_aov(folder, name, renderer.aov(name))
    print(f"screenshot: {len(names)} AOVs in {folder}/", file=sys.stderr)


_KEYS = {"KEY_O": "O", "KEY_L": "L", "KEY_M": "M", "KEY_R": "R", "KEY_I": "I", "KEY_G": "G", "KEY_B": "B",
         "KEY_F4": "F4",
         "KEY_H": "H", "KEY_P": "P", **{f"KEY_{d}": str(d) for d in range(1, 10)}}
OVERLAY_PERIOD = 0.5  # seconds between measured frames (and title updates) while the overlay is on


def _loop(glfw, window, ctx, scene, shadows, max_frames, screenshot, Renderer, PresentPass, images,
          debug4=False, ssr: SSRSettings | None = None, settings: dict | None = None, ssr_frames: int = 1) -> int:
    from runtime.demo_controls import LIGHT_SPEED, DemoControls
    from runtime.renderer import PassTimer, default_clock

    controls = DemoControls.for_scene(scene, shadows, ssr, debug4, **(settings or {}))
    fly = FlyCamera.from_view(scene.views[0])
    codes = {getattr(glfw, code): name for code, name in _KEYS.items()}
    debug_texture = None  # F4: the four-textures view, uploaded each frame
    state = {"drag": None}
    renderer = present = None
    frames = shots = 0
    started = last = last_measured = time.perf_counter()
    clock = default_clock(ctx)
    frame_ms, pass_ms = None, None
    shown_notes: set[str] = set()

    from runtime.overlay import clock_label, create_overlay

    overlay = create_overlay(window)
    label = clock_label(clock, ctx.info.get("GL_RENDERER", ""))

    def on_key(_window, key, scancode, action, mods):
        if overlay is not None:
            overlay.key(_window, key, scancode, action, mods)
            if overlay.wants_keyboard:
                return
        if action != glfw.PRESS:
            return
        if key == glfw.KEY_ESCAPE:
            glfw.set_window_should_close(window, True)
        elif key in codes:
            controls.press(codes[key])

    glfw.set_key_callback(window, on_key)
    if overlay is not None:
        glfw.set_char_callback(window, overlay.char)
        glfw.set_cursor_pos_callback(window, overlay.cursor)
        glfw.set_mouse_button_callback(window, overlay.mouse_button)
        glfw.set_scroll_callback(window, overlay.scroll)
    try:
        present = PresentPass(ctx)
        while not glfw.window_should_close(window):
            width, height = glfw.get_framebuffer_size(window)
            if width == 0 or height == 0:
                glfw.wait_events()
                continue
            for message in controls.messages:
                print(message, file=sys.stderr)
            controls.messages.clear()
            if renderer is None or renderer.size != (width, height) or controls.rebuild:
                if renderer is not None:
                    renderer.release()
                renderer = Renderer(ctx, controls.scene, (width, height), shadows=controls.methods,
                                    ssr=controls.ssr, ibl=controls.ibl, ibl_specular=controls.ibl_specular,
                                    exposure=controls.exposure,
                                    bloom=controls.bloom_strength, still_frames=ssr_frames)
                controls.rebuild = controls.lights_moved = False
                controls.methods_changed.clear()
                controls.changed_lights.clear()
                for note in renderer.notes:
                    if note not in shown_notes:
                        print(f"note: {note}", file=sys.stderr)
                        shown_notes.add(note)
            if controls.view_requested is not None:
                fly, controls.view_requested = FlyCamera.from_view(scene.views[controls.view_requested]), None
            now = time.perf_counter()
            dt, last = now - last, now
            step = dt * MOVE_SPEED * (4.0 if glfw.get_key(window, glfw.KEY_LEFT_SHIFT) == glfw.PRESS else 1.0)
            keyboard = overlay is None or not overlay.wants_keyboard
            held = {k: keyboard and glfw.get_key(window, getattr(glfw, f"KEY_{k}")) == glfw.PRESS
                    for k in ("W", "A", "S", "D", "Q", "E", "LEFT", "RIGHT", "UP", "DOWN", "PAGE_UP", "PAGE_DOWN")}
            fly.move(step * (held["W"] - held["S"]), step * (held["D"] - held["A"]), step * (held["E"] - held["Q"]))
            moved = dt * LIGHT_SPEED
            controls.move_selected_light(moved * (held["RIGHT"] - held["LEFT"]), moved * (held["PAGE_UP"] - held["PAGE_DOWN"]),
                                         moved * (held["DOWN"] - held["UP"]))
            for name in controls.methods_changed:
                renderer.set_shadow_method(name, controls.methods[name])  # that light's pass only
                for note in renderer.notes:
                    if note not in shown_notes:
                        print(f"note: {note}", file=sys.stderr)
                        shown_notes.add(note)
            controls.methods_changed.clear()
            if controls.lights_moved:
                for index in sorted(controls.changed_lights):
                    renderer.set_light(controls.scene.lights[index])
                controls.changed_lights.clear()
                controls.lights_moved = False
            tonemap = renderer.pass_named("tonemap")
            tonemap.bloom_strength, tonemap.exposure = controls.bloom_strength, controls.exposure
            x, y = glfw.get_cursor_pos(window)
            if glfw.get_mouse_button(window, glfw.MOUSE_BUTTON_LEFT) == glfw.PRESS and (
                    state["drag"] is not None or overlay is None or not overlay.wants_mouse):
                if state["drag"] is not None:
                    fly.look(x - state["drag"][0], y - state["drag"][1])
                state["drag"] = (x, y)
            else:
                state["drag"] = None
            if controls.orbit:
                fly = _orbit_camera(scene, now - started)
            camera = fly.camera(renderer.size)
            if controls.overlay and now - last_measured >= OVERLAY_PERIOD:
                # One measured frame now and then: per-pass timing brackets every pass with a finish().
                timer = PassTimer(ctx, clock)
                ctx.finish()
                begin = time.perf_counter()
                renderer.render(camera, timer)
                ctx.finish()
                frame_ms, pass_ms, last_measured = (time.perf_counter() - begin) * 1e3, timer.times, now
                status = controls.status_line(frame_ms, pass_ms, still=renderer.still_progress)
                glfw.set_window_title(window, f"Penumbra — {scene.name} — {status}")
            else:
                renderer.render(camera)
            shown = renderer.display_texture
            if controls.debug4:
                image = renderer.aov("debug4")  # (H, W, 3) uint8, top row first
                if debug_texture is None or debug_texture.size != renderer.size:
                    if debug_texture is not None:
                        debug_texture.release()
                    debug_texture = ctx.texture(renderer.size, 4)
                rgba = np.concatenate([image, np.full(image.shape[:2] + (1,), 255, np.uint8)], axis=2)
                debug_texture.write(np.ascontiguousarray(rgba[::-1]).tobytes())
                shown = debug_texture
            present.run(shown, (width, height))
            frames += 1
            from runtime.gl.stencil import read_window

            shot_path = None
            if controls.screenshot_requested:  # the frame without the overlay: the headless render's pixels
                shots += 1
                shot_path = Path("out/screenshots") / f"penumbra_{shots:03d}.png"
                shot_path.parent.mkdir(parents=True, exist_ok=True)
                images.write_image(shot_path, images.png_bytes(read_window((width, height))))
                print(f"screenshot: {shot_path}", file=sys.stderr)
                if controls.screenshot_aovs:
                    _write_aovs(renderer, shot_path.with_name(shot_path.stem + "_aovs"))
                controls.screenshot_requested = False
            last_frame = None
            if max_frames is not None and frames >= max_frames and screenshot is not None:
                last_frame = read_window((width, height))
            if overlay is not None:
                if controls.overlay:
                    overlay.draw(controls, frame_ms, pass_ms, label)
                    if shot_path is not None:
                        with_overlay = shot_path.with_name(shot_path.stem + "_overlay.png")
                        images.write_image(with_overlay, images.png_bytes(read_window((width, height))))
                        print(f"screenshot: {with_overlay}", file=sys.stderr)
                else:
                    overlay.shown = False
            if max_frames is not None and frames >= max_frames:
                if last_frame is not None:
                    images.write_image(screenshot, images.png_bytes(last_frame))
                break
            glfw.swap_buffers(window)
            glfw.poll_events()
        return 0
    finally:
        if overlay is not None:
            overlay.release()
        if renderer is not None:
            renderer.release()
        if present is not None:
            present.release()
        if debug_texture is not None:
            debug_texture.release()
        ctx.release()
