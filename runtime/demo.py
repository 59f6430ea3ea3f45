"""``penumbra demo``: the demo scene, headless for now.

Renders every named view and a camera orbit to PNG frames in a folder and
says where they are. The frames go through the same :class:`Renderer` as
``penumbra render`` and the tests.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

from runtime.camera import Camera
from runtime.errors import PenumbraError
from runtime.gl.context import create_context
from runtime.pack import open_pack
from runtime.render import write_aov
from runtime.renderer import Renderer
from runtime.scene import Scene, load_scene

DEFAULT_SIZE = (960, 540)
DEFAULT_ORBIT_FRAMES = 24


def orbit_cameras(scene: Scene, size: tuple[int, int], frames: int) -> list[Camera]:
    """A full turn around the mean view target, at the first view's height and distance."""
    if not scene.views:
        raise PenumbraError("the scene has no views to orbit around")
    view = scene.views[0]
    center = np.mean([v.target for v in scene.views], axis=0)
    offset = np.asarray(view.eye, np.float64) - center
    radius = float(np.hypot(offset[0], offset[2]))
    start = math.atan2(offset[2], offset[0])
    cameras = []
    for k in range(frames):
        angle = start + 2.0 * math.pi * k / frames
        eye = center + (radius * math.cos(angle), offset[1], radius * math.sin(angle))
        cameras.append(Camera.look(eye, center, size, view.fov, view.near, view.up))
    return cameras


def run_headless(pack_path: Path, out: Path, *, size=DEFAULT_SIZE, frames: int = DEFAULT_ORBIT_FRAMES,
                 shadows: dict[str, str] | None = None, debug4: bool = False, ssr: bool | None = None,
                 ibl: bool = True, bloom: bool = True, exposure: float = 1.0, edit_scene=None,
                 stream=sys.stdout, ibl_specular: str | None = None, ibl_samples: int | None = None) -> list[Path]:
    """Write ``view_<name>.png`` for every view and ``orbit_<k>.png`` frames; returns the files.

    ``debug4``: also ``debug4_<name>.png``, the four-textures view (runtime/debug4.py) of every view.
    ``ssr``: reflections on or off (None: the scene's ``[render] ssr``). ``ibl``, ``bloom``,
    ``exposure``: as the window's overlay sets them. ``ibl_specular`` / ``ibl_samples``: the
    environment specular's method and sample count (None: the scene's ``[render]``). ``edit_scene``: scene -> scene after loading
    (the light options, :func:`runtime.demo_controls.edit_lights`). Progress: a tqdm bar on a
    terminal (:func:`runtime.progress.progress`), nothing otherwise.
    """
    from runtime.passes.bloom import DEFAULT_STRENGTH
    from runtime.progress import progress

    written = []
    with open_pack(pack_path) as pack:
        scene = load_scene(pack)
        if edit_scene is not None:
            scene = edit_scene(scene)
        ctx = create_context()
        renderer = None
        try:
            settings = None if ssr is None else dataclasses.replace(scene.render.ssr, enabled=bool(ssr))
            renderer = Renderer(ctx, scene, size, shadows=shadows, ssr=settings, ibl=ibl,
                                bloom=DEFAULT_STRENGTH if bloom else 0.0, exposure=exposure,
                                ibl_specular=scene.render.ibl.overridden(ibl_specular, ibl_samples))
            for note in renderer.notes:
                print(f"note: {note}", file=sys.stderr)
            try:
                out.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise PenumbraError(f"{out}: cannot create output folder: {exc.strerror}") from exc
            shots = [(f"view_{v.name}", Camera.from_view(v, renderer.size)) for v in scene.views]
            shots += [(f"orbit_{k:03d}", cam) for k, cam in enumerate(orbit_cameras(scene, renderer.size, frames))]
            for name, camera in progress(shots, desc="demo", unit="frame"):
                renderer.render(camera)
                path = write_aov(out, "ldr", renderer.aov("ldr"), stem=name)
                written.append(path)
                if debug4 and name.startswith("view_"):
                    written.append(write_aov(out, "debug4", renderer.aov("debug4"), stem="debug4_" + name[5:]))
        finally:
            if renderer is not None:
                renderer.release()
            ctx.release()
    print(f"demo: {len(written)} frames in {out}/ ({len(scene.views)} views, {frames}-frame orbit)", file=stream)
    return written
