"""Issue 18's SSR tables for comparing estimator candidates: ``python -m scripts.ssr_glossy``.

Prints, for every view of the chosen scenes (default: ``roughness_strips``, ``curved_receivers``,
``mirror_floor``): the ``reflection`` error per roughness bin and per material with SSR and with
the cube alone, the SSR mask against the reference's on-screen fraction, the no-hit exactness and
the mirror precision / recall (tests/support/ssr_measure.py); then the spheres under the probe,
SSR on vs off against the neighbour-aware path-tracer reference (``--no-spheres`` skips them).

``--pack PATH`` measures a baked pack's views instead of the suite's scenes (``--views`` picks some; add
``--scenes`` for both): its maps, lights and environment as the runtime loads them, e.g.
``python -m scripts.ssr_glossy --pack assets_built/demo.pack --size 640x360 --samples 64 --converge 0.02
--no-spheres`` for the demo (docs/ssr.md, "The demo's own views"); ``--ssr-frames N`` measures a still image of
N frames. The demo's lobes see hot spots and highlights that one set of samples does not converge on, hence
``--converge`` (rounds of ``--samples`` per pixel until its standard error is within 2 %, at most
``--max-samples``); the tables' "± ref" column gives the reference's own expected share of each error.

Candidates: ``--pass-option key=value`` goes to :class:`runtime.passes.ssr.SSRPass`
(``--pass-option lobe_rays=8``), ``--composite-option key=value`` to
:class:`ReflectionCompositePass`, ``--ssr key=value`` to :class:`SSRSettings`
(``--ssr trace=linear``); ``--size WxH`` renders the scenes at another size than the tests' 256×144
(the pixel classes depend on it: docs/ssr.md). Values are parsed as Python literals where they can be
(``8``, ``0.25``, ``True``), else kept as strings. The scene frames and references are built
once per view, so several ``--candidate`` runs compare cheaply: each ``--candidate NAME`` starts
a new candidate, the options after it belong to it (without any, one candidate: the options given).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import time
from pathlib import Path

from penumbra_core.render_settings import SSRSettings
from runtime.cli import parse_size
from runtime.gl.context import create_context
from runtime.pack import open_pack
from runtime.scene import load_scene
from tests.support import ssr_measure as M
from tests.support import ssr_scenes as S
from tests.support.ssr_frame import Frame

DEFAULT_SCENES = ("roughness_strips", "curved_receivers", "mirror_floor")


def _literal(text: str):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text  # a plain string such as trace=linear


def _option(text: str) -> tuple[str, object]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"{text!r}: expected key=value")
    key, value = text.split("=", 1)
    return key.strip(), _literal(value.strip())


@dataclasses.dataclass
class Candidate:
    name: str
    ssr: dict = dataclasses.field(default_factory=dict)
    pass_options: dict = dataclasses.field(default_factory=dict)
    composite_options: dict = dataclasses.field(default_factory=dict)

    def settings(self) -> SSRSettings:
        return SSRSettings(**self.ssr)


def _candidates(argv: list[str]) -> tuple[list[Candidate], list[str]]:
    """Split the candidate options off argv: (candidates, the remaining arguments)."""
    candidates = [Candidate("defaults")]
    rest, named = [], False
    it = iter(argv)
    for arg in it:
        if arg == "--candidate":
            if named or candidates[0].ssr or candidates[0].pass_options or candidates[0].composite_options:
                candidates.append(Candidate(next(it)))
            else:
                candidates[0].name = next(it)
            named = True
        elif arg in ("--pass-option", "--composite-option", "--ssr"):
            key, value = _option(next(it))
            target = candidates[-1]
            {"--pass-option": target.pass_options, "--composite-option": target.composite_options,
             "--ssr": target.ssr}[arg][key] = value
        else:
            rest.append(arg)
    for c in candidates:
        if c.name == "defaults" and (c.ssr or c.pass_options or c.composite_options):
            c.name = " ".join(f"{k}={v}" for k, v in {**c.ssr, **c.pass_options, **c.composite_options}.items())
    return candidates, rest


def main(argv: list[str] | None = None) -> int:
    import sys

    candidates, rest = _candidates(sys.argv[1:] if argv is None else list(argv))
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog="--candidate NAME, --pass-option k=v, --composite-option k=v, "
                                            "--ssr k=v: see the module docstring")
    parser.add_argument("--scenes", nargs="+", default=None, choices=sorted(S.SSR_SCENES),
                        help=f"the suite's scenes (default: {' '.join(DEFAULT_SCENES)}; none with --pack)")
    parser.add_argument("--pack", type=Path, help="measure this baked pack's views (with --scenes: as well)")
    parser.add_argument("--views", nargs="+", help="with --pack: these of its views (default: all)")
    parser.add_argument("--samples", type=int, default=128,
                        help="lobe samples of the glossy reference (≥ 128; with --converge, per round)")
    parser.add_argument("--pixels", type=int, default=6000, help="most pixels the glossy reference evaluates")
    parser.add_argument("--converge", type=float, default=None, metavar="TOLERANCE",
                        help="rounds of --samples per pixel until the reference's standard error is within this "
                             f"share of its value (the demo's lobes need it: {M.CONVERGED['tolerance']})")
    parser.add_argument("--max-samples", type=int, default=M.CONVERGED["max_samples"],
                        help="with --converge: the most lobe samples a pixel takes")
    parser.add_argument("--max-below-horizon", type=float, default=M.MAX_BELOW_HORIZON,
                        help="judge the pixels with less of their lobe under the horizon (1: every pixel)")
    parser.add_argument("--ssr-frames", type=int, default=1, metavar="N",
                        help="the glossy bins of a still image averaged over N frames of moved lobe samples")
    parser.add_argument("--no-spheres", action="store_true", help="skip the spheres under the probe")
    parser.add_argument("--size", type=parse_size, default=S.SIZE, help="frame size of the scenes (default: the tests')")
    parser.add_argument("--sphere-samples", type=int, default=256)
    args = parser.parse_args(rest)
    if args.views and not args.pack:
        parser.error("--views: the views of a --pack (the suite's scenes measure all of theirs)")
    if args.scenes is None:
        args.scenes = [] if args.pack else list(DEFAULT_SCENES)
    build = {name: S.SSR_SCENES[name] for name in args.scenes}  # scene name -> () -> Scene
    frames = [(name, view) for name in args.scenes for view in S.SSR_VIEWS[name]]
    if args.pack:
        if not args.pack.is_file():
            parser.error(f"--pack {args.pack}: no such file")
        with open_pack(args.pack) as pack:
            baked = load_scene(pack)
        names = [v.name for v in baked.views]
        unknown = sorted(set(args.views or ()) - set(names))
        if unknown:
            parser.error(f"--views {' '.join(unknown)}: not views of {args.pack} (it has {' '.join(names)})")
        build[baked.name] = lambda: baked
        frames += [(baked.name, view) for view in (args.views or names)]

    reference = None if args.converge is None else {"tolerance": args.converge, "max_samples": args.max_samples}
    ctx = create_context()
    start = time.perf_counter()
    results = {c.name: [] for c in candidates}
    scenes = {}
    for scene_name, view in frames:
        if scene_name not in scenes:  # each scene built once, for its first view
            scenes[scene_name] = build[scene_name]()
        frame = Frame(ctx, scenes[scene_name], view, size=args.size)
        try:
            for c in candidates:
                results[c.name].append(M.measure_frame(frame, c.settings(), c.pass_options, c.composite_options,
                                                       samples=args.samples, pixels=args.pixels,
                                                       scene_name=scene_name, view_name=view,
                                                       max_below_horizon=args.max_below_horizon,
                                                       ssr_frames=args.ssr_frames, reference=reference))
        finally:
            frame.release()
    for c in candidates:
        print(f"\n## {c.name}: reflection error per roughness bin and material\n")
        print(M.glossy_table(results[c.name]))
        print(f"\n## {c.name}: mirror pixels (inside)\n")
        print(M.mirror_table(results[c.name]))
    if not args.no_spheres:
        room = M.sphere_room(32)
        for c in candidates:
            rows = M.measure_spheres(ctx, room, samples=args.sphere_samples, neighbour_samples=32,
                                     ssr_settings=c.settings())
            if c.pass_options or c.composite_options:
                print("\n(the spheres render through the Renderer: pass and composite options do not apply)")
            print(f"\n## {c.name}: spheres under bake_room(sun=False), SSR on vs off\n")
            print(M.sphere_table(rows))
    print(f"\n{time.perf_counter() - start:.1f} s")
    ctx.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
