"""Time the lighting pass with each environment-specular method (docs/runtime.md, "Filtered importance sampling").

    .venv/bin/python -m scripts.ibl_cost                       # the demo pack, 640×360, 16 / 32 / 64 samples
    .venv/bin/python -m scripts.ibl_cost --pack P --size 1280x720 --samples 32 --frames 9

Renders the pack's first view with SSR off, the split sum and then filtered importance sampling at
each sample count, and prints the median over ``--frames`` frames (after one warm-up frame) of the
``lighting`` and ``composite`` steps and the whole frame, in milliseconds, each bracketed by
``ctx.finish()`` (:class:`runtime.renderer.PassTimer`, wall clock: llvmpipe's timer queries do not
measure rasterization), after the one-off cost of building the radiance mip chain at load.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from penumbra_core.render_settings import IBLSpecularSettings, SSRSettings
from runtime.cli import parse_count, parse_size
from runtime.gl.context import create_context
from runtime.gpu_environment import GpuEnvironment
from runtime.pack import open_pack
from runtime.bench import time_frames
from runtime.renderer import Renderer, default_clock
from runtime.scene import load_scene


def measure(pack: Path, size=(640, 360), samples=(16, 32, 64), frames: int = 5, log=print) -> list[dict]:
    """``[{"method", "samples", "lighting_ms", "composite_ms", "frame_ms"}]`` (medians, ms) and, logged, the
    time :meth:`GpuEnvironment.radiance_cube` takes (box mip chain in numpy + upload)."""
    ctx = create_context()
    rows = []
    try:
        clock = default_clock(ctx)
        with open_pack(pack) as opened:
            scene = load_scene(opened)
        environment = GpuEnvironment(ctx, scene.environment)
        try:
            ctx.finish()
            started = time.perf_counter()
            environment.radiance_cube()
            ctx.finish()
            log(f"radiance chain ({scene.environment.skybox.shape[1]}² skybox, {environment.radiance_levels} mips): "
                f"{(time.perf_counter() - started) * 1e3:.0f} ms at load")
        finally:
            environment.release()
        settings = [IBLSpecularSettings()] + [IBLSpecularSettings(specular="importance", samples=n) for n in samples]
        for ibl_specular in settings:
            renderer = Renderer(ctx, scene, size, ssr=SSRSettings(enabled=False), ibl_specular=ibl_specular)
            try:
                camera = renderer.camera()
                renderer.render(camera)
                frame_ms, times = time_frames(ctx, renderer, camera, frames, clock)
                times["frame"] = frame_ms
            finally:
                renderer.release()
            row = {"method": ibl_specular.specular, "samples": ibl_specular.samples if ibl_specular.specular != "split_sum"
                   else None, "lighting_ms": statistics.median(times["lighting"]),
                   "composite_ms": statistics.median(times["composite"]), "frame_ms": statistics.median(times["frame"])}
            rows.append(row)
            label = "split sum" if row["samples"] is None else f"importance {row['samples']}"
            log(f"| {label} | {row['lighting_ms']:.1f} | {row['composite_ms']:.1f} | {row['frame_ms']:.1f} |")
    finally:
        ctx.release()
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pack", type=Path, default=Path("assets_built/demo.pack"))
    parser.add_argument("--size", type=parse_size, default=(640, 360), metavar="WxH")
    parser.add_argument("--samples", type=parse_count, nargs="+", default=[16, 32, 64])
    parser.add_argument("--frames", type=parse_count, default=5)
    args = parser.parse_args(argv)
    print(f"{args.pack}, {args.size[0]}×{args.size[1]}, median of {args.frames} frames (ms, ctx.finish() around each)")
    print("| environment specular | lighting | composite | frame |\n|---|---|---|---|")
    measure(args.pack, args.size, args.samples, args.frames)


if __name__ == "__main__":
    main()
