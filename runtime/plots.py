"""Pictures of the measured figures (matplotlib, optional) and the README's pictures.

- :func:`pass_breakdown`: ``penumbra bench render``'s per-pass times, one
  stacked bar per configuration (``bench.run`` writes it next to its JSON);
- :func:`lod_tradeoff`: the key light's volume pass, LOD against full
  casters: caster triangles against the ``volume`` pass time (the bench has
  no shadow-error figure for them, so only the two measured points);
- :func:`soft_error`: penumbra MAE of each soft-shadow method by scene, from
  the table in docs/soft-shadows.md (read from that file; a JSON of the same
  shape, ``{scene: {method: mae}}``, works too);
- :func:`scale_plots`: ``penumbra bench scale``'s curves (frame time of each
  method against the copies in view, against the lights, with and without 4N
  copies behind the camera; bake time and pack size against N) in one figure;
- ``python -m runtime.plots PACK --out DIR [--size WxH]``: the README's
  pictures (``make pictures``): the demo's hero view, the four-textures view,
  and the plots of a short bench run.

Plots go through matplotlib's Agg backend at a small DPI; the hero frame is a
JPEG (quality 90); every picture stays well under 300 kB.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

SOFT_TABLE = Path(__file__).resolve().parents[1] / "docs" / "soft-shadows.md"
SOFT_METHODS = ("soft", "wedge", "pcss", "blur")


def _pyplot():
    try:
        import matplotlib
    except ImportError as exc:  # a plain install has no matplotlib: the bench still writes its JSON
        raise RuntimeError("plots need matplotlib (pip install 'penumbra[plots]')") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, bbox_inches="tight", metadata={"Software": None})
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def _clock_label(result: dict) -> str:
    clock = result.get("pass_clock", "")
    where = result.get("gl_renderer") or "?"
    return f"{'GPU timer queries' if 'quer' in clock else 'wall clock (ctx.finish around each pass)'} — {where}"


def pass_breakdown(result: dict, path: Path) -> Path:
    """One horizontal stacked bar per bench configuration: its passes' median milliseconds."""
    plt = _pyplot()
    entries = result["results"]
    names = []
    for entry in entries:
        for name in entry["passes_ms"]:
            if name not in names and name != "blur (same radius)":
                names.append(name)
    fig, ax = plt.subplots(figsize=(8.5, 0.45 * len(entries) + 1.6))
    colours = plt.get_cmap("tab20")
    labelled = set()
    for row, entry in enumerate(entries):
        left = 0.0
        for index, name in enumerate(names):
            ms = entry["passes_ms"].get(name, 0.0)
            if ms > 0:
                ax.barh(row, ms, left=left, color=colours(index % 20), label=None if name in labelled else name)
                labelled.add(name)
                left += ms
    ax.set_yticks(range(len(entries)), [e["configuration"] for e in entries], fontsize=8)
    ax.invert_yaxis()
    w, h = result["size"]
    ax.set_xlabel(f"ms per frame at {w}×{h}, median of {result['frames']} frames")
    ax.set_title(f"Per-pass time — {_clock_label(result)}", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(axis="x", alpha=0.3)
    return _save(fig, path)


def lod_tradeoff(result: dict, path: Path) -> Path | None:
    """Caster triangles against the volume pass time, LOD vs full casters, each point labelled with its
    shadow error: the share of covered pixels whose shadow class differs from the full casters' (None
    without both rows)."""
    rows = [e for e in result["results"] if "volume" in e["configuration"] and "casters)" in e["configuration"]]
    if len(rows) < 2:
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5, 3.4))
    for entry in rows:
        volume = sum(ms for name, ms in entry["passes_ms"].items() if name.startswith("shadow") or "volume" in name)
        ax.scatter(entry["caster_triangles"], volume, s=40)
        error = entry.get("shadow_mismatch_vs_full")
        label = entry["casters"] + ("" if error is None else f", {error:.2%} of pixels unlike full")
        ax.annotate(label, (entry["caster_triangles"], volume), textcoords="offset points",
                    xytext=(6, 4), fontsize=8)
    ax.set_xscale("log")
    ax.set_xlabel("caster triangles")
    ax.set_ylabel("shadow volume pass, ms")
    ax.set_title(f"LOD trade-off — {_clock_label(result)}", fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def soft_error_table(source: Path = SOFT_TABLE) -> dict[str, dict[str, float]]:
    """``{scene: {method: penumbra MAE}}``: a JSON of that shape, or the measured table of docs/soft-shadows.md
    (the one whose header starts ``| scene | `soft` pen MAE``)."""
    text = Path(source).read_text(encoding="utf-8")
    if Path(source).suffix == ".json":
        return json.loads(text)
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| scene | `soft` pen MAE"))
    table = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        numbers = [float(re.findall(r"[0-9.]+", cell.replace("**", ""))[0]) for cell in cells[1:5]]
        table[cells[0]] = dict(zip(SOFT_METHODS, numbers))
    return table


def soft_error(table: dict[str, dict[str, float]], path: Path) -> Path:
    """Grouped bars: the penumbra MAE against the Monte Carlo reference, per method and scene."""
    plt = _pyplot()
    scenes = list(table)
    fig, ax = plt.subplots(figsize=(9, 3.6))
    width = 0.8 / len(SOFT_METHODS)
    for index, method in enumerate(SOFT_METHODS):
        ax.bar([i + (index - 1.5) * width for i in range(len(scenes))],
               [table[s].get(method, 0.0) for s in scenes], width, label=method)
    ax.set_xticks(range(len(scenes)), [s.replace(" (", "\n(") for s in scenes], fontsize=7, rotation=30, ha="right")
    ax.set_ylabel("penumbra MAE (visibility)")
    ax.set_title("Soft-shadow error against Monte Carlo, by method and scene (docs/soft-shadows.md)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def bench_plots(result: dict, json_path: Path) -> list[Path]:
    """The plots of one bench result, next to its JSON: ``<stem>_passes.png``, ``<stem>_lod.png``."""
    stem = json_path.with_suffix("")
    written = [pass_breakdown(result, Path(f"{stem}_passes.png"))]
    lod = lod_tradeoff(result, Path(f"{stem}_lod.png"))
    return written + ([lod] if lod is not None else [])


def scale_plots(result: dict, path: Path) -> list[Path]:
    """``penumbra bench scale``'s figure (one PNG, four panels): frame ms per method against N in view
    (solid) and N in view + 4N behind (dashed); frame ms per method against lights; bake seconds and pack MiB
    against the instances baked. Log-log where the series has more than one size."""
    plt = _pyplot()
    results = result["results"]
    series = {name: [e for e in results if e["series"] == name] for name in ("in view", "behind", "lights")}
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    colours = plt.get_cmap("tab10")
    for index, method in enumerate(result["methods"]):
        for name, style in (("in view", "-"), ("behind", "--")):
            rows = sorted(series[name], key=lambda e: e["n_view"])
            if rows:
                axes[0].plot([e["n_view"] for e in rows], [e["frame_ms"][method] for e in rows], style, marker="o",
                             ms=3, color=colours(index), label=method if name == "in view" else None)
        rows = sorted(series["lights"], key=lambda e: e["lights"])
        if rows:
            axes[1].plot([e["lights"] for e in rows], [e["frame_ms"][method] for e in rows], marker="o", ms=3,
                         color=colours(index), label=method)
    w, h = result["size"]
    axes[0].set_xlabel("copies in view (dashed: + 4× as many behind the camera)")
    axes[0].set_ylabel(f"frame ms at {w}×{h}")
    axes[0].set_title(f"{result['mesh']['triangles']}-triangle copies, 1 light", fontsize=9)
    lights_at = series["lights"][0]["n_view"] if series["lights"] else "?"
    axes[1].set_xlabel("sphere lights, every one shadowed by the method")
    axes[1].set_title(f"{lights_at} copies in view", fontsize=9)
    for ax in axes[:2]:
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=7)
    baked = sorted([e for e in results if e["lights"] == 1], key=lambda e: e["instances"])
    ax = axes[2]
    ax.plot([e["instances"] for e in baked], [e["bake_s"] for e in baked], marker="o", ms=3, color="k",
            label="bake s")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("copies baked")
    ax.set_ylabel("clean bake, s")
    ax.grid(alpha=0.3, which="both")
    twin = ax.twinx()
    twin.plot([e["instances"] for e in baked], [e["pack_bytes"] / 2**20 for e in baked], marker="s", ms=3,
              color="tab:red", label="pack MiB")
    twin.set_yscale("log")
    twin.set_ylabel("pack MiB", color="tab:red")
    ax.set_title("bake time (black) and pack size (red)", fontsize=9)
    fig.suptitle(f"penumbra bench scale — wall clock, {result.get('gl_renderer') or '?'}", fontsize=9)
    fig.tight_layout()
    return [_save(fig, Path(path))]


def _frame_png(renderer, aov: str, path: Path) -> Path:
    from PIL import Image

    image = Image.fromarray(renderer.aov(aov)[..., :3])
    if path.suffix == ".jpg":  # the photographic hero: a PNG of it is over 300 kB
        image.save(path, quality=90, optimize=True)
    else:
        image.save(path, optimize=True)
    return path


def pictures(pack: Path, out: Path, *, size=(960, 540), view: str = "main", bench_size=(320, 180),
             frames: int = 2) -> list[Path]:
    """The README's pictures: ``demo_<view>.jpg``, ``demo_debug4.png``, ``bench_passes.png``,
    ``bench_lod.png``, ``soft_error.png``."""
    from runtime import bench
    from runtime.gl.context import create_context
    from runtime.pack import open_pack
    from runtime.renderer import Renderer
    from runtime.scene import load_scene

    out.mkdir(parents=True, exist_ok=True)
    written = []
    ctx = create_context()
    try:
        with open_pack(pack) as opened:
            scene = load_scene(opened)
        renderer = Renderer(ctx, scene, size)
        try:
            renderer.render(renderer.camera(view))
            written.append(_frame_png(renderer, "ldr", out / f"demo_{view}.jpg"))
            written.append(_frame_png(renderer, "debug4", out / "demo_debug4.png"))
        finally:
            renderer.release()
    finally:
        ctx.release()
    result = bench.bench_render(pack, size=bench_size, view=view, frames=frames)
    json_path = out / "bench.json"
    json_path.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    written += bench_plots(result, json_path)
    written.append(soft_error(soft_error_table(), out / "soft_error.png"))
    return written


def main(argv: list[str] | None = None) -> int:
    from runtime.cli import parse_size

    parser = argparse.ArgumentParser(prog="python -m runtime.plots", description=__doc__.split("\n\n")[0])
    parser.add_argument("pack", type=Path)
    parser.add_argument("--out", type=Path, default=Path("docs/images"))
    parser.add_argument("--size", type=parse_size, default=(960, 540), help="the demo pictures")
    parser.add_argument("--bench-size", type=parse_size, default=(320, 180))
    parser.add_argument("--frames", type=int, default=2, help="measured bench frames per configuration")
    args = parser.parse_args(argv)
    for path in pictures(args.pack, args.out, size=args.size, bench_size=args.bench_size, frames=args.frames):
        print(f"{path}  ({path.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
