"""``penumbra bench render``: per-pass and per-frame times of the runtime.

Clock: on llvmpipe (a CPU rasterizer whose timer queries do not measure
rasterization) each pass is bracketed by ``ctx.finish()`` and timed with
``perf_counter``; on a real GPU, GL_TIME_ELAPSED queries. The JSON says which.
Times are medians over the measured frames, after warm-up frames. Compare
ratios from one run; absolute figures hold only for the machine that made them.
"""

from __future__ import annotations

import json
import platform
import statistics
import time
from pathlib import Path

from runtime.gl.context import create_context
from runtime.pack import open_pack
from runtime.renderer import PassTimer, Renderer, default_clock
from runtime.scene import load_scene

DEFAULT_SIZE = (640, 360)


def configurations(scene) -> list[dict]:
    """What is compared: each method alone on the first point light, LOD vs full casters."""
    point = next((light for light in scene.lights if light.type == "point"), scene.lights[0])
    others = {light.name: "none" for light in scene.lights if light.name != point.name}
    return [
        {"name": f"{point.name}=volume (LOD casters)", "shadows": {point.name: "volume", **others}, "casters": "lod"},
        {"name": f"{point.name}=volume (full casters)", "shadows": {point.name: "volume", **others}, "casters": "full"},
        {"name": f"{point.name}=map", "shadows": {point.name: "map", **others}, "casters": "lod"},
        {"name": "scene methods", "shadows": {}, "casters": "lod"},
    ]


def bench_render(pack_path: Path, *, size=DEFAULT_SIZE, view: str | None = None, frames: int = 5,
                 warmup: int = 1, clock: str | None = None) -> dict:
    ctx = create_context()
    results = []
    try:
        clock = clock or default_clock(ctx)
        with open_pack(pack_path) as pack:
            scene = load_scene(pack)
            for config in configurations(scene):
                renderer = Renderer(ctx, scene, size, shadows=config["shadows"], casters=config["casters"])
                try:
                    camera = renderer.camera(view)
                    for _ in range(warmup):
                        renderer.render(camera)
                    per_pass: dict[str, list[float]] = {}
                    frame_ms = []
                    for _ in range(frames):
                        timer = PassTimer(ctx, clock)
                        ctx.finish()
                        start = time.perf_counter()
                        renderer.render(camera, timer)
                        ctx.finish()
                        frame_ms.append((time.perf_counter() - start) * 1e3)
                        for name, ms in timer.times.items():
                            per_pass.setdefault(name, []).append(ms)
                    results.append({
                        "configuration": config["name"],
                        "casters": config["casters"],
                        "caster_triangles": sum(len(c.adjacency) for c in renderer.scene.casters),
                        "methods": renderer.methods,
                        "passes_ms": {name: statistics.median(v) for name, v in per_pass.items()},
                        "frame_wall_ms": statistics.median(frame_ms),
                    })
                finally:
                    renderer.release()
        info = ctx.info
    finally:
        ctx.release()
    return {
        "benchmark": "render",
        "pack": str(pack_path),
        "size": list(size),
        "view": view or "first view",
        "frames": frames,
        "pass_clock": "GL timer queries" if clock == "query" else "wall time bracketed by ctx.finish()",
        "frame_clock": "wall time bracketed by ctx.finish()",
        "gl_renderer": info.get("GL_RENDERER"),
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine()},
        "results": results,
    }


def format_table(result: dict) -> str:
    w, h = result["size"]
    lines = [f"render bench: {result['pack']} at {w}×{h}, {result['gl_renderer']}",
             f"pass times: {result['pass_clock']}; median of {result['frames']} frames", ""]
    for entry in result["results"]:
        lines.append(f"{entry['configuration']}  ({entry['caster_triangles']} caster triangles)")
        for name, ms in entry["passes_ms"].items():
            lines.append(f"    {name:<34}{ms:>10.2f} ms")
        lines.append(f"    {'frame (wall)':<34}{entry['frame_wall_ms']:>10.2f} ms")
    return "\n".join(lines)


def run(pack: Path, *, size=DEFAULT_SIZE, view=None, frames=5, json_path: Path | None = None) -> int:
    result = bench_render(pack, size=size, view=view, frames=frames)
    print(format_table(result))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {json_path}")
    return 0
