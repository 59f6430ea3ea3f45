"""SSR reuse over frames under a moving camera (docs/ssr.md, "Reuse over frames"):
``python -m scripts.ssr_reuse_motion``.

    .venv/bin/python -m scripts.ssr_reuse_motion                          # strips and curved, 0.25/0.5/1 deg
    .venv/bin/python -m scripts.ssr_reuse_motion --scenes roughness_strips --deg 0.5 --turn 0.25 0.5 1
    .venv/bin/python -m scripts.ssr_reuse_motion --scenes mirror_floor --deg 0.5 --follow 0 1 2 --px 0.5 1 2

Each scene's view (default its first) is orbited about its target by ``--deg`` degrees a frame for
``--frames`` frames (:func:`runtime.bench.orbited`), the frame built pass by pass
(tests/support/ssr_frame.py: G-buffer, lighting, skybox; shadows left out) for every camera of the path,
and one SSR pass + composite per candidate renders every frame in turn: the full frame (temporal_frames
1) and reuse over 4 frames at each ``--turn`` (the pass's ``reuse_turn``, k: a result is reused while the
view turned by at most k × α). Printed per candidate and roughness bin (tests/support/ssr_measure.py's
bins): the ``reflection`` error against the full frame of the same camera (Σ|a − b| / Σ|b| over the
traced pixels of the bin; the mean and the largest over the frames after the first), the error of the
last frame against the Embree glossy reference (tests/support/ssr_measure.py's frame_reference and its
judged pixels; the full frame's beside it), and the share of each class's pixels reused (mean over the
frames after the first). ``--follow`` / ``--px`` add candidates of the pass's ``reuse_follow`` (0: the surface
point's texel and the view-turn test, the reuse before it followed the reflection) and ``reuse_px`` at the
default k. Where the scene has mirror pixels (roughness < tests/support/ssr_measure.MIRROR_MAX): their
``reflection`` error against the full frame (mean / max over the frames after the first), and the last frame's
mirror precision / recall and colour error against Embree (ssr_reference.mirror_metrics, "inside"), of the
``ssr`` / ``ssr_hit`` targets the frame's reused pixels copied from the history.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from penumbra_core.render_settings import SSRSettings
from runtime.bench import orbited
from runtime.camera import Camera
from runtime.cli import parse_count
from runtime.frame import read_output
from runtime.gl.context import create_context
from runtime.passes.ssr import ReflectionCompositePass, SSRPass, classes
from tests.support import ssr_measure as M
from tests.support import ssr_reference as R
from tests.support import ssr_scenes as S
from tests.support.ssr_frame import _RGBA, Frame

DEFAULT_SCENES = ("roughness_strips", "curved_receivers")


def _errors(reflection, reference, roughness, pixels) -> dict:
    return {b: e["error"] for b, e in R.reflection_error(reflection, reference, roughness, pixels,
                                                            bins=M.GLOSSY_BINS).items()}


def motion(ctx, scene, view_name: str, degrees: float, frames: int, turns, period: int = 4,
           extra: dict | None = None) -> dict:
    """{candidate: {"vs_full": {bin: [error per frame]}, "vs_reference": {bin: error}, "reused": {class:
    [share per frame]}, "mirror_vs_full": [error per frame], "mirror": {"precision", "recall", "colour_error"}
    or None}} over the orbit (candidates: "full", one per k in ``turns``, and ``extra``: name -> SSRPass
    options, with reuse over ``period`` frames; the mirror entries where the frame has mirror pixels)."""
    view = scene.view(view_name)
    path = [orbited(view, degrees * k) for k in range(frames)]
    last = dataclasses.replace(path[-1], name="last")
    reference_frame = Frame(ctx, dataclasses.replace(scene, views=[last]), "last")
    frame = Frame(ctx, scene, view_name)
    built = []
    try:
        candidates = {"full": (SSRSettings(temporal_frames=1), {})}
        candidates.update({f"k={k:g}": (SSRSettings(temporal_frames=period), {"reuse_turn": k}) for k in turns})
        candidates.update({name: (SSRSettings(temporal_frames=period), options)
                           for name, options in (extra or {}).items()})
        passes = {}
        for name, (settings, options) in candidates.items():
            ssr = SSRPass(ctx, frame.resources, settings, **frame._pass_options(settings, options))
            built.append(ssr)
            composite = ReflectionCompositePass(ctx, {**frame.resources, **ssr.resources}, frame.environment,
                                                ssr=ssr, ambient=frame.ambient)
            built.append(composite)
            passes[name] = (ssr, composite)
        out = {name: {"vs_full": {b: [] for b in M.GLOSSY_BINS}, "reused": {}, "mirror_vs_full": [], "mirror": None}
               for name in candidates}
        outputs = {o.name: o for o in frame.gbuffer.outputs}
        for index, eye_view in enumerate(path):
            camera = Camera.from_view(eye_view, frame.camera.size)
            for frame_pass in (frame.gbuffer, frame.lighting, frame.skybox):
                frame_pass.run(camera)
            roughness = read_output(frame.resources["material"], outputs["material"])[..., 1]
            covered = read_output(frame.resources["position"], outputs["position"])[..., 3] > 0.5
            mirror = covered & (roughness < M.MIRROR_MAX)
            reflections, targets = {}, {}
            for name, (ssr, composite) in passes.items():
                ssr.run(camera)
                composite.run(camera)
                reflections[name] = read_output(composite.resources["reflection"], _RGBA)
                if index == len(path) - 1 and mirror.any():
                    targets[name] = (ssr.read_aov(ssr.outputs[0], camera), ssr.read_aov(ssr.outputs[1], camera))
                if index > 0:
                    for cls, share in ssr.reused_share().items():
                        out[name]["reused"].setdefault(cls, []).append(share)
            if index > 0:
                for name, reflection in reflections.items():
                    for b, e in _errors(reflection, reflections["full"][..., :3], roughness, covered).items():
                        out[name]["vs_full"][b].append(e)
                    if mirror.any():
                        full = reflections["full"][..., :3][mirror]
                        out[name]["mirror_vs_full"].append(
                            float(np.abs(reflection[..., :3][mirror] - full).sum() / max(np.abs(full).sum(), 1e-12)))
        ref = M.frame_reference(reference_frame)
        judged = ref.evaluated & (ref.below_horizon_fraction < M.MAX_BELOW_HORIZON)
        for name, reflection in reflections.items():
            out[name]["vs_reference"] = _errors(reflection, ref, reference_frame.roughness, judged)
        if targets:
            mirror = reference_frame.traced & (reference_frame.roughness < M.MIRROR_MAX)
            reference = R.mirror_reference(reference_frame.aov["position"], reference_frame.aov["normal"],
                                           reference_frame.camera, reference_frame.tracer(), covered=mirror)
            for name, (ssr_image, hit) in targets.items():
                inside = R.mirror_metrics(ssr_image, hit, reference_frame.aov["lit"], reference,
                                          reference_frame.camera, pixels_mask=mirror,
                                          hit_radiance=reference_frame.hit_shading())["inside"]
                out[name]["mirror"] = {key: float(inside[key]) for key in ("precision", "recall", "colour_error")}
        return out
    finally:
        for obj in reversed(built):
            obj.release()
        frame.release()
        reference_frame.release()


def _pct(x: float) -> str:
    return "   –  " if not np.isfinite(x) else f"{100 * x:5.1f}%"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", nargs="+", default=list(DEFAULT_SCENES), choices=sorted(S.SSR_SCENES))
    parser.add_argument("--view", default=None, help="the view orbited (default: each scene's first)")
    parser.add_argument("--deg", type=float, nargs="+", default=[0.25, 0.5, 1.0])
    parser.add_argument("--turn", type=float, nargs="+", default=[0.5])
    parser.add_argument("--frames", type=parse_count, default=8)
    parser.add_argument("--follow", type=int, nargs="+", default=[],
                        help="also candidates of these reuse_follow (0: the surface point's texel, the view-turn test)")
    parser.add_argument("--px", type=float, nargs="+", default=[],
                        help="also candidates of these reuse_px (with each --follow, or the default follow)")
    parser.add_argument("--follow-all", action="store_true",
                        help="also the defaults with every full-resolution class following the reflection "
                             "(reuse_follow_classes; the default: reuse.FOLLOW_CLASSES)")
    parser.add_argument("--nearest", action="store_true",
                        help="also the default k with the history reflection read at its texel (reuse_bilinear=False)")
    args = parser.parse_args(argv)
    ctx = create_context()
    try:
        for scene_name in args.scenes:
            scene = S.SSR_SCENES[scene_name]()
            view = args.view or scene.views[0].name
            for degrees in args.deg:
                extra = {"nearest": {"reuse_bilinear": False}} if args.nearest else {}
                for follow in args.follow or ([None] if args.px else []):
                    for px in args.px or [None]:
                        options = {**({} if follow is None else {"reuse_follow": follow}),
                                   **({} if px is None else {"reuse_px": px})}
                        extra[" ".join(f"{key[6:]}={value:g}" for key, value in options.items())] = options
                if args.follow_all:
                    extra["follow all"] = {"reuse_follow_classes": (classes.MIRROR, classes.GLOSSY, classes.MULTI,
                                                                    classes.MULTI_FAST)}
                result = motion(ctx, scene, view, degrees, args.frames, args.turn, extra=extra)
                print(f"\n{scene_name}/{view}, orbit {degrees:g}°/frame, {args.frames} frames")
                width = max(9, *(len(name) for name in result))
                print(f"  {'candidate':<{width}} {'bin':<9} {'vs full mean':>12} {'max':>7} {'last vs ref':>11}")
                for name, row in result.items():
                    for b in M.GLOSSY_BINS:
                        errors = np.asarray(row["vs_full"][b], float)
                        mean = float(np.nanmean(errors)) if np.isfinite(errors).any() else float("nan")
                        top = float(np.nanmax(errors)) if np.isfinite(errors).any() else float("nan")
                        print(f"  {name:<{width}} {b[0]:g}–{b[1]:g}{'':<3} {_pct(mean):>12} {_pct(top):>7} "
                              f"{_pct(row['vs_reference'][b]):>11}")
                    if row["mirror"] is not None:
                        errors = row["mirror_vs_full"]
                        vs_full = f"{_pct(np.mean(errors))} / {_pct(np.max(errors))}" if errors else "–"
                        print(f"  {name:<{width}} mirror: vs full {vs_full}, last frame P "
                              f"{row['mirror']['precision']:.4f} R {row['mirror']['recall']:.4f} colour error "
                              f"{row['mirror']['colour_error']:.4f}")
                    if row["reused"]:
                        print(f"  {name:<{width}} reused: " + ", ".join(f"{cls} {np.mean(v):.0%}"
                                                                      for cls, v in row["reused"].items()))
    finally:
        ctx.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
