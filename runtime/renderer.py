"""The frame: an ordered list of passes wired by name.

G-buffer → one shadow pass per light (its method: ``volume``, ``soft``,
``izb``, ``map``, ``pcss``, ``none``; see :data:`SHADOW_PASSES`; a pass with
``steps(camera)`` contributes each sub-step, e.g. ``shadow:lamp:soft:wedges``)
→ lighting (PBR: image based lighting plus each light × its visibility) →
skybox → ``particles`` (sphere lights with ``particles > 0``) → bloom →
tonemap (docs/runtime.md). The AOV ``debug4`` is runtime/debug4.py.
:meth:`Renderer.aov` reads any AOV back as numpy.
The context is passed in; :meth:`Renderer.release` frees every GL object.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import moderngl
import numpy as np

from runtime.camera import Camera
from runtime.errors import PenumbraError
from runtime.gl.readback import read_texture
from runtime.gpu_environment import GpuEnvironment
from runtime.gpu_scene import GpuScene
from runtime.passes.bloom import DEFAULT_STRENGTH, BloomPass
from runtime.passes.gbuffer import GBufferPass
from runtime.passes.lighting import DEFAULT_AMBIENT, LightingPass
from runtime.passes.no_shadow import NoShadowPass
from runtime.passes.particles import ParticlePass, particle_lights
from runtime.passes.pcss import PCSSPass
from runtime.passes.shadow_izb import IrregularZBufferPass
from runtime.passes.shadow_map import ShadowMapPass
from runtime.passes.shadow_volume import ShadowVolumePass
from runtime.passes.skybox import SkyboxPass
from runtime.passes.soft_shadow import SoftShadowPass
from runtime.passes.tonemap import TonemapPass
from runtime.scene import SHADOW_METHODS, Scene

#: method -> factory(ctx, gpu_scene, gbuffer, light)
SHADOW_PASSES: dict[str, Callable] = {
    "volume": lambda ctx, scene, gbuffer, light: ShadowVolumePass(ctx, scene, gbuffer, light),
    "map": lambda ctx, scene, gbuffer, light: ShadowMapPass(ctx, scene, gbuffer, light),
    "izb": lambda ctx, scene, gbuffer, light: IrregularZBufferPass(ctx, scene, gbuffer, light),
    "soft": lambda ctx, scene, gbuffer, light: SoftShadowPass(ctx, scene, gbuffer, light),
    "pcss": lambda ctx, scene, gbuffer, light: PCSSPass(ctx, scene, gbuffer, light),
    "none": lambda ctx, scene, gbuffer, light: NoShadowPass(ctx, gbuffer.size),
}
#: methods not implemented yet, and the one drawn instead (with a note)
SHADOW_FALLBACKS: dict[str, str] = {}

BASE_AOVS = ("beauty", "ldr", "position", "normal", "depth", "albedo", "material", "bloom")
LIGHT_AOVS = ("mask", "visibility")
DEBUG_AOVS = ("debug4",)  # runtime/debug4.py


def resolve_shadow_methods(scene: Scene, overrides: dict[str, str] | None) -> tuple[dict[str, str], list[str]]:
    """Light name → method actually drawn, and notes about substitutions.

    ``overrides`` maps light names to methods (``--shadow key=map``); an
    unknown light or method is a :class:`PenumbraError`.
    """
    overrides = dict(overrides or {})
    names = [light.name for light in scene.lights]
    for name, method in overrides.items():
        if name not in names:
            raise PenumbraError(f"--shadow {name}={method}: no light named {name!r} "
                                f"(lights: {', '.join(names) or 'none'})")
        if method not in SHADOW_METHODS:
            raise PenumbraError(f"--shadow {name}={method}: unknown method {method!r} "
                                f"(methods: {', '.join(SHADOW_METHODS)})")
    methods, notes = {}, []
    for light in scene.lights:
        requested = overrides.get(light.name, light.shadow)
        used = SHADOW_FALLBACKS.get(requested, requested)
        if used != requested:
            notes.append(f"light {light.name!r}: shadow method {requested!r} is not implemented yet; "
                         f"drawing {used!r}")
        methods[light.name] = used
    return methods, notes


class PassTimer:
    """Per-pass times in milliseconds.

    ``"wall"``: ``ctx.finish()`` before and after, perf_counter in between
    (llvmpipe, whose timer queries do not measure rasterization);
    ``"query"``: GL_TIME_ELAPSED queries (real GPUs).
    """

    def __init__(self, ctx: moderngl.Context, clock: str):
        if clock not in ("wall", "query"):
            raise ValueError(clock)
        self.ctx = ctx
        self.clock = clock
        self.times: dict[str, float] = {}

    def measure(self, name: str, work: Callable[[], None]) -> None:
        if self.clock == "query":
            query = self.ctx.query(time=True)
            with query:
                work()
            self.ctx.finish()
            self.times[name] = self.times.get(name, 0.0) + query.elapsed / 1e6
            query.release()
            return
        self.ctx.finish()
        start = time.perf_counter()
        work()
        self.ctx.finish()
        self.times[name] = self.times.get(name, 0.0) + (time.perf_counter() - start) * 1e3


def default_clock(ctx: moderngl.Context) -> str:
    """``"wall"`` on software rasterizers (llvmpipe, softpipe), ``"query"`` elsewhere."""
    renderer = ctx.info.get("GL_RENDERER", "").lower()
    return "wall" if any(name in renderer for name in ("llvmpipe", "softpipe", "swrast")) else "query"


class Renderer:
    """Renders a scene at ``size`` = (W, H) with one shadow pass per light.

    ``casters``: ``"lod"`` (the pack's reduced casters, default) or ``"full"``.
    ``bloom``: the fraction of light the tonemap takes from the bloom blur
    (0 = none); ``ambient``: the uniform radiance lighting a scene without an
    environment (ignored when ``scene.environment`` is set).
    """

    def __init__(self, ctx: moderngl.Context, scene: Scene, size: tuple[int, int], *,
                 shadows: dict[str, str] | None = None, casters: str = "lod", exposure: float = 1.0,
                 bloom: float = DEFAULT_STRENGTH, ambient=DEFAULT_AMBIENT):
        if casters not in ("lod", "full"):
            raise ValueError(casters)
        if casters == "full":
            scene = dataclasses.replace(scene, casters=scene.full_casters)
        self.ctx = ctx
        self.scene = scene
        self.size = (int(size[0]), int(size[1]))
        self.methods, self.notes = resolve_shadow_methods(scene, shadows)
        self.gpu_scene = self.gpu_environment = self.gbuffer = self.lighting = self.tonemap = None
        self.skybox = self.bloom = None
        self.shadow_passes: dict[str, object] = {}
        self.particles = None
        self._camera: Camera | None = None
        try:
            self.gpu_scene = GpuScene(ctx, scene)
            self.gbuffer = GBufferPass(ctx, self.gpu_scene, self.size)
            for light in scene.lights:
                factory = SHADOW_PASSES[self.methods[light.name]]
                self.shadow_passes[light.name] = factory(ctx, self.gpu_scene, self.gbuffer, light)
                self.notes += getattr(self.shadow_passes[light.name], "notes", [])
            if particle_lights(scene.lights):
                self.particles = ParticlePass(ctx, self.gbuffer, scene.lights)
            if scene.environment is not None:
                self.gpu_environment = GpuEnvironment(ctx, scene.environment)
            self.lighting = LightingPass(ctx, self.gbuffer, self.gpu_environment, ambient=ambient)
            self.skybox = SkyboxPass(ctx, self.gbuffer, self.lighting.textures["beauty"], self.gpu_environment)
            self.bloom = BloomPass(ctx, self.size)
            self.tonemap = TonemapPass(ctx, self.size, exposure=exposure, bloom_strength=bloom)
        except BaseException:
            self.release()
            raise

    def camera(self, view_name: str | None = None) -> Camera:
        """The camera of a named view (default: the scene's first view)."""
        if not self.scene.views:
            raise PenumbraError("the scene has no views; pass --eye/--target")
        if view_name is None:
            return Camera.from_view(self.scene.views[0], self.size)
        try:
            return Camera.from_view(self.scene.view(view_name), self.size)
        except KeyError:
            names = ", ".join(v.name for v in self.scene.views)
            raise PenumbraError(f"--view {view_name}: no such view (views: {names})") from None

    def frame(self, camera: Camera) -> list[tuple[str, Callable[[], None]]]:
        """The ordered passes of one frame, as (name, run) pairs."""
        steps = [("gbuffer", lambda: self.gbuffer.run(camera))]
        for name, shadow in self.shadow_passes.items():
            label = f"shadow:{name}:{self.methods[name]}"
            if hasattr(shadow, "steps"):  # a pass with sub-steps (soft): each is timed on its own
                steps += [(f"{label}:{sub}", run) for sub, run in shadow.steps(camera)]
            else:
                steps.append((label, lambda shadow=shadow: shadow.run(camera)))
        lit = [(light, self.shadow_passes[light.name].textures["visibility"]) for light in self.scene.lights]
        steps.append(("lighting", lambda: self.lighting.run(camera, lit)))
        steps.append(("skybox", lambda: self.skybox.run(camera)))
        steps.append(("bloom", lambda: self.bloom.run(self.lighting.textures["beauty"])))
        steps.append(("tonemap", lambda: self.tonemap.run(self.lighting.textures["beauty"],
                                                          self.bloom.textures["bloom"])))
        if self.particles is not None:  # sphere lights as particles, added to the beauty before bloom/tonemap
            at = next(i for i, (name, _) in enumerate(steps) if name in ("bloom", "tonemap"))
            steps.insert(at, ("particles", lambda: self.particles.run(camera, self.lighting.textures["beauty"])))
        return steps

    def render(self, camera: Camera, timer: PassTimer | None = None) -> None:
        if tuple(camera.size) != self.size:
            raise ValueError(f"camera size {camera.size} != renderer size {self.size}")
        for name, run in self.frame(camera):
            if timer is None:
                run()
            else:
                timer.measure(name, run)
        self._camera = camera

    @property
    def display_texture(self) -> moderngl.Texture:
        """The last frame's display image (RGBA8, sRGB-encoded), for presenting in a window."""
        return self.tonemap.textures["ldr"]

    def aov_names(self) -> list[str]:
        return (list(BASE_AOVS) + [f"{kind}:{light.name}" for kind in LIGHT_AOVS for light in self.scene.lights]
                + list(DEBUG_AOVS))

    def aov(self, name: str) -> np.ndarray:
        """An AOV of the last frame as numpy, top row first (see docs/aovs.md for each layout)."""
        if self._camera is None:
            raise RuntimeError("render a frame first")
        if name == "debug4":
            from runtime.debug4 import debug4

            return debug4(self)
        kind, _, light = name.partition(":")
        if light:
            if kind not in LIGHT_AOVS or light not in self.shadow_passes:
                raise PenumbraError(f"--aov {name}: unknown AOV (available: {', '.join(self.aov_names())})")
            image = read_texture(self.shadow_passes[light].textures[kind]).astype(np.float32)
            return image[:, :, 0] if kind == "visibility" else image
        if name == "beauty":
            return self.lighting.read()
        if name == "ldr":
            return self.tonemap.read()[:, :, :3]
        if name == "bloom":
            return self.bloom.read()
        if name in ("position", "normal"):
            return self.gbuffer.read(name).astype(np.float32)
        if name == "albedo":
            return self.gbuffer.read("albedo")[:, :, :3].astype(np.float32)
        if name == "material":
            return self.gbuffer.read("material")[:, :, :2].astype(np.float32) / 255.0
        if name == "depth":
            return view_depth(self.gbuffer.read("position"), self._camera)
        raise PenumbraError(f"--aov {name}: unknown AOV (available: {', '.join(self.aov_names())})")

    def release(self) -> None:
        for shadow in self.shadow_passes.values():
            shadow.release()
        self.shadow_passes = {}
        if self.particles is not None:
            self.particles.release()
            self.particles = None
        for name in ("tonemap", "bloom", "skybox", "lighting", "gbuffer", "gpu_environment", "gpu_scene"):
            part = getattr(self, name)
            if part is not None:
                part.release()
                setattr(self, name, None)


def view_depth(position: np.ndarray, camera: Camera) -> np.ndarray:
    """(H, W) float32 view-space depth in metres (distance along the view axis); +inf where uncovered."""
    points = position[:, :, :3].astype(np.float64)
    view = camera.view.astype(np.float64)
    depth = -(points @ view[2, :3] + view[2, 3])
    return np.where(position[:, :, 3] > 0.0, depth, np.inf).astype(np.float32)
