"""``penumbra``: the one entry point (bake, verify, inspect, render, demo, bench).

Only parses arguments and calls the pipeline; the runtime commands come from
:mod:`runtime.cli`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from runtime import cli as runtime_cli


def _bake(args: argparse.Namespace) -> int:
    from bake.pipeline import Progress, bake

    report = bake(args.source, args.out, jobs=args.jobs, progress=Progress(quiet=args.quiet))
    if report.up_to_date:
        print(f"{report.pack}: up to date, nothing to do ({report.seconds:.2f} s)")
    else:
        print(f"{report.pack}: wrote {report.pack.stat().st_size / 2**20:.2f} MiB; "
              f"{len(report.ran)} steps ran, {len(report.cached)} from the cache ({report.seconds:.2f} s)")
    return 0


def _verify(args: argparse.Namespace) -> int:
    from bake.pipeline import Progress
    from bake.verify import format_report, verify

    report = verify(args.source, args.out, progress=Progress(quiet=args.quiet))
    print(format_report(report))
    return 0 if report.identical else 1


def _bench(args: argparse.Namespace) -> int:
    if args.target == "render":
        return runtime_cli.bench_render(args)
    from bake import bench

    return bench.run(args.target, source=args.source, json_path=args.json)


def _register(commands: argparse._SubParsersAction) -> None:
    bake = commands.add_parser("bake", help="build packs from a source folder (incremental)")
    bake.add_argument("source", nargs="?", default="assets_src", type=Path, help="source folder or scene.toml")
    bake.add_argument("--out", default="assets_built", type=Path, help="output folder (default assets_built)")
    bake.add_argument("--jobs", type=int, default=1, help="steps to run in parallel (processes)")
    bake.add_argument("--quiet", action="store_true", help="no progress lines")
    bake.set_defaults(handler=_bake)

    verify = commands.add_parser("verify", help="rebake in a temporary folder and compare byte for byte")
    verify.add_argument("source", nargs="?", default="assets_src", type=Path)
    verify.add_argument("--out", default="assets_built", type=Path)
    verify.add_argument("--quiet", action="store_true")
    verify.set_defaults(handler=_verify)

    runtime_cli.add_runtime_commands(commands, with_bench=False)

    bench = commands.add_parser("bench", help="benchmarks: bake stage times, per-pass render times")
    bench.add_argument("target", choices=["bake", "render"])
    bench.add_argument("--source", default="assets_src", type=Path, help="bake: the source folder")
    runtime_cli.add_bench_render_options(bench)
    bench.set_defaults(handler=_bench)


def main(argv: list[str] | None = None) -> int:
    return runtime_cli.run(runtime_cli.make_parser("penumbra", _register), argv)


if __name__ == "__main__":
    sys.exit(main())
