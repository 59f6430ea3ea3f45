"""The demo window (glfw on EGL) shows the same frame as headless rendering.

Needs an X server: the test starts Xvfb when it is installed (Debian package
``xvfb``) and is skipped, saying why, when it is not.
"""

from __future__ import annotations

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


def test_window_shows_the_headless_frame(x_display, demo_pack, tmp_path):
    env = {**os.environ, "DISPLAY": x_display}
    shot = tmp_path / "window.png"
    window = subprocess.run([sys.executable, "-m", "bake", "demo", str(demo_pack), "--size", "160x90",
                             "--max-frames", "3", "--screenshot", str(shot), "--shadow", "lamp=none"],
                            capture_output=True, text=True, env=env, cwd=REPO, timeout=300)
    assert window.returncode == 0, window.stderr
    headless = subprocess.run([sys.executable, "-m", "bake", "render", str(demo_pack), "--size", "160x90",
                               "--aov", "ldr", "--shadow", "lamp=none", "--out", str(tmp_path / "frame")],
                              capture_output=True, text=True, cwd=REPO, timeout=300)
    assert headless.returncode == 0, headless.stderr
    seen = np.asarray(Image.open(shot), dtype=np.int16)
    expected = np.asarray(Image.open(tmp_path / "frame" / "ldr.png"), dtype=np.int16)
    assert seen.shape == expected.shape == (90, 160, 3)
    assert np.abs(seen - expected).mean() < 1.0
