"""The runtime's commands (``python -m runtime``): inspect, render, demo, bench render.

``penumbra`` (``bake.cli``) adds the bake commands on top of these. Every
command reports user errors as one line on stderr and exits non-zero;
``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from runtime.errors import PenumbraError


def _inspect(args: argparse.Namespace) -> int:
    from runtime import inspect
    from runtime.pack import open_pack

    with open_pack(args.pack) as pack:
        summary = inspect.summarize(pack)
        if args.export is not None:
            written = inspect.export(pack, Path(args.export))
            summary["exported"] = [str(p) for p in written]
    if args.json:
        print(json.dumps(summary, indent=2, sort_keys=True))
    else:
        print(inspect.format_summary(summary))
        if args.export is not None:
            print(f"exported {len(summary['exported'])} files to {args.export}")
    return 0


def add_runtime_commands(commands: argparse._SubParsersAction) -> None:
    """Register the commands that need only the runtime."""
    inspect = commands.add_parser("inspect", help="summarize a pack; export its casters")
    inspect.add_argument("pack", type=Path)
    inspect.add_argument("--json", action="store_true", help="print the summary as JSON")
    inspect.add_argument("--export", metavar="DIR", help="write casters (PLY, world space), their adjacency "
                         "(.npy uint32 T×6) and the shadow centers")
    inspect.set_defaults(handler=_inspect)


def make_parser(prog: str, register) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description="Penumbra: shadow volumes, soft shadows and "
                                     "PBR with IBL — bake and runtime.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    register(commands)
    return parser


def run(parser: argparse.ArgumentParser, argv: list[str] | None) -> int:
    """Parse ``argv``, dispatch, and turn user errors into one line and exit status 2."""
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except PenumbraError as exc:
        if args.debug:
            raise
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted", file=sys.stderr)
        return 130


def main(argv: list[str] | None = None) -> int:
    return run(make_parser("python -m runtime", add_runtime_commands), argv)
