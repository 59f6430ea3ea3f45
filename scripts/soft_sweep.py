"""The measurements behind the soft-shadow defaults (docs/soft-shadows.md): ``python -m scripts.soft_sweep``.

Not a test (a few minutes on llvmpipe): renders the generated scenes of
``tests.support.sv_scenes.SOFT_SCENES`` and the demo's lamp (views main, sculpture;
needs ``assets_built/demo.pack`` or ``--pack``) at the test size, and prints
the penumbra MAE against the Monte-Carlo reference of tests/test_soft_shadow.py
for each setting of the gradient, one at a time from the defaults, plus how
well the independent wedges classify pixels (wedge pixels the reference sees
fully occluded or fully lit, reference penumbra pixels outside every wedge).
``--table`` prints instead the table of docs/soft-shadows.md: ``soft``, ``wedge``, ``pcss`` and the blurred
hard shadow (its best sigma, chosen with the reference) on every scene, penumbra and all-pixel MAE / RMSE.
``--pictures FOLDER`` writes the before / after / Monte-Carlo pictures of docs/soft-shadows.md instead
(``soft-demo-main.png``, ``soft_demo_main_before_after.png``, ``soft_knot_before_after.png``).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from runtime.gl.context import create_context
from runtime.pack import open_pack
from runtime.scene import load_scene
from tests.support import raytrace
from tests.support import sv_scenes as S
from tests.test_soft_shadow import _reference, _render

SETTINGS = [
    ("defaults", {}),
    ("before the fixes", {"center_mode": "shadow", "fallback_disk": "screen", "fallback_taps": 16,
                          "fallback_rotate": True, "pair_limit": 0.0}),
    ("pair_limit 0 (no limit)", {"pair_limit": 0.0}),
    ("pair_limit 1.0", {"pair_limit": 1.0}),
    ("pair_limit 1.5", {"pair_limit": 1.5}),
    ("pair_limit 2.0", {"pair_limit": 2.0}),
    ("center_mode shadow", {"center_mode": "shadow"}),
    ("fallback_disk screen (16, turned)", {"fallback_disk": "screen", "fallback_taps": 16, "fallback_rotate": True}),
    ("fallback_disk light", {"fallback_disk": "light"}),
    ("fallback_disk light, shadow", {"fallback_disk": "light", "center_mode": "shadow", "fallback_taps": 32}),
    ("fallback_taps 16", {"fallback_taps": 16}),
    ("fallback_taps 32", {"fallback_taps": 32}),
    ("fallback_rotate", {"fallback_rotate": True}),
    ("profile sin (original)", {"profile": "sin"}),
    ("profile sin_half", {"profile": "sin_half"}),
    ("profile linear", {"profile": "linear"}),
    ("center_mode object (original)", {"center_mode": "object"}),
    ("fallback none (original)", {"fallback": "none"}),
    ("fallback hard_disk_everywhere", {"fallback": "hard_disk_everywhere"}),
    ("alpha 30", {"alpha_deg": 30.0}),
    ("alpha 60", {"alpha_deg": 60.0}),
    ("alpha 90", {"alpha_deg": 90.0}),
    ("search_scale 0.35", {"search_scale": 0.35}),
    ("search_scale 0.75", {"search_scale": 0.75}),
    ("search_scale 1.0", {"search_scale": 1.0}),
    ("search_scale 1.5", {"search_scale": 1.5}),
]
COMPILED = [  # (N, L, B): directions per group, linear steps, bisection steps
    (2, 2, 2), (2, 4, 3), (3, 2, 4), (3, 4, 3), (4, 3, 3), (4, 4, 4), (6, 6, 4),
]


def cases(pack: Path | None):
    out = [(name, build(), None) for name, build in S.SOFT_SCENES.items()]
    if pack is not None and pack.exists():
        with open_pack(pack) as p:
            demo = load_scene(p)
        demo = dataclasses.replace(demo, lights=[demo.light("lamp")])
        out += [(f"demo {view}", demo, view) for view in ("main", "sculpture")]
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pack", type=Path, default=Path("assets_built/demo.pack"))
    parser.add_argument("--table", action="store_true", help="the methods' table against Monte Carlo only")
    parser.add_argument("--pictures", type=Path, metavar="FOLDER", help="write the before / after pictures only")
    args = parser.parse_args(argv)
    ctx = create_context()
    if args.pictures is not None:
        pictures(ctx, args.pack, args.pictures)
        ctx.release()
        return 0
    scenes = cases(args.pack)
    if args.table:
        table(ctx, scenes)
        ctx.release()
        return 0
    refs, rows = {}, []
    print(f"{'wedges':<18} {'wedge px':>8} {'ref umbra':>10} {'ref lit':>8} {'pen missed':>10}")
    for name, scene, view in scenes:
        out = _render(ctx, scene, {"lamp": "soft"}, view)
        refs[name] = ref = _reference(scene, out)
        covered = out["position"][..., 3] > 0.5
        wedge = (out["mask:lamp"][..., 0] == 0.5) & covered & np.isfinite(ref)
        pen = covered & np.isfinite(ref) & (ref > 0.02) & (ref < 0.98)
        print(f"{name:<18} {wedge.sum():>8} {(wedge & (ref == 0)).mean() / max(wedge.mean(), 1e-9):>10.1%} "
              f"{(wedge & (ref == 1)).mean() / max(wedge.mean(), 1e-9):>8.1%} "
              f"{(pen & ~wedge).sum() / max(pen.sum(), 1):>10.1%}")

    def figure(name, scene, view, **options):
        out = _render(ctx, scene, {"lamp": "soft"}, view, **options)
        return raytrace.soft_errors(out["visibility:lamp"], refs[name], out["position"][..., 3] > 0.5)["mae_penumbra"]

    header = f"{'setting':<32}" + "".join(f"{name[:14]:>15}" for name, _, _ in scenes) + f"{'mean':>9}"
    print("\npenumbra MAE\n" + header)
    for label, options in SETTINGS:
        values = [figure(name, scene, view, **options) for name, scene, view in scenes]
        rows.append((label, values))
        print(f"{label:<32}" + "".join(f"{v:>15.4f}" for v in values) + f"{np.mean(values):>9.4f}")
    from runtime.passes.shadows.soft import SoftShadowPass, texture_reads_per_fragment

    print("\ncompiled (N, L, B), reads = worst case per penumbra fragment\n" + header)
    for n, l, b in COMPILED:
        values = []
        for name, scene, view in scenes:
            original = SoftShadowPass.__init__.__kwdefaults__.copy()
            SoftShadowPass.__init__.__kwdefaults__.update(directions=n, linear_steps=l, binary_steps=b)
            try:
                values.append(figure(name, scene, view))
            finally:
                SoftShadowPass.__init__.__kwdefaults__.update(original)
        reads = texture_reads_per_fragment(n, l, b, "hard_disk")
        print(f"{f'N={n} L={l} B={b} ({reads} reads)':<32}" + "".join(f"{v:>15.4f}" for v in values)
              + f"{np.mean(values):>9.4f}")
    ctx.release()
    return 0


def table(ctx, scenes) -> None:
    """soft, wedge, pcss, blur (best sigma): penumbra MAE / RMSE and all-pixel MAE / RMSE per scene."""
    from tests.test_soft_shadow import _measure

    print(f"{'scene':<18} {'method':<6} {'pen MAE':>8} {'pen RMSE':>9} {'all MAE':>8} {'all RMSE':>9}  note")
    for name, scene, view in scenes:
        result = _measure(ctx, scene, view)
        wedge = _render(ctx, scene, {"lamp": "wedge"}, view)
        figures = dict(result["figures"])
        figures["wedge"] = raytrace.soft_errors(wedge["visibility:lamp"], result["ref"], result["covered"],
                                                result["region"])
        for method in ("soft", "wedge", "pcss", "blur"):
            f = figures[method]
            note = f"sigma {f['sigma']} px" if method == "blur" else ""
            print(f"{name:<18} {method:<6} {f['mae_penumbra']:>8.4f} {f['rmse_penumbra']:>9.4f} "
                  f"{f['mae_all']:>8.4f} {f['rmse_all']:>9.4f}  {note}", flush=True)


def pictures(ctx, pack: Path, folder: Path) -> None:
    """The lamp's visibility, ``soft`` with the settings before the fixes (tests/test_soft_shadow.py
    BEFORE_SETTINGS), with the defaults, and the 256-sample Monte-Carlo reference, side by side (4 px apart),
    rendered at twice the size written: the demo's main view 640x360, the knot 480x270."""
    from PIL import Image

    from tests.test_soft_shadow import BEFORE_SETTINGS

    def half(v):
        v = np.nan_to_num(np.asarray(v, np.float64), nan=1.0)
        v = 0.25 * (v[0::2, 0::2] + v[1::2, 0::2] + v[0::2, 1::2] + v[1::2, 1::2])
        return np.round(255 * np.clip(v, 0, 1)).astype(np.uint8)

    folder.mkdir(parents=True, exist_ok=True)
    demo = [case for case in cases(pack) if case[0] == "demo main"]
    if not demo:
        raise SystemExit(f"no demo pack at {pack}")
    jobs = [("soft_demo_main_before_after.png", demo[0][1], "main", (640, 360)),
            ("soft_knot_before_after.png", S.SOFT_SCENES["knot"](), None, (480, 270))]
    for name, scene, view, size in jobs:
        before = _render(ctx, scene, {"lamp": "soft"}, view, size=size, **BEFORE_SETTINGS)
        after = _render(ctx, scene, {"lamp": "soft"}, view, size=size)
        ref = _reference(scene, after)
        panels = [half(before["visibility:lamp"]), half(after["visibility:lamp"]), half(ref)]
        h, w = panels[0].shape
        image = np.full((h, 3 * w + 8), 255, np.uint8)
        for i, panel in enumerate(panels):
            image[:, i * (w + 4):i * (w + 4) + w] = panel
        Image.fromarray(image, "L").save(folder / name, optimize=True)
        print(folder / name)
        if view == "main":
            Image.fromarray(panels[0], "L").save(folder / "soft-demo-main.png", optimize=True)
            print(folder / "soft-demo-main.png")
            covered = after["position"][..., 3] > 0.5
            pen = (after["mask:lamp"][..., 0] == 0.5) & covered
            reads = after["gradient"][..., 3]
            print(f"demo main {size[0]}x{size[1]}: penumbra pixels {pen.mean():.1%} of the frame, texture reads "
                  f"{reads[pen].mean():.1f} per penumbra pixel, {reads.mean():.1f} per pixel, "
                  f"fallback on {(after['gradient'][..., 1] < 0)[pen].mean():.0%} of the penumbra pixels")


if __name__ == "__main__":
    raise SystemExit(main())
