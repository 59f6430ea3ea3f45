"""The irregular z-buffer's frame for directional and spot lights against the point light's, same scene.

    python -m scripts.izb_lights_cost [--size 640x360] [--frames 9] [--scenes convex,concave,...]

Scenes: the generated scenes of tests/test_shadow_volume.py (their point light; the directional light
shines from it toward (0, 0.4, 0); the spot sits at it, aimed there). One G-buffer per scene, then per
light configuration one IrregularZBufferPass; each frame (its ``run``) is bracketed by ``ctx.finish()``
and timed with ``perf_counter`` (llvmpipe's timer queries do not measure rasterization); medians over
``--frames`` frames after two warm-up frames. The fit of a directional light's grid is also timed
alone (after the clear), both ways: the GPU reduction (``fit="gpu"``) and the read-back of the position
texture reduced by numpy (``fit="readback"``). Prints a table and the ratios to the point light's frame.
The configurations are timed in turn, frame by frame (see :func:`timed`).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from runtime.camera import Camera
from runtime.gl.context import create_context
from runtime.gpu_scene import GpuScene
from runtime.passes.gbuffer import GBufferPass
from runtime.passes.shadows.izb import IrregularZBufferPass
from runtime.scene import Light
from tests.test_shadow_volume import SCENES, _build

AIM = np.array([0.0, 0.4, 0.0])


def timed(ctx, fns: dict, frames: int) -> dict[str, float]:
    """Median wall time (ms) of each ``fns[key]()`` over ``frames`` rounds after 2 warm-up rounds; each call
    ctx.finish()-bracketed, the calls of one round in turn (so a change of the machine's load hits all)."""
    times = {key: [] for key in fns}
    for round_ in range(frames + 2):
        for key, fn in fns.items():
            ctx.finish()
            t = time.perf_counter()
            fn()
            ctx.finish()
            if round_ >= 2:
                times[key].append(1e3 * (time.perf_counter() - t))
    return {key: statistics.median(v) for key, v in times.items()}


def lights(point: Light) -> dict[str, tuple[Light, dict]]:
    p = np.asarray(point.position)
    d = tuple(map(float, AIM - p))
    spot = {cone: Light("key", type="spot", position=point.position, direction=d, inner_cone=0.8 * cone,
                        outer_cone=cone) for cone in (30.0, 60.0)}
    return {
        "point (cube)": (point, {}),
        "directional (ortho, gpu fit)": (Light("key", type="directional", direction=d), {}),
        "directional (ortho, read-back fit)": (Light("key", type="directional", direction=d), {"fit": "readback"}),
        "spot 30 deg (face)": (spot[30.0], {}),
        "spot 30 deg (cube)": (spot[30.0], {"screen": "cube"}),
        "spot 60 deg (face)": (spot[60.0], {}),
        "spot 60 deg (cube)": (spot[60.0], {"screen": "cube"}),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x360")
    parser.add_argument("--frames", type=int, default=9)
    parser.add_argument("--scenes", default="convex,concave,light_inside_closed_room")
    args = parser.parse_args()
    size = tuple(int(s) for s in args.size.split("x"))
    ctx = create_context()
    print(f"izb frame, {size[0]}x{size[1]}, median of {args.frames} (ms), {ctx.info['GL_RENDERER']}")
    for name in args.scenes.split(","):
        scene = _build(name)
        camera = Camera.from_view(scene.views[0], size)
        gpu = GpuScene(ctx, scene)
        gbuffer = GBufferPass(ctx, gpu, size)
        gbuffer.run(camera)
        print(f"\n[{name}] {sum(len(c.triangles) for c in scene.casters)} caster triangles")
        passes = {label: IrregularZBufferPass(ctx, gpu, gbuffer.resources, light, **kwargs)
                  for label, (light, kwargs) in lights(scene.lights[0]).items()}
        try:
            fns = {label: (lambda p=p: p.run(camera)) for label, p in passes.items()}
            for label, p in passes.items():
                if p.screen == "ortho":
                    fns[f"{label}: fit alone"] = lambda p=p: (p._bind(), p.fit_bounds())
            ms = timed(ctx, fns, args.frames)
        finally:
            for p in passes.values():
                p.release()
        base = ms["point (cube)"]
        for label, value in ms.items():
            print(f"  {label:48s} {value:7.2f} ms  x{value / base:5.2f}")
        gbuffer.release()
        gpu.release()


if __name__ == "__main__":
    main()
