"""Bake wall time and pack size of 1 vs N instances of one mesh (issue 21's instance targets).

The scenes are ``penumbra bench scale``'s (penumbra_scale.py ``write_scene``): a floor and N copies of the
procedural torus knot of about ``--triangles`` triangles, caster LOD 0.25, one light. Each is baked clean
(no cache, one process, :func:`bake.pipeline.bake`) in this one process, after one warm-up bake (imports,
numba's cached kernels); the 1- and N-copy bakes alternate for ``--rounds`` rounds and the median of each
is reported (wall and CPU time; the host is shared, so also the minima and the median of each round's
ratio), with the ratio (target ≤ 1.5) and the pack target: pack(N) ≤ 1.1 × pack(1) + N records,
where a record is the instance's own JSON (its object and caster entries, canonical, plus the comma that
joins it) and its 12-byte row of ``shadow_centers``.

    PYTHONPATH=. .venv/bin/python -m scripts.instance_bake_cost [--triangles 20000,30000] [--count 256]
        [--rounds 5] [--profile 30]   # --profile: cProfile of one N-copy bake, the top 30 by cumulative time
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import tempfile
import time
from pathlib import Path

import penumbra_scale
from bake.pack_writer import canonical_json
from bake.pipeline import Progress, bake
from runtime.pack import open_pack


def bake_once(folder: Path, out: Path, profile: cProfile.Profile | None = None) -> tuple[float, float, Path]:
    """Wall and CPU seconds (this process, all its threads) of one clean bake of ``folder`` into ``out``,
    and the pack."""
    started, cpu = time.perf_counter(), time.process_time()
    if profile is not None:
        profile.enable()
    report = bake(folder, out, use_cache=False, progress=Progress(quiet=True))
    if profile is not None:
        profile.disable()
    return time.perf_counter() - started, time.process_time() - cpu, report.pack


def record_bytes(pack_path: Path, name: str) -> int:
    """Bytes the instance ``name`` adds to the pack: its object and caster entries as canonical JSON (each
    with the comma that joins it to the list) and its row of ``shadow_centers`` (3 float32)."""
    with open_pack(pack_path) as pack:
        scene = pack.json("scene")
    entries = [e for e in scene["objects"] + scene["casters"] if e["name"] == name]
    return sum(len(canonical_json(e)) + 1 for e in entries) + 12


def measure(triangles: int, count: int, rounds: int, scratch: Path, say=print) -> dict:
    """Bake seconds of 1 and ``count`` copies, interleaved: medians and minima of wall and CPU time, the
    median of each round's ratio (its two bakes ran back to back), pack bytes and the pack limit."""
    folders = {n: penumbra_scale.write_scene(scratch / f"src{triangles}_{n}", n, 0, 1, triangles) for n in (1, count)}
    bake_once(folders[1], scratch / "warm")  # imports and compiled kernels load here, not in a timed bake
    wall: dict[int, list[float]] = {1: [], count: []}
    cpu: dict[int, list[float]] = {1: [], count: []}
    packs = {}
    for _ in range(rounds):
        for n in (1, count):
            seconds, cpu_seconds, packs[n] = bake_once(folders[n], scratch / f"out{triangles}_{n}")
            wall[n].append(seconds)
            cpu[n].append(cpu_seconds)
    median = {n: statistics.median(wall[n]) for n in wall}
    ratios = {"median": median[count] / median[1], "min": min(wall[count]) / min(wall[1]),
              "paired": statistics.median(b / a for a, b in zip(wall[1], wall[count])),
              "cpu": statistics.median(cpu[count]) / statistics.median(cpu[1])}
    size = {n: packs[n].stat().st_size for n in (1, count)}
    record = record_bytes(packs[count], "knot_v1")  # a copy other than the first (the first names the group)
    limit = 1.1 * size[1] + count * record
    result = {"triangles": int(len(penumbra_scale.knot_for(triangles)[1])), "count": count, "rounds": rounds,
              "wall_s": {str(n): v for n, v in wall.items()}, "cpu_s": {str(n): v for n, v in cpu.items()},
              "bake_ratio": ratios, "pack_bytes": {"1": size[1], str(count): size[count]},
              "record_bytes": record, "pack_limit_bytes": limit, "pack_ratio_to_limit": size[count] / limit}
    say(f"{result['triangles']} triangles, 1 vs {count} copies, {rounds} rounds: bake wall median "
        f"{median[1]:.3f} / {median[count]:.3f} s, min {min(wall[1]):.3f} / {min(wall[count]):.3f} s, CPU median "
        f"{statistics.median(cpu[1]):.3f} / {statistics.median(cpu[count]):.3f} s")
    say(f"  bake ratio (target ≤ 1.5): median {ratios['median']:.2f}, min {ratios['min']:.2f}, "
        f"paired median {ratios['paired']:.2f}, CPU {ratios['cpu']:.2f}")
    say(f"  pack {size[1]} → {size[count]} bytes, record {record} B; limit 1.1 × pack(1) + {count} records = "
        f"{limit:.0f} bytes ({size[count] / limit:.2f} of it)")
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--triangles", default="20000,30000", help="knot sizes, comma-separated")
    parser.add_argument("--count", type=int, default=256)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--profile", type=int, default=0, metavar="LINES",
                        help="after the timing, profile one N-copy bake per size and print the top LINES")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="penumbra-instances-") as scratch:
        for triangles in (int(t) for t in args.triangles.split(",")):
            measure(triangles, args.count, args.rounds, Path(scratch))
            if args.profile:
                profile = cProfile.Profile()
                folder = Path(scratch) / f"src{triangles}_{args.count}"
                bake_once(folder, Path(scratch) / "profiled", profile)
                text = io.StringIO()
                pstats.Stats(profile, stream=text).sort_stats("cumulative").print_stats(args.profile)
                print(text.getvalue())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
