"""``penumbra bench bake``: stage and step times of a clean bake (no cache, one process).

Times are wall-clock seconds on the machine that ran them. To compare across
machines (or across a busy and an idle one), the same run times a fixed
single-threaded numpy kernel, the *yardstick* (:func:`yardstick`, best of
several, before and after the bake), and reports every stage in units of it.
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
from pathlib import Path

import numpy as np

from bake.pipeline import Progress, bake

YARDSTICK_SIZE = 1 << 22  # 4M float64
YARDSTICK_REPEATS = 5


def yardstick_kernel(size: int = YARDSTICK_SIZE) -> float:
    """The fixed workload: exp, sin, sqrt over ``size`` float64, then a sort (single-threaded numpy).

    The input is a fixed pseudo-random array (seed 14), so the sort does real work.
    """
    x = np.random.default_rng(14).random(size) * 8.0
    y = np.sqrt(np.exp(-x) + np.sin(x * 7.0) ** 2)
    y.sort()
    return float(y[size // 2])


def yardstick(repeats: int = YARDSTICK_REPEATS, size: int = YARDSTICK_SIZE) -> float:
    """Seconds of :func:`yardstick_kernel`, best of ``repeats`` (the machine's unit of time for bench bake)."""
    import time

    best = float("inf")
    for _ in range(repeats):
        started = time.perf_counter()
        yardstick_kernel(size)
        best = min(best, time.perf_counter() - started)
    return best


def bench_bake(source: str | Path = "assets_src", jobs: int = 1) -> dict:
    """A clean bake (no cache) of ``source`` with ``jobs`` concurrent steps, timed in seconds and yardsticks.

    The yardstick is timed before and after the bake (best of both runs), so it sees the same machine.
    """
    before = yardstick()
    with tempfile.TemporaryDirectory(prefix="penumbra-bench-") as scratch:
        report = bake(source, scratch, use_cache=False, jobs=jobs, progress=Progress(quiet=True))
        size = report.pack.stat().st_size
    unit = min(before, yardstick())
    return {
        "benchmark": "bake",
        "source": str(source),
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "python": platform.python_version()},
        "clock": "wall (time.perf_counter)",
        "jobs": jobs,
        "yardstick": {"kernel": f"exp, sin, sqrt over {YARDSTICK_SIZE} float64 then a sort, numpy, one thread",
                      "best_of": 2 * YARDSTICK_REPEATS, "seconds": unit},
        "total_s": report.seconds,
        "total_units": report.seconds / unit,
        "stages_s": dict(sorted(report.timings.items())),
        "stages_units": {stage: seconds / unit for stage, seconds in sorted(report.timings.items())},
        "steps_s": report.step_seconds,
        "pack_bytes": size,
    }


def format_table(result: dict) -> str:
    unit = result["yardstick"]["seconds"]
    lines = [f"bake of {result['source']} on {result['machine']['processor']} "
             f"({result['machine']['cpus']} CPUs), wall time, no cache, {result.get('jobs', 1)} job(s)",
             f"yardstick: {result['yardstick']['kernel']}, best of {result['yardstick']['best_of']}: "
             f"{unit:.3f} s = 1 unit", "", f"{'stage':<40}{'seconds':>10}{'units':>10}"]
    lines += [f"{stage:<40}{seconds:>10.3f}{seconds / unit:>10.1f}" for stage, seconds in result["stages_s"].items()]
    lines += ["", f"{'step':<40}{'seconds':>10}{'units':>10}"]
    lines += [f"{step:<40}{seconds:>10.3f}{seconds / unit:>10.1f}" for step, seconds in result["steps_s"].items()]
    lines += ["", f"{'total':<40}{result['total_s']:>10.3f}{result['total_s'] / unit:>10.1f}",
              f"pack size: {result['pack_bytes']} bytes"]
    return "\n".join(lines)


def run(target: str, *, source: str | Path = "assets_src", json_path: Path | None = None, jobs: int = 1) -> int:
    if target != "bake":
        raise ValueError(target)
    result = bench_bake(source, jobs=jobs)
    print(format_table(result))
    if json_path is not None:
        json_path.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {json_path}")
    return 0


def make_copies(source: str | Path, folder: Path, scenes: int) -> list[Path]:
    """``scenes`` copies of ``source`` named ``<name>_<k>``, each with its environment scaled by 1 + k/8
    (so each environment step is its own work; meshes, textures and the LUT are shared steps)."""
    import shutil

    from bake.deps import require
    from bake.manifest import load_manifest

    manifest = load_manifest(source)
    oiio = require("OpenImageIO", "writing bench environments")
    copies = []
    for k in range(scenes):
        target = folder / f"scene_{k}"
        shutil.copytree(manifest.root, target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        toml = target / "scene.toml"
        toml.write_text(toml.read_text().replace(f'name = "{manifest.name}"', f'name = "{manifest.name}_{k}"', 1))
        if manifest.environment is not None and not manifest.environment.is_studio:
            env = target / manifest.relative(manifest.environment.map)
            image = oiio.ImageBuf(str(env))
            scaled = oiio.ImageBufAlgo.mul(image, 1.0 + k / 8.0)
            scaled.write(str(env))
        copies.append(target)
    return copies


def bench_throughput(source: str | Path = "assets_src", scenes: int = 4, worker_counts=(1, 2)) -> dict:
    """Scenes per minute of a clean cluster bake (Dask LocalCluster, one thread per worker) per worker count."""
    import time

    from bake.cluster import bake_many

    runs = []
    with tempfile.TemporaryDirectory(prefix="penumbra-bench-") as scratch:
        copies = make_copies(source, Path(scratch) / "src", scenes)
        for workers in worker_counts:
            out = Path(scratch) / f"out_{workers}"
            started = time.perf_counter()
            report = bake_many(copies, out, workers=workers, quiet=True)
            seconds = time.perf_counter() - started  # includes starting the LocalCluster
            if report.failed:
                raise RuntimeError(f"bench bake failed: {report.failed[0].error}")
            runs.append({"workers": workers, "seconds": seconds, "bake_seconds": report.seconds,
                         "scenes_per_minute": 60.0 * scenes / seconds, "steps_run": report.steps_run})
    base = runs[0]["scenes_per_minute"]
    return {
        "benchmark": "bake throughput",
        "source": str(source),
        "scenes": scenes,
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "python": platform.python_version()},
        "clock": "wall (time.perf_counter), cluster start included",
        "runs": runs,
        "scaling": {str(r["workers"]): r["scenes_per_minute"] / base for r in runs},
    }


def format_throughput(result: dict) -> str:
    lines = [f"bake throughput: {result['scenes']} copies of {result['source']} with different environments, "
             f"{result['machine']['cpus']} CPUs, clean cache", "",
             f"{'workers':>8}{'seconds':>10}{'scenes/min':>12}{'steps':>8}{'scaling':>9}"]
    for run in result["runs"]:
        lines.append(f"{run['workers']:>8}{run['seconds']:>10.2f}{run['scenes_per_minute']:>12.2f}"
                     f"{run['steps_run']:>8}{result['scaling'][str(run['workers'])]:>9.2f}")
    return "\n".join(lines)


def run_throughput(source: str | Path = "assets_src", *, scenes: int = 4, worker_counts=(1, 2),
                   json_path: Path | None = None) -> int:
    result = bench_throughput(source, scenes, worker_counts)
    print(format_throughput(result))
    if json_path is not None:
        json_path.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {json_path}")
    return 0
