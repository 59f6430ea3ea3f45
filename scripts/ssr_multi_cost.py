"""What the multi pass of the glossy rays costs (docs/ssr.md, "Several rays where the surface turns fast").

    .venv/bin/python -m scripts.ssr_multi_cost --pack assets_built/demo.pack              # every demo view
    .venv/bin/python -m scripts.ssr_multi_cost --scene curved_receivers --rays 0,0 4,16 4,8   # a test scene

Per view, at ``--size`` (640×360): the frame is rendered once with SSR on (G-buffer, lighting: what SSR
reads); then SSR passes with ``multi_rays`` = each of ``--rays`` (the rays of a MULTI and a MULTI_FAST pixel;
``0,0``: no multi classes, the estimator before; ``4,16:0``: with ``multi_lobe_px`` 0; ``4,16/0,0``: with
``multi_miss_stop`` (0, 0), no stop after misses), ``--back-layer on`` the
second depth layer for all of them,
each with its composite, and the SSR-off frame of the same view run interleaved, ``--frames`` rounds after
one warm-up (the shared host's load moves them alike). Each SSR candidate's time is its steps (``ssr:``) and
its composite, each bracketed by ``ctx.finish()`` (wall clock); the figures are medians over the rounds, and
what a candidate adds is its median per-round difference to the first candidate (``--rays``' first), also as
a fraction of the SSR-off frame (issue 18's cost targets are fractions of it). The share of the pixels SSR
serves (not class NONE) that are of the multi classes is printed with each.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import statistics

import numpy as np

from runtime.cli import parse_size
from runtime.gl.context import create_context
from runtime.pack import open_pack
from runtime.passes.ssr import ReflectionCompositePass, SSRPass
from runtime.passes.ssr import classes as C
from runtime.passes.ssr import multi as MT
from runtime.renderer import PassTimer, Renderer
from runtime.scene import load_scene
from tests.support import ssr_scenes as S

_COMPOSITE_INPUTS = ("lit", "env_specular", "position", "normal", "albedo", "material")


def _timed(ctx, run) -> float:
    """``run()``'s wall time in ms, ``ctx.finish()``-bracketed (:class:`runtime.renderer.PassTimer`'s clock)."""
    timer = PassTimer(ctx, "wall")
    timer.measure("run", run)
    return timer.times["run"]


@contextlib.contextmanager
def ssr_renderers(ctx, scene, size, back_layer: bool | None = None):
    """Yield (settings, off, on, built): the scene's SSR settings switched on (``back_layer`` in place of the
    scene's unless None), a Renderer of ``scene`` at ``size`` without SSR and one with it, and a list for the
    caller's own GL objects; all of them are released on leaving, ``built`` in reverse order."""
    settings = dataclasses.replace(scene.render.ssr, enabled=True)
    if back_layer is not None:
        settings = dataclasses.replace(settings, back_layer=back_layer)
    off = Renderer(ctx, scene, size, ssr=dataclasses.replace(settings, enabled=False))
    on, built = None, []
    try:
        on = Renderer(ctx, scene, size, ssr=settings)
        yield settings, off, on, built
    finally:
        for obj in reversed(built):
            obj.release()
        if on is not None:
            on.release()
        off.release()


def measure_view(ctx, scene, view: str, rays, size, frames: int, log=print, back_layer: bool | None = None) -> dict:
    """{"off_ms", "candidates": {rays: {"ms", "steps_ms", "added_ms", "multi_share"}}} for one view (medians).
    ``rays``: (K1, K2), (K1, K2, multi_lobe_px) or (K1, K2, multi_lobe_px, S1, S2: multi_miss_stop) per
    candidate; ``back_layer``: the SSR setting for all
    candidates (None: the scene's)."""
    with ssr_renderers(ctx, scene, size, back_layer) as (settings, off, on, built):
        camera = on.camera(view)
        on.render(camera)
        lighting = on.pass_named("lighting")
        for k in rays:
            ssr = SSRPass(ctx, on.resources, settings, multi_rays=k[:2], lights=on.scene.lights,
                          multi_lobe_px=k[2] if len(k) > 2 else MT.LOBE_PX,
                          multi_miss_stop=k[3:5] if len(k) > 3 else MT.MISS_STOP,
                          gpu_scene=on.gpu_scene if settings.back_layer else None)
            built.append(ssr)
            composite = ReflectionCompositePass(
                ctx, {**{name: on.resources[name] for name in _COMPOSITE_INPUTS}, **ssr.resources},
                on.gpu_environment, ssr=ssr, ambient=on.ambient, dominant_direction=lighting.dominant_direction,
                cube_from_lighting=lighting.importance)
            built.append(composite)
        pairs = list(zip(rays, built[0::2], built[1::2]))
        times = {k: [] for k in rays}
        steps = {k: {} for k in rays}
        off_ms = []
        for round_ in range(frames + 1):
            frame_ms = _timed(ctx, lambda: off.render(camera))
            for k, ssr, composite in pairs:
                per = {name: _timed(ctx, run) for name, run in ssr.steps(camera)}
                per["composite"] = _timed(ctx, lambda: composite.run(camera))
                if round_ > 0:  # the first round warms up
                    times[k].append(sum(per.values()))
                    for name, ms in per.items():
                        steps[k].setdefault(name, []).append(ms)
            if round_ > 0:
                off_ms.append(frame_ms)
        out = {"off_ms": statistics.median(off_ms), "candidates": {}}
        for k, ssr, _ in pairs:
            codes = ssr.classes.read()
            served = max(np.count_nonzero(~C.is_class(codes, C.NONE)), 1)
            share = tuple(float(C.is_class(codes, c).sum() / served) for c in (C.MULTI, C.MULTI_FAST))
            added = statistics.median(a - b for a, b in zip(times[k], times[rays[0]]))
            out["candidates"][k] = {"ms": statistics.median(times[k]), "added_ms": added, "multi_share": share,
                                    "steps_ms": {name: statistics.median(v) for name, v in steps[k].items()}}
            c = out["candidates"][k]
            lobe_px = (f", multi_lobe_px {k[2]:g}" if len(k) > 2 else "") \
                + (f", multi_miss_stop {k[3]},{k[4]}" if len(k) > 3 else "")
            log(f"{view}: multi_rays {k[0]},{k[1]}{lobe_px}: SSR + composite {c['ms']:.1f} ms, adds {added:+.1f} ms = "
                f"{added / out['off_ms']:+.3f}× the SSR-off frame ({out['off_ms']:.0f} ms); MULTI / MULTI_FAST "
                f"{100 * share[0]:.1f} / {100 * share[1]:.1f} % of the pixels SSR serves; "
                + ", ".join(f"{name} {ms:.1f}" for name, ms in c["steps_ms"].items()))
        return out


def _rays(text: str) -> tuple:
    try:
        rays, _, stop = text.partition("/")
        counts, _, lobe_px = rays.partition(":")
        k1, k2 = (int(k) for k in counts.split(","))
        if stop:
            s1, s2 = (int(k) for k in stop.split(","))
            return k1, k2, float(lobe_px) if lobe_px else MT.LOBE_PX, s1, s2
        return (k1, k2, float(lobe_px)) if lobe_px else (k1, k2)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--rays {text!r}: expected two counts K1,K2 (and :P, multi_lobe_px; "
                                         "/S1,S2, multi_miss_stop)") from None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--pack", help="a baked pack (its views)")
    source.add_argument("--scene", choices=sorted(S.SSR_SCENES), help="a scene of tests/support/ssr_scenes.py")
    parser.add_argument("--views", nargs="+", help="views to time (default: all)")
    parser.add_argument("--rays", nargs="+", type=_rays, default=[(0, 0), (4, 16)],
                        help="multi_rays candidates K1,K2 (MULTI, MULTI_FAST; first: the base), K1,K2:P with "
                             "multi_lobe_px P (default multi.LOBE_PX), K1,K2/S1,S2 with multi_miss_stop S1,S2 "
                             "(default multi.MISS_STOP)")
    parser.add_argument("--back-layer", choices=("on", "off"), help="[render] ssr_back_layer for every candidate "
                        "(default: the scene's)")
    parser.add_argument("--size", type=parse_size, default=(640, 360))
    parser.add_argument("--frames", type=int, default=5)
    args = parser.parse_args(argv)
    back_layer = None if args.back_layer is None else args.back_layer == "on"
    ctx = create_context()
    try:
        if args.pack:
            with open_pack(args.pack) as pack:
                scene = load_scene(pack)
                for view in args.views or [v.name for v in scene.views]:
                    measure_view(ctx, scene, view, args.rays, args.size, args.frames, back_layer=back_layer)
        else:
            scene = S.SSR_SCENES[args.scene]()
            for view in args.views or S.SSR_VIEWS[args.scene]:
                measure_view(ctx, scene, view, args.rays, args.size, args.frames, back_layer=back_layer)
    finally:
        ctx.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
