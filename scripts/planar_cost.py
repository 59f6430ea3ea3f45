"""Wall time of the ``map`` pass: a directional light's orthographic cascades against a point light's cube.

Usage: ``python -m scripts.planar_cost [--size 1280x720] [--runs 9]``. One generated scene
(tests/support/sv_scenes.py's box, sphere and torus over a ground) at ``--size``; per light, the
median over ``--runs`` rounds (the lights taking turns) of the pass's run (map drawing + resolve) bracketed by ``ctx.finish()``
(llvmpipe's timer queries do not measure rasterization), after one warm-up run. Prints the
cascade count and the ratio directional / point.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import trimesh

from runtime.camera import Camera
from runtime.gl.context import create_context
from runtime.gpu_scene import GpuScene
from runtime.passes.gbuffer import GBufferPass
from runtime.passes.shadows.map import ShadowMapPass
from runtime.scene import Light
from tests.support import sv_scenes as S


def _scene():
    casters = {"box": S.split_box((0.9, 1.0, 0.9), (-1.3, 0.5, 0.2)),
               "sphere": trimesh.creation.icosphere(subdivisions=3, radius=0.55).apply_translation((1.1, 0.9, -0.5)),
               "knot": S.torus_knot(center=(0.1, 1.7, 1.0))}
    return S.build_scene(casters, (-0.2, 4.5, -1.0), (3.2, 3.2, 4.8), (0.0, 0.5, 0.0))


def time_passes(ctx, passes: dict, camera, runs: int) -> dict:
    """Median seconds of each ``pass.run(camera)`` over ``runs`` rounds, each run bracketed by
    ``ctx.finish()``; the passes take turns within a round (a busy machine slows them alike)."""
    times = {key: [] for key in passes}
    for shadow in passes.values():
        shadow.run(camera)  # warm-up
    for _ in range(runs):
        for key, shadow in passes.items():
            ctx.finish()
            start = time.perf_counter()
            shadow.run(camera)
            ctx.finish()
            times[key].append(time.perf_counter() - start)
    return {key: float(np.median(t)) for key, t in times.items()}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="1280x720")
    parser.add_argument("--runs", type=int, default=9)
    parser.add_argument("--resolution", type=int, default=1024)
    args = parser.parse_args(argv)
    size = tuple(int(s) for s in args.size.split("x"))
    ctx = create_context()
    scene = _scene()
    camera = Camera.from_view(scene.views[0], size)
    gpu = GpuScene(ctx, scene)
    gbuffer = GBufferPass(ctx, gpu, size)
    try:
        gbuffer.run(camera)
        lights = {"point": scene.lights[0],
                  "directional": Light("sun", type="directional", direction=(0.3, -1.0, 0.45)).normalized()}
        passes = {}
        try:
            for kind, light in lights.items():
                passes[kind] = ShadowMapPass(ctx, gpu, gbuffer.resources, light, resolution=args.resolution)
            seconds = time_passes(ctx, passes, camera, args.runs)
            for kind, shadow in passes.items():
                extra = f" cascades={shadow.layout.layers}" if shadow.layout is not None else " (cube, 6 faces)"
                print(f"{kind:12s} map R={args.resolution}{extra}: {seconds[kind] * 1000:.1f} ms")
        finally:
            for shadow in passes.values():
                shadow.release()
        print(f"ratio directional / point = {seconds['directional'] / seconds['point']:.2f} at {size[0]}x{size[1]}")
    finally:
        gbuffer.release()
        gpu.release()
        ctx.release()


if __name__ == "__main__":
    main()
