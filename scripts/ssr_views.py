"""Issue 18's accuracy targets around the test views: ``python -m scripts.ssr_views``.

A test view can pass where a view half a degree away fails: sub-pixel edges, glints and silhouettes move
across pixels as the camera turns. This script measures each chosen view of the SSR scenes turned about its
target, by every angle of ``--angles`` (degrees), orbited about the vertical axis
(:func:`runtime.bench.orbited`) and tilted about the horizontal one (:func:`runtime.bench.tilted`, positive
raises the eye), with the measurement of ``python -m scripts.ssr_glossy`` (``tests/support/ssr_measure.py``):
per view, the ``reflection`` error of every roughness bin against the Embree-traced GGX lobes and, where the
view has mirror-ray pixels, the mirror precision / recall (inside). Each line that misses a target (every bin
≤ 5 %, P ≥ 0.98, R ≥ 0.95) is marked, and a summary counts the views that meet each target. As in the tests, a
bin with fewer than ``MIN_BIN_PIXELS`` (20) judged pixels is printed, not judged.

``--samples``: the glossy reference's lobe samples. The tests' 128 add their own noise to the figure (on
curved_receivers/above about 0.7 points in the 0.2–0.35 bin, docs/ssr-measurements.md "Accuracy around the views"): a
figure near 5 % is worth re-measuring at 512. ``--pass-option key=value`` measures a candidate (an
:class:`runtime.passes.ssr.SSRPass` keyword argument, as in ``scripts.ssr_glossy``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

from runtime.bench import orbited, tilted
from runtime.cli import parse_size
from runtime.gl.context import create_context
from scripts.ssr_glossy import _option
from tests.support import ssr_measure as M
from tests.support import ssr_scenes as S
from tests.support.ssr_frame import Frame

DEFAULT_ANGLES = (-2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0)
TURNS = {"orbit": orbited, "tilt": tilted}


@dataclasses.dataclass
class TurnedView:
    """One measured view: ``turn`` ("orbit" or "tilt") by ``degrees`` of the scene's view ``view``."""

    scene: str
    view: str
    turn: str
    degrees: float
    measurement: M.ViewMeasurement

    def glossy_met(self) -> bool | None:
        """Every bin with :data:`~tests.support.ssr_measure.MIN_BIN_PIXELS` judged pixels or more (as the tests
        judge them) ≤ :data:`~tests.support.ssr_measure.MAX_GLOSSY_ERROR` (None: no such bin)."""
        errors = [row.error_ssr for row in self.measurement.bins.values() if row.pixels >= M.MIN_BIN_PIXELS]
        return None if not errors else max(errors) <= M.MAX_GLOSSY_ERROR

    def mirror_met(self) -> bool | None:
        """P ≥ :data:`~tests.support.ssr_measure.MIN_PRECISION` and R ≥ its ``MIN_RECALL`` (None: no mirror
        pixel, or nothing to judge: no hit and no reference on screen, as from an eye turned under the floor)."""
        mirror = self.measurement.mirror
        if mirror is None or not (math.isfinite(mirror["precision"]) and math.isfinite(mirror["recall"])):
            return None
        return mirror["precision"] >= M.MIN_PRECISION and mirror["recall"] >= M.MIN_RECALL


def measure_turned(ctx, scene, view_name: str, turn: str, degrees: float, *, size=S.SIZE, samples: int = 128,
                   pixels: int = 6000, pass_options: dict | None = None) -> TurnedView:
    """The :class:`TurnedView` of ``scene``'s view ``view_name`` turned by ``degrees`` (``turn``: "orbit" or
    "tilt"), rendered at ``size``, the glossy reference at ``samples`` lobe samples; ``pass_options``: keyword
    arguments of :class:`runtime.passes.ssr.SSRPass` (a candidate; default its defaults)."""
    view = dataclasses.replace(TURNS[turn](scene.view(view_name), degrees), name=f"{view_name}~{turn}")
    frame = Frame(ctx, dataclasses.replace(scene, views=[view]), view.name, size=size)
    try:
        measurement = M.measure_frame(frame, pass_options=pass_options, samples=samples, pixels=pixels,
                                      scene_name=scene.name, view_name=view_name)
    finally:
        frame.release()
    return TurnedView(scene.name, view_name, turn, float(degrees), measurement)


def format_line(result: TurnedView) -> str:
    bins = " / ".join("–" if not row.pixels else f"{100 * row.error_ssr:.1f} %"
                      + ("" if row.pixels >= M.MIN_BIN_PIXELS else f" ({row.pixels} px: not judged)")
                      for row in result.measurement.bins.values())
    mirror = result.measurement.mirror
    parts = [f"{result.scene}/{result.view} {result.turn} {result.degrees:+.2f}°:"]
    if any(row.pixels for row in result.measurement.bins.values()):
        parts.append(f"bins {bins}")
    if mirror is not None:
        parts.append(f"P {mirror['precision']:.4f} R {mirror['recall']:.4f} ({mirror['pixels']} px)")
    missed = [name for name, met in (("glossy", result.glossy_met()), ("mirror", result.mirror_met()))
              if met is False]
    if missed:
        parts.append("  <- misses " + " and ".join(missed))
    return " ".join(parts)


def summary(results: list[TurnedView]) -> list[str]:
    """Per (scene, view, turn): how many of its angles meet each target."""
    lines = []
    groups: dict[tuple, list[TurnedView]] = {}
    for r in results:
        groups.setdefault((r.scene, r.view, r.turn), []).append(r)
    for (scene, view, turn), rows in groups.items():
        for target, met in (("glossy ≤ 5 %", [r.glossy_met() for r in rows]),
                            ("mirror P ≥ 0.98, R ≥ 0.95", [r.mirror_met() for r in rows])):
            judged = [m for m in met if m is not None]
            if judged:
                lines.append(f"{scene}/{view} {turn}: {target} on {sum(judged)} of {len(judged)} views")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", nargs="+", default=["mirror_floor", "curved_receivers", "roughness_strips"],
                        choices=sorted(S.SSR_SCENES))
    parser.add_argument("--views", nargs="+", default=None, help="view names (default: each scene's own)")
    parser.add_argument("--turns", nargs="+", default=list(TURNS), choices=list(TURNS))
    parser.add_argument("--angles", type=float, nargs="+", default=list(DEFAULT_ANGLES), help="degrees")
    parser.add_argument("--samples", type=int, default=128, help="lobe samples of the glossy reference (≥ 128)")
    parser.add_argument("--pixels", type=int, default=6000, help="most pixels the glossy reference evaluates")
    parser.add_argument("--size", type=parse_size, default=S.SIZE, help="frame size (default: the tests')")
    parser.add_argument("--pass-option", type=_option, action="append", default=[], metavar="KEY=VALUE",
                        help="an SSRPass keyword argument (a candidate), e.g. multi_rays=(8,16); repeatable")
    args = parser.parse_args(argv)
    if any(not math.isfinite(a) for a in args.angles):
        parser.error("--angles: finite degrees expected")

    pass_options = dict(args.pass_option) or None
    ctx = create_context()
    start = time.perf_counter()
    results = []
    try:
        for scene_name in args.scenes:
            scene = S.SSR_SCENES[scene_name]()
            names = [v for v in S.SSR_VIEWS[scene_name] if args.views is None or v in args.views]
            for view_name in names:
                for turn in args.turns:
                    for degrees in args.angles:
                        result = measure_turned(ctx, scene, view_name, turn, degrees, size=args.size,
                                                samples=args.samples, pixels=args.pixels,
                                                pass_options=pass_options)
                        results.append(result)
                        print(format_line(result), flush=True)
    finally:
        ctx.release()
    print("\n" + "\n".join(summary(results)))
    print(f"\n{len(results)} views, {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
