"""Frame cost of lights with a small range: their shadow passes limited to the range rectangle or not.

16 torus knots (3.2k triangles each) on a 4 x 4 grid and 8 sphere lights of radius 0.1 m and range
``--range`` metres spread over it (one per method's pass, all of one method). One Renderer; the limit
(``ShadowPass.range_limit``) and the per-pixel range test (``ShadowPass.range_test``) are switched
between frames: whole image, rectangle, rectangle + test; interleaved, each round starting with the next
state. Every frame is Renderer.render with ctx.finish() before and after (wall clock,
llvmpipe), and its shadow steps are each bracketed by ctx.finish() too (a second, timed frame of the same
state). Reported per method: the medians, the ratio of the medians (limited / whole image) and the median
of each round's own ratio, for the frame and for the shadow steps alone, and the mean share of the image
the rectangles cover.

``--test-steps``: instead, only the steps the per-pixel range test changes (each light's resolve; wedge's
volumes, wedges and resolve; izb's whole pass; soft's gradient), all 8 lights together, rectangle vs
rectangle + test, interleaved, with the share of the rectangles' pixels that lie beyond the range.

    PYTHONPATH=. .venv/bin/python scripts/range_bench.py [--size 640x360] [--rounds 7] [--range 1.5]
        [--methods volume,map] [--test-steps]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from penumbra_core.records import Light
from penumbra_core.render_settings import SSRSettings
from runtime.gl.context import create_context
from runtime.renderer import PassTimer, Renderer
from tests.support import sv_scenes as S

METHODS = ("volume", "soft", "wedge", "izb", "map", "pcss")


def scene(method: str, light_range: float):
    """16 knots on a grid in view, 8 sphere lights of ``light_range`` metres among them (method ``method``)."""
    centres = [(-2.4 + 1.6 * (i % 4), 0.8, -1.6 * (i // 4)) for i in range(16)]
    casters = {f"k{i}": S.torus_knot(radius=0.35, tube=0.08, center=c) for i, c in enumerate(centres)}
    s = S.build_scene(casters, (0.0, 6.0, -2.0), (0.0, 4.0, 6.0), (0.0, 0.0, -2.5), ground_mesh=S.ground(40.0, 0.0, 8))
    lights = [Light(f"l{i}", type="sphere", radius=0.1, intensity=8.0, range=light_range, shadow=method,
                    position=(-3.2 + 2.1 * (i % 4) + 0.5 * (i // 4), 1.7, -0.8 - 3.0 * (i // 4)))
              for i in range(8)]
    return dataclasses.replace(s, lights=lights)


#: The states compared: (label, range_limit, range_test).
STATES = (("whole", False, False), ("rect", True, False), ("rect+test", True, True))


def _set(renderer: Renderer, state) -> None:
    for shadow in renderer.shadow_passes.values():
        shadow.range_limit, shadow.range_test = state[1], state[2]


def _tested_steps(method: str, shadow, camera) -> None:
    """The steps of ``shadow`` whose shaders hold the per-pixel range test, after its size check."""
    shadow.check_size(camera)
    if method in ("volume", "map", "pcss"):
        shadow.resolve_mask()
    elif method == "wedge":
        shadow.draw_volumes(camera)
        shadow.draw_wedges(camera)
        shadow.resolve_visibility()
    elif method == "izb":
        shadow.draw(camera)
    else:
        shadow.resolve_gradient(camera)


def time_tested_steps(ctx, size, method: str, rounds: int, light_range: float) -> None:
    """Print the ``--test-steps`` line of ``method``."""
    r = Renderer(ctx, scene(method, light_range), size, ssr=SSRSettings(enabled=False), bloom=0.0)
    camera = r.camera()
    r.render(camera)
    passes = list(r.shadow_passes.values())
    times = {False: [], True: []}
    for round_index in range(rounds + 1):
        for test in ((False, True) if round_index % 2 == 0 else (True, False)):
            for shadow in passes:
                shadow.range_test = test
            ctx.finish()
            t0 = time.perf_counter()
            for shadow in passes:
                _tested_steps(method, shadow, camera)
            ctx.finish()
            if round_index:  # the first round warms up
                times[test].append(time.perf_counter() - t0)
    position = r.aov("position")
    beyond = []
    for shadow in passes:
        x, y, w, h = shadow.rect
        sub = position[size[1] - (y + h): size[1] - y, x: x + w]
        d = np.linalg.norm(sub[..., :3] - np.asarray(shadow.light.position), axis=-1)
        beyond.append(float(((d > shadow.light.range) | (sub[..., 3] == 0)).mean()))
    r.release()
    off, on = np.asarray(times[False]), np.asarray(times[True])
    print(f"{method:8s} {1e3 * np.median(off):9.1f} ms {1e3 * np.median(on):9.1f} ms "
          f"{np.median(on) / np.median(off):14.3f} {float(np.median(on / off)):17.3f}   {np.mean(beyond):9.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x360")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--range", type=float, default=1.5, dest="light_range")
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--test-steps", action="store_true", help="time only the steps the range test changes")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    ctx = create_context()
    if args.test_steps:
        print(f"{ctx.info['GL_RENDERER']}, {size[0]}x{size[1]}, 8 lights of range {args.light_range} m, the steps "
              f"with the range test, median of {args.rounds} interleaved rounds")
        print("method      rect      rect+test   ratio (medians)  ratio (per round)   beyond range")
        for method in args.methods.split(","):
            time_tested_steps(ctx, size, method, args.rounds, args.light_range)
        return
    print(f"{ctx.info['GL_RENDERER']}, {size[0]}x{size[1]}, 8 lights of range {args.light_range} m, "
          f"median of {args.rounds} interleaved rounds")
    print("method    state       frame ms  ratio (medians)  ratio (per round)   shadow ms  ratio (medians)  "
          "ratio (per round)   rect share")
    for method in args.methods.split(","):
        r = Renderer(ctx, scene(method, args.light_range), size, ssr=SSRSettings(enabled=False), bloom=0.0)
        camera = r.camera()
        for state in STATES:  # warm-up (shader compiles, uploads)
            _set(r, state)
            r.render(camera)
        ctx.finish()
        frames = {state[0]: [] for state in STATES}
        shadows = {state[0]: [] for state in STATES}
        share = []
        for round_index in range(args.rounds):
            shift = round_index % len(STATES)
            for state in STATES[shift:] + STATES[:shift]:
                _set(r, state)
                ctx.finish()
                t0 = time.perf_counter()
                r.render(camera)
                ctx.finish()
                frames[state[0]].append(time.perf_counter() - t0)
                timer = PassTimer(ctx, "wall")
                r.render(camera, timer)
                shadows[state[0]].append(sum(t for name, t in timer.times.items() if name.startswith("shadow:")) / 1e3)
                if state[1]:
                    rects = [p.rect for p in r.shadow_passes.values()]
                    share.append(np.mean([1.0 if q is None else q[2] * q[3] / (size[0] * size[1]) for q in rects]))
        r.release()
        for label, _, _ in STATES:
            row = [f"{method:8s}  {label:10s}"]
            for t in (frames, shadows):
                whole, this = np.asarray(t["whole"]), np.asarray(t[label])
                row.append(f"{1e3 * np.median(this):9.1f} {np.median(this) / np.median(whole):14.3f} "
                           f"{float(np.median(this / whole)):17.3f}")
            print("  ".join(row) + ("" if label == "whole" else f"   {np.mean(share):9.3f}"))


if __name__ == "__main__":
    main()
