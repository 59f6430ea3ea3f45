"""Cost of the volume and wedge steps with shadow volumes clamped to the receivers (CC shadow volumes' clamping)
and extruded to infinity, on a pack, and whether the frames are the same.

One Renderer per method (every light of the pack drawn by it, optionally with ``--range`` metres set on every
light at a position); each round renders a frame with clamping off and one with it on (``ShadowPass.clamp``),
in alternating order, every step ctx.finish()-bracketed
(runtime/renderer.py PassTimer, wall clock); ``--range-box`` adds frames clamped with the range box too
(``clamp_to_range``; not for ``soft``). Reported per step: the median ms of each configuration and the
median of each round's own ratio clamped / infinite (the host's load changes between rounds cancel). After the
rounds it compares the last frames: the display image (RGBA8) and the HDR lit image bit for bit, and each
light's visibility (pixels that differ, and how many of them lie beyond the light's range, where it adds
nothing).

    python -m scripts.clamp_bench --pack assets_built/demo.pack
        [--methods volume,wedge,soft] [--rounds 5] [--size 640x360] [--range 2.5] [--range-box] [--view main]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
from pathlib import Path

import numpy as np

from runtime.gl.context import create_context
from runtime.pack import open_pack
from runtime.renderer import PassTimer, Renderer
from runtime.scene import load_scene
from tests.support import raytrace


def _set_clamp(renderer: Renderer, mode: str) -> None:
    for shadow in renderer.shadow_passes.values():
        shadow.clamp = mode != "off"
        if shadow.method != "soft":
            shadow.clamp_to_range = mode == "range"


def _frame(ctx, renderer: Renderer, camera) -> dict[str, float]:
    timer = PassTimer(ctx, "wall")
    ctx.finish()
    renderer.render(camera, timer)
    ctx.finish()
    return dict(timer.times)


def _images(renderer: Renderer, lights) -> dict[str, np.ndarray]:
    out = {"display": np.frombuffer(renderer.display_texture.read(), np.uint8).copy(),
           "hdr": renderer.aov("beauty").copy() if "beauty" in renderer.aov_names() else None}
    names = renderer.aov_names()
    for light in lights:
        out[f"visibility:{light.name}"] = renderer.aov(f"visibility:{light.name}").copy()
        hard = f"hard_visibility:{light.name}"
        out[hard] = renderer.aov(hard).copy() if hard in names else None
        shadow = renderer.shadow_passes[light.name]
        if out[hard] is None and hasattr(shadow, "read_coverage"):  # wedge: the centre's winding number
            out[hard] = (shadow.read_coverage()[..., 1] == 0.0).astype(np.float32)
    out["position"] = renderer.aov("position").copy() if "position" in renderer.aov_names() else None
    return out


def run(pack: Path, methods, rounds: int, size, light_range: float | None, view: str | None,
        range_box: bool) -> None:
    ctx = create_context()
    with open_pack(pack) as opened:
        scene = load_scene(opened)
    if light_range is not None:
        scene = dataclasses.replace(scene, lights=[l if l.is_directional else dataclasses.replace(l, range=light_range)
                                                   for l in scene.lights])
    modes = ["off", "on"] + (["range"] if range_box else [])
    print(f"{pack.name}: {size[0]}x{size[1]}, lights "
          + ", ".join(f"{l.name} ({l.type}, range {l.range:g})" for l in scene.lights) + f", {rounds} rounds")
    for method in methods:
        renderer = Renderer(ctx, scene, size, shadows={l.name: method for l in scene.lights}, bloom=0.0)
        try:
            camera = renderer.camera(view)
            times: dict[str, dict[str, list[float]]] = {m: {} for m in modes}
            images = {}
            for mode in modes:  # warm-up
                _set_clamp(renderer, mode)
                _frame(ctx, renderer, camera)
            for r in range(rounds):  # noqa: B007
                order = modes if r % 2 == 0 else modes[::-1]
                for mode in order:
                    _set_clamp(renderer, mode)
                    for step, ms in _frame(ctx, renderer, camera).items():
                        times[mode].setdefault(step, []).append(ms)
            for mode in modes:
                _set_clamp(renderer, mode)
                _frame(ctx, renderer, camera)
                images[mode] = _images(renderer, scene.lights)
            steps = [s for s in times["off"] if s.startswith("shadow:")] + ["frame"] if rounds else []
            for mode in modes:
                times[mode]["frame"] = [sum(v[i] for v in times[mode].values()) for i in range(rounds)]
            print(f"\n[{method}] step: " + " / ".join(f"{m} ms" for m in modes) + " ; ratio clamped / off "
                  "(median of the rounds' own)")
            for step in steps:
                base = times["off"][step]
                cells = [f"{statistics.median(times[m][step]):8.1f}" for m in modes]
                ratios = [f"{statistics.median([a / b for a, b in zip(times[m][step], base)]):.3f}" for m in modes[1:]]
                print(f"  {step:<34}" + " ".join(cells) + "   " + " ".join(ratios))
            off = images["off"]
            for mode in modes[1:]:
                on = images[mode]
                same = {k: bool(np.array_equal(on[k], off[k])) for k in ("display", "hdr") if off[k] is not None}
                display = np.abs(on["display"].astype(int) - off["display"].astype(int)).reshape(size[1], size[0], -1)
                notes = [f"display differs in {int((display > 0).any(-1).sum())} px by at most {int(display.max())} "
                         "levels"]
                for light in scene.lights:
                    key = f"visibility:{light.name}"
                    delta = np.abs(on[key] - off[key])
                    differ = delta > 0
                    beyond = 0
                    if off["position"] is not None and light.range > 0 and not light.is_directional:
                        d = np.linalg.norm(off["position"][..., :3] - np.asarray(light.position), axis=-1)
                        beyond = int((differ & (d >= light.range)).sum())
                    outline = ""
                    hard = off[f"hard_visibility:{light.name}"] if f"hard_visibility:{light.name}" in off else None
                    if hard is None and method == "volume":
                        hard = off[key]
                    if hard is not None:
                        edge = raytrace.boundary(hard > 0.5)
                        outline = "; within 1 / 3 / 8 px of the hard outline " + " / ".join(
                            str(int((differ & raytrace.dilate(edge, r - 1)).sum())) for r in (1, 3, 8))
                    notes.append(f"{key} differs {int(differ.sum())} px, max {float(delta.max()):.3g} "
                                 f"({beyond} beyond the range{outline})")
                print(f"  {mode} vs off: " + ", ".join(f"{k} identical {v}" for k, v in same.items()) + "; "
                      + "; ".join(notes))
        finally:
            renderer.release()
    ctx.release()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pack", type=Path, required=True)
    parser.add_argument("--methods", default="volume,wedge,soft")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--size", default="640x360")
    parser.add_argument("--range", type=float, default=None, help="set this range (metres) on every positional light")
    parser.add_argument("--range-box", action="store_true",
                        help="also time clamping with the range box's faces as planes (clamp_to_range)")
    parser.add_argument("--view", default=None)
    args = parser.parse_args()
    w, h = (int(x) for x in args.size.split("x"))
    run(args.pack, args.methods.split(","), args.rounds, (w, h), args.range, args.view, args.range_box)


if __name__ == "__main__":
    main()
