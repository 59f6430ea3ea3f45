"""``penumbra bench bake``: stage and step times of a clean bake (no cache, one process).

Times are wall-clock seconds on the machine that ran them; compare ratios,
not absolute figures, across machines.
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
from pathlib import Path

from bake.pipeline import Progress, bake


def bench_bake(source: str | Path = "assets_src") -> dict:
    with tempfile.TemporaryDirectory(prefix="penumbra-bench-") as scratch:
        report = bake(source, scratch, use_cache=False, jobs=1, progress=Progress(quiet=True))
        size = report.pack.stat().st_size
    return {
        "benchmark": "bake",
        "source": str(source),
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "python": platform.python_version()},
        "clock": "wall (time.perf_counter)",
        "total_s": report.seconds,
        "stages_s": dict(sorted(report.timings.items())),
        "steps_s": report.step_seconds,
        "pack_bytes": size,
    }


def format_table(result: dict) -> str:
    lines = [f"bake of {result['source']} on {result['machine']['processor']} "
             f"({result['machine']['cpus']} CPUs), wall time, no cache", "", f"{'stage':<40}{'seconds':>10}"]
    lines += [f"{stage:<40}{seconds:>10.3f}" for stage, seconds in result["stages_s"].items()]
    lines += ["", f"{'step':<40}{'seconds':>10}"]
    lines += [f"{step:<40}{seconds:>10.3f}" for step, seconds in result["steps_s"].items()]
    lines += ["", f"{'total':<40}{result['total_s']:>10.3f}", f"pack size: {result['pack_bytes']} bytes"]
    return "\n".join(lines)


def run(target: str, *, source: str | Path = "assets_src", json_path: Path | None = None) -> int:
    if target != "bake":
        raise ValueError(target)
    result = bench_bake(source)
    print(format_table(result))
    if json_path is not None:
        json_path.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {json_path}")
    return 0
