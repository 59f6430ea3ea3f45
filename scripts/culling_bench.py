"""Frame cost of casters that cannot be seen: 16 copies of a mesh in view vs the same 16 plus 48 behind
the camera (their shadows fall away from the view), every shadow method, culling on and off.

Each frame is a whole Renderer.render bracketed by ctx.finish() (wall clock, llvmpipe); the three scenes
are timed in interleaved rounds, each round starting with the next scene in turn (so that none is always
the first after another's frame), and the median per scene reported, with the ratios to "16 alone": of the
medians, and the median of each round's own ratio (the frames of a round are seconds apart, so a change of
the shared host's load between rounds cancels).
``--instances``: the copies are the instances of one knot (one shared mesh and caster, drawn instanced and
culled per instance) instead of 64 separate objects.

    PYTHONPATH=. .venv/bin/python scripts/culling_bench.py [--size 640x360] [--rounds 5] [--methods volume,map]
        [--instances]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from penumbra_core.records import Light
from penumbra_core.render_settings import SSRSettings
from runtime.gl.context import create_context
from runtime.renderer import Renderer
from tests.support import sv_scenes as S

METHODS = ("volume", "soft", "wedge", "izb", "map", "pcss")


def scene(behind: int, method: str, instances: bool = False):
    """16 knots (3.2k triangles each) on a 4 x 4 grid in view, ``behind`` more on a grid behind the eye;
    ``instances``: all of them instances of one knot (tests/support/sv_scenes.py ``add_instances``)."""
    centres = [(-2.4 + 1.6 * (i % 4), 0.8, -1.6 * (i // 4)) for i in range(16)]
    centres += [(-4.0 + 1.6 * (i % 6), 0.8, 9.0 + 1.6 * (i // 6)) for i in range(behind)]
    names = [f"in{i}" for i in range(16)] + [f"out{i}" for i in range(behind)]
    casters = {} if instances else {n: S.torus_knot(radius=0.35, tube=0.08, center=c) for n, c in zip(names, centres)}
    s = S.build_scene(casters, (0.0, 6.0, -2.0), (0.0, 4.0, 6.0), (0.0, 0.0, -2.5), ground_mesh=S.ground(40.0, 0.0, 8))
    if instances:
        knot = S.torus_knot(radius=0.35, tube=0.08, center=(0.0, 0.0, 0.0))
        matrices = [np.eye(4) for _ in centres]
        for m, c in zip(matrices, centres):
            m[:3, 3] = c
        S.add_instances(s, S.render_mesh_from_trimesh(knot, "knot"), S.caster_from_trimesh(knot, "knot"), matrices)
    light = Light("key", type="sphere", position=(1.0, 6.0, -4.0), radius=0.3, shadow=method)
    return dataclasses.replace(s, lights=[light])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x360")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--instances", action="store_true", help="the copies as instances of one knot")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    ctx = create_context()
    print(f"{ctx.info['GL_RENDERER']}, {size[0]}x{size[1]}, median of {args.rounds} interleaved rounds, "
          f"{'instances of one knot' if args.instances else 'separate knots'}")
    print("method   16 alone   16+48 culled   16+48 unculled   ratio culled   ratio unculled   "
          "per round: culled  unculled")
    for method in args.methods.split(","):
        cases = {"alone": (scene(0, method, args.instances), True), "culled": (scene(48, method, args.instances), True),
                 "unculled": (scene(48, method, args.instances), False)}
        renderers = {}
        for name, (s, cull) in cases.items():
            r = Renderer(ctx, s, size, ssr=SSRSettings(enabled=False), bloom=0.0)
            for frame_pass in r.passes:
                if hasattr(frame_pass, "cull"):
                    frame_pass.cull = cull
            r.render(r.camera())  # warm-up (shader compiles, uploads)
            ctx.finish()
            renderers[name] = r
        times = {name: [] for name in cases}
        for round_index in range(args.rounds):
            names = list(renderers)
            for name in names[round_index % 3:] + names[:round_index % 3]:
                r = renderers[name]
                camera = r.camera()
                ctx.finish()
                t0 = time.perf_counter()
                r.render(camera)
                ctx.finish()
                times[name].append(time.perf_counter() - t0)
        med = {name: 1e3 * float(np.median(t)) for name, t in times.items()}
        paired = {name: float(np.median(np.asarray(times[name]) / np.asarray(times["alone"])))
                  for name in ("culled", "unculled")}
        print(f"{method:8s} {med['alone']:8.1f} ms {med['culled']:10.1f} ms {med['unculled']:12.1f} ms "
              f"{med['culled'] / med['alone']:12.3f} {med['unculled'] / med['alone']:14.3f} "
              f"{paired['culled']:12.3f} {paired['unculled']:12.3f}")
        for r in renderers.values():
            r.release()


if __name__ == "__main__":
    main()
