"""The bake's commands: ``bake``, ``verify`` and ``bench bake``.

Only parses arguments and calls the pipeline. :mod:`penumbra_cli` (the
``penumbra`` entry point, and ``python -m bake``) puts these next to the
runtime's commands from :mod:`runtime.cli`; this module imports nothing of
the runtime.
"""

from __future__ import annotations

import argparse
from pathlib import Path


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


def bench_bake(args: argparse.Namespace) -> int:
    """``bench bake``: ``args.source`` (:func:`add_bench_bake_options`) and ``args.json`` (the shared option)."""
    from bake import bench

    return bench.run(args.target, source=args.source, json_path=args.json)


def add_bake_commands(commands: argparse._SubParsersAction) -> None:
    """Register ``bake`` and ``verify``."""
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


def add_bench_bake_options(parser: argparse.ArgumentParser) -> None:
    """Options of ``bench bake`` that ``bench render`` lacks (``--json`` is common to both)."""
    parser.add_argument("--source", default="assets_src", type=Path, help="bake: the source folder")
