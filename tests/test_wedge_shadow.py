"""The ``wedge`` method (physically based soft shadow volumes, runtime/passes/shadows/wedge.py) against
Monte-Carlo area-light visibility (tests/support/raytrace.py, 256 stratified samples), beside PCSS.

Scenes: every generated scene of ``tests.support.sv_scenes.SOFT_SCENES`` (overlapping casters at different
heights, a detailed knot, a large light close to a caster, a receiver far below) and the demo's lamp in its
views ``main`` and ``sculpture``, 240x135. Targets (docs/soft-shadows.md): penumbra MAE <= 0.04 everywhere,
ahead of PCSS everywhere, umbra dark and lit areas lit. The bounds are the measured figures plus a margin.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from runtime.pack import open_pack
from runtime.passes.shadows.wedge import WedgeShadowPass, sample_points
from runtime.scene import load_scene
from tests.support import raytrace
from tests.support import sv_scenes as S
from tests.test_soft_shadow import _reference, _render
from tests.support.leaks import live_gl_objects

DEMO_VIEWS = ("main", "sculpture")
TARGET_PENUMBRA_MAE = 0.04


@pytest.fixture(scope="module")
def cases(demo_pack):
    with open_pack(demo_pack) as pack:
        demo = load_scene(pack)
    demo = dataclasses.replace(demo, lights=[demo.light("lamp")])
    return {**{name: (build(), None) for name, build in S.SOFT_SCENES.items()},
            **{f"demo {view}": (demo, view) for view in DEMO_VIEWS}}


@pytest.fixture(scope="module")
def measured(ctx, cases):
    results = {}
    for label, (scene, view) in cases.items():
        wedge = _render(ctx, scene, {"lamp": "wedge"}, view)
        pcss = _render(ctx, scene, {"lamp": "pcss"}, view)
        ref = _reference(scene, wedge)
        covered = wedge["position"][..., 3] > 0.5
        region = raytrace.penumbra_region(ref, covered)
        results[label] = {"ref": ref, "covered": covered, "wedge": wedge, "scene": scene, "view": view,
                          "figures": {m: raytrace.soft_errors(o["visibility:lamp"], ref, covered, region)
                                      for m, o in (("wedge", wedge), ("pcss", pcss))}}
    return results


def test_wedge_targets_on_every_scene(measured):
    lines = []
    for label, result in measured.items():
        w, p = result["figures"]["wedge"], result["figures"]["pcss"]
        lines.append(f"{label:<18} wedge {w['mae_penumbra']:.4f} / {w['rmse_penumbra']:.4f} / {w['mae_all']:.4f}"
                     f"   pcss {p['mae_penumbra']:.4f} / {p['rmse_penumbra']:.4f} / {p['mae_all']:.4f}")
    print("\n" + "\n".join(lines))
    for label, result in measured.items():
        w, p = result["figures"]["wedge"], result["figures"]["pcss"]
        assert w["penumbra_pixels"] > 300, label
        # measured 0.005-0.021 (the large light close to the box); the target leaves 2x margin
        assert w["mae_penumbra"] <= TARGET_PENUMBRA_MAE, (label, w)
        assert w["mae_penumbra"] < 0.7 * p["mae_penumbra"], (label, w, p)
        assert w["mae_all"] < p["mae_all"], (label, w, p)


@pytest.mark.parametrize("label", ["box_over_plane", "two_overlapping", "far_above", "large_light", "knot",
                                   "far_below", "demo main"])
def test_wedge_umbra_is_dark_and_lit_is_lit(measured, label):
    """Reference fully occluded -> wedge < 0.1; fully lit -> > 0.9; except within 2 px of where it leaves 0 or 1."""
    result = measured[label]
    ref, covered, vis = result["ref"], result["covered"], result["wedge"]["visibility:lamp"]
    umbra, lit = covered & (ref == 0.0), covered & (ref == 1.0)
    dark_wrong = umbra & ~raytrace.dilate(covered & ~umbra, 2) & (vis >= 0.1)
    lit_wrong = lit & ~raytrace.dilate(covered & ~lit, 2) & (vis <= 0.9)
    print(f"\n[{label}] umbra {umbra.sum()} px, wrong {dark_wrong.sum()}; lit {lit.sum()} px, wrong {lit_wrong.sum()}")
    assert umbra.sum() > 100 and lit.sum() > 1000
    # the knot: 9 of 1851 umbra pixels (0.5 %), on the tube itself where the silhouettes of the centre miss edges
    assert dark_wrong.sum() <= 0.006 * umbra.sum() + 2
    assert lit_wrong.sum() <= 0.001 * lit.sum() + 2


#: scenes whose silhouettes overlap on the light -> the largest allowed ratio corrected / plain sum of the penumbra
#: MAE. Measured (issue 11's demo): knot 0.0115 / 0.0357 = 0.32, demo main 0.0088 / 0.0149 = 0.59, demo
#: sculpture 0.0143 / 0.0652 = 0.22.
OVERLAP_RATIO = {"knot": 0.45, "demo main": 0.75, "demo sculpture": 0.35}
#: one convex caster each: no two silhouettes overlap, the correction changes nothing (large_light_close, the
#: light 0.3 m above the box, differs in one pixel of 32400 and has the same MAE)
SINGLE_CONVEX = ("box_over_plane", "thin_pole", "far_above", "large_light", "far_below")


def test_overlap_correction_beats_the_plain_sum(ctx, measured):
    """The paper's plain sum of the edges' coverages (samples = 0) over-darkens where silhouettes of
    different parts overlap; the per-sample union correction is never worse, clearly better where silhouettes
    overlap, and exact (no change) where none do."""
    for label, result in measured.items():
        plain = _render(ctx, result["scene"], {"lamp": "wedge"}, result["view"], wedge={"samples": 0})
        f = raytrace.soft_errors(plain["visibility:lamp"], result["ref"], result["covered"])
        corrected = result["figures"]["wedge"]["mae_penumbra"]
        print(f"\n[{label}] plain sum {f['mae_penumbra']:.4f}, corrected {corrected:.4f}")
        assert corrected <= f["mae_penumbra"] + 1e-4, label
        if label in OVERLAP_RATIO:
            assert corrected < OVERLAP_RATIO[label] * f["mae_penumbra"], label
        if label in SINGLE_CONVEX:
            np.testing.assert_allclose(plain["visibility:lamp"], result["wedge"]["visibility:lamp"], atol=1e-6)


def test_hard_part_is_the_volume_pass(ctx, measured):
    """The winding number of the centre, counted in float, is nonzero exactly where the stencil volumes shadow."""
    for label in ("two_overlapping", "demo sculpture"):
        result = measured[label]
        volume = _render(ctx, result["scene"], {"lamp": "volume"}, result["view"])
        wc = result["wedge"]["coverage"][..., 1]
        covered = result["covered"]
        np.testing.assert_array_equal((np.round(wc) != 0) & covered, (volume["visibility:lamp"] < 0.5) & covered)


def test_mask_and_radius_zero(ctx, measured):
    result = measured["box_over_plane"]
    mask, vis = result["wedge"]["mask:lamp"], result["wedge"]["visibility:lamp"]
    np.testing.assert_allclose(mask[..., 0], 1.0 - vis, atol=1e-3)
    assert np.all(mask[..., 1][mask[..., 0] == 0] == 0) and np.all(mask[..., 1][mask[..., 0] > 0.01] > 0)
    scene = S.SOFT_SCENES["box_over_plane"]()
    scene.lights = [dataclasses.replace(scene.lights[0], radius=0.0)]
    wedge = _render(ctx, scene, {"lamp": "wedge"})
    hard = _render(ctx, scene, {"lamp": "volume"})
    np.testing.assert_array_equal(wedge["visibility:lamp"], hard["visibility:lamp"])


def test_samples_and_choices():
    points = sample_points(36)
    assert points.shape == (36, 2) and np.all(np.hypot(*points.T) < 1.0)
    assert WedgeShadowPass.__init__.__kwdefaults__["samples"] == 36
    with pytest.raises(ValueError, match="samples"):
        WedgeShadowPass(None, None, {}, None, samples=5)


def test_wedge_sub_steps_and_release(ctx):
    before = live_gl_objects()
    scene = S.SOFT_SCENES["box_over_plane"]()
    out = S.render_shadows(ctx, scene, {"lamp": "wedge"}, size=(64, 36))
    try:
        lamp = out["passes"]["lamp"]
        assert [label for label, _ in lamp.steps(out["camera"])] == [
            f"shadow:lamp:wedge:{s}" for s in ("volume", "wedges", "resolve")]
    finally:
        out["release"]()
    assert live_gl_objects() == before
