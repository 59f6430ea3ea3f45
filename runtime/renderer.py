"""The frame: an ordered list of passes wired by name from what they declare.

:data:`FRAME` lists the passes of a frame in order, each as a builder that
returns the pass (or None where the scene does not need it):

G-buffer → one shadow pass per light (its method, see
:data:`runtime.passes.shadows.SHADOW_PASSES`) → ``lighting`` (writes ``lit``
and ``env_specular``) → ``skybox`` (adds the background to ``lit``) →
``ssr`` (when on: Hi-Z, trace, mip chain) → ``composite`` (writes ``beauty``:
``lit`` with its environment-specular term replaced by the reflection) →
``particles`` (adds to ``beauty``) → ``bloom`` → ``tonemap`` (``ldr``).

Each pass declares its ``inputs``, ``outputs`` and ``modifies``
(:mod:`runtime.frame`); the renderer hands each builder the resource table
built so far, so a pass that reads something no earlier pass writes stops
the construction with one line, and so does a resource with two writers.
Every declared output is an AOV by its name (docs/aovs.md), plus the derived
AOVs of :data:`DERIVED_AOVS`. :meth:`Renderer.aov` reads any AOV back as
numpy. The context is passed in; :meth:`Renderer.release` frees every GL
object.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping

import moderngl
import numpy as np

from penumbra_core.render_settings import IBLSpecularSettings, SSRSettings
from runtime.camera import Camera
from runtime.errors import PenumbraError
from runtime.frame import RenderPass, ResourceTable, Step
from runtime.gpu_environment import GpuEnvironment
from runtime.gpu_scene import GpuScene
from runtime.passes.bloom import DEFAULT_STRENGTH, BloomPass
from runtime.passes.gbuffer import GBufferPass
from runtime.passes.lighting import DEFAULT_AMBIENT, LightingPass
from runtime.passes.particles import ParticlePass, particle_lights
from runtime.passes.shadows import SHADOW_PASSES
from runtime.passes.skybox import SkyboxPass
from runtime.passes.ssr import ReflectionCompositePass, SSRPass
from runtime.passes.ssr.still import StillAccumulator, run_averaged, sample_shifts
from runtime.passes.tonemap import TonemapPass
from runtime.scene import SHADOW_METHODS, Scene


def resolve_shadow_methods(scene: Scene, overrides: dict[str, str] | None) -> dict[str, str]:
    """Light name → the shadow method it is drawn with.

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
    return {light.name: overrides.get(light.name, light.shadow) for light in scene.lights}


class PassTimer:
    """Per-step times in milliseconds.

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


class _PassResources(Mapping):
    """The resource table as one pass under construction sees it: a missing name is a
    one-line :class:`FrameError` naming the pass."""

    def __init__(self, table: ResourceTable, pass_name: str):
        self.table, self.pass_name = table, pass_name

    def __getitem__(self, name: str):
        if name not in self.table:
            self.table.check_inputs(self.pass_name, [name])
        return self.table[name]

    def get(self, name: str, default=None):
        """The resource, or ``default`` for an optional input no earlier pass writes."""
        return self.table[name] if name in self.table else default

    def __iter__(self):
        return iter(self.table)

    def __len__(self) -> int:
        return len(self.table)


# ----------------------------------------------------------------------------- the frame, in order
# Each builder: (renderer, resources) -> a RenderPass, a list of them, or None (not needed by this scene).

def _gbuffer(r: "Renderer", resources) -> RenderPass:
    return GBufferPass(r.ctx, r.gpu_scene, r.size, instanced=r.instanced)




def _shadows(r: "Renderer", resources) -> list[RenderPass]:
    built = []
    for light in r.scene.lights:
        shadow = r.shadow_pass(r.methods[light.name], resources, light)
        r.shadow_passes[light.name] = shadow
        built.append(shadow)
    return built


def _lighting(r: "Renderer", resources) -> RenderPass:
    # the lights' term apart (direct) for the SSR trace, which re-shades a hit's lights toward its ray
    return LightingPass(r.ctx, resources, r.scene.lights, r.gpu_environment, ambient=r.ambient,
                        ibl_specular=r.ibl_specular, direct=r.ssr.enabled and bool(r.scene.lights))


def _skybox(r: "Renderer", resources) -> RenderPass:
    return SkyboxPass(r.ctx, resources, r.gpu_environment)


def _ssr(r: "Renderer", resources) -> RenderPass | None:
    if not r.ssr.enabled:
        return None
    return SSRPass(r.ctx, resources, r.ssr, gpu_scene=r.gpu_scene if r.ssr.back_layer else None,
                   instanced=r.instanced, lights=r.scene.lights)


def _composite(r: "Renderer", resources) -> RenderPass:
    ssr = r.pass_named("ssr") if r.ssr.enabled else None
    lighting = r.pass_named("lighting")
    return ReflectionCompositePass(r.ctx, resources, r.gpu_environment, ssr=ssr, ambient=r.ambient,
                                   dominant_direction=lighting.dominant_direction,
                                   cube_from_lighting=lighting.importance)


def _particles(r: "Renderer", resources) -> RenderPass | None:
    return ParticlePass(r.ctx, resources, r.scene.lights) if particle_lights(r.scene.lights) else None


def _bloom(r: "Renderer", resources) -> RenderPass:
    return BloomPass(r.ctx, resources)


def _tonemap(r: "Renderer", resources) -> RenderPass:
    return TonemapPass(r.ctx, resources, exposure=r.exposure, bloom_strength=r.bloom_strength)


FRAME: tuple[Callable, ...] = (_gbuffer, _shadows, _lighting, _skybox, _ssr, _composite, _particles, _bloom,
                               _tonemap)


def _debug4(renderer: "Renderer") -> np.ndarray:
    from runtime.debug4 import debug4

    return debug4(renderer)


#: AOVs computed from other AOVs rather than written by a pass: name -> f(renderer) -> array.
DERIVED_AOVS: dict[str, Callable[["Renderer"], np.ndarray]] = {"debug4": _debug4}


class Renderer:
    """Renders a scene at ``size`` = (W, H): the passes of :data:`FRAME`.

    ``shadows``: light name -> method overrides. ``casters``: ``"lod"`` (the
    pack's reduced casters, default) or ``"full"``. ``bloom``: the fraction
    of light the tonemap takes from the bloom blur (0 = none). ``ambient``:
    the uniform radiance lighting a scene without an environment (ignored when
    ``scene.environment`` is set). ``ssr``: screen-space reflection settings,
    default the scene's own (``scene.render.ssr``, the manifest's ``[render]``).
    ``ibl``: False draws the scene as if it had no environment (uniform
    ``ambient`` light, plain background), to see what image based lighting adds.
    ``instanced``: the G-buffer and every shadow method draw each shared geometry of the scene's
    instances with instanced draws (default); False draws the expanded world-space copies
    (docs/frame.md, "Instanced draws").
    ``ibl_specular``: how the environment's specular term is integrated (split
    sum or importance sampling, and the sample count), default the scene's own
    (``scene.render.ibl``).
    """

    def __init__(self, ctx: moderngl.Context, scene: Scene, size: tuple[int, int], *,
                 shadows: dict[str, str] | None = None, casters: str = "lod", exposure: float = 1.0,
                 bloom: float = DEFAULT_STRENGTH, ambient=DEFAULT_AMBIENT, ssr: SSRSettings | None = None,
                 ibl: bool = True, ibl_specular: IBLSpecularSettings | None = None, instanced: bool = True,
                 still_frames: int = 1):
        if casters not in ("lod", "full"):
            raise ValueError(casters)
        if still_frames < 1:
            raise PenumbraError(f"--ssr-frames {still_frames}: expected a whole number >= 1")
        if casters == "full":
            scene = dataclasses.replace(scene, casters=scene.full_casters, caster_instances=scene.full_caster_instances)
        self.ctx = ctx
        self.instanced = bool(instanced)
        self.scene = dataclasses.replace(scene, lights=list(scene.lights))  # set_light changes only ours
        self.size = (int(size[0]), int(size[1]))
        self.methods = resolve_shadow_methods(scene, shadows)
        self.exposure, self.bloom_strength, self.ambient = float(exposure), float(bloom), ambient
        self.ssr = ssr if ssr is not None else scene.render.ssr
        self.ibl_specular = ibl_specular if ibl_specular is not None else scene.render.ibl
        self.notes: list[str] = []
        self.gpu_scene = self.gpu_environment = None
        self.shadow_passes: dict[str, RenderPass] = {}
        self.passes: list[RenderPass] = []
        self.resources = ResourceTable(self.size)
        self._camera: Camera | None = None
        #: while the camera stands still, :meth:`render` averages up to this many frames of moved lobe samples
        #: (1: every frame is one frame)
        self.still_frames = int(still_frames)
        self._accumulator: StillAccumulator | None = None
        self._still_camera: bytes | None = None  # the camera the accumulated mean is of (None: none yet)
        self._samples_moved = False  # the SSR pass's shift or history is a still image's
        try:
            self.gpu_scene = GpuScene(ctx, scene)
            if scene.environment is not None and ibl:
                self.gpu_environment = GpuEnvironment(ctx, scene.environment)
            for build in FRAME:
                built = build(self, _PassResources(self.resources, build.__name__.lstrip("_")))
                for frame_pass in built if isinstance(built, list) else [built] if built is not None else []:
                    self.passes.append(frame_pass)  # released by release() even if add() refuses it
                    self.resources.add(frame_pass)
                    self.notes += getattr(frame_pass, "notes", [])
        except BaseException:
            self.release()
            raise

    def pass_named(self, name: str) -> RenderPass:
        for frame_pass in self.passes:
            if frame_pass.name == name:
                return frame_pass
        raise KeyError(name)

    def shadow_pass(self, method: str, resources, light) -> RenderPass:
        """A new shadow pass of ``method`` for ``light``, drawing instanced as :attr:`instanced` says."""
        return SHADOW_PASSES[method](self.ctx, self.gpu_scene, resources, light, instanced=self.instanced)

    def set_light(self, light) -> None:
        """Replace the scene's light of the same name (moved, recoloured) for the next frames,
        without rebuilding the frame; its shadow method stays (change it with :meth:`set_shadow_method`).
        Its shadow pass is rebuilt only when it cannot take the changed light (:meth:`ShadowPass.accepts`)."""
        names = [old.name for old in self.scene.lights]
        if light.name not in names:
            raise PenumbraError(f"no light named {light.name!r} (lights: {', '.join(names) or 'none'})")
        self.scene.lights = [light if old.name == light.name else old for old in self.scene.lights]
        if self.shadow_passes[light.name].accepts(light):
            self.shadow_passes[light.name].light = light
        else:  # e.g. a spot's cone widened past what one perspective map covers
            self._replace_shadow_pass(light.name, self.methods[light.name])
        for frame_pass in self.passes:
            if hasattr(frame_pass, "set_light"):
                frame_pass.set_light(light)
        self._still_camera = None  # the mean is of the old light

    def set_shadow_method(self, light_name: str, method: str) -> None:
        """Draw ``light_name``'s shadow with ``method`` from the next frame on, rebuilding only that
        light's shadow pass: the new pass takes the old one's place in :attr:`passes`,
        :attr:`shadow_passes` and the resource table (its ``mask:``/``visibility:`` outputs and any
        extras of the method), and the passes that hold its outputs (``rebind``) take them again.
        The other lights' passes stay the same objects. An unknown light or method is a
        :class:`PenumbraError`; the renderer is unchanged when the new pass cannot be built."""
        resolve_shadow_methods(self.scene, {light_name: method})  # the one-line errors of --shadow
        if self.methods[light_name] == method:
            return
        self._replace_shadow_pass(light_name, method)

    def _replace_shadow_pass(self, light_name: str, method: str) -> None:
        """Build ``light_name``'s shadow pass anew with ``method`` and wire it in (:meth:`set_shadow_method`)."""
        old = self.shadow_passes[light_name]
        light = next(light for light in self.scene.lights if light.name == light_name)
        new = self.shadow_pass(method, _PassResources(self.resources, "shadows"), light)
        try:
            self.resources.replace(old, new)
        except BaseException:
            new.release()
            raise
        self.passes[self.passes.index(old)] = new
        self.shadow_passes = {name: new if name == light_name else shadow
                              for name, shadow in self.shadow_passes.items()}
        self.methods[light_name] = method
        self.notes += [note for note in getattr(new, "notes", []) if note not in self.notes]
        for frame_pass in self.passes:
            if hasattr(frame_pass, "rebind"):
                frame_pass.rebind(self.resources)
        old.release()
        self._still_camera = None  # the mean is of the old shadow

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

    def frame(self, camera: Camera, passes: list[RenderPass] | None = None) -> list[Step]:
        """The ordered steps of one frame (or of ``passes``, a run of its passes), as (label, run) pairs (a pass
        may have several)."""
        return [step for frame_pass in (self.passes if passes is None else passes)
                for step in frame_pass.steps(camera)]

    def _run(self, camera: Camera, passes: list[RenderPass] | None = None, timer: PassTimer | None = None) -> None:
        if tuple(camera.size) != self.size:
            raise ValueError(f"camera size {camera.size} != renderer size {self.size}")
        for name, run in self.frame(camera, passes):
            if timer is None:
                run()
            else:
                timer.measure(name, run)

    def render(self, camera: Camera, timer: PassTimer | None = None) -> None:
        """One frame. With :attr:`still_frames` > 1 and SSR on, a frame whose camera is the last frame's (and
        no light or shadow method changed since) adds one frame of moved lobe samples to the mean of those
        before it, up to :attr:`still_frames`, and then shows that mean with no SSR steps at all: after
        ``still_frames`` + 1 frames the image is :meth:`render_still`'s. A frame that moved is one frame, as
        without (docs/ssr.md, "A still image that converges")."""
        if self.still_frames > 1 and self.ssr.enabled:
            self._render_converging(camera, timer)
        else:
            self._run(camera, timer=timer)
        self._camera = camera

    @property
    def still_progress(self) -> tuple[int, int]:
        """(frames in the shown mean, :attr:`still_frames`); (1, n) on a frame that moved."""
        frames = self._accumulator.frames if self._accumulator is not None and self._still_camera else 0
        return max(frames, 1), self.still_frames

    def _ssr_span(self) -> tuple[SSRPass, ReflectionCompositePass, list, list, list]:
        """(the SSR pass, the composite, the passes before the SSR's, from it through the composite, after)."""
        ssr, composite = self.pass_named("ssr"), self.pass_named("composite")
        first, last = self.passes.index(ssr), self.passes.index(composite)
        return ssr, composite, self.passes[:first], self.passes[first:last + 1], self.passes[last + 1:]

    def _still_accumulator(self, composite: ReflectionCompositePass) -> StillAccumulator:
        if self._accumulator is None:
            self._accumulator = StillAccumulator(self.ctx, composite)
        return self._accumulator

    def _render_converging(self, camera: Camera, timer: PassTimer | None) -> None:
        ssr, composite, before, steps, after = self._ssr_span()
        accumulator = self._still_accumulator(composite)
        key = camera.view.tobytes() + camera.proj.tobytes()
        if key != self._still_camera:  # moved: one frame, from unmoved samples
            self._still_camera = key
            accumulator.reset()
            self._unmove_samples()
            self._run(camera, timer=timer)
            return
        self._run(camera, before, timer)
        if accumulator.frames < self.still_frames:  # the next frame of the still image, every pixel traced
            ssr.sample_shift = sample_shifts(self.still_frames)[accumulator.frames]
            ssr.reset_history()
            self._samples_moved = True
            self._run(camera, steps, timer)
            work, name = accumulator.add, "ssr:accumulate"
        else:  # converged: the mean again, for the passes after the composite (the particles add to it)
            work, name = accumulator.restore, "ssr:converged"
        if timer is None:
            work()
        else:
            timer.measure(name, work)
        self._run(camera, after, timer)

    def _unmove_samples(self) -> None:
        """The SSR pass's samples unmoved and its history dropped, if a still image of the window's moved them."""
        if self._samples_moved:
            ssr = self.pass_named("ssr")
            ssr.sample_shift = (0.0, 0.0)
            ssr.reset_history()
            self._samples_moved = False

    def render_still(self, camera: Camera, ssr_frames: int = 1) -> None:
        """One frame whose glossy reflections average ``ssr_frames`` frames of the SSR steps and the composite,
        each with its lobe samples moved (:mod:`runtime.passes.ssr.still`; the passes before the SSR's and after
        the composite run once). 1, or SSR off: one frame, as :attr:`still_frames` 1 renders it."""
        if ssr_frames < 1:
            raise PenumbraError(f"--ssr-frames {ssr_frames}: expected a whole number >= 1")
        self._still_camera = None  # what follows starts anew
        self._unmove_samples()
        if ssr_frames == 1 or not self.ssr.enabled:
            self._run(camera)
            self._camera = camera
            return
        ssr, composite, before, steps, after = self._ssr_span()
        self._run(camera, before)
        run_averaged(ssr, self._still_accumulator(composite), lambda: self._run(camera, steps), ssr_frames)
        self._run(camera, after)
        self._camera = camera

    @property
    def display_texture(self) -> moderngl.Texture:
        """The last frame's display image (RGBA8, sRGB-encoded), for presenting in a window."""
        return self.resources["ldr"]

    def _aov_outputs(self) -> dict[str, str]:
        """AOV name -> the resource it reads (aliases included)."""
        names = {}
        for resource, output in self.resources.output.items():
            if output.aov:
                names[resource] = resource
                names.update({alias: resource for alias in output.aliases})
        return names

    def aov_names(self) -> list[str]:
        return list(self._aov_outputs()) + list(DERIVED_AOVS)

    def aov(self, name: str) -> np.ndarray:
        """An AOV of the last frame as numpy, top row first (docs/aovs.md has each layout)."""
        if self._camera is None:
            raise RuntimeError("render a frame first")
        if name in DERIVED_AOVS:
            return DERIVED_AOVS[name](self)
        resource = self._aov_outputs().get(name)
        if resource is None:
            raise PenumbraError(f"--aov {name}: unknown AOV (available: {', '.join(self.aov_names())})")
        writer = self.pass_named(self.resources.writer[resource])
        return writer.read_aov(self.resources.output[resource], self._camera)

    def release(self) -> None:
        if self._accumulator is not None:
            self._accumulator.release()
            self._accumulator = None
        for frame_pass in reversed(self.passes):
            frame_pass.release()
        self.passes, self.shadow_passes = [], {}
        for name in ("gpu_environment", "gpu_scene"):
            part = getattr(self, name)
            if part is not None:
                part.release()
                setattr(self, name, None)
