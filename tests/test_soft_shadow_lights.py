"""The ``soft`` method (penumbra wedges + screen-space gradient) with directional and spot lights, against
Monte-Carlo references with Embree (docs/soft-shadows.md, "soft with directional and spot lights").

Directional: scenes of tests/support/sv_scenes.SOFT_SCENES lit instead by a
sun whose rays travel from the scene's sphere lamp toward its casters (so the
shadows fall where the lamp's did), a disc of angular radius 2° or 5°; the
reference is tests/support/raytrace.py:disc_light_visibility (256 stratified
directions in the disc's cone, the volumes' bias, the receiver's horizon left
out), the figures those of tests/test_soft_shadow.py (raytrace.soft_errors in
raytrace.penumbra_region). Spot: a spot at the lamp's position with the lamp's
radius shadows as the sphere light does, inside its cone.

The bounds are the measured figures (llvmpipe, 240x135) plus 25 %, rounded up;
a change that moves them is a change of the method, to be measured and documented.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from runtime.gl.readback import read_texture
from runtime.scene import Light
from tests.support import raytrace
from tests.support import sv_scenes as S

SIZE = (240, 135)

#: label -> (SOFT_SCENES scene, angular radius in degrees of the sun)
DIRECTIONAL_SCENES = {
    "box_over_plane 5°": ("box_over_plane", 5.0),
    "two_overlapping 2°": ("two_overlapping", 2.0),
    "far_above 5°": ("far_above", 5.0),
    "knot 2°": ("knot", 2.0),
    "far_below 2°": ("far_below", 2.0),
}

#: Measured on llvmpipe at SIZE, plus 25 % rounded up: label -> (MAE in the penumbra, RMSE in the penumbra,
#: MAE over all covered pixels). Measured: see docs/soft-shadows.md.
BOUNDS = {
    "box_over_plane 5°": (0.040, 0.109, 0.0015),
    "two_overlapping 2°": (0.044, 0.103, 0.0014),
    "far_above 5°": (0.047, 0.070, 0.0019),
    "knot 2°": (0.044, 0.108, 0.0035),
    "far_below 2°": (0.043, 0.072, 0.0007),
}


def sun_for(scene, angular_radius: float) -> Light:
    """A directional light "lamp" (soft shadows) travelling from the scene's sphere lamp to the mean of its
    casters' vertex means, of ``angular_radius`` degrees."""
    lamp = scene.light("lamp")
    target = np.mean([np.asarray(c.positions, np.float64).mean(0) for c in scene.casters], axis=0)
    direction = tuple(float(x) for x in target - np.asarray(lamp.position, np.float64))
    return Light("lamp", type="directional", direction=direction, angular_radius=float(angular_radius),
                 shadow="soft").normalized()


def render(ctx, scene, method="soft"):
    """The G-buffer and the lamp's shadow pass (sv_scenes.render_shadows), with the soft pass's hard
    visibility and wedge counts; numpy copies."""
    out = S.render_shadows(ctx, scene, {"lamp": method}, size=SIZE)
    try:
        lamp = out["passes"]["lamp"]
        if method == "soft":
            out["hard"] = read_texture(lamp.textures["hard_visibility"])[..., 0]
            out["wedge_counts"] = lamp.read_counts()
        return out
    finally:
        out.pop("release")()
        out.pop("passes")


@pytest.fixture(scope="module")
def directional(ctx):
    """label -> the soft render of the sun, its reference and figures (computed once)."""
    results = {}
    for label, (name, angle) in DIRECTIONAL_SCENES.items():
        base = S.SOFT_SCENES[name]()
        sun = sun_for(base, angle)
        scene = dataclasses.replace(base, lights=[sun])
        out = render(ctx, scene)
        ref = raytrace.disc_light_visibility(out["position"], scene.casters, sun.direction,
                                             math.radians(sun.angular_radius), samples=256, eps=out["bias"],
                                             normal=out["normal"])
        covered = out["position"][..., 3] > 0.5
        region = raytrace.penumbra_region(ref, covered)
        results[label] = {"out": out, "ref": ref, "covered": covered, "scene": scene,
                          "soft": raytrace.soft_errors(out["visibility:lamp"], ref, covered, region),
                          "hard": raytrace.soft_errors(out["hard"], ref, covered, region)}
    return results


def test_directional_error_table(directional):
    lines = [f"{'scene':<20} {'pen MAE':>8} {'pen RMSE':>9} {'all MAE':>8} {'hard MAE':>9} {'pen px':>7}"]
    for label, r in directional.items():
        f, h = r["soft"], r["hard"]
        lines.append(f"{label:<20} {f['mae_penumbra']:>8.4f} {f['rmse_penumbra']:>9.4f} {f['mae_all']:>8.4f} "
                     f"{h['mae_penumbra']:>9.4f} {f['penumbra_pixels']:>7}")
    print("\n" + "\n".join(lines))
    for label, (mae, rmse, mae_all) in BOUNDS.items():
        f = directional[label]["soft"]
        assert f["penumbra_pixels"] > 300, (label, f)
        assert f["mae_penumbra"] <= mae, (label, f)
        assert f["rmse_penumbra"] <= rmse, (label, f)
        assert f["mae_all"] <= mae_all, (label, f)


@pytest.mark.parametrize("label", list(DIRECTIONAL_SCENES))
def test_directional_gradient_beats_the_hard_shadow(directional, label):
    """The penumbra is really soft: well under the error of the hard shadow of the disc's centre."""
    r = directional[label]
    assert r["soft"]["mae_penumbra"] < 0.6 * r["hard"]["mae_penumbra"], (label, r["soft"], r["hard"])


@pytest.mark.parametrize("label", ["box_over_plane 5°", "two_overlapping 2°", "far_above 5°", "far_below 2°"])
def test_directional_wedges_cover_the_penumbra_and_little_more(directional, label):
    """The wedges of a disc (planes tangent to the cone of half-angle theta) contain every pixel that the
    reference sees partly lit (0.02 < v < 0.98), and few of their pixels are fully lit or fully occluded in
    the reference (the conservative side planes square the shadow's corners; wedges that were too wide or
    too narrow for theta would fail one side)."""
    r = directional[label]
    ref, covered, counts = r["ref"], r["covered"], r["out"]["wedge_counts"]
    finite = covered & np.isfinite(ref)
    partial = finite & (ref > 0.02) & (ref < 0.98)
    wedge = finite & (counts != 0)
    missed = partial & ~wedge
    # a pixel the wedges miss by one pixel (rasterisation at the boundary) is not a miss
    far_missed = missed & ~raytrace.dilate(wedge, 1)
    full_lit = (wedge & (ref == 1.0)).sum() / wedge.sum()
    full_dark = (wedge & (ref == 0.0)).sum() / wedge.sum()
    print(f"\n[{label}] partial {partial.sum()} px, wedge {wedge.sum()} px, missed {missed.sum()} "
          f"(> 1 px off {far_missed.sum()}); wedge px fully lit {full_lit:.3f}, fully occluded {full_dark:.3f}")
    assert partial.sum() > 100
    assert far_missed.sum() == 0 and missed.sum() <= 0.01 * partial.sum()
    assert full_lit <= 0.12 and full_dark <= 0.03


@pytest.mark.parametrize("label", ["box_over_plane 5°", "two_overlapping 2°"])
def test_directional_umbra_is_dark_lit_is_lit_strength_one(directional, label):
    """Reference fully occluded -> soft < 0.1, fully lit -> > 0.9, except within 2 px of where the reference
    leaves 0 or 1; the mask's strength G is 1 wherever R > 0 (a directional light has no distance)."""
    r = directional[label]
    ref, covered, out = r["ref"], r["covered"], r["out"]
    vis, mask = out["visibility:lamp"], out["mask:lamp"]
    umbra, lit = covered & (ref == 0.0), covered & (ref == 1.0)
    dark_wrong = umbra & ~raytrace.dilate(covered & ~umbra, 2) & (vis >= 0.1)
    lit_wrong = lit & ~raytrace.dilate(covered & ~lit, 2) & (vis <= 0.9)
    assert umbra.sum() > 200 and lit.sum() > 1000
    assert dark_wrong.sum() <= 0.002 * umbra.sum() and lit_wrong.sum() <= 0.001 * lit.sum()
    shadowed = mask[..., 0] > 0
    assert set(np.unique(mask[..., 0]).tolist()) == {0.0, 0.5, 1.0}
    assert np.all(mask[..., 1][shadowed] == 1.0) and np.all(mask[..., 1][~shadowed] == 0.0)


def test_directional_penumbra_grows_with_the_angle(ctx, directional):
    """The same sun at 2° and 5° over the box: the penumbra (pixels the render leaves strictly between 0.02
    and 0.98) widens about as tan(theta) does, as the reference's does."""
    base = S.SOFT_SCENES["box_over_plane"]()
    wide = directional["box_over_plane 5°"]
    scene = dataclasses.replace(base, lights=[sun_for(base, 2.0)])
    narrow = render(ctx, scene)

    def soft_px(v, covered):
        return int((covered & (v > 0.02) & (v < 0.98)).sum())

    n_px, w_px = soft_px(narrow["visibility:lamp"], wide["covered"]), soft_px(wide["out"]["visibility:lamp"],
                                                                                 wide["covered"])
    ref_w = soft_px(wide["ref"], wide["covered"])
    print(f"\npenumbra px: 2° {n_px}, 5° {w_px} (reference at 5°: {ref_w})")
    ratio = math.tan(math.radians(5.0)) / math.tan(math.radians(2.0))
    assert 0.6 * ratio < w_px / n_px < 1.4 * ratio
    assert 0.7 * ref_w < w_px < 1.3 * ref_w


def test_directional_angle_zero_is_the_hard_shadow(ctx):
    base = S.SOFT_SCENES["box_over_plane"]()
    scene = dataclasses.replace(base, lights=[sun_for(base, 0.0)])
    soft, hard = render(ctx, scene), render(ctx, scene, "volume")
    np.testing.assert_array_equal(soft["visibility:lamp"], hard["visibility:lamp"])
    np.testing.assert_array_equal(soft["mask:lamp"], hard["mask:lamp"])
    assert not np.all(soft["visibility:lamp"] == 1.0)


def test_spot_shadows_as_its_sphere_inside_the_cone(ctx):
    """A spot of the lamp's radius at its position, aimed at the box: the same visibility as the sphere light
    (bit for bit), within the sphere's bound against the sphere's Monte-Carlo reference on the pixels inside
    its outer cone; of radius 0, the hard shadow."""
    scene = S.SOFT_SCENES["box_over_plane"]()
    lamp = scene.light("lamp")
    target = np.asarray(scene.casters[0].positions, np.float64).mean(0)
    spot = Light("lamp", type="spot", position=lamp.position, radius=lamp.radius, shadow="soft",
                 direction=tuple(float(x) for x in target - np.asarray(lamp.position)), inner_cone=35.0,
                 outer_cone=45.0).normalized()
    sphere_out = render(ctx, scene)
    spot_out = render(ctx, dataclasses.replace(scene, lights=[spot]))
    np.testing.assert_array_equal(spot_out["visibility:lamp"], sphere_out["visibility:lamp"])
    ref = raytrace.area_light_visibility(spot_out["position"], scene.casters, lamp.position, lamp.radius,
                                         eps=spot_out["bias"], normal=spot_out["normal"])
    inside = raytrace.inside_outer_cone(spot_out["position"], spot)
    figures = raytrace.soft_errors(spot_out["visibility:lamp"], ref, inside)
    print(f"\nspot inside its cone: {figures}")
    assert figures["penumbra_pixels"] > 300
    assert figures["mae_penumbra"] <= 0.031  # tests/test_soft_shadow.py BOUNDS["box_over_plane"]["soft"]
    hard_spot = dataclasses.replace(spot, radius=0.0)
    soft0 = render(ctx, dataclasses.replace(scene, lights=[hard_spot]))
    hard0 = render(ctx, dataclasses.replace(scene, lights=[hard_spot]), "volume")
    np.testing.assert_array_equal(soft0["visibility:lamp"], hard0["visibility:lamp"])
