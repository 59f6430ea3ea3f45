"""Instanced vs expanded draws: 64 instances of one ~30k-triangle torus knot, G-buffer + ``volume`` shadow pass.

Both draw paths run on one GpuScene (the expanded copies are uploaded when the expanded passes are built);
each frame is ``GBufferPass.run`` + ``ShadowVolumePass.run`` bracketed by ``ctx.finish()`` (wall clock,
llvmpipe), the two paths timed in interleaved rounds, median reported. Buffer bytes: what each path
draws from (expanded: the 64 world-space VBOs + IBOs of meshes and casters; instanced: the shared
geometry once + the per-instance rows).

    .venv/bin/python scripts/instanced_bench.py [--size 640x360] [--rounds 5] [--count 64]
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
from runtime.passes.shadows.volume import ShadowVolumePass
from runtime.scene import InstanceGroup, place_caster, place_mesh
from tests.support import sv_scenes as S


def scene(count: int):
    """``count`` knots (1500 x 10 x 2 = 30k triangles each) on a square grid, each turned about +Y."""
    knot = S.torus_knot(radius=0.35, tube=0.08, segments=1500, sides=10, center=(0.0, 0.0, 0.0))
    mesh, caster = S.render_mesh_from_trimesh(knot, "knot"), S.caster_from_trimesh(knot, "knot")
    side = int(np.ceil(np.sqrt(count)))
    matrices = []
    for i in range(count):
        a = np.radians(37.0 * i)
        m = np.eye(4)
        m[:3, :3] = [[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]]
        m[:3, 3] = (1.0 * (i % side - (side - 1) / 2), 0.6, -1.0 * (i // side))
        matrices.append(m)
    base = S.build_scene({}, (0.0, 8.0, -3.0), (0.0, 6.0, 5.0), (0.0, 0.0, -3.5), ground_mesh=S.ground(40.0, 0.0, 8))
    meshes = [place_mesh(mesh, m) for m in matrices]
    casters = [place_caster(caster, m) for m in matrices]
    first = len(base.meshes)
    base.meshes.extend(meshes)
    base.casters = base.full_casters = casters
    base.mesh_instances = [InstanceGroup(mesh, np.stack(matrices), tuple(range(first, first + count)))]
    base.caster_instances = base.full_caster_instances = [InstanceGroup(caster, np.stack(matrices),
                                                                        tuple(range(count)))]
    base.lights = [Light("key", position=(1.0, 8.0, -4.0))]
    return base, int(len(knot.faces))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="640x360")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--count", type=int, default=64)
    args = parser.parse_args()
    size = tuple(int(x) for x in args.size.split("x"))
    ctx = create_context()
    s, triangles = scene(args.count)
    gpu = GpuScene(ctx, s)
    camera = Camera.from_view(s.views[0], size)
    passes = {}
    try:
        on_gpu = {}
        for instanced in (True, False):  # instanced first: the expanded copies are uploaded by the second
            gb = GBufferPass(ctx, gpu, size, instanced=instanced)
            passes[instanced] = (gb, ShadowVolumePass(ctx, gpu, gb.resources, s.lights[0], instanced=instanced))
            on_gpu[instanced] = gpu.buffer_bytes()
        times = {True: [], False: []}
        split = {True: [], False: []}
        for _ in range(args.rounds + 1):  # the first round warms up (shader compiles, first uploads)
            for instanced, (gb, sv) in passes.items():
                ctx.finish()
                start = time.perf_counter()
                gb.run(camera)
                ctx.finish()
                middle = time.perf_counter()
                sv.run(camera)
                ctx.finish()
                times[instanced].append(time.perf_counter() - start)
                split[instanced].append(middle - start)
        expanded_bytes = sum(m.vbo.size + m.ibo.size for g in gpu.mesh_instances for m in g.expanded) + sum(
            c.vbo.size + c.ibo.size for g in gpu.caster_instances for c in g.expanded)
        instanced_bytes = sum(g.nbytes for g in gpu.mesh_instances + gpu.caster_instances)
        print(f"{args.count} instances x {triangles} triangles, {size[0]}x{size[1]}, {args.rounds} rounds (median)")
        for instanced, (gb, sv) in passes.items():
            t = float(np.median(times[instanced][1:]))
            g = float(np.median(split[instanced][1:]))
            print(f"  {'instanced' if instanced else 'expanded '}: {t * 1e3:8.1f} ms (G-buffer {g * 1e3:.1f}, "
                  f"volume {(t - g) * 1e3:.1f})  draws gbuffer {gb.draw_calls} "
                  f"volume {sv.draw_calls}  culled {gb.culled}/{sv.culled}")
        ratio = np.median(times[True][1:]) / np.median(times[False][1:])
        print(f"  instanced / expanded time: {ratio:.3f}")
        print(f"  buffer bytes drawn from: expanded {expanded_bytes / 2**20:.1f} MiB, "
              f"instanced {instanced_bytes / 2**20:.2f} MiB ({expanded_bytes / instanced_bytes:.1f}x less)")
        shared = sum(g.nbytes for g in gpu.mesh_instances + gpu.caster_instances)
        print(f"  GpuScene buffer bytes: instanced passes only {on_gpu[True] / 2**20:.2f} MiB; expanded "
              f"{(on_gpu[False] - shared) / 2**20:.1f} MiB (both: {on_gpu[False] / 2**20:.1f} MiB)")
        visibility = {k: np.frombuffer(sv.textures["visibility"].read(), np.float32) for k, (gb, sv) in passes.items()}
        differ = int(np.count_nonzero((visibility[True] < 0.5) != (visibility[False] < 0.5)))
        print(f"  visibility: {differ} of {visibility[True].size} pixels differ (last frame of each; float32 "
              f"placement in the shader vs float64 on the CPU moves shadow edges by rounding)")
    finally:
        for gb, sv in passes.values():
            sv.release()
            gb.release()
        gpu.release()


if __name__ == "__main__":
    main()
