"""Wall time of every shadow method for each light type on the demo: a point, a sphere, the sun, a spot.

Usage: ``python -m scripts.light_types_cost PACK [--view main] [--size 640x360] [--runs 7]``. The
pack's point light (the first), directional light and spot, each with every method, on one G-buffer of
``--view``: per (light, method), the median over ``--runs`` rounds of the shadow pass's run bracketed by
``ctx.finish()`` (llvmpipe's timer queries do not measure rasterization; on a GPU the same wall clock
holds), all passes taking turns within a round so that a busy machine slows them alike. Prints the
table in milliseconds and the directional light's and the spot's ratios to the point light's (the hard
methods' comparison) and to the sphere light's (the soft methods': a point light of radius 0 draws no
wedges), method by method.
"""

from __future__ import annotations

import argparse

from runtime.camera import Camera
from runtime.cli import parse_size
from runtime.gl.context import create_context
from runtime.gpu_scene import GpuScene
from runtime.pack import open_pack
from runtime.passes.gbuffer import GBufferPass
from runtime.passes.shadows import SHADOW_PASSES
from runtime.scene import load_scene
from scripts.planar_cost import time_passes

KINDS = ("point", "sphere", "directional", "spot")


def measure(pack_path, view: str | None, size: tuple[int, int], runs: int, log=print) -> dict:
    """{(kind, method): milliseconds} for the first light of each kind in the pack (kinds it lacks are left out)."""
    ctx = create_context()
    try:
        with open_pack(pack_path) as pack:
            scene = load_scene(pack)
            lights = {kind: next((light for light in scene.lights if light.type == kind), None) for kind in KINDS}
            camera = Camera.from_view(scene.view(view) if view else scene.views[0], size)
            gpu = GpuScene(ctx, scene)
            gbuffer = GBufferPass(ctx, gpu, size)
            passes = {}
            try:
                gbuffer.run(camera)
                for kind, light in lights.items():
                    for method, cls in SHADOW_PASSES.items():
                        if light is not None and method != "none":
                            passes[kind, method] = cls(ctx, gpu, gbuffer.resources, light)
                seconds = time_passes(ctx, passes, camera, runs)
            finally:
                for shadow in passes.values():
                    shadow.release()
                gbuffer.release()
                gpu.release()
    finally:
        ctx.release()
    ms = {key: value * 1e3 for key, value in seconds.items()}
    methods = [m for m in SHADOW_PASSES if m != "none"]
    kinds = [k for k in KINDS if lights[k] is not None]
    ratios = [(k, base) for base in ("point", "sphere") for k in ("directional", "spot") if {k, base} <= set(kinds)]
    log(f"{'method':<8}" + "".join(f"{k:>14}" for k in kinds) + "".join(f"{k + '/' + b:>20}" for k, b in ratios))
    for method in methods:
        row = "".join(f"{ms[k, method]:11.1f} ms" for k in kinds)
        row += "".join(f"{ms[k, method] / ms[b, method]:20.2f}" for k, b in ratios)
        log(f"{method:<8}{row}")
    return ms


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("pack")
    parser.add_argument("--view", default=None)
    parser.add_argument("--size", type=parse_size, default=(640, 360))
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args(argv)
    measure(args.pack, args.view, args.size, args.runs)


if __name__ == "__main__":
    main()
