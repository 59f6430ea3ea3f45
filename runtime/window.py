"""The demo in a window: fly through the scene with the same Renderer as headless.

glfw opens an OpenGL 4.5 core window through EGL (the same platform the
stencil helper's PyOpenGL calls use); the frame renders offscreen exactly as
in ``penumbra render`` and :class:`~runtime.passes.present.PresentPass`
draws the tonemapped image into the window.

Controls: W A S D move, Q E down/up, Shift faster, drag with the left mouse
button to look, 1–9 jump to the named views, O toggles the orbit, R toggles
screen-space reflections, F4 toggles the four-textures debug view
(runtime/debug4.py), Esc quits.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import dataclasses

import numpy as np

from penumbra_core.render_settings import SSRSettings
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


def toggled_ssr(settings: SSRSettings) -> SSRSettings:
    """The settings with screen-space reflections switched (the R key)."""
    return dataclasses.replace(settings, enabled=not settings.enabled)


def run_window(scene: Scene, *, size=(1280, 720), shadows: dict[str, str] | None = None,
               max_frames: int | None = None, screenshot: Path | None = None, debug4: bool = False,
               ssr: SSRSettings | None = None) -> int:
    """Open the window and run until closed (or ``max_frames``, then write ``screenshot`` as PNG).

    ``debug4``: start with the four-textures view on (F4 toggles it). ``ssr``: the
    reflection settings to start with (default the scene's; R toggles them).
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
        return _loop(glfw, window, ctx, scene, shadows, max_frames, screenshot, Renderer, PresentPass, images,
                     debug4, ssr if ssr is not None else scene.render.ssr)
    finally:
        if window is not None:
            glfw.destroy_window(window)
        glfw.terminate()


def _loop(glfw, window, ctx, scene, shadows, max_frames, screenshot, Renderer, PresentPass, images,
          debug4=False, ssr: SSRSettings = SSRSettings()) -> int:
    fly = FlyCamera.from_view(scene.views[0])
    orbit = False
    settings = {"ssr": ssr, "rebuild": False}  # R: reflections on/off (the frame is rebuilt without the pass)
    debug = {"on": bool(debug4), "texture": None}  # F4: the four-textures view, uploaded each frame
    state = {"drag": None}
    renderer = present = None
    frames = 0
    started = last = time.perf_counter()

    def on_key(_window, key, _scancode, action, _mods):
        nonlocal fly, orbit
        if action != glfw.PRESS:
            return
        if key == glfw.KEY_ESCAPE:
            glfw.set_window_should_close(window, True)
        elif key == glfw.KEY_O:
            orbit = not orbit
        elif key == glfw.KEY_F4:
            debug["on"] = not debug["on"]
        elif key == glfw.KEY_R:
            settings["ssr"], settings["rebuild"] = toggled_ssr(settings["ssr"]), True
            print(f"screen-space reflections {'on' if settings['ssr'].enabled else 'off'}", file=sys.stderr)
        elif glfw.KEY_1 <= key <= glfw.KEY_9 and key - glfw.KEY_1 < len(scene.views):
            fly, orbit = FlyCamera.from_view(scene.views[key - glfw.KEY_1]), False

    glfw.set_key_callback(window, on_key)
    try:
        present = PresentPass(ctx)
        while not glfw.window_should_close(window):
            width, height = glfw.get_framebuffer_size(window)
            if width == 0 or height == 0:
                glfw.wait_events()
                continue
            if renderer is None or renderer.size != (width, height) or settings["rebuild"]:
                if renderer is not None:
                    renderer.release()
                renderer = Renderer(ctx, scene, (width, height), shadows=shadows, ssr=settings["ssr"])
                settings["rebuild"] = False
                for note in renderer.notes:
                    print(f"note: {note}", file=sys.stderr)
            now = time.perf_counter()
            step, last = (now - last) * MOVE_SPEED, now
            if glfw.get_key(window, glfw.KEY_LEFT_SHIFT) == glfw.PRESS:
                step *= 4.0
            pressed = {k: glfw.get_key(window, getattr(glfw, f"KEY_{k}")) == glfw.PRESS for k in "WASDQE"}
            fly.move(step * (pressed["W"] - pressed["S"]), step * (pressed["D"] - pressed["A"]),
                     step * (pressed["E"] - pressed["Q"]))
            x, y = glfw.get_cursor_pos(window)
            if glfw.get_mouse_button(window, glfw.MOUSE_BUTTON_LEFT) == glfw.PRESS:
                if state["drag"] is not None:
                    fly.look(x - state["drag"][0], y - state["drag"][1])
                state["drag"] = (x, y)
            else:
                state["drag"] = None
            if orbit:
                fly = _orbit_camera(scene, now - started)
            renderer.render(fly.camera(renderer.size))
            shown = renderer.display_texture
            if debug["on"]:
                image = renderer.aov("debug4")  # (H, W, 3) uint8, top row first
                if debug["texture"] is None or debug["texture"].size != renderer.size:
                    if debug["texture"] is not None:
                        debug["texture"].release()
                    debug["texture"] = ctx.texture(renderer.size, 4)
                rgba = np.concatenate([image, np.full(image.shape[:2] + (1,), 255, np.uint8)], axis=2)
                debug["texture"].write(np.ascontiguousarray(rgba[::-1]).tobytes())
                shown = debug["texture"]
            present.run(shown, (width, height))
            frames += 1
            if max_frames is not None and frames >= max_frames:
                if screenshot is not None:
                    from runtime.gl.stencil import read_window

                    images.write_image(screenshot, images.png_bytes(read_window((width, height))))
                break
            glfw.swap_buffers(window)
            glfw.poll_events()
        return 0
    finally:
        if renderer is not None:
            renderer.release()
        if present is not None:
            present.release()
        if debug["texture"] is not None:
            debug["texture"].release()
        ctx.release()
