"""The ``wedge`` method (runtime/passes/shadows/wedge.py) with directional and spot lights.

Directional: scenes of ``tests.support.sv_scenes.SOFT_SCENES`` lit by a disc of ``angular_radius`` 2 or 5
degrees travelling along the ray from the scene's lamp to the origin, 256x144, against the Monte-Carlo
visibility of the disc (tests/support/raytrace.py:disc_light_visibility, 256 stratified directions, the
receiver's horizon left out); penumbra MAE as in tests/test_wedge_shadow.py. The sun (0.27 degrees) is
checked against the hard reference (Embree rays along the direction): soft values only on the shadow
boundary. Spot: shadowed exactly as the sphere light of the same position and radius (which
tests/test_wedge_shadow.py holds against Monte Carlo). Bounds: the measured figures (llvmpipe) plus a
margin; docs/soft-shadows.md has the table.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from runtime.passes.shadows.pcss import PCSSPass
from runtime.passes.shadows.wedge import WedgeShadowPass
from runtime.scene import Light, View
from tests.support import raytrace
from tests.support import sv_scenes as S
from tests.test_soft_shadow import _render

SIZE = (256, 144)
SUN = 0.27  # degrees
#: (scene of SOFT_SCENES, angular radius in degrees) -> largest penumbra MAE. Measured 0.0018, 0.0034, 0.0045,
#: 0.0096 (the knot: terminator lines on the tube, where the receiver's horizon cuts the disc), plus ~60 %.
CASES = {("box_over_plane", 2.0): 0.003, ("two_overlapping", 5.0): 0.0055, ("far_above", 5.0): 0.007,
         ("knot", 2.0): 0.015}
#: the penumbra MAE bar of the sphere light (tests/test_wedge_shadow.py: TARGET_PENUMBRA_MAE)
SPHERE_TARGET = 0.04


def directional_scene(name: str, angular_radius: float, shadow: str = "wedge"):
    """SOFT_SCENES[name] with its lamp replaced by a directional "lamp" travelling from the lamp's position
    toward the origin, a disc of ``angular_radius`` degrees; returns (scene, unit direction)."""
    scene = S.SOFT_SCENES[name]()
    direction = -np.asarray(scene.lights[0].position, np.float64)
    direction /= np.linalg.norm(direction)
    light = Light("lamp", type="directional", direction=tuple(direction), angular_radius=angular_radius,
                  shadow=shadow)
    return dataclasses.replace(scene, lights=[light]), direction


def disc_reference(scene, direction, angular_radius, out):
    return raytrace.disc_light_visibility(out["position"], scene.casters, direction, math.radians(angular_radius),
                                          samples=256, eps=out["bias"], normal=out["normal"])


@pytest.fixture(scope="module")
def measured(ctx):
    results = {}
    for name, angle in CASES:
        scene, direction = directional_scene(name, angle)
        wedge = _render(ctx, scene, {"lamp": "wedge"}, size=SIZE)
        hard = _render(ctx, scene, {"lamp": "volume"}, size=SIZE)
        ref = disc_reference(scene, direction, angle, wedge)
        covered = wedge["position"][..., 3] > 0.5
        region = raytrace.penumbra_region(ref, covered)
        results[(name, angle)] = {
            "scene": scene, "ref": ref, "covered": covered, "region": region, "wedge": wedge,
            "figures": {m: raytrace.soft_errors(o["visibility:lamp"], ref, covered, region)
                        for m, o in (("wedge", wedge), ("hard", hard))}}
    return results


def test_directional_penumbra_mae(measured):
    """Penumbra MAE against the disc's Monte Carlo: within the measured bound, far under the sphere light's
    target, and a small fraction of the hard shadow's error (the penumbrae are several pixels wide)."""
    lines = []
    for (name, angle), result in measured.items():
        w, h = result["figures"]["wedge"], result["figures"]["hard"]
        lines.append(f"{name:<16} {angle:3.1f} deg  wedge {w['mae_penumbra']:.4f} / {w['rmse_penumbra']:.4f} / "
                     f"{w['mae_all']:.5f}   hard {h['mae_penumbra']:.4f}   penumbra {w['penumbra_pixels']} px")
    print("\n" + "\n".join(lines))
    for key, bound in CASES.items():
        w, h = measured[key]["figures"]["wedge"], measured[key]["figures"]["hard"]
        assert w["penumbra_pixels"] > 500, key
        assert w["mae_penumbra"] <= bound, (key, w)
        assert w["mae_penumbra"] < SPHERE_TARGET, (key, w)
        assert w["mae_penumbra"] < 0.2 * h["mae_penumbra"], (key, w, h)
        assert w["mae_all"] < h["mae_all"], (key, w, h)


def test_directional_umbra_dark_and_lit_lit(measured):
    """Reference fully occluded -> wedge < 0.1; fully lit -> > 0.9; except within 2 px of where it leaves 0 or 1."""
    for key, result in measured.items():
        ref, covered, vis = result["ref"], result["covered"], result["wedge"]["visibility:lamp"]
        umbra, lit = covered & (ref == 0.0), covered & (ref == 1.0)
        dark_wrong = umbra & ~raytrace.dilate(covered & ~umbra, 2) & (vis >= 0.1)
        lit_wrong = lit & ~raytrace.dilate(covered & ~lit, 2) & (vis <= 0.9)
        assert umbra.sum() > 100 and lit.sum() > 10000, key
        # measured: 0 everywhere but the knot (1 of 1627 umbra pixels)
        assert dark_wrong.sum() <= 0.003 * umbra.sum(), (key, int(dark_wrong.sum()))
        assert lit_wrong.sum() == 0, (key, int(lit_wrong.sum()))


def test_directional_mask_strength_is_one(measured):
    """A light at infinity: shadow strength 1 wherever the mask shadows (no distance), R = 1 - visibility."""
    out = measured[("box_over_plane", 2.0)]["wedge"]
    mask, vis = out["mask:lamp"], out["visibility:lamp"]
    np.testing.assert_allclose(mask[..., 0], 1.0 - vis, atol=1e-3)
    shadowed = mask[..., 0] > 0.01
    assert shadowed.sum() > 500 and np.allclose(mask[..., 1][shadowed], 1.0, atol=1e-3)


@pytest.mark.parametrize("name", ["two_overlapping", "knot"])
def test_sun_is_hard_away_from_the_boundary(ctx, name):
    """The sun (0.27 degrees): penumbrae under a pixel wide at this size. Against the hard reference
    (Embree rays along the direction): no mismatch more than 1 px from its boundary, and away from it
    (2 px) the visibility is the hard one to within 0.05 (measured 0.026, 0.034: the penumbra's tail);
    angular radius 0 is the volume pass exactly."""
    scene, direction = directional_scene(name, SUN)
    out = _render(ctx, scene, {"lamp": "wedge"}, size=SIZE)
    covered = out["position"][..., 3] > 0.5
    light = scene.lights[0]
    ref = raytrace.visibility(out["position"], scene.casters, light.homogeneous(), eps=out["bias"])
    figures = raytrace.compare_hard(out["visibility:lamp"], ref, covered)
    away = covered & ~raytrace.dilate(raytrace.boundary(ref > 0.5, covered), 1)
    err = np.abs(out["visibility:lamp"] - ref)[away]
    soft = covered & (out["visibility:lamp"] > 0.02) & (out["visibility:lamp"] < 0.98)
    print(f"\n[{name} sun] mismatches {figures['mismatches']} far {figures['mismatches_far_from_boundary']}; "
          f"away from the boundary max |error| {err.max():.4f}; soft pixels {soft.sum()}")
    assert ((ref < 0.5) & covered).sum() > 500
    assert figures["mismatches_far_from_boundary"] == 0
    assert err.max() < 0.05
    assert soft.sum() > 30  # the sun is not a point: the wedges do soften the boundary pixels
    zero = dataclasses.replace(scene, lights=[dataclasses.replace(light, angular_radius=0.0)])
    np.testing.assert_array_equal(_render(ctx, zero, {"lamp": "wedge"}, size=SIZE)["visibility:lamp"],
                                  _render(ctx, zero, {"lamp": "volume"}, size=SIZE)["visibility:lamp"])


def test_eye_inside_a_directional_wedge(ctx):
    """The camera on the shadow boundary of the box's bottom edge, 0.5 m below it, inside that edge's
    wedge: the second wedge draw (exits behind the point) must run. Measured 0.0057 penumbra MAE
    (0.097 when the second draw is skipped)."""
    scene, direction = directional_scene("box_over_plane", 5.0)
    eye = np.array([0.0, 0.9, -0.5]) + 0.5 * direction
    scene.views = [View("main", tuple(eye), tuple(eye + (0.3, -1.0, 0.2)), fov=70.0, near=0.01)]
    out = S.render_shadows(ctx, scene, {"lamp": "wedge"}, size=SIZE)
    try:
        inside = out["passes"]["lamp"].inside_casters
    finally:
        out.pop("release")()
    ref = disc_reference(scene, direction, 5.0, out)
    f = raytrace.soft_errors(out["visibility:lamp"], ref, out["position"][..., 3] > 0.5)
    print(f"\n[eye inside] penumbra MAE {f['mae_penumbra']:.4f}, {f['penumbra_pixels']} px")
    assert inside == 1
    assert f["penumbra_pixels"] > 3000 and f["mae_penumbra"] < 0.01


@pytest.mark.parametrize("name", ["box_over_plane", "knot"])
def test_spot_is_shadowed_as_its_sphere(ctx, name):
    """A spot of radius r is, for the shadow, the sphere light of radius r at its position (the cone is the
    lighting pass's): the same visibility bit for bit; radius 0 is the volume pass's hard shadow
    (box_over_plane)."""
    scene = S.SOFT_SCENES[name]()
    sphere = scene.lights[0]
    spot = Light("lamp", type="spot", position=sphere.position, radius=sphere.radius, shadow="wedge",
                 direction=tuple(-np.asarray(sphere.position)), inner_cone=20.0, outer_cone=40.0).normalized()
    as_spot = dataclasses.replace(scene, lights=[spot])
    a = _render(ctx, scene, {"lamp": "wedge"}, size=SIZE)["visibility:lamp"]
    b = _render(ctx, as_spot, {"lamp": "wedge"}, size=SIZE)["visibility:lamp"]
    assert ((a > 0.02) & (a < 0.98)).sum() > 500
    np.testing.assert_array_equal(a, b)
    if name != "box_over_plane":  # the knot: 1 pixel of 36864 differs between float and stencil counts
        return
    point = dataclasses.replace(scene, lights=[dataclasses.replace(spot, radius=0.0)])
    np.testing.assert_array_equal(_render(ctx, point, {"lamp": "wedge"}, size=SIZE)["visibility:lamp"],
                                  _render(ctx, point, {"lamp": "volume"}, size=SIZE)["visibility:lamp"])


def test_light_types():
    assert {"point", "sphere", "spot", "directional"} <= set(WedgeShadowPass.light_types)


# --- Against PCSS: the bar of issue 19, "wedge ahead of pcss on penumbra MAE" --------------------------------------
# Runs wherever PCSSPass takes directional lights (the `pcss` directional path is another branch's work, now on
# main; skipped on this branch's base). Measured on a trial merge with it: wedge / pcss penumbra MAE 0.0018 / 0.0088, 0.0034 / 0.0206,
# 0.0045 / 0.0166, 0.0096 / 0.0440 (CASES in order).


@pytest.mark.skipif("directional" not in PCSSPass.light_types,
                    reason="PCSSPass refuses directional lights (not in PCSSPass.light_types) on this branch")
def test_wedge_ahead_of_pcss_for_directional_lights(ctx, measured):
    lines = []
    for key, result in measured.items():
        pcss = _render(ctx, result["scene"], {"lamp": "pcss"}, size=SIZE)
        p = raytrace.soft_errors(pcss["visibility:lamp"], result["ref"], result["covered"], result["region"])
        w = result["figures"]["wedge"]
        lines.append(f"{key[0]:<16} {key[1]:3.1f} deg  wedge {w['mae_penumbra']:.4f}  pcss {p['mae_penumbra']:.4f}")
        assert w["mae_penumbra"] < 0.7 * p["mae_penumbra"], (key, w, p)
        assert w["mae_all"] < p["mae_all"], (key, w, p)
    print("\n" + "\n".join(lines))

