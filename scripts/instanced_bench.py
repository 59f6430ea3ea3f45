"""Instanced vs expanded draws: 64 instances of one ~30k-triangle torus knot, the G-buffer and each shadow method.

Per method, both draw paths run on one GpuScene: a G-buffer and a shadow pass with ``instanced=True``, and the
same pair with ``instanced=False`` (the expanded copies are uploaded when the first expanded pass is built).
Each frame is ``GBufferPass.run`` + the shadow pass's ``run``, each bracketed by ``ctx.finish()`` (wall clock,
llvmpipe); the two paths are timed in interleaved rounds after a warm-up round, the first path alternating
from round to round, medians reported, and the ratio as the median of each round's own ratio (the two frames
of a round are close in time, so a change of the shared host's load between rounds cancels). The light is
a sphere light of 0.3 m (the hard methods shadow its centre). Buffer bytes: ``GpuScene.buffer_bytes()`` with
only the instanced passes built (the shared geometry once + the per-instance rows, plus the ground), and what
the expanded passes add (the 64 world-space VBOs + IBOs of meshes and casters).

    PYTHONPATH=. .venv/bin/python scripts/instanced_bench.py [--size 640x360] [--rounds 5] [--count 64]
        [--methods volume,soft,wedge,izb,map,pcss]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from penumbra_core.records import Light
from runtime.camera import Camera
from runtime.gl.context import create_context
from runtime.gpu_scene import GpuScene
from runtime.passes.gbuffer import GBufferPass
from runtime.passes.shadows import SHADOW_PASSES
from tests.support import sv_scenes as S

METHODS = ("volume", "soft", "wedge", "izb", "map", "pcss")


def scene(count: int):
    """``count`` knots (1500 x 10 x 2 = 30k triangles each) on a square grid, each turned about +Y, as the
    instances of one mesh and caster; a sphere light of 0.3 m above them."""
    knot = S.torus_knot(radius=0.35, tube=0.08, segments=1500, sides=10, center=(0.0, 0.0, 0.0))
    side = int(np.ceil(np.sqrt(count)))
    matrices = []
    for i in range(count):
        a = np.radians(37.0 * i)
        m = np.eye(4)
        m[:3, :3] = [[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]]
        m[:3, 3] = (1.0 * (i % side - (side - 1) / 2), 0.6, -1.0 * (i // side))
        matrices.append(m)
    base = S.build_scene({}, (0.0, 8.0, -3.0), (0.0, 6.0, 5.0), (0.0, 0.0, -3.5), ground_mesh=S.ground(40.0, 0.0, 8))
    S.add_instances(base, S.render_mesh_from_trimesh(knot, "knot"), S.caster_from_trimesh(knot, "knot"), matrices)
    base.lights = [Light("key", type="sphere", position=(1.0, 8.0, -4.0), radius=0.3)]
    return base, int(len(knot.faces))


def timed(ctx, gbuffer, shadow, camera) -> tuple[float, float]:
    """(G-buffer, shadow) seconds of one frame, each bracketed by ctx.finish()."""
    ctx.finish()
    start = time.perf_counter()
    gbuffer.run(camera)
    ctx.finish()
    middle = time.perf_counter()
    shadow.run(camera)
    ctx.finish()
    return middle - start, time.perf_counter() - middle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x360")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--count", type=int, default=64)
    parser.add_argument("--methods", default=",".join(METHODS))
    args = parser.parse_args()
    size = tuple(int(x) for x in args.size.split("x"))
    methods = args.methods.split(",")
    ctx = create_context()
    s, triangles = scene(args.count)
    gpu = GpuScene(ctx, s)
    camera = Camera.from_view(s.views[0], size)
    light = s.lights[0]
    passes: dict[tuple[str, bool], tuple] = {}
    try:
        for instanced in (True, False):  # instanced first: the expanded copies are uploaded by the second
            for method in methods:
                gb = GBufferPass(ctx, gpu, size, instanced=instanced)
                passes[method, instanced] = (gb, SHADOW_PASSES[method](ctx, gpu, gb.resources, light,
                                                                       instanced=instanced))
            if instanced:
                instanced_only = gpu.buffer_bytes()
        everything = gpu.buffer_bytes()
        shared = sum(g.nbytes for g in gpu.mesh_instances + gpu.caster_instances)
        print(f"{ctx.info['GL_RENDERER']}; {args.count} instances x {triangles} triangles, {size[0]}x{size[1]}, "
              f"median of {args.rounds} interleaved rounds (+1 warm-up)")
        print(f"GpuScene buffer bytes: instanced passes only {instanced_only / 2**20:.2f} MiB (shared geometry + "
              f"rows {shared / 2**20:.2f} MiB); the expanded copies add "
              f"{(everything - instanced_only) / 2**20:.1f} MiB")
        print("method   path       G-buffer ms  shadow ms  frame ms  draws (G-buffer/shadow)  instanced/expanded"
              " (per round)  visibility px differing")
        for method in methods:
            times = {True: [], False: []}
            for round_index in range(args.rounds + 1):
                for instanced in ((True, False) if round_index % 2 else (False, True)):
                    gb, sv = passes[method, instanced]
                    times[instanced].append(timed(ctx, gb, sv, camera))
            median = {k: np.median(np.asarray(v[1:]), axis=0) for k, v in times.items()}
            visibility = {k: np.frombuffer(passes[method, k][1].textures["visibility"].read(), np.float32)
                          for k in (True, False)}
            differ = int(np.count_nonzero(np.abs(visibility[True] - visibility[False]) > 1e-3))
            frames = {k: np.asarray(v[1:]).sum(axis=1) for k, v in times.items()}
            ratio = float(np.median(frames[True] / frames[False]))  # each round's own ratio: load drift cancels
            for instanced in (True, False):
                gb, sv = passes[method, instanced]
                g, t = median[instanced] * 1e3
                tail = f"{ratio:30.3f}  {differ} of {visibility[True].size}" if instanced else ""
                print(f"{method:8s} {'instanced' if instanced else 'expanded':9s} {g:12.1f} {t:10.1f} {g + t:9.1f}"
                      f"  {gb.draw_calls:>10d} / {sv.draw_calls:<10d} {tail}")
    finally:
        for gb, sv in passes.values():
            sv.release()
            gb.release()
        gpu.release()


if __name__ == "__main__":
    main()
