"""``map`` and ``pcss`` for directional and spot lights against Embree and Monte Carlo.

The orthographic cascades of a directional light and a spot's perspective map
(runtime/passes/shadows/planar.py): hard masks against ray casts toward the
light (the bars of tests/test_shadow_map.py for point lights, plus a bound on
the mismatches away from boundaries), the cascade split lines (mismatches not
concentrated there), ``pcss`` against the Monte-Carlo disc
(``raytrace.disc_light_visibility``) and a spot's sphere
(``raytrace.area_light_visibility``), and the fitting geometry itself.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from runtime.camera import Camera, view_depth
from runtime.passes.shadows import planar
from runtime.scene import Light
from tests.support import raytrace
from tests.support import sv_scenes as S
from tests.test_shadow_map import SCENES, SIZE, _build

SUN_DIRECTION = (0.3, -1.0, 0.45)


def _render(ctx, scene, method="map", params=None, size=SIZE):
    out = S.render_shadows(ctx, scene, {scene.lights[0].name: method}, size=size,
                           params={method: params} if params else None)
    shadow = out["passes"][scene.lights[0].name]
    keep = dict(position=out["position"], normal=out["normal"], bias=out["bias"], camera=out["camera"],
                visibility=out[f"visibility:{scene.lights[0].name}"].astype(np.float32),
                mask=out[f"mask:{scene.lights[0].name}"], projection=shadow.projection, layout=shadow.layout,
                pass_=shadow)
    assert ctx.error == "GL_NO_ERROR"
    out["release"]()
    return keep


def _hard_figures(out, scene, light, covered):
    ref = raytrace.visibility(out["position"], scene.casters, light, eps=out["bias"])
    vis = out["visibility"]
    figures = raytrace.compare_hard(vis, ref, covered)
    umbra, lit = (ref < 0.5) & covered, (ref > 0.5) & covered
    figures["umbra_agree"] = float((vis[umbra] < 0.5).mean())
    figures["lit_agree"] = float((vis[lit] >= 0.5).mean())
    figures["shadowed"] = float(umbra.sum()) / max(int(covered.sum()), 1)
    return figures, ref


def _assert_hard_bars(f):
    """The point-light map's bars (tests/test_shadow_map.py), and few mismatches away from boundaries."""
    assert 0.01 < f["shadowed"] < 0.9, "the scene must show both lit and shadowed pixels"
    assert f["mismatch_fraction"] < 0.05
    assert f["umbra_agree"] > 0.9 and f["lit_agree"] > 0.9
    # measured 0 .. 41 of ~24 000 covered (grazing light on the coarse open dome: the bias decides)
    assert f["mismatches_far_from_boundary"] <= 0.005 * f["covered"]


@pytest.mark.parametrize("name", list(SCENES))
def test_directional_map_against_ray_tracing(ctx, name):
    scene = _build(name)
    light = Light("key", type="directional", direction=SUN_DIRECTION, shadow="map").normalized()
    scene.lights = [light]
    out = _render(ctx, scene)
    covered = out["position"][..., 3] > 0.5
    f, _ = _hard_figures(out, scene, light.homogeneous(), covered)
    layout = out["layout"]
    print(f"\n[{name} directional] cascades={layout.layers} splits={np.round(layout.splits, 2)} "
          f"texels={np.round(layout.texel * 1000, 2)} mm: mismatches={f['mismatches']} "
          f"({f['mismatch_fraction']:.3%}) far_from_boundary={f['mismatches_far_from_boundary']} "
          f"umbra_agree={f['umbra_agree']:.2%} lit_agree={f['lit_agree']:.2%}")
    assert out["projection"] == planar.ORTHOGRAPHIC
    _assert_hard_bars(f)
    # a directional light's shadow has full strength: G = 1 where R > 0, else 0; R = 1 - visibility
    r, g = out["mask"][..., 0], out["mask"][..., 1]
    assert np.allclose(r, 1.0 - out["visibility"], atol=1e-3)
    assert np.allclose(g[r > 0], 1.0, atol=1e-3) and np.all(g[r == 0] == 0.0)
    assert np.all(out["visibility"][~covered] == 1.0)


def _seam_scene():
    """A long row of posts and slabs on a 60 m ground, seen from low along the row: a view depth range
    of ~40 m that needs cascades; the sun throws their shadows across the split lines."""
    casters = {}
    for i, z in enumerate(np.arange(8.0, -30.0, -2.5)):
        casters[f"post{i}"] = S.split_box((0.3, 1.6, 0.3), (0.9 * (-1) ** i, 0.8, float(z)))
        casters[f"slab{i}"] = S.split_box((1.0, 0.1, 0.6), (-0.6 * (-1) ** i, 1.3, float(z) - 1.2))
    scene = S.build_scene(casters, (0.0, 5.0, 0.0), (0.0, 1.7, 11.0), (0.0, 0.2, -20.0),
                          ground_mesh=S.ground(size=60.0, divisions=24))
    scene.lights = [Light("sun", type="directional", direction=(0.7, -1.0, 0.25), shadow="map").normalized()]
    return scene


CASCADE_BLEND = 0.1  # the default


def test_cascade_split_lines_show_no_jump(ctx):
    """On the ground (the receiver the split lines cross): mismatches against Embree are not concentrated at
    the split lines, none away from boundaries there, and the visibility just before and after each split
    agrees with the reference alike."""
    scene = _seam_scene()
    light = scene.lights[0]
    out = _render(ctx, scene, params={"resolution": 512, "cascade_blend": CASCADE_BLEND})
    covered = out["position"][..., 3] > 0.5
    f, ref = _hard_figures(out, scene, light.homogeneous(), covered)
    layout = out["layout"]
    assert layout.layers >= 3, "the view's depth range must need cascades"
    depth = view_depth(out["position"], out["camera"])
    near = raytrace.boundary(ref > 0.5, covered)
    ground = covered & (np.abs(out["position"][..., 1]) < 1e-3)
    near &= ground
    wrong = ((out["visibility"] > 0.5) != (ref > 0.5)) & ground
    error = np.abs(out["visibility"] - ref)
    overall_rate = wrong.sum() / max(int(near.sum()), 1)
    zones = np.zeros_like(covered)
    lines = []
    for k, split in enumerate(layout.splits[1:-1]):
        before = ground & (depth >= 0.9 * split) & (depth < split)  # cascade k (and its blend band)
        after = ground & (depth >= split) & (depth < 1.05 * split)  # cascade k + 1 alone
        zones |= before | after
        lines.append((split, int(before.sum()), int(after.sum()), float(error[before].mean()) if before.any() else 0.0,
                      float(error[after].mean()) if after.any() else 0.0))
    zone_boundary = int((zones & near).sum())
    zone_rate = wrong[zones].sum() / max(zone_boundary, 1)
    print(f"\n[seams] cascades={layout.layers} splits={np.round(layout.splits, 2)} "
          f"bands={np.round(layout.split_band, 2)} mismatches={f['mismatches']} "
          f"far_from_boundary={f['mismatches_far_from_boundary']} per boundary px: overall {overall_rate:.3f}, "
          f"at the splits {zone_rate:.3f} ({zone_boundary} boundary px)")
    for split, nb, na, eb, ea in lines:
        print(f"  split {split:.2f} m: before {nb} px MAE {eb:.4f}, after {na} px MAE {ea:.4f}")
    _assert_hard_bars(f)
    assert zone_boundary > 50, "shadow boundaries must cross the split lines"
    assert int((wrong & zones & ~near).sum()) == 0
    assert zone_rate <= 1.5 * overall_rate + 0.02
    overall_mae = float(error[ground].mean())
    for split, nb, na, eb, ea in lines:
        assert max(eb, ea) <= 3.0 * overall_mae + 0.01, f"a jump at the split {split:.2f} m"


def test_directional_pcss_against_monte_carlo_disc(ctx):
    """An 8-degree sun: PCSS's penumbra against the Monte-Carlo disc, far ahead of the hard map's."""
    scene = S.SOFT_SCENES["box_over_plane"]()
    light = Light("lamp", type="directional", direction=(-0.35, -1.0, -0.2), angular_radius=8.0,
                  shadow="pcss").normalized()
    scene.lights = [light]
    size = (240, 135)
    soft = _render(ctx, scene, "pcss", size=size)
    hard = _render(ctx, scene, "map", size=size)
    covered = soft["position"][..., 3] > 0.5
    ref = raytrace.disc_light_visibility(soft["position"], scene.casters, light.direction, np.radians(8.0),
                                         samples=256, normal=soft["normal"])
    fs = raytrace.soft_errors(soft["visibility"], ref, covered)
    fh = raytrace.soft_errors(hard["visibility"], ref, covered)
    umbra, lit = covered & (ref < 0.02), covered & (ref > 0.98)
    print(f"\n[pcss sun 8 deg] penumbra px={fs['penumbra_pixels']} MAE pcss {fs['mae_penumbra']:.4f} "
          f"(RMSE {fs['rmse_penumbra']:.4f}) vs hard map {fh['mae_penumbra']:.4f}; all-pixel MAE "
          f"{fs['mae_all']:.4f}")
    assert soft["projection"] == planar.ORTHOGRAPHIC
    assert fs["penumbra_pixels"] > 500
    assert fs["mae_penumbra"] < 0.03  # measured 0.019
    assert fs["mae_penumbra"] < 0.3 * fh["mae_penumbra"]
    assert soft["visibility"][umbra].mean() < 0.02 and soft["visibility"][lit].mean() > 0.99


def _spot(scene, outer, radius=0.0, method="map"):
    position = np.asarray(scene.lights[0].position, np.float64)
    return Light(scene.lights[0].name, type="spot", position=tuple(position),
                 direction=tuple(np.array([0.0, 0.5, 0.0]) - position), radius=radius, inner_cone=10.0,
                 outer_cone=outer, shadow=method).normalized()


@pytest.mark.parametrize("outer, projection", [(45.0, planar.PERSPECTIVE), (80.0, planar.CUBE)])
def test_spot_map_against_ray_tracing(ctx, outer, projection):
    """A 45-degree spot through one perspective map, an 80-degree one through the cube: the point-light
    bars inside the outer cone."""
    scene = _build("box_sphere_torus")
    light = _spot(scene, outer)
    scene.lights = [light]
    out = _render(ctx, scene)
    inside = raytrace.inside_outer_cone(out["position"], light)
    f, _ = _hard_figures(out, scene, light.position, inside)
    print(f"\n[spot {outer:.0f} deg, {out['projection']}] inside={inside.mean():.1%}: mismatches="
          f"{f['mismatches']} ({f['mismatch_fraction']:.3%}) far_from_boundary={f['mismatches_far_from_boundary']}")
    assert out["projection"] == projection
    assert inside.mean() > 0.3
    _assert_hard_bars(f)


def test_spot_pcss_against_monte_carlo_sphere(ctx):
    """A spot of radius 0.25 m (45 degrees): PCSS on its perspective map against the Monte-Carlo sphere
    inside the cone, as good as PCSS on the cube of the same sphere light."""
    scene = S.SOFT_SCENES["box_over_plane"]()
    sphere = scene.lights[0]
    position = np.asarray(sphere.position)
    spot = Light("lamp", type="spot", position=sphere.position, direction=tuple(np.array([0.0, 0.0, 0.0]) - position),
                 radius=sphere.radius, outer_cone=45.0, inner_cone=30.0, shadow="pcss").normalized()
    size = (240, 135)
    scene.lights = [spot]
    on_spot = _render(ctx, scene, "pcss", size=size)
    scene.lights = [sphere]
    on_cube = _render(ctx, scene, "pcss", size=size)
    inside = raytrace.inside_outer_cone(on_spot["position"], spot)
    ref = raytrace.area_light_visibility(on_spot["position"], scene.casters, sphere.position, sphere.radius,
                                         samples=256, normal=on_spot["normal"])
    fs = raytrace.soft_errors(on_spot["visibility"], ref, inside)
    fc = raytrace.soft_errors(on_cube["visibility"], ref, inside)
    print(f"\n[pcss spot r={sphere.radius}] penumbra px={fs['penumbra_pixels']} MAE perspective map "
          f"{fs['mae_penumbra']:.4f}, cube {fc['mae_penumbra']:.4f}")
    assert on_spot["projection"] == planar.PERSPECTIVE and on_cube["projection"] == planar.CUBE
    assert fs["penumbra_pixels"] > 300
    assert fs["mae_penumbra"] < 0.06
    assert fs["mae_penumbra"] < 1.3 * fc["mae_penumbra"] + 0.005


# --- The fitting geometry (numpy only) ---------------------------------------------------------------------------


def test_polytope_vertices_of_a_box_are_its_corners():
    lo, hi = np.array([-1.0, 0.5, 2.0]), np.array([3.0, 1.5, 2.5])
    verts = planar.polytope_vertices(planar.box_planes(lo, hi))
    corners = np.array(list(itertools.product(*zip(lo, hi))))
    assert len(verts) == 8
    assert np.allclose(np.sort(verts, axis=0), np.sort(corners, axis=0))


def test_cascade_count_rule_and_practical_splits():
    # (f / n)^(1/N) <= texel_ratio R / W: a ratio of 64 with 4 per cascade takes 3 cascades
    assert planar.cascade_count(1.0, 64.0, 256, 512, 2.0, 4) == 3
    assert planar.cascade_count(1.0, 3.9, 256, 512, 2.0, 4) == 1
    assert planar.cascade_count(1.0, 1e6, 256, 512, 2.0, 4) == 4
    assert planar.cascade_count(1.0, 2.0, 2048, 512, 2.0, 4) == 4  # a texel wider than the allowed pixels
    z = planar.practical_splits(0.5, 40.0, 4, 0.75)
    log = 0.5 * (40.0 / 0.5) ** (np.arange(5) / 4)
    uniform = np.linspace(0.5, 40.0, 5)
    assert z[0] == 0.5 and z[-1] == 40.0 and np.all(np.diff(z) > 0)
    assert np.allclose(z, 0.75 * log + 0.25 * uniform)


def test_cascades_cover_their_slices():
    """Every point of the view inside the scene box falls inside its cascade (and the band's points inside
    both cascades), away from the padded edge."""
    camera = Camera.look((0.0, 1.7, 11.0), (0.0, 0.2, -20.0), (256, 144))
    lo, hi = np.array([-30.0, 0.0, -30.0]), np.array([30.0, 1.6, 30.0])
    layout = planar.fit_cascades(camera, (lo, hi), (0.7, -1.0, 0.25), 512, texel_ratio=2.0)
    assert layout.layers >= 3
    rng = np.random.default_rng(1)
    rays = camera.pixel_rays().reshape(-1, 3)[rng.choice(256 * 144, 20000)]
    points = camera.eye + rays * rng.uniform(0.05, 80.0, (len(rays), 1))
    points = points[np.all((points >= lo) & (points <= hi), axis=1)]
    depth = points @ layout.view_axis[:3] + layout.view_axis[3]
    assert len(points) > 1000
    for k in range(layout.layers):
        start = layout.splits[k] - (layout.split_band[k - 1] if k else 0.0)
        sel = (depth >= start) & (depth <= layout.splits[k + 1])
        clip = np.c_[points[sel], np.ones(sel.sum())] @ layout.clip[k].T
        uv = 0.5 * clip[:, :2] / clip[:, 3:] + 0.5
        margin = 3.0 / 512
        assert np.all((uv > margin) & (uv < 1.0 - margin)), f"cascade {k}"
    assert np.all(np.diff(layout.texel) > 0)  # farther cascades: coarser texels
