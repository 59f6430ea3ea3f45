"""The cost of SSR on a matte scene (docs/ssr-measurements.md, "Cost").

    .venv/bin/python -m scripts.ssr_cost                        # 1 and 16 spheres, 640×360, 5 frames
    .venv/bin/python -m scripts.ssr_cost --spheres 1 4 16 --size 1280x720 --frames 9

The scene is generated, no pack needed: N spheres of 20k triangles (dielectric, roughness 0.5) in a
grid on a grey dielectric floor of roughness 0.5 under the SSR tests' sky, one point light without
shadows: everything on screen sends a glossy ray, and little of it shows. Each scene renders with SSR
off and on (defaults), their frames interleaved (the shared host's load moves both alike); the medians
over ``--frames`` frames (after a reuse period of warm-up frames each: SSR's steady state with its reuse
over frames; then as many frames again with SSR's history dropped before each, the first-frame cost) of
the whole frame and of the SSR steps (:data:`SSR_STEPS`, and what the lighting and the composite cost beyond their SSR-off selves: :func:`runtime.bench.ssr_steps_ms`), in milliseconds, each bracketed by
``ctx.finish()`` (:class:`runtime.renderer.PassTimer`, wall clock: llvmpipe's timer queries do not
measure rasterization). The ratio SSR / the SSR-off frame is the figure issue 18 sets a target for (≤ 0.5).
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from penumbra_core.render_settings import SSRSettings
from runtime.bench import reset_reuse, ssr_cost, time_interleaved
from runtime.cli import parse_count, parse_size
from runtime.gl.context import create_context
from runtime.renderer import Renderer, default_clock
from runtime.scene import View
from tests.support import ssr_scenes as S

SSR_STEPS = ("ssr:back", "ssr:hiz", "ssr:trace", "ssr:reuse", "ssr:trace (multi)", "ssr:trace (half)",
             "ssr:reuse (half)", "ssr:mips", "ssr:history")


def matte_scene(count: int):
    """``count`` spheres (radius 0.4, 1 m apart, in rows of ⌈√count⌉) on the SSR tests' floor, roughness 0.5."""
    per_row = int(np.ceil(np.sqrt(count)))
    spheres = [S.sphere_mesh(f"ball{i}", ((i % per_row - (per_row - 1) / 2), 0.4, -(i // per_row)), 0.4, "yellow",
                             subdivisions=5) for i in range(count)]
    views = [View("main", (0.0, 1.6, 3.5), (0.0, 0.3, -1.0), fov=50.0)]
    return S.ssr_scene("matte", spheres, views, floor_roughness=0.5, floor_metallic=0.0, floor_color=(0.6, 0.6, 0.6))


def measure(counts=(1, 16), size=(640, 360), frames: int = 5, log=print) -> list[dict]:
    """``[{"spheres", "frame_off_ms", "frame_on_ms", "ssr_ms", "steps_ms", "first_frame"}]`` (medians, ms;
    ``first_frame``: :func:`runtime.bench.ssr_cost` of the frames without history)."""
    ctx = create_context()
    rows = []
    try:
        clock = default_clock(ctx)
        for count in counts:
            scene = matte_scene(count)
            renderers = {}
            try:
                for name, settings in (("off", SSRSettings(enabled=False)), ("on", SSRSettings())):
                    renderers[name] = Renderer(ctx, scene, size, ssr=settings)
                camera = renderers["on"].camera()
                for renderer in renderers.values():  # warm-up: a reuse period of history (steady state)
                    for _ in range(max(1, renderer.ssr.temporal_frames)):
                        renderer.render(camera)
                # off and on frames interleaved: the host's load moves both alike
                steady = dict(zip(renderers, time_interleaved(ctx, list(renderers.values()), [camera] * frames,
                                                              clock)))
                first = dict(zip(renderers, time_interleaved(ctx, list(renderers.values()), [camera] * frames,
                                                             clock, before=reset_reuse)))
            finally:
                for renderer in renderers.values():
                    renderer.release()
            cost = ssr_cost(steady["on"], steady["off"])
            first_cost = ssr_cost(first["on"], first["off"])
            off, on = cost["frame_off_ms"], statistics.median(steady["on"][0])
            ssr, steps = cost["ssr_ms"], cost["steps_ms"]
            rows.append({"spheres": count, "frame_off_ms": off, "frame_on_ms": on, "ssr_ms": ssr, "steps_ms": steps,
                         "first_frame": first_cost})
            log(f"{count} spheres: frame {off:.0f} ms SSR off, {on:.0f} ms on; SSR {ssr:.0f} ms = {ssr / off:.2f}× "
                f"the SSR-off frame ({', '.join(f'{k} {v:.0f}' for k, v in steps.items())}); first frame (no "
                f"history) {first_cost['ssr_ms']:.0f} ms = {first_cost['ratio']:.2f}×")
    finally:
        ctx.release()
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--spheres", type=parse_count, nargs="+", default=[1, 16])
    parser.add_argument("--size", type=parse_size, default=(640, 360))
    parser.add_argument("--frames", type=parse_count, default=5)
    args = parser.parse_args(argv)
    measure(args.spheres, args.size, args.frames)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
