"""The demo window (glfw on EGL) shows the same frame as headless rendering.

Needs an X server: the test starts Xvfb when it is installed (Debian package
``xvfb``) and is skipped, saying why, when it is not. The test that steers the
window with key and mouse events also needs ``xdotool`` (``.ci/run`` installs
both).
"""

from __future__ import annotations

import importlib.util
import math
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from PIL import Image

from runtime.scene import View
from runtime.window import FlyCamera
from tests.conftest import REPO


def test_fly_camera_starts_looking_along_the_view():
    view = View("v", eye=(1.0, 2.0, 3.0), target=(0.0, 1.0, 0.0), fov=40.0)
    fly = FlyCamera.from_view(view)
    direction = np.subtract(view.target, view.eye)
    np.testing.assert_allclose(fly.forward(), direction / np.linalg.norm(direction), atol=1e-12)
    fly.move(1.0, 0.0, 0.5)
    assert math.isclose(fly.eye[1], 2.5) and np.linalg.norm(fly.eye[[0, 2]] - [1.0, 3.0]) > 0.99


@pytest.fixture(scope="module")
def x_display():
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb); the window path needs an X server")
    display = f":{90 + os.getpid() % 50}"
    server = subprocess.Popen(["Xvfb", display, "-screen", "0", "800x600x24", "-nolisten", "tcp"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    if server.poll() is not None:
        pytest.fail(f"Xvfb could not start on {display}")
    yield display
    server.terminate()
    server.wait(timeout=10)


#: Runs the penumbra command with imgui-bundle hidden (an import of it raises ImportError).
WITHOUT_IMGUI = ("import sys; sys.modules['imgui_bundle'] = None; from penumbra_cli import main; "
                 "sys.exit(main(sys.argv[1:]))")


@pytest.mark.parametrize("imgui", ["installed", "missing"])
def test_window_shows_the_headless_frame(x_display, demo_pack, tmp_path, imgui):
    """The window's frame (the --screenshot is taken before the overlay is drawn) is the headless
    render, with the overlay on; without imgui-bundle the window runs and says so once. The camera stands
    still, so the window's third frame is a still image of two (its first frame is one frame, each after it
    adds one of moved lobe samples: ``--ssr-frames``, default 16), ``penumbra render --ssr-frames 2``'s."""
    if imgui == "installed":
        pytest.importorskip("imgui_bundle")
    env = {**os.environ, "DISPLAY": x_display}
    shot = tmp_path / "window.png"
    python = [sys.executable, "-m", "bake"] if imgui == "installed" else [sys.executable, "-c", WITHOUT_IMGUI]
    window = subprocess.run([*python, "demo", str(demo_pack), "--size", "160x90",
                             "--max-frames", "3", "--screenshot", str(shot), "--shadow", "lamp=none"],
                            capture_output=True, text=True, env=env, cwd=REPO, timeout=300)
    assert window.returncode == 0, window.stderr
    missing = [line for line in window.stderr.splitlines() if "no overlay: imgui-bundle" in line]
    if imgui == "missing":
        assert len(missing) == 1 and "pip install 'penumbra[window]'" in missing[0], window.stderr
    else:
        assert not missing, window.stderr
    headless = subprocess.run([sys.executable, "-m", "bake", "render", str(demo_pack), "--size", "160x90",
                               "--aov", "ldr", "--shadow", "lamp=none", "--ssr-frames", "2",
                               "--out", str(tmp_path / "frame")],
                              capture_output=True, text=True, cwd=REPO, timeout=300)
    assert headless.returncode == 0, headless.stderr
    seen = np.asarray(Image.open(shot), dtype=np.int16)
    expected = np.asarray(Image.open(tmp_path / "frame" / "ldr.png"), dtype=np.int16)
    assert seen.shape == expected.shape == (90, 160, 3)
    # measured identical; one frame instead of the still image of two differs by 0.21 on average, 49 at most
    assert np.abs(seen - expected).max() <= 1 and np.abs(seen - expected).mean() < 0.05


def _xdotool(display: str, *args: str, timeout: float = 60) -> str:
    done = subprocess.run(["xdotool", *args], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "DISPLAY": display})
    assert done.returncode == 0, (args, done.stderr)
    return done.stdout


def _wait_for(path, process, seconds: float = 120.0) -> None:
    deadline = time.monotonic() + seconds
    while not path.exists() or path.stat().st_size == 0:
        assert process.poll() is None, process.communicate()[1]
        assert time.monotonic() < deadline, f"no {path} after {seconds} s"
        time.sleep(0.2)
    time.sleep(0.3)  # the PNG is written in one call; let it land


def test_window_steered_by_keys_and_mouse(x_display, demo_pack, tmp_path):
    """Drive the window as a user: screenshot with the overlay shown (P: the frame, and the frame with
    the overlay), hide the overlay (H), drag the mouse to look, screenshot, back to the first view
    (1), select the lamp (L), switch its method (M: soft -> wedge, through Renderer.set_shadow_method),
    screenshot again, switch the environment specular (G: split sum -> importance), screenshot, Esc. The
    frames without the overlay are the headless render of that view with the same settings."""
    if shutil.which("xdotool") is None:
        pytest.skip("xdotool is not installed (apt-get install xdotool); it sends the key and mouse events")
    with_overlay = importlib.util.find_spec("imgui_bundle") is not None
    env = {**os.environ, "DISPLAY": x_display}
    window = subprocess.Popen([sys.executable, "-m", "bake", "demo", str(demo_pack), "--size", "160x90"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    shots = tmp_path / "out" / "screenshots"
    try:
        wid = _xdotool(x_display, "search", "--sync", "--name", "Penumbra", timeout=120).split()[0]
        _xdotool(x_display, "mousemove", "--window", wid, "150", "85")
        time.sleep(2.0)  # a few frames
        _xdotool(x_display, "key", "p")
        _wait_for(shots / "penumbra_001.png", window)
        if with_overlay:
            _wait_for(shots / "penumbra_001_overlay.png", window)
        _xdotool(x_display, "key", "h")  # hide the overlay: the drag below turns the camera, not the panel
        time.sleep(1.0)
        _xdotool(x_display, "mousemove", "--window", wid, "80", "45")
        time.sleep(0.5)
        _xdotool(x_display, "mousedown", "1")
        for x in range(84, 124, 4):  # drag 40 px to the right: the camera turns
            _xdotool(x_display, "mousemove", "--window", wid, str(x), "45")
            time.sleep(0.15)
        _xdotool(x_display, "mouseup", "1")
        time.sleep(0.5)
        _xdotool(x_display, "key", "p")
        _wait_for(shots / "penumbra_002.png", window)
        _xdotool(x_display, "key", "1", "l", "m")
        time.sleep(1.0)
        _xdotool(x_display, "key", "p")
        _wait_for(shots / "penumbra_003.png", window)
        _xdotool(x_display, "key", "g")
        time.sleep(1.0)
        _xdotool(x_display, "key", "p")
        _wait_for(shots / "penumbra_004.png", window)
        _xdotool(x_display, "key", "Escape")
        _, stderr = window.communicate(timeout=120)
    finally:
        if window.poll() is None:
            window.kill()
            window.wait()
    assert window.returncode == 0, stderr
    assert "selected light 'lamp'" in stderr and "light 'lamp': shadow method wedge" in stderr, stderr
    assert "environment specular: importance, 32 samples" in stderr, stderr
    frames = {}
    for label, method, extra in (("soft", "soft", []), ("wedge", "wedge", []),
                                 ("importance", "wedge", ["--ibl-specular", "importance"])):
        headless = subprocess.run([sys.executable, "-m", "bake", "render", str(demo_pack), "--size", "160x90",
                                   "--view", "main", "--aov", "ldr", "--shadow", f"lamp={method}", *extra,
                                   "--out", str(tmp_path / label)],
                                  capture_output=True, text=True, cwd=REPO, timeout=300)
        assert headless.returncode == 0, headless.stderr
        frames[label] = np.asarray(Image.open(tmp_path / label / "ldr.png"), dtype=np.int16)
    first = np.asarray(Image.open(shots / "penumbra_001.png"), dtype=np.int16)
    turned = np.asarray(Image.open(shots / "penumbra_002.png"), dtype=np.int16)
    steered = np.asarray(Image.open(shots / "penumbra_003.png"), dtype=np.int16)
    assert first.shape == turned.shape == steered.shape == frames["wedge"].shape == (90, 160, 3)
    assert np.abs(first - frames["soft"]).mean() < 1.0  # the overlay is not in the screenshot
    if with_overlay:
        shown = np.asarray(Image.open(shots / "penumbra_001_overlay.png"), dtype=np.int16)
        assert np.abs(shown - first)[:40, :80].mean() > 5.0  # the panel, top left
        assert not (shots / "penumbra_002_overlay.png").exists()  # hidden by H
    assert np.abs(turned - frames["wedge"]).mean() > 5.0  # the drag turned the camera away from the view
    assert np.abs(steered - frames["wedge"]).mean() < 1.0
    specular = np.asarray(Image.open(shots / "penumbra_004.png"), dtype=np.int16)
    assert np.abs(specular - frames["importance"]).mean() < 1.0
    assert np.abs(frames["importance"] - frames["wedge"]).max() > 0  # G changed the frame
