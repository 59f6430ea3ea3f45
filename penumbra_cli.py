"""``penumbra``: the one entry point (bake, verify, inspect, render, demo, view, bench).

The bake's commands come from :mod:`bake.cli`, the runtime's from
:mod:`runtime.cli`; this module only puts them into one parser, so that
neither package imports the other (``python -m bake`` runs this too, and
``python -m runtime`` offers the runtime's commands alone). Both modules are
cheap to import: each command's handler imports what it needs when it runs,
so ``penumbra bake`` loads no GL and ``penumbra render`` no bake library.
"""

from __future__ import annotations

import argparse
import sys

import penumbra_view
from bake import cli as bake_cli
from runtime import cli as runtime_cli


def _ints(text: str | None) -> tuple[int, ...] | None:
    return None if text is None else tuple(int(n) for n in text.split(",") if n.strip())


def _bench_scale(args: argparse.Namespace) -> int:
    """``bench scale`` (penumbra_scale.py): it bakes and renders, so it lives beside this module."""
    import penumbra_scale
    from penumbra_core.errors import PenumbraError

    methods = tuple(args.methods.split(",")) if args.methods else penumbra_scale.METHODS
    unknown = [m for m in methods if m not in penumbra_scale.METHODS]
    if unknown:
        raise PenumbraError(f"--methods: unknown {', '.join(unknown)} (methods: {', '.join(penumbra_scale.METHODS)})")
    size = penumbra_scale.QUICK_SIZE if args.quick and tuple(args.size) == (640, 360) else tuple(args.size)
    return penumbra_scale.run(quick=args.quick, counts=_ints(args.counts), behind=_ints(args.behind),
                              lights=_ints(args.lights), lights_at=args.lights_at, methods=methods, size=size,
                              frames=args.scale_frames, jobs=args.scale_jobs, triangles=args.triangles,
                              json_path=args.json)


def _bench(args: argparse.Namespace) -> int:
    if args.target == "scale":
        return _bench_scale(args)
    if args.target == "render":
        return runtime_cli.bench_render(args)
    return bake_cli.bench_bake(args)


def _register(commands: argparse._SubParsersAction) -> None:
    bake_cli.add_bake_commands(commands)
    runtime_cli.add_runtime_commands(commands, with_bench=False)
    penumbra_view.add_view_command(commands)

    # One bench command for both sides; the bake's options, then the runtime's (``--json`` among them).
    bench = commands.add_parser("bench", help="benchmarks: bake stage times, per-pass render times, "
                                              "cost against scene size (scale)")
    bench.add_argument("target", choices=["bake", "render", "scale"])
    bake_cli.add_bench_bake_options(bench)
    runtime_cli.add_bench_render_options(bench)
    _add_bench_scale_options(bench)
    bench.set_defaults(handler=_bench)


def _add_bench_scale_options(parser: argparse.ArgumentParser) -> None:
    """Options of ``bench scale`` (penumbra_scale.py); ``--size`` and ``--json`` are shared with render."""
    parser.add_argument("--quick", action="store_true",
                        help="scale: a small subset (N = 1, 4 in view; 1 + 4 behind; 1, 2 lights), one frame, "
                             "small frames")
    parser.add_argument("--counts", default=None, help="scale: copies in view, e.g. 1,4,16,64,256")
    parser.add_argument("--behind", default=None,
                        help="scale: N of the runs with N in view plus 4N behind the camera (empty: none)")
    parser.add_argument("--lights", default=None, help="scale: light counts, e.g. 1,2,4,8")
    parser.add_argument("--lights-at", type=int, default=None, help="scale: copies in view of the light runs (16)")
    parser.add_argument("--methods", default=None, help="scale: methods, e.g. volume,map (default all six)")
    parser.add_argument("--scale-frames", type=int, default=None, help="scale: measured frames per method (3)")
    parser.add_argument("--triangles", type=int, default=30000, help="scale: triangles of the knot mesh (30000)")
    parser.add_argument("--scale-jobs", type=int, default=1, help="scale: bake steps in parallel (1)")


def main(argv: list[str] | None = None) -> int:
    return runtime_cli.run(runtime_cli.make_parser("penumbra", _register), argv)


if __name__ == "__main__":
    sys.exit(main())
