"""The cost of a ``wedge`` shadow frame of a directional light against a sphere light's (docs/soft-shadows.md).

    .venv/bin/python -m scripts.wedge_cost                                  # 3 scenes, 640x360, 9 frames
    .venv/bin/python -m scripts.wedge_cost --scenes knot --size 1280x720 --frames 15

Scenes of ``tests.support.sv_scenes.SOFT_SCENES``: each is rendered once into the G-buffer, then its
wedge pass runs ``--frames`` times (after one warm-up, the two lights' frames interleaved) with the scene's
sphere lamp, and with a directional
light travelling from the lamp's position toward the origin whose disc has the angular radius the sphere
has seen from the origin (asin(r / |lamp|), so the penumbrae are of a similar width; ``--angular-radius``
sets another). Every step
(``volume``, ``wedges``, ``resolve``) and the whole pass are bracketed by ``ctx.finish()`` and timed with the
wall clock (llvmpipe's timer queries do not measure rasterization); medians in milliseconds, and the
ratio directional / sphere.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time

import numpy as np

from runtime.camera import Camera
from runtime.cli import parse_count, parse_size
from runtime.gl.context import create_context
from runtime.gpu_scene import GpuScene
from runtime.passes.gbuffer import GBufferPass
from runtime.passes.shadows.wedge import WedgeShadowPass
from runtime.scene import Light
from tests.support import sv_scenes as S

DEFAULT_SCENES = ("box_over_plane", "two_overlapping", "knot")


def directional_like(sphere: Light, angular_radius: float | None = None) -> Light:
    """The directional light from ``sphere``'s position toward the origin, its disc ``angular_radius``
    degrees, by default the sphere's size seen from the origin."""
    position = np.asarray(sphere.position, np.float64)
    distance = float(np.linalg.norm(position))
    if angular_radius is None:
        angular_radius = math.degrees(math.asin(min(sphere.radius / distance, 1.0)))
    return Light(sphere.name, type="directional", direction=tuple(-position / distance),
                 angular_radius=float(angular_radius), shadow="wedge")


def time_frame(ctx, shadow: WedgeShadowPass, camera: Camera, into: dict[str, list[float]]) -> None:
    """One frame of ``shadow``: wall-clock milliseconds of each step and of the whole (``total``) appended to
    ``into``, every step bracketed by ``ctx.finish()``."""
    ctx.finish()
    start = time.perf_counter()
    for label, step in shadow.steps(camera):
        t0 = time.perf_counter()
        step()
        ctx.finish()
        into.setdefault(label.rsplit(":", 1)[1], []).append((time.perf_counter() - t0) * 1e3)
    into.setdefault("total", []).append((time.perf_counter() - start) * 1e3)


def measure(scenes=DEFAULT_SCENES, size=(640, 360), frames: int = 9, angular_radius: float | None = None,
            log=print) -> list[dict]:
    """``[{"scene", "angular_radius", "sphere", "directional"}]``, the last two step -> median ms."""
    ctx = create_context()
    rows = []
    try:
        for name in scenes:
            scene = S.SOFT_SCENES[name]()
            sphere = scene.lights[0]
            sun = directional_like(sphere, angular_radius)
            gpu = GpuScene(ctx, scene)
            gbuffer = GBufferPass(ctx, gpu, size)
            try:
                camera = Camera.from_view(scene.views[0], size)
                gbuffer.run(camera)
                row = {"scene": name, "angular_radius": sun.angular_radius}
                passes = {label: WedgeShadowPass(ctx, gpu, gbuffer.resources,
                                                 dataclasses.replace(light, shadow="wedge"))
                          for label, light in (("sphere", sphere), ("directional", sun))}
                try:
                    for shadow in passes.values():  # warm-up: shader compilation, first uploads
                        time_frame(ctx, shadow, camera, {})
                    samples = {label: {} for label in passes}
                    for _ in range(frames):  # interleaved, so that a change of the machine's load hits both
                        for label, shadow in passes.items():
                            time_frame(ctx, shadow, camera, samples[label])
                    for label, steps in samples.items():
                        row[label] = {k: statistics.median(v) for k, v in steps.items()}
                finally:
                    for shadow in passes.values():
                        shadow.release()
            finally:
                gbuffer.release()
                gpu.release()
            rows.append(row)
            s, d = row["sphere"], row["directional"]
            steps = "  ".join(f"{k} {s[k]:.2f}/{d[k]:.2f}" for k in ("volume", "wedges", "resolve"))
            log(f"{name:<16} ({sun.angular_radius:.2f} deg)  sphere {s['total']:7.2f} ms  directional "
                f"{d['total']:7.2f} ms  ratio {d['total'] / s['total']:.2f}   [{steps}]")
    finally:
        ctx.release()
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", nargs="+", default=list(DEFAULT_SCENES), choices=sorted(S.SOFT_SCENES))
    parser.add_argument("--size", type=parse_size, default=(640, 360))
    parser.add_argument("--frames", type=parse_count, default=9)
    parser.add_argument("--angular-radius", type=float, default=None,
                        help="degrees (default: the sphere's angular radius seen from the origin)")
    args = parser.parse_args(argv)
    measure(args.scenes, args.size, args.frames, args.angular_radius)


if __name__ == "__main__":
    main()
