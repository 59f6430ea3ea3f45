"""Time the lighting pass with each environment-specular method (docs/runtime.md, "Filtered importance sampling").

    .venv/bin/python -m scripts.ibl_cost                       # the demo pack, 640×360, 16 / 32 / 64 samples
    .venv/bin/python -m scripts.ibl_cost --pack P --size 1280x720 --samples 32 --frames 9
    .venv/bin/python -m scripts.ibl_cost --room --samples 64   # the reference's sphere grid under the room probe

Renders the pack's first view (or, with ``--room``, the 24-sphere grid of scripts/pbr_reference.py under
the 128² room probe) with SSR off, the split sum and
filtered importance sampling at each sample count, all renderers built first and their frames
**interleaved** (round k renders each configuration once, so that a change of the machine's load hits
all of them), and prints per configuration the median over ``--frames`` rounds (after one warm-up
frame each) of the ``lighting`` and ``composite`` steps and the whole frame, in milliseconds, each
bracketed by ``ctx.finish()`` (:class:`runtime.renderer.PassTimer`, wall clock: llvmpipe's timer
queries do not measure rasterization), and the median over the rounds of the lighting's ratio to
the split sum's in the same round. Logged first: the one-off cost at load of the radiance chain
and the bright tiers (:meth:`GpuEnvironment.radiance_cube`).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from penumbra_core.render_settings import IBLSpecularSettings, SSRSettings
from runtime.bench import time_interleaved
from runtime.cli import parse_count, parse_size
from runtime.gl.context import create_context
from runtime.gpu_environment import GpuEnvironment
from runtime.pack import open_pack
from runtime.renderer import Renderer, default_clock
from runtime.scene import load_scene


def label_of(settings: IBLSpecularSettings) -> str:
    return "split sum" if settings.specular == "split_sum" else f"importance {settings.samples}"


def room_scene(width: int = 640):
    """(scene, size): the sphere grid of scripts/pbr_reference.py's full configuration (3 metallic × 8
    roughness, base colour 0.8) under its 128² room probe with windows and sun, ``width`` pixels wide."""
    from bake import ibl
    from scripts.pbr_reference import FULL
    from tests.support import path_tracer_scenes as S

    environment = S.bake_room(FULL["cube"], ibl.IBLSettings(lut_size=FULL["lut"][0], lut_samples=FULL["lut"][1]))
    scene, size, _, _ = S.sphere_grid_scene(environment, FULL["metallic"], FULL["roughness"],
                                            pixels_per_sphere=width / len(FULL["roughness"]))
    return scene, size


def measure(scene, size=(640, 360), samples=(16, 32, 64), frames: int = 5, log=print) -> list[dict]:
    """``[{"method", "samples", "lighting_ms", "composite_ms", "frame_ms", "ratio"}]`` (medians over the
    interleaved rounds, ms; ``ratio``: the median of the lighting's ratio to the split sum's in each round)
    and, logged, the time :meth:`GpuEnvironment.radiance_cube` takes (split, chains and lists in numpy +
    upload)."""
    ctx = create_context()
    renderers = []
    try:
        clock = default_clock(ctx)
        environment = GpuEnvironment(ctx, scene.environment)
        try:
            ctx.finish()
            started = time.perf_counter()
            environment.radiance_cube()
            ctx.finish()
            lists = ", ".join(f"tier {k}: {t.count} texels at {t.width}²" for k, t in enumerate(environment.bright))
            log(f"radiance chain and bright tiers ({scene.environment.skybox.shape[1]}² skybox, "
                f"{environment.radiance_levels} mips; {lists}): {(time.perf_counter() - started) * 1e3:.0f} ms at load")
        finally:
            environment.release()
        settings = [IBLSpecularSettings()] + [IBLSpecularSettings(specular="importance", samples=n) for n in samples]
        for ibl_specular in settings:
            renderer = Renderer(ctx, scene, size, ssr=SSRSettings(enabled=False), ibl_specular=ibl_specular)
            renderers.append(renderer)
            camera = renderer.camera()
            renderer.render(camera)  # warm-up: shader compilation, the radiance chain
        # round k renders each configuration once (one scene, one camera)
        timed = time_interleaved(ctx, renderers, [renderers[0].camera()] * frames, clock)
        times = [{"lighting": per_pass["lighting"], "composite": per_pass["composite"], "frame": frame_ms}
                 for frame_ms, per_pass in timed]
        rows = []
        for ibl_specular, record in zip(settings, times):
            ratios = [a / b for a, b in zip(record["lighting"], times[0]["lighting"])]
            row = {"method": ibl_specular.specular,
                   "samples": ibl_specular.samples if ibl_specular.specular != "split_sum" else None,
                   "lighting_ms": statistics.median(record["lighting"]),
                   "composite_ms": statistics.median(record["composite"]),
                   "frame_ms": statistics.median(record["frame"]), "ratio": statistics.median(ratios)}
            rows.append(row)
            log(f"| {label_of(ibl_specular)} | {row['lighting_ms']:.1f} | {row['ratio']:.2f} | "
                f"{row['composite_ms']:.1f} | {row['frame_ms']:.1f} |")
    finally:
        for renderer in renderers:
            renderer.release()
        ctx.release()
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pack", type=Path, default=Path("assets_built/demo.pack"))
    parser.add_argument("--room", action="store_true", help="the reference's sphere grid under the room probe")
    parser.add_argument("--size", type=parse_size, default=(640, 360), metavar="WxH")
    parser.add_argument("--samples", type=parse_count, nargs="+", default=[16, 32, 64])
    parser.add_argument("--frames", type=parse_count, default=5)
    args = parser.parse_args(argv)
    if args.room:
        scene, size = room_scene(args.size[0])
        where = "room probe sphere grid"
    else:
        with open_pack(args.pack) as opened:
            scene = load_scene(opened)
        size, where = args.size, str(args.pack)
    print(f"{where}, {size[0]}×{size[1]}, median of {args.frames} interleaved rounds "
          "(ms, ctx.finish() around each step)")
    print("| environment specular | lighting | × split sum | composite | frame |\n|---|---|---|---|---|")
    measure(scene, size, args.samples, args.frames)


if __name__ == "__main__":
    main()
