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


def _bench(args: argparse.Namespace) -> int:
    if args.target == "render":
        return runtime_cli.bench_render(args)
    return bake_cli.bench_bake(args)


def _register(commands: argparse._SubParsersAction) -> None:
    bake_cli.add_bake_commands(commands)
    runtime_cli.add_runtime_commands(commands, with_bench=False)
    penumbra_view.add_view_command(commands)

    # One bench command for both sides; the bake's options, then the runtime's (``--json`` among them).
    bench = commands.add_parser("bench", help="benchmarks: bake stage times, per-pass render times")
    bench.add_argument("target", choices=["bake", "render"])
    bake_cli.add_bench_bake_options(bench)
    runtime_cli.add_bench_render_options(bench)
    bench.set_defaults(handler=_bench)


def main(argv: list[str] | None = None) -> int:
    return runtime_cli.run(runtime_cli.make_parser("penumbra", _register), argv)


if __name__ == "__main__":
    sys.exit(main())
