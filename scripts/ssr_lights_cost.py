"""What re-shading the lights at the SSR hits costs (docs/ssr.md, "The hit's radiance toward the ray").

    .venv/bin/python -m scripts.ssr_lights_cost --pack assets_built/demo.pack          # every demo view

Per view, at ``--size`` (640×360): the frame is rendered once with SSR on (G-buffer, shadows, lighting: what
SSR reads). Then, interleaved with the SSR-off frame of the same view, ``--frames`` rounds after one warm-up:
two SSR passes, ``toward_ray_lights=False`` (the trace compiled without the lights: the code before, bit for
bit) and ``True`` (the scene's lights re-shaded toward each ray), and two lighting passes, without and with
the lights' own target ``direct`` (what the re-shade reads of ``lit``). Every step is bracketed by
``ctx.finish()`` (wall clock). Printed per view: the medians of the SSR steps, the lighting pass and the
SSR-off frame, and what the lights' re-shade adds (its SSR steps and the lighting's ``direct`` target, the
median of the per-round differences), also as a fraction of the SSR-off frame (issue 18's cost targets are
fractions of it).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics

from runtime.cli import parse_size
from runtime.gl.context import create_context
from runtime.pack import open_pack
from runtime.passes.lighting import LightingPass
from runtime.passes.ssr import SSRPass
from runtime.renderer import Renderer
from runtime.scene import load_scene
from scripts.ssr_multi_cost import _timed, ssr_renderers  # _timed: ctx.finish()-bracketed wall clock, ms


def measure_view(ctx, scene, view: str, size, frames: int, log=print) -> dict:
    """{"off_ms", "lights", "ssr_ms": {flag: median}, "lighting_ms": {flag: median}, "added_ms", "added"} for
    one view (``flag``: the lights re-shaded / the lighting's direct target)."""
    with ssr_renderers(ctx, scene, size) as (settings, off, on, built):
        camera = on.camera(view)
        on.render(camera)
        lighting = on.pass_named("lighting")
        for flag in (False, True):
            ssr = SSRPass(ctx, on.resources, settings, lights=on.scene.lights, toward_ray_lights=flag,
                          gpu_scene=on.gpu_scene if settings.back_layer else None)
            built.append(ssr)
            ssr.use_environment(on.gpu_environment, on.ambient)
        plain = LightingPass(ctx, on.resources, on.scene.lights, on.gpu_environment, ambient=on.ambient,
                             ibl_specular=on.ibl_specular, direct=False)
        built.append(plain)
        ssr_ms = {False: [], True: []}
        lighting_ms = {False: [], True: []}
        off_ms = []
        for round_ in range(frames + 1):
            frame_ms = _timed(ctx, lambda: off.render(camera))
            lit = {False: _timed(ctx, lambda: plain.run(camera)), True: _timed(ctx, lambda: lighting.run(camera))}
            traced = {flag: sum(_timed(ctx, run) for _, run in ssr.steps(camera))
                      for flag, ssr in zip((False, True), built[:2])}
            if round_ > 0:  # the first round warms up
                off_ms.append(frame_ms)
                for flag in (False, True):
                    ssr_ms[flag].append(traced[flag])
                    lighting_ms[flag].append(lit[flag])
        added = [s1 - s0 + l1 - l0 for s0, s1, l0, l1 in zip(ssr_ms[False], ssr_ms[True], lighting_ms[False],
                                                               lighting_ms[True])]
        out = {"off_ms": statistics.median(off_ms), "lights": len(on.scene.lights),
               "ssr_ms": {k: statistics.median(v) for k, v in ssr_ms.items()},
               "lighting_ms": {k: statistics.median(v) for k, v in lighting_ms.items()},
               "added_ms": statistics.median(added)}
        out["added"] = out["added_ms"] / out["off_ms"]
        ratios = [a / o for a, o in zip(added, off_ms)]
        log(f"{view}: SSR steps {out['ssr_ms'][False]:.1f} → {out['ssr_ms'][True]:.1f} ms (lights re-shaded), "
            f"lighting {out['lighting_ms'][False]:.1f} → {out['lighting_ms'][True]:.1f} ms (direct target); adds "
            f"{out['added_ms']:+.1f} ms = {out['added']:+.3f}× the SSR-off frame ({out['off_ms']:.0f} ms; per round "
            + ", ".join(f"{r:+.3f}" for r in ratios) + f"); {out['lights']} lights")
        return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pack", required=True, help="a baked pack (its views)")
    parser.add_argument("--views", nargs="+", help="views to time (default: all)")
    parser.add_argument("--size", type=parse_size, default=(640, 360))
    parser.add_argument("--frames", type=int, default=5)
    args = parser.parse_args(argv)
    ctx = create_context()
    try:
        with open_pack(args.pack) as pack:
            scene = load_scene(pack)
            for view in args.views or [v.name for v in scene.views]:
                measure_view(ctx, scene, view, args.size, args.frames)
    finally:
        ctx.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
