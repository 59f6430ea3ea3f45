"""``penumbra render``: one frame of a pack, any view, any AOVs, written to a folder.

Linear AOVs are written as float32 OpenEXR, ``ldr`` as sRGB PNG; the file of
AOV ``name`` is ``DIR/<name with ':' → '_'>.<ext>`` (docs/aovs.md).
"""

from __future__ import annotations

import dataclasses

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from runtime import images
from runtime.camera import Camera
from runtime.errors import PenumbraError
from runtime.gl.context import create_context
from runtime.pack import open_pack
from runtime.renderer import Renderer
from runtime.scene import load_scene

DISPLAY_AOVS = ("ldr", "debug4")
EXR_CHANNELS = {"depth": ("Z",), "material": ("R", "G"), "mask": ("R", "G"), "visibility": ("Y",)}


@dataclass(frozen=True)
class CameraRequest:
    """Either a named view or an explicit camera (eye, target, fov in degrees)."""

    view: str | None = None
    eye: tuple[float, float, float] | None = None
    target: tuple[float, float, float] | None = None
    fov: float | None = None

    def camera(self, renderer: Renderer) -> Camera:
        if self.fov is not None and not 1.0 <= self.fov <= 179.0:
            raise PenumbraError(f"--fov {self.fov:g}: must be in [1, 179] degrees")
        if self.eye is None and self.target is None:
            camera = renderer.camera(self.view)  # a one-line PenumbraError for an unknown view or none at all
            if self.fov is None:
                return camera
            view = renderer.scene.view(self.view) if self.view else renderer.scene.views[0]
            return Camera.look(view.eye, view.target, renderer.size, self.fov, view.near, view.up)
        if self.eye is None or self.target is None:
            raise PenumbraError("--eye and --target go together")
        if self.view is not None:
            raise PenumbraError("give either --view or --eye/--target, not both")
        if np.allclose(self.eye, self.target):
            raise PenumbraError("--eye and --target must differ")
        return Camera.look(self.eye, self.target, renderer.size, self.fov or 50.0)


def aov_filename(name: str) -> str:
    return name.replace(":", "_") + (".png" if name in DISPLAY_AOVS else ".exr")


def write_aov(folder: Path, name: str, image: np.ndarray, stem: str | None = None) -> Path:
    """Write AOV ``name`` as ``folder/<stem or the AOV's file name>``."""
    filename = aov_filename(name)
    path = folder / (filename if stem is None else stem + Path(filename).suffix)
    if name in DISPLAY_AOVS:
        data = images.png_bytes(image)
    else:
        channels = EXR_CHANNELS.get(name.partition(":")[0])
        data = images.exr_bytes(image, channels)
    images.write_image(path, data)
    return path


def render_to_folder(pack_path: Path, out: Path, *, size: tuple[int, int], aovs: list[str],
                     shadows: dict[str, str] | None = None, request: CameraRequest = CameraRequest(),
                     casters: str = "lod", exposure: float = 1.0, ssr: bool | None = None,
                     ctx=None, ibl: bool = True, bloom: bool = True,
                     edit_scene=None, ibl_specular: str | None = None,
                     ibl_samples: int | None = None, ssr_frames: int = 1) -> tuple[list[Path], list[str]]:
    """Render one frame and write the requested AOVs; returns (files, notes).

    ``ssr``: turn screen-space reflections on or off (None: the scene's ``[render] ssr``).
    ``ibl``/``bloom``: image based lighting and bloom on or off. ``ibl_specular`` / ``ibl_samples``:
    the environment specular's method and sample count (None: the scene's ``[render]`` ones). ``ssr_frames``:
    the glossy reflections averaged over that many frames of moved lobe samples (Renderer.render_still).
    ``edit_scene``: scene -> scene,
    applied after loading (the command line's light options, runtime.demo_controls.edit_lights)."""
    own_context = ctx is None
    with open_pack(pack_path) as pack:
        scene = load_scene(pack)
        if edit_scene is not None:
            scene = edit_scene(scene)
        ctx = ctx or create_context()
        renderer = None
        try:
            from runtime.passes.bloom import DEFAULT_STRENGTH

            settings = None if ssr is None else dataclasses.replace(scene.render.ssr, enabled=bool(ssr))
            renderer = Renderer(ctx, scene, size, shadows=shadows, casters=casters, exposure=exposure, ssr=settings,
                                ibl=ibl, bloom=DEFAULT_STRENGTH if bloom else 0.0,
                                ibl_specular=scene.render.ibl.overridden(ibl_specular, ibl_samples))
            if not aovs:
                raise PenumbraError("--aov: give at least one AOV name")
            unknown = [name for name in aovs if name not in renderer.aov_names()]
            if unknown:
                raise PenumbraError(f"--aov {unknown[0]}: unknown AOV (available: {', '.join(renderer.aov_names())})")
            camera = request.camera(renderer)
            renderer.render_still(camera, ssr_frames)
            notes = list(renderer.notes)
            if ssr_frames > 1 and not renderer.ssr.enabled:
                notes.append(f"--ssr-frames {ssr_frames}: screen-space reflections are off, so one frame was rendered")
            try:
                out.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise PenumbraError(f"{out}: cannot create output folder: {exc.strerror}") from exc
            files = [write_aov(out, name, renderer.aov(name)) for name in aovs]
            return files, notes
        finally:
            if renderer is not None:
                renderer.release()
            if own_context:
                ctx.release()
