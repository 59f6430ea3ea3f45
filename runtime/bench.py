"""``penumbra bench render``: per-pass and per-frame times of the runtime.

Clock: on llvmpipe (a CPU rasterizer whose timer queries do not measure
rasterization) each pass is bracketed by ``ctx.finish()`` and timed with
``perf_counter``; on a real GPU, GL_TIME_ELAPSED queries. The JSON says which.
Times are medians over the measured frames, after warm-up frames. Compare
ratios from one run; absolute figures hold only for the machine that made them.

Soft shadows (the first sphere light, others off): ``soft`` reports its
sub-steps (``volume``, ``wedges``, ``mask``, ``gradient``) as passes of their
own, and beside them, in the same run and on the same frame, a two-pass
Gaussian blur of the light's hard visibility whose kernel radius is the
gradient's mean search radius over the penumbra pixels (``blur (same
radius)``), with the texture reads per fragment of both: the gradient's
worst case 2 + 2 N (L + B) (+ the fallback's taps), the mean it made over the
penumbra and over all pixels (counted by the shader), and 2 (2 radius + 1)
for the blur. ``pcss`` is the shadow-map baseline of the same light.

Light types: the first directional and the first spot light, each alone with every method that takes
its type (``sun=volume (directional)``, ...), beside the point light's configurations above.

Reflections: the shadow configurations run with SSR off; the scene's own
methods run three times, SSR off and on with each trace (``hiz``,
``linear``), their frames interleaved (:func:`config_groups`), so the whole
frame with and without SSR and the two traces sit side by side; SSR's steps (``ssr:hiz``, ``ssr:trace``, ``ssr:trace (multi)``, ``ssr:trace (half)``,
``ssr:mips``, ``composite``) are timed apart. Each SSR-on entry also has
``ssr_cost``: what SSR adds (its steps, and the lighting's and the composite's time beyond the
SSR-off run's: :data:`BEYOND_SSR_OFF`) against the rest of the frame (the SSR-off frame), and issue
18's target for that ratio on the demo views (:data:`SSR_COST_TARGET`). With SSR's reuse over frames
(``temporal_frames`` > 1) the SSR configurations warm up a whole reuse period first (the steady state), and
their group is timed twice more, interleaved alike: with SSR's history dropped before each frame
(``ssr_cost_first_frame``: the first frame, or one after a reset) and with the view orbited by
:data:`ORBIT_DEG` a frame about its target (``ssr_cost_moving``), each against the SSR-off frames timed
beside it, each with the same target (the table gives each one's verdict: a still camera alone meeting it
is not the target met); ``ssr_reused_share`` gives the share of each class's pixels reused (steady, moving).
The window's still image (``--ssr-frames``, :data:`WINDOW_STILL_FRAMES`) is timed too, without a target:
``ssr_cost_window_still_accumulating`` while each frame adds one of moved lobe samples (a first frame's SSR
steps and the running mean), ``ssr_cost_window_still_converged`` once the mean holds them all (the mean put
back for the passes after the composite, no SSR step).
"""

from __future__ import annotations

import dataclasses
import json
import math
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from penumbra_core.render_settings import SSR_TRACES, WINDOW_STILL_FRAMES
from runtime.camera import Camera
from runtime.gl.context import create_context
from runtime.gl.readback import read_texture
from runtime.pack import open_pack
from runtime.progress import progress
from runtime.renderer import PassTimer, Renderer, default_clock
from runtime.scene import load_scene

DEFAULT_SIZE = (640, 360)
SSR_COST_TARGET = 0.25  # issue 18: SSR costs at most this fraction of the rest of the frame on the demo views
ORBIT_DEG = 0.5  # the moving-camera SSR cost: the view orbited by this many degrees a frame about its target


#: the passes of the frame that do more with SSR on: the lighting writes the lights' term (``direct``) the trace
#: re-shades its hits with, the composite resolves the rays
BEYOND_SSR_OFF = ("lighting", "composite")


def ssr_steps_ms(on_passes: dict[str, float], off_passes: dict[str, float]) -> dict[str, float]:
    """What SSR costs in a frame, by step (ms): every ``ssr:`` step of the SSR-on frame, and for each pass of
    :data:`BEYOND_SSR_OFF` in both frames ``"<pass> (beyond SSR off)"``, its time beyond that of the same frame
    with SSR off."""
    steps = {name: ms for name, ms in on_passes.items() if name.startswith("ssr:")}
    for name in BEYOND_SSR_OFF:
        if name in on_passes and name in off_passes:
            steps[f"{name} (beyond SSR off)"] = on_passes[name] - off_passes[name]
    return steps


def orbited(view, degrees: float):
    """``view`` (a :class:`runtime.scene.View`) with its eye turned by ``degrees`` about the vertical axis
    through its target (the moving-camera figures)."""
    angle = math.radians(degrees)
    offset = np.asarray(view.eye, np.float64) - np.asarray(view.target, np.float64)
    c, s = math.cos(angle), math.sin(angle)
    turned = (c * offset[0] + s * offset[2], offset[1], -s * offset[0] + c * offset[2])
    eye = np.asarray(view.target, np.float64) + turned
    return dataclasses.replace(view, eye=tuple(float(x) for x in eye))


def tilted(view, degrees: float):
    """``view`` with its eye turned by ``degrees`` about the horizontal axis through its target that is
    perpendicular to the view's offset (eye − target): positive raises the eye, so the view looks down more
    steeply. With :func:`orbited`, the views around a test view (``python -m scripts.ssr_views``)."""
    offset = np.asarray(view.eye, np.float64) - np.asarray(view.target, np.float64)
    axis = np.cross(offset, (0.0, 1.0, 0.0))
    norm = np.linalg.norm(axis)
    if norm < 1e-12:
        raise ValueError(f"view {view.name!r}: the eye is straight above or below its target, no tilt axis")
    axis /= norm
    angle = math.radians(degrees)
    # Rodrigues' rotation of the offset about the unit axis (perpendicular to it: no axial term)
    turned = offset * math.cos(angle) + np.cross(axis, offset) * math.sin(angle)
    eye = np.asarray(view.target, np.float64) + turned
    return dataclasses.replace(view, eye=tuple(float(x) for x in eye))


def time_interleaved(ctx, renderers: list[Renderer], cameras, clock: str, before=None) -> list[tuple[list, dict]]:
    """Per renderer, (frame times, step times by label) over ``cameras`` (one frame each, the renderers'
    frames interleaved: the host's load moves them alike); ``before(renderer)`` runs ahead of each frame,
    untimed."""
    timed = [([], {}) for _ in renderers]
    for camera in cameras:
        for renderer, (frame_ms, per_pass) in zip(renderers, timed):
            if before is not None:
                before(renderer)
            ms, passes = time_frames(ctx, renderer, camera, 1, clock)
            frame_ms.extend(ms)
            for name, v in passes.items():
                per_pass.setdefault(name, []).extend(v)
    return timed


def ssr_cost_of(on_passes: dict[str, float], off_passes: dict[str, float], frame_off_ms: float) -> dict:
    """What SSR costs from the SSR-on and SSR-off frames' step times (ms) and the SSR-off frame's: ``ssr_ms``
    (:func:`ssr_steps_ms` summed), ``steps_ms``, ``frame_off_ms`` and ``ratio`` (SSR / the SSR-off frame)."""
    steps = ssr_steps_ms(on_passes, off_passes)
    total = sum(steps.values())
    return {"ssr_ms": total, "steps_ms": steps, "frame_off_ms": frame_off_ms, "ratio": total / frame_off_ms}


def ssr_cost(on: tuple[list, dict], off: tuple[list, dict]) -> dict:
    """:func:`ssr_cost_of` the medians of :func:`time_interleaved`'s SSR-on and SSR-off results."""
    medians = [{name: statistics.median(v) for name, v in passes.items()} for _, passes in (on, off)]
    return ssr_cost_of(*medians, statistics.median(off[0]))


def shares_of(renderer: Renderer) -> dict[str, float] | None:
    """Per class that sends rays, the share of its pixels that took their previous result in the last frame
    (:meth:`runtime.passes.ssr.trace.SSRPass.reused_share`); None with SSR off."""
    return renderer.pass_named("ssr").reused_share() if renderer.ssr.enabled else None


def reset_reuse(renderer: Renderer) -> None:
    """Drop the SSR pass's history (the next frame traces every pixel: the first-frame cost)."""
    if renderer.ssr.enabled:
        renderer.pass_named("ssr").reset_history()


def time_window_still(ctx, renderers: list[Renderer], camera, frames: int, clock: str) -> tuple[list, list]:
    """The window's still image (``Renderer.still_frames`` = :data:`WINDOW_STILL_FRAMES` on the SSR-on
    renderers): :func:`time_interleaved`'s results over ``frames`` frames that each add one frame of moved lobe
    samples, and over ``frames`` frames once the mean holds all of them; the renderers' ``still_frames`` are put
    back."""
    saved = [renderer.still_frames for renderer in renderers]
    try:
        for renderer in renderers:
            if renderer.ssr.enabled:
                renderer.still_frames = WINDOW_STILL_FRAMES
            renderer.render(camera)  # one frame: the next adds the still image's first
        adding = min(frames, WINDOW_STILL_FRAMES)
        accumulating = time_interleaved(ctx, renderers, [camera] * adding, clock)
        for renderer in renderers:
            for _ in range(WINDOW_STILL_FRAMES - adding):
                renderer.render(camera)
        converged = time_interleaved(ctx, renderers, [camera] * frames, clock)
    finally:
        for renderer, still_frames in zip(renderers, saved):
            renderer.still_frames = still_frames
    return accumulating, converged


def configurations(scene) -> list[dict]:
    """What is compared: each method alone on the first point light, LOD vs full casters."""
    point = next((light for light in scene.lights if light.type == "point"), scene.lights[0])
    others = {light.name: "none" for light in scene.lights if light.name != point.name}
    result = [
        {"name": f"{point.name}=volume (LOD casters)", "shadows": {point.name: "volume", **others}, "casters": "lod",
         "lod_light": point.name},
        {"name": f"{point.name}=volume (full casters)", "shadows": {point.name: "volume", **others}, "casters": "full",
         "lod_light": point.name},
        {"name": f"{point.name}=map", "shadows": {point.name: "map", **others}, "casters": "lod"},
        {"name": f"{point.name}=izb", "shadows": {point.name: "izb", **others}, "casters": "lod"},
    ]
    sphere = next((light for light in scene.lights if light.type == "sphere" and light.radius > 0), None)
    if sphere is not None:
        off = {light.name: "none" for light in scene.lights if light.name != sphere.name}
        for method in ("soft", "wedge", "pcss"):
            result.append({"name": f"{sphere.name}={method}", "shadows": {sphere.name: method, **off},
                           "casters": "lod", "soft_light": sphere.name if method == "soft" else None})
    result += light_type_configurations(scene)
    result.append({"name": "scene methods, SSR off", "shadows": {}, "casters": "lod", "interleave": "ssr",
                   "ssr": dataclasses.replace(scene.render.ssr, enabled=False)})
    for trace in SSR_TRACES:
        result.append({"name": f"scene methods, SSR on ({trace} trace)", "shadows": {}, "casters": "lod",
                       "interleave": "ssr", "ssr": dataclasses.replace(scene.render.ssr, enabled=True, trace=trace)})
    return result


def config_groups(configs: list[dict]) -> list[list[dict]]:
    """The configurations in runs of one, except consecutive ones of the same ``"interleave"`` key, which
    form one group whose frames are timed in turn (the SSR off / on comparison)."""
    groups: list[list[dict]] = []
    for config in configs:
        key = config.get("interleave")
        if key is not None and groups and groups[-1][0].get("interleave") == key:
            groups[-1].append(config)
        else:
            groups.append([config])
    return groups


def light_type_configurations(scene) -> list[dict]:
    """The first directional and the first spot light of ``scene``, each alone (the other lights off) with
    every shadow method that takes its type: what a sun or a spot costs beside the point light above."""
    from runtime.passes.shadows import SHADOW_PASSES

    result = []
    for kind in ("directional", "spot"):
        light = next((light for light in scene.lights if light.type == kind), None)
        if light is None:
            continue
        off = {other.name: "none" for other in scene.lights if other.name != light.name}
        for method, cls in SHADOW_PASSES.items():
            if method != "none" and kind in cls.light_types:
                result.append({"name": f"{light.name}={method} ({kind})", "shadows": {light.name: method, **off},
                               "casters": "lod"})
    return result


def blur_comparison(ctx, renderer, light: str, clock: str, frames: int) -> dict:
    """The gradient of ``light``'s soft pass against a two-pass Gaussian of its hard visibility at the
    gradient's mean search radius (last frame), over the pass's range rectangle (``ShadowPass.rect``), timed
    ``frames`` times; reads per fragment of both."""
    from runtime.passes.shadows.blur import BlurPass

    soft = renderer.shadow_passes[light]
    gradient = read_texture(soft.textures["gradient"]).astype(np.float64)
    mask = read_texture(soft.textures["mask"])[:, :, 0]
    penumbra = mask == 0.5
    radius_px = float(gradient[:, :, 2][penumbra].mean()) if penumbra.any() else soft.min_search_px
    radius = max(int(math.ceil(radius_px)), 1)
    blur = BlurPass(ctx, renderer.size, sigma_px=radius / 3.0, radius_px=radius)
    try:
        times = []
        for _ in range(frames + 1):
            timer = PassTimer(ctx, clock)
            timer.measure("blur", lambda: blur.run(soft.textures["hard_visibility"], soft.rect))
            times.append(timer.times["blur"])
        reads = gradient[:, :, 3]
        return {
            "blur_ms": statistics.median(times[1:]),
            "blur_radius_px": radius,
            "gradient_mean_search_radius_px": radius_px,
            "penumbra_fraction": float(penumbra.mean()),
            "gradient_reads_worst_case": soft.reads_per_fragment,
            "gradient_reads_mean_penumbra": float(reads[penumbra].mean()) if penumbra.any() else 0.0,
            "gradient_reads_mean_all": float(reads.mean()),
            "blur_reads_per_fragment": blur.reads_per_fragment,
        }
    finally:
        blur.release()


def time_frames(ctx, renderer: Renderer, camera, frames: int, clock: str) -> tuple[list[float], dict[str, list[float]]]:
    """Render ``frames`` frames: each frame's wall time (ms, ``ctx.finish()`` before and after) and
    each step's times by label (:class:`PassTimer` with ``clock``)."""
    frame_ms: list[float] = []
    per_pass: dict[str, list[float]] = {}
    for _ in range(frames):
        timer = PassTimer(ctx, clock)
        ctx.finish()
        start = time.perf_counter()
        renderer.render(camera, timer)
        ctx.finish()
        frame_ms.append((time.perf_counter() - start) * 1e3)
        for name, ms in timer.times.items():
            per_pass.setdefault(name, []).append(ms)
    return frame_ms, per_pass


def bench_render(pack_path: Path, *, size=DEFAULT_SIZE, view: str | None = None, frames: int = 5,
                 warmup: int = 1, clock: str | None = None) -> dict:
    ctx = create_context()
    results = []
    lod_visibility: dict[str, np.ndarray] = {}  # casters ("lod" / "full") -> the point light's visibility
    try:
        clock = clock or default_clock(ctx)
        with open_pack(pack_path) as pack:
            scene = load_scene(pack)
            validation_ms = validation_cost(pack)
            for group in progress(config_groups(configurations(scene)), desc="bench render", unit="group"):
                renderers = []
                try:
                    for config in group:
                        renderers.append(Renderer(ctx, scene, size, shadows=config["shadows"], casters=config["casters"],
                                                  ssr=config.get("ssr", dataclasses.replace(scene.render.ssr, enabled=False))))
                    camera = renderers[0].camera(view)
                    # SSR's steady state: its reuse over frames has a full period of history
                    reuse = max([r.ssr.temporal_frames for r in renderers if r.ssr.enabled], default=1)
                    for renderer in renderers:
                        for _ in range(max(warmup, reuse) if renderer.ssr.enabled else warmup):
                            renderer.render(camera)
                    # the group's frames interleaved: the host's load moves them alike
                    timed = time_interleaved(ctx, renderers, [camera] * frames, clock)
                    shares = [{"steady": shares_of(r)} for r in renderers]
                    first = moving = None
                    if group[0].get("interleave") == "ssr":  # SSR without history, and with the camera moving
                        first = time_interleaved(ctx, renderers, [camera] * frames, clock, before=reset_reuse)
                        scene_view = scene.view(view) if view else scene.views[0]
                        path = [Camera.from_view(orbited(scene_view, ORBIT_DEG * (k + 1)), size)
                                for k in range(reuse + frames)]
                        for orbit_camera in path[:reuse]:
                            for renderer in renderers:
                                renderer.render(orbit_camera)
                        moving = time_interleaved(ctx, renderers, path[reuse:], clock)
                        for share, renderer in zip(shares, renderers):
                            share["moving"] = shares_of(renderer)
                        accumulating, converged = time_window_still(ctx, renderers, camera, frames, clock)
                    for index, (config, renderer, (frame_ms, per_pass)) in enumerate(zip(group, renderers, timed)):
                        entry = {
                            "configuration": config["name"],
                            "casters": config["casters"],
                            "caster_triangles": sum(len(c.adjacency) for c in renderer.scene.casters),
                            "methods": renderer.methods,
                            "ssr": dataclasses.asdict(renderer.ssr),
                            "passes_ms": {name: statistics.median(v) for name, v in per_pass.items()},
                            "frame_wall_ms": statistics.median(frame_ms),
                        }
                        if first is not None:
                            entry["_first"], entry["_moving"] = first[index], moving[index]
                            entry["_accumulating"], entry["_converged"] = accumulating[index], converged[index]
                        if renderer.ssr.enabled and renderer.ssr.temporal_frames > 1:
                            entry["ssr_reused_share"] = shares[index]
                        if config.get("lod_light"):
                            lod_visibility[config["casters"]] = renderer.aov(f"visibility:{config['lod_light']}")
                            lod_visibility["covered"] = renderer.aov("position")[:, :, 3] > 0
                        if config.get("soft_light"):
                            comparison = blur_comparison(ctx, renderer, config["soft_light"], clock, frames)
                            entry["passes_ms"]["blur (same radius)"] = comparison.pop("blur_ms")
                            entry["gradient_vs_blur"] = comparison
                        results.append(entry)
                finally:
                    for renderer in renderers:
                        renderer.release()
        off = next((e for e in results if e["configuration"] == "scene methods, SSR off"), None)
        for entry in results:
            if off is not None and entry["configuration"].startswith("scene methods, SSR on"):
                entry["ssr_cost"] = {**ssr_cost_of(entry["passes_ms"], off["passes_ms"], off["frame_wall_ms"]),
                                     "target": SSR_COST_TARGET}
                if "_first" in entry:  # the same against the SSR-off frames timed beside them
                    entry["ssr_cost_first_frame"] = {**ssr_cost(entry["_first"], off["_first"]),
                                                     "target": SSR_COST_TARGET}
                    entry["ssr_cost_moving"] = {**ssr_cost(entry["_moving"], off["_moving"]),
                                                "orbit_deg_per_frame": ORBIT_DEG, "target": SSR_COST_TARGET}
                    for key in ("accumulating", "converged"):
                        entry[f"ssr_cost_window_still_{key}"] = {**ssr_cost(entry[f"_{key}"], off[f"_{key}"]),
                                                                 "still_frames": WINDOW_STILL_FRAMES}
        for entry in results:
            for key in ("_first", "_moving", "_accumulating", "_converged"):
                entry.pop(key, None)
        if "lod" in lod_visibility and "full" in lod_visibility:
            # The LOD casters' shadow error: covered pixels whose shadow class differs from the full casters'.
            covered = lod_visibility["covered"]
            differ = (lod_visibility["lod"] < 0.5) != (lod_visibility["full"] < 0.5)
            for entry in results:
                if entry["configuration"].endswith("casters)"):
                    entry["shadow_mismatch_vs_full"] = (float(differ[covered].mean()) if entry["casters"] == "lod"
                                                        else 0.0)
        info = ctx.info
    finally:
        ctx.release()
    return {
        "benchmark": "render",
        "pack": str(pack_path),
        "size": list(size),
        "view": view or "first view",
        "frames": frames,
        "pass_clock": "GL timer queries" if clock == "query" else "wall time bracketed by ctx.finish()",
        "frame_clock": "wall time bracketed by ctx.finish()",
        "gl_renderer": info.get("GL_RENDERER"),
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine()},
        "validate_scene_ms": validation_ms,
        "results": results,
    }


def validation_cost(pack, repeats: int = 5) -> float:
    """Median milliseconds of :func:`penumbra_core.schema.validate_scene_pack` (the load-time checks of the
    scene record and of every array that reaches the GPU, on the mapped arrays) for an open pack."""
    from penumbra_core.schema import validate_scene_pack

    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        validate_scene_pack(pack)
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


def format_table(result: dict) -> str:
    w, h = result["size"]
    lines = [f"render bench: {result['pack']} at {w}×{h}, {result['gl_renderer']}",
             f"pass times: {result['pass_clock']}; median of {result['frames']} frames",
             f"validate scene (load-time checks of the record and the GPU arrays): "
             f"{result.get('validate_scene_ms', float('nan')):.2f} ms", ""]
    for entry in result["results"]:
        lines.append(f"{entry['configuration']}  ({entry['caster_triangles']} caster triangles)")
        for name, ms in entry["passes_ms"].items():
            lines.append(f"    {name:<34}{ms:>10.2f} ms")
        lines.append(f"    {'frame (wall)':<34}{entry['frame_wall_ms']:>10.2f} ms")
        if "shadow_mismatch_vs_full" in entry:
            lines.append(f"    {'shadow pixels unlike full casters':<34}{entry['shadow_mismatch_vs_full']:>10.2%}")
        for key, label in (("ssr_cost", "camera still"), ("ssr_cost_first_frame", "first frame (no history)"),
                           ("ssr_cost_moving", f"camera orbiting {ORBIT_DEG:g}°/frame"),
                           ("ssr_cost_window_still_accumulating", "window's still image, adding a frame"),
                           ("ssr_cost_window_still_converged", "window's still image, converged")):
            if key in entry:
                c = entry[key]
                line = (f"    SSR cost, {label}: {c['ssr_ms']:.1f} ms = {c['ratio']:.2f}× the SSR-off frame "
                        f"({c['frame_off_ms']:.1f} ms)")
                if "target" in c:
                    verdict = "met" if c["ratio"] <= c["target"] else "not met"
                    line += f"; target ≤ {c['target']:g}× (issue 18): {verdict}"
                else:
                    line += f" (--ssr-frames {c['still_frames']}: no target)"
                lines.append(line)
        for when, share in entry.get("ssr_reused_share", {}).items():
            lines.append(f"    SSR pixels reused ({when}): " + ", ".join(
                f"{name} {value:.0%}" for name, value in share.items()))
        if "gradient_vs_blur" in entry:
            c = entry["gradient_vs_blur"]
            lines.append(f"    gradient reads/fragment: worst {c['gradient_reads_worst_case']}, mean "
                         f"{c['gradient_reads_mean_penumbra']:.1f} over the penumbra ({c['penumbra_fraction']:.1%} "
                         f"of pixels), {c['gradient_reads_mean_all']:.2f} over all; blur radius "
                         f"{c['blur_radius_px']} px (the gradient's mean search radius "
                         f"{c['gradient_mean_search_radius_px']:.1f} px): {c['blur_reads_per_fragment']} reads/fragment")
    return "\n".join(lines)


def run(pack: Path, *, size=DEFAULT_SIZE, view=None, frames=5, json_path: Path | None = None) -> int:
    result = bench_render(pack, size=size, view=view, frames=frames)
    print(format_table(result))
    if json_path is not None:
        write_json_and_plots(result, json_path, "bench_plots", json_path)
    return 0


def write_json_and_plots(result: dict, json_path: Path, plots: str, plot_path: Path) -> None:
    """Write ``result`` as JSON to ``json_path``, then the plots of ``runtime.plots.<plots>(result,
    plot_path)`` beside it where matplotlib is installed (a note line where it is not)."""
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {json_path}")
    try:
        from runtime import plots as plotting

        for path in getattr(plotting, plots)(result, plot_path):
            print(f"wrote {path}")
    except RuntimeError as exc:
        print(f"note: no plots: {exc}")
