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
                          "fallback_rotate": True}),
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
    args = parser.parse_args(argv)
    ctx = create_context()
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


if __name__ == "__main__":
    raise SystemExit(main())
