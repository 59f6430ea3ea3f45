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
    import os

    from bake.pipeline import Progress, bake

    sources = args.source or [Path("assets_src")]
    if len(sources) > 1 or args.scheduler or args.workers or os.environ.get("PENUMBRA_SCHEDULER"):
        if args.no_ground or args.no_instances:
            from penumbra_core.errors import PenumbraError

            raise PenumbraError("--no-ground and --no-instances bake one source on its own; write "
                                "[defaults] ground = false in the manifests of a cluster bake")
        return _bake_cluster(args, sources)
    report = bake(sources[0], args.out, jobs=args.jobs, progress=Progress(quiet=args.quiet),
                  ground=not args.no_ground, instances=not args.no_instances)
    if report.up_to_date:
        print(f"{report.pack}: up to date, nothing to do ({report.seconds:.2f} s)")
    else:
        print(f"{report.pack}: wrote {report.pack.stat().st_size / 2**20:.2f} MiB; "
              f"{len(report.ran)} steps ran, {len(report.cached)} from the cache ({report.seconds:.2f} s)")
    return 0


def _bake_cluster(args: argparse.Namespace, sources: list[Path]) -> int:
    """Several scenes (or any --scheduler / --workers): tasks on Dask distributed (bake/cluster.py)."""
    from bake.cluster import bake_many

    report = bake_many(sources, args.out, scheduler=args.scheduler, workers=args.workers, cache=args.cache,
                       quiet=args.quiet)
    for scene in report.scenes:
        if scene.error is not None:
            print(f"{scene.source}: FAILED: {scene.error}")
        else:
            print(f"{scene.pack}: ok")
    print(f"{len(report.scenes) - len(report.failed)} of {len(report.scenes)} scenes baked on {report.workers} "
          f"workers; {report.steps_run} steps ran, {report.steps_cached} from the cache ({report.seconds:.2f} s)")
    return 1 if report.failed else 0


def _verify(args: argparse.Namespace) -> int:
    from bake.pipeline import Progress
    from bake.verify import format_report, verify

    report = verify(args.source, args.out, progress=Progress(quiet=args.quiet))
    print(format_report(report))
    return 0 if report.identical else 1


def bench_bake(args: argparse.Namespace) -> int:
    """``bench bake``: ``args.source`` (:func:`add_bench_bake_options`) and ``args.json`` (the shared option)."""
    from bake import bench

    if getattr(args, "scenes", 0):
        counts = tuple(int(n) for n in args.worker_counts.split(","))
        return bench.run_throughput(args.source, scenes=args.scenes, worker_counts=counts, json_path=args.json)
    return bench.run(args.target, source=args.source, json_path=args.json)


def add_bake_commands(commands: argparse._SubParsersAction) -> None:
    """Register ``bake`` and ``verify``."""
    bake = commands.add_parser("bake", help="build packs from a source folder (incremental)")
    bake.add_argument("source", nargs="*", type=Path,
                      help="source folders, scene.toml files or .glb/.gltf/.obj scenes (default assets_src); "
                           "several are baked on a Dask cluster")
    bake.add_argument("--out", default="assets_built", type=Path, help="output folder (default assets_built)")
    bake.add_argument("--jobs", type=int, default=1, help="steps to run in parallel (processes)")
    bake.add_argument("--quiet", action="store_true", help="no progress lines")
    bake.add_argument("--no-ground", action="store_true",
                      help="an imported scene gets no default ground plane (docs/scene-format.md)")
    bake.add_argument("--no-instances", action="store_true",
                      help="objects of one mesh each bake their own world-space mesh (docs/bake.md, Instances)")
    bake.add_argument("--scheduler", default=None,
                      help="tcp://HOST:PORT of an existing Dask scheduler (or $PENUMBRA_SCHEDULER)")
    bake.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: one per core)")
    bake.add_argument("--cache", default=None, type=Path,
                      help="shared step cache folder the workers can all reach (default OUT/.cache)")
    bake.set_defaults(handler=_bake)

    verify = commands.add_parser("verify", help="rebake in a temporary folder and compare byte for byte")
    verify.add_argument("source", nargs="?", default="assets_src", type=Path)
    verify.add_argument("--out", default="assets_built", type=Path)
    verify.add_argument("--quiet", action="store_true")
    verify.set_defaults(handler=_verify)


def add_bench_bake_options(parser: argparse.ArgumentParser) -> None:
    """Options of ``bench bake`` that ``bench render`` lacks (``--json`` is common to both)."""
    parser.add_argument("--source", default="assets_src", type=Path, help="bake: the source folder")
    parser.add_argument("--scenes", type=int, default=0,
                        help="bake: throughput on N copies of the source with different environments, "
                             "on 1 and 2 workers (Dask LocalCluster), and the scaling ratio")
    parser.add_argument("--worker-counts", default="1,2", help="bake --scenes: worker counts to compare")
