"""Soft shadows of sphere lights (penumbra wedges + screen-space gradient, PCSS, a blurred hard shadow)
against Monte-Carlo area-light visibility with Embree (docs/techniques.md, "How correctness is measured").

Reference: tests/support/raytrace.py:area_light_visibility, 256 stratified samples
of the cone the light subtends, from the ``position`` AOV, against the same
casters the passes draw, rays starting ``bias`` (the volume pass's) off the
point, the receiver's own horizon left out (the ``normal`` AOV). Figures:
MAE / RMSE of ``visibility:lamp`` in the penumbra (reference strictly in
(0.02, 0.98), grown by 2 px) and over all covered pixels; the table prints
with ``pytest -s``. The bounds are the measured figures (llvmpipe, this
size) plus a margin, see docs/soft-shadows.md; a change that moves them is a
change of the method, to be measured and documented, not a reason to loosen them.
"""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pytest

from penumbra_core.render_settings import SSRSettings
from runtime.gl.readback import read_texture
from runtime.pack import open_pack
from runtime.passes.shadows.blur import BlurPass
from runtime.passes.shadows.soft import PROFILES, SoftShadowPass, shadow_centers, texture_reads_per_fragment
from runtime.passes.shadows.wedge import WedgeShadowPass
from runtime.renderer import Renderer
from runtime.scene import Caster, Light, load_scene
from tests.support import raytrace
from tests.support import sv_scenes as S
from tests.support.leaks import live_gl_objects

SIZE = (240, 135)
BLUR_SIGMAS = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)  # pixels; the baseline gets the best one per scene
DEMO_VIEWS = ("main", "sculpture")
NO_SSR = SSRSettings(enabled=False)


def _reference(scene, out, light_name="lamp"):
    light = scene.light(light_name)
    return raytrace.area_light_visibility(out["position"], scene.casters, light.position, light.radius,
                                          eps=out["bias"], normal=out["normal"])


def _render(ctx, scene, shadows, view=None, size=SIZE, blur=False, wedge=None, **soft_options):
    """One frame of the G-buffer and the shadow passes (tests/support/sv_scenes.py:render_shadows); numpy
    copies of what the tests read (and the blurred hard visibilities when asked). ``soft_options``: attributes
    of a soft pass; ``wedge``: constructor keywords of a wedge pass."""
    out = S.render_shadows(ctx, scene, shadows, view, size, params={"soft": soft_options, "wedge": wedge or {}})
    try:
        lamp = out["passes"].get("lamp")
        if isinstance(lamp, SoftShadowPass):
            out["hard"] = read_texture(lamp.textures["hard_visibility"])[..., 0]
            out["gradient"] = read_texture(lamp.textures["gradient"]).astype(np.float32)
            out["wedge_counts"] = lamp.read_counts()
            if blur:
                out["blur"] = {}
                for sigma in BLUR_SIGMAS:
                    pass_ = BlurPass(ctx, size, sigma_px=sigma)
                    try:
                        pass_.run(lamp.textures["hard_visibility"])
                        out["blur"][sigma] = read_texture(pass_.textures["visibility"])[..., 0]
                    finally:
                        pass_.release()
        if isinstance(lamp, WedgeShadowPass):
            out["coverage"] = lamp.read_coverage()
        return out
    finally:
        out.pop("release")()
        out.pop("passes")


def _measure(ctx, scene, view=None):
    """soft / pcss / blurred figures of one scene and view against its reference."""
    soft = _render(ctx, scene, {"lamp": "soft"}, view, blur=True)
    pcss = _render(ctx, scene, {"lamp": "pcss"}, view)
    np.testing.assert_array_equal(soft["position"], pcss["position"])
    ref = _reference(scene, soft)
    covered = soft["position"][..., 3] > 0.5
    region = raytrace.penumbra_region(ref, covered)
    figures = {"soft": raytrace.soft_errors(soft["visibility:lamp"], ref, covered, region),
               "pcss": raytrace.soft_errors(pcss["visibility:lamp"], ref, covered, region)}
    blurred = {s: raytrace.soft_errors(v, ref, covered, region) for s, v in soft["blur"].items()}
    sigma = min(blurred, key=lambda s: blurred[s]["mae_penumbra"])
    figures["blur"] = {**blurred[sigma], "sigma": sigma}
    figures["hard"] = raytrace.soft_errors(soft["hard"], ref, covered, region)
    return {"figures": figures, "ref": ref, "covered": covered, "soft": soft, "pcss": pcss, "region": region}


@pytest.fixture(scope="module")
def demo_scene(demo_pack):
    with open_pack(demo_pack) as pack:
        yield load_scene(pack)


@pytest.fixture(scope="module")
def measured(ctx, demo_scene):
    """scene label -> measurements, every generated scene and the demo's lamp in DEMO_VIEWS (computed once)."""
    results = {name: _measure(ctx, build()) for name, build in S.SOFT_SCENES.items()}
    demo = dataclasses.replace(demo_scene, lights=[demo_scene.light("lamp")])  # the lamp alone
    for view in DEMO_VIEWS:
        results[f"demo {view}"] = _measure(ctx, demo, view)
    return results


# Bounds: measured (soft after the fixes of issues 9 and 11, pcss, blur with its best sigma) at SIZE on llvmpipe,
# the demo with its lamp at (0.4, 2.6, -0.2) above the knot (issue 11), plus 25 % rounded up (docs/soft-shadows.md; scripts/soft_sweep.py --table):
# label -> method -> (MAE in the penumbra, RMSE in the penumbra, MAE over all covered pixels)
BOUNDS = {
    "box_over_plane": {"soft": (0.031, 0.063, 0.0018), "pcss": (0.034, 0.063, 0.0022), "blur": (0.039, 0.076, 0.0049)},
    "two_overlapping": {"soft": (0.05, 0.11, 0.0055), "pcss": (0.053, 0.085, 0.0062), "blur": (0.089, 0.15, 0.013)},
    "thin_pole": {"soft": (0.052, 0.088, 0.0019), "pcss": (0.056, 0.088, 0.0022), "blur": (0.099, 0.16, 0.0038)},
    "far_above": {"soft": (0.042, 0.067, 0.0055), "pcss": (0.039, 0.057, 0.005), "blur": (0.052, 0.066, 0.007)},
    "large_light": {"soft": (0.051, 0.11, 0.0059), "pcss": (0.041, 0.062, 0.0048), "blur": (0.083, 0.15, 0.014)},
    "knot": {"soft": (0.074, 0.13, 0.018), "pcss": (0.063, 0.13, 0.018), "blur": (0.096, 0.15, 0.032)},
    "large_light_close": {"soft": (0.094, 0.18, 0.054), "pcss": (0.16, 0.22, 0.077), "blur": (0.1, 0.15, 0.057)},
    "far_below": {"soft": (0.037, 0.061, 0.0049), "pcss": (0.042, 0.062, 0.0055), "blur": (0.045, 0.06, 0.0063)},
    "demo main": {"soft": (0.09, 0.18, 0.011), "pcss": (0.044, 0.11, 0.0054), "blur": (0.12, 0.2, 0.016)},
    "demo sculpture": {"soft": (0.1, 0.16, 0.023), "pcss": (0.053, 0.14, 0.014), "blur": (0.13, 0.2, 0.041)},
}


def test_error_table(measured):
    lines = [f"{'scene':<16} {'method':<6} {'pen MAE':>8} {'pen RMSE':>9} {'all MAE':>8} {'all RMSE':>9} "
             f"{'pen px':>7}  note"]
    for label, result in measured.items():
        for method in ("soft", "pcss", "blur", "hard"):
            f = result["figures"][method]
            note = f"sigma = {f['sigma']} px (best)" if method == "blur" else ""
            lines.append(f"{label:<16} {method:<6} {f['mae_penumbra']:>8.4f} {f['rmse_penumbra']:>9.4f} "
                         f"{f['mae_all']:>8.4f} {f['rmse_all']:>9.4f} {f['penumbra_pixels']:>7}  {note}")
    print("\n" + "\n".join(lines))
    for label, bounds in BOUNDS.items():
        figures = measured[label]["figures"]
        assert figures["soft"]["penumbra_pixels"] > 300, label
        for method, (mae, rmse, mae_all) in bounds.items():
            f = figures[method]
            assert f["mae_penumbra"] <= mae, (label, method, f)
            assert f["rmse_penumbra"] <= rmse, (label, method, f)
            assert f["mae_all"] <= mae_all, (label, method, f)


@pytest.mark.parametrize("label", ["box_over_plane", "two_overlapping", "large_light"])
def test_soft_beats_the_best_blur_on_simple_convex_casters(measured, label):
    """The original claim, measured: the gradient beats a blur of the hard shadow, here even a blur
    whose radius was picked with the reference in hand."""
    figures = measured[label]["figures"]
    assert figures["soft"]["mae_penumbra"] < 0.9 * figures["blur"]["mae_penumbra"]
    assert figures["soft"]["rmse_penumbra"] < figures["blur"]["rmse_penumbra"]
    assert figures["soft"]["mae_penumbra"] < 0.35 * figures["hard"]["mae_penumbra"]


# Every scene, the knot included since the pair limit (issue 11): 0.059 against the best blur's 0.076 (0.102
# without it: the gradient searched across wedges that cross the tube's own umbra, docs/soft-shadows.md).
# The closest: large_light_close, 0.0752 against 0.0798.
AHEAD_OF_BLUR = ["box_over_plane", "two_overlapping", "thin_pole", "far_above", "large_light", "knot",
                 "large_light_close", "far_below", "demo main", "demo sculpture"]

#: The settings before the fixes of issues 9 and 11: the nearest shadow centre on the screen, 16 nearest-texel
#: fallback taps turned per pixel, no pair limit.
OLD_FALLBACK = {"fallback_disk": "screen", "fallback_taps": 16, "fallback_rotate": True}
BEFORE_SETTINGS = {"center_mode": "shadow", "pair_limit": 0.0, **OLD_FALLBACK}
#: soft's penumbra MAE with BEFORE_SETTINGS (the demo re-measured on its scene of issue 19: the lamp above the
#: knot): the fixed method is no worse on any scene.
BEFORE_FIXES = {"box_over_plane": 0.0247, "two_overlapping": 0.0409, "thin_pole": 0.0472, "far_above": 0.0361,
                "large_light": 0.0426, "knot": 0.1031, "large_light_close": 0.0784, "far_below": 0.0360,
                "demo main": 0.0798, "demo sculpture": 0.0965}


@pytest.mark.parametrize("label", AHEAD_OF_BLUR)
def test_soft_is_ahead_of_the_best_blur(measured, label):
    figures = measured[label]["figures"]
    assert figures["soft"]["mae_penumbra"] < figures["blur"]["mae_penumbra"], (label, figures)


def test_soft_is_no_worse_than_before_the_fixes(ctx, demo_scene, measured):
    """The pair measured now: BEFORE_SETTINGS against the defaults, on every scene (the recorded figures of
    BEFORE_FIXES are those of this render)."""
    demo = dataclasses.replace(demo_scene, lights=[demo_scene.light("lamp")])
    lines = []
    for label, recorded in BEFORE_FIXES.items():
        scene, view = (demo, label.split()[1]) if label.startswith("demo ") else (S.SOFT_SCENES[label](), None)
        result = measured[label]
        old = _render(ctx, scene, {"lamp": "soft"}, view, **BEFORE_SETTINGS)
        before = raytrace.soft_errors(old["visibility:lamp"], result["ref"], result["covered"],
                                      result["region"])["mae_penumbra"]
        after = result["figures"]["soft"]["mae_penumbra"]
        lines.append(f"{label:<18} before {before:.4f}  after {after:.4f}")
        assert abs(before - recorded) <= 2e-4, (label, before, recorded)
        assert after <= before, (label, before, after)
    print("\n" + "\n".join(lines))


#: view -> the largest allowed ratio of the mean step between neighbouring fallback pixels, the fallback's disk
#: of now (48 bilinear taps, unturned) over the first one's (16 nearest-texel taps turned per pixel), on the same
#: pixels, of the visibility and of its error. Measured: main 0.89 / 0.86 (1025 pairs, narrow penumbrae where
#: the true visibility itself changes by 0.088 per pixel), sculpture 0.54 / 0.51 (6021 pairs, the knot's wide
#: penumbra).
SMOOTH_RATIO = {"main": 0.95, "sculpture": 0.65}


@pytest.mark.parametrize("view", DEMO_VIEWS)
def test_fallback_is_smooth_on_the_demo(ctx, demo_scene, measured, view):
    """Neighbouring fallback pixels of the demo differ less with the taps bilinear on a disk that does not
    turn per pixel than with the first fallback's 16 turned taps (blotches), both in the visibility and in
    its error against the reference, and no more than the reference's own visibility does."""
    result = measured[f"demo {view}"]
    soft, ref = result["soft"], np.nan_to_num(result["ref"], nan=1.0)
    demo = dataclasses.replace(demo_scene, lights=[demo_scene.light("lamp")])
    old = _render(ctx, demo, {"lamp": "soft"}, view, **OLD_FALLBACK)["visibility:lamp"]
    fb = soft["gradient"][..., 1] < 0
    both = fb[:, 1:] & fb[:, :-1]

    def step(v):
        return float(np.abs(v[:, 1:] - v[:, :-1])[both].mean())

    new = soft["visibility:lamp"]
    print(f"\n[{view}] fallback pixels {int(fb.sum())}, pairs {int(both.sum())}; mean step: new {step(new):.4f}, "
          f"old {step(old):.4f}, reference {step(ref):.4f}; of the error: new {step(new - ref):.4f}, "
          f"old {step(old - ref):.4f}")
    assert both.sum() > 500
    assert step(new) < SMOOTH_RATIO[view] * step(old)
    assert step(new - ref) < SMOOTH_RATIO[view] * step(old - ref)
    assert step(new) <= step(ref)


@pytest.mark.parametrize("label", ["box_over_plane", "two_overlapping", "far_above", "large_light"])
def test_umbra_is_dark_and_lit_is_lit(measured, label):
    """Reference fully occluded (every sample blocked) -> soft < 0.1; fully lit -> soft > 0.9;
    except within 2 px of where the reference leaves 0 or 1."""
    result = measured[label]
    ref, covered, vis = result["ref"], result["covered"], result["soft"]["visibility:lamp"]
    umbra, lit = covered & (ref == 0.0), covered & (ref == 1.0)
    near_umbra = raytrace.dilate(covered & ~umbra, 2)
    near_lit = raytrace.dilate(covered & ~lit, 2)
    dark_wrong = umbra & ~near_umbra & (vis >= 0.1)
    lit_wrong = lit & ~near_lit & (vis <= 0.9)
    print(f"\n[{label}] umbra {umbra.sum()} px, wrong {dark_wrong.sum()}; lit {lit.sum()} px, wrong {lit_wrong.sum()}")
    assert umbra.sum() > 200 and lit.sum() > 1000
    assert dark_wrong.sum() <= 0.002 * umbra.sum()
    assert lit_wrong.sum() <= 0.001 * lit.sum()


def test_profile_default_is_the_measured_best(ctx):
    """The original sin(pi t) (not monotonic) against the monotonic forms, on the generated scenes."""
    scenes = {name: S.SOFT_SCENES[name]() for name in ("box_over_plane", "two_overlapping", "far_above")}
    refs = {}
    mae = {profile: [] for profile in PROFILES}
    for name, scene in scenes.items():
        for profile in PROFILES:
            out = _render(ctx, scene, {"lamp": "soft"}, profile=profile)
            if name not in refs:
                refs[name] = _reference(scene, out)
            covered = out["position"][..., 3] > 0.5
            mae[profile].append(raytrace.soft_errors(out["visibility:lamp"], refs[name], covered)["mae_penumbra"])
    mean = {profile: float(np.mean(v)) for profile, v in mae.items()}
    print("\nmean penumbra MAE by profile:", {k: round(v, 4) for k, v in mean.items()})
    assert min(mean, key=mean.get) == SoftShadowPass.__init__.__kwdefaults__["profile"] == "disc"
    assert mean["sin"] > 1.5 * mean["disc"]


def test_mask_classes_and_strength(measured):
    result = measured["box_over_plane"]
    soft = result["soft"]
    mask, vis, covered = soft["mask:lamp"], soft["visibility:lamp"], result["covered"]
    assert set(np.unique(mask[..., 0]).tolist()) == {0.0, 0.5, 1.0}
    # penumbra = inside a wedge; umbra = in the hard shadow of the centre and in no wedge; lit = neither
    in_wedge = soft["wedge_counts"] != 0
    assert np.array_equal(mask[..., 0] == 0.5, in_wedge & covered)
    assert np.array_equal(mask[..., 0] == 1.0, (soft["hard"] < 0.5) & ~in_wedge & covered)
    scene = S.SOFT_SCENES["box_over_plane"]()
    d = np.linalg.norm(soft["position"][..., :3] - np.asarray(scene.light("lamp").position, np.float32), axis=-1)
    shadowed = mask[..., 0] > 0
    np.testing.assert_allclose(mask[..., 1][shadowed], (10.0 / (10.0 + d))[shadowed], atol=2e-3)
    assert np.all(mask[..., 1][~shadowed] == 0.0)
    assert np.all(vis[mask[..., 0] == 1.0] == 0.0) and np.all(vis[mask[..., 0] == 0.0] == 1.0)
    pen = mask[..., 0] == 0.5
    assert 0.0 <= vis[pen].min() and vis[pen].max() <= 1.0 and 0.2 < vis[pen].mean() < 0.8
    # the gradient's record: reads per penumbra fragment within the algorithm's count
    g = soft["gradient"]
    assert g[..., 3][pen].max() <= texture_reads_per_fragment(3, 2, 4, "hard_disk") == 2 + 2 * 3 * (2 + 4) + 48 + 1
    assert g[..., 3][pen].min() > 2


def test_radius_zero_draws_the_hard_shadow(ctx):
    scene = S.SOFT_SCENES["box_over_plane"]()
    scene.lights = [dataclasses.replace(scene.lights[0], radius=0.0)]
    soft = _render(ctx, scene, {"lamp": "soft"})
    hard = _render(ctx, scene, {"lamp": "volume"})
    np.testing.assert_array_equal(soft["visibility:lamp"], hard["visibility:lamp"])
    np.testing.assert_array_equal(soft["mask:lamp"], hard["mask:lamp"])


def test_hard_and_soft_lights_in_one_frame_are_independent(ctx):
    scene = S.SOFT_SCENES["two_overlapping"]()
    lamp = scene.light("lamp")
    key = Light("key", position=(-1.0, 3.0, 1.2), shadow="volume")
    scene.lights = [key, lamp]
    both = _render(ctx, scene, {})
    key_alone = _render(ctx, scene, {"lamp": "none"})
    lamp_alone = _render(ctx, scene, {"key": "none"})
    np.testing.assert_array_equal(both["visibility:key"], key_alone["visibility:key"])
    np.testing.assert_array_equal(both["visibility:lamp"], lamp_alone["visibility:lamp"])
    np.testing.assert_array_equal(both["mask:lamp"], lamp_alone["mask:lamp"])
    by_bias, physical = raytrace.hard_shadow_figures(both["position"], both["visibility:key"], scene.casters,
                                                     key.position, both["bias"])
    assert by_bias["mismatches_far_from_boundary"] == 0 and by_bias["mismatch_fraction"] <= 0.005
    covered = both["position"][..., 3] > 0.5
    ref = _reference(scene, both)
    figures = raytrace.soft_errors(both["visibility:lamp"], ref, covered)
    assert figures["mae_penumbra"] <= BOUNDS["two_overlapping"]["soft"][0]
    assert not np.array_equal(both["visibility:key"], both["visibility:lamp"])


def test_demo_centers_auto_and_manual(demo_scene):
    """The pack's centers: manual where the manifest gives one, else the bounding-box centre of the full caster."""
    manual = {"sculpture": (-1.3, 0.591, -1.0)}
    full = {c.name: c for c in demo_scene.full_casters}
    for caster in demo_scene.casters:
        if caster.name in manual:
            np.testing.assert_allclose(caster.center, manual[caster.name], atol=1e-6)
        else:
            p = np.asarray(full[caster.name].positions, np.float64)
            np.testing.assert_allclose(caster.center, 0.5 * (p.min(0) + p.max(0)), atol=1e-5)
    centers, notes = shadow_centers(demo_scene.casters)
    assert centers.shape == (len(demo_scene.casters), 4) and not notes
    assert np.all(centers[:, 3] > 0)


def _with_center(scene, center):
    caster = scene.casters[0]
    replaced = Caster(caster.name, caster.positions, caster.adjacency, np.asarray(center, np.float32),
                      caster.open_edges)
    return dataclasses.replace(scene, casters=[replaced], full_casters=[replaced])


def test_auto_and_manual_centers_both_work(ctx, measured):
    """Rendering with the bounding-box centre ("auto") and with a hand-placed one (its bottom face's
    centre) both stay within the scene's bound; the center is used (the frames differ)."""
    base = S.SOFT_SCENES["box_over_plane"]()
    ref, covered = measured["box_over_plane"]["ref"], measured["box_over_plane"]["covered"]
    p = np.asarray(base.casters[0].positions, np.float64)
    auto = 0.5 * (p.min(0) + p.max(0))
    manual = (auto[0], p.min(0)[1], auto[2])
    results = {}
    for label, center in (("auto", auto), ("manual", manual)):
        out = _render(ctx, _with_center(base, center), {"lamp": "soft"})
        results[label] = out["visibility:lamp"]
        figures = raytrace.soft_errors(out["visibility:lamp"], ref, covered)
        print(f"\n[center {label}] penumbra MAE {figures['mae_penumbra']:.4f}")
        assert figures["mae_penumbra"] <= BOUNDS["box_over_plane"]["soft"][0]
    assert not np.array_equal(results["auto"], results["manual"])


def test_nan_center_falls_back_to_the_bounding_box_centre(ctx):
    base = S.SOFT_SCENES["box_over_plane"]()
    p = np.asarray(base.casters[0].positions, np.float64)
    fallback = _render(ctx, _with_center(base, (np.nan, 0.0, 0.0)), {"lamp": "soft"})
    explicit = _render(ctx, _with_center(base, 0.5 * (p.min(0) + p.max(0))), {"lamp": "soft"})
    np.testing.assert_array_equal(fallback["visibility:lamp"], explicit["visibility:lamp"])
    assert len(fallback["notes"]) == 1 and "shadow center is not finite" in fallback["notes"][0]
    assert "bounding-box centre" in fallback["notes"][0] and not explicit["notes"]


def test_monte_carlo_reference_of_a_half_plane():
    """A point under the straight edge of a large occluding sheet sees half of the light; one well
    to either side sees all or none of it."""
    import trimesh

    sheet = trimesh.Trimesh([[-5, 1, -5], [0, 1, -5], [0, 1, 5], [-5, 1, 5]], [[0, 2, 1], [0, 3, 2]], process=False)
    caster = S.caster_from_trimesh(sheet, "sheet")
    xs = np.array([-1.0, -0.05, 0.0, 0.05, 1.0])
    position = np.zeros((1, len(xs), 4), np.float32)
    position[0, :, 0], position[0, :, 3] = xs, 1.0
    vis = raytrace.area_light_visibility(position, [caster], (0.0, 3.0, 0.0), 0.3)[0]
    assert vis[0] == 0.0 and vis[-1] == 1.0
    assert abs(vis[2] - 0.5) < 0.02
    assert vis[1] < vis[2] < vis[3] and abs((vis[1] + vis[3]) - 1.0) < 0.03  # symmetric about the edge


def test_soft_pass_releases_everything(ctx):
    before = live_gl_objects()
    scene = S.SOFT_SCENES["box_over_plane"]()
    scene.lights = [dataclasses.replace(scene.lights[0], particles=64)]
    for method in ("soft", "pcss"):
        _render(ctx, scene, {"lamp": method}, size=(64, 36))
    assert live_gl_objects() == before


def test_particles_are_deterministic_inside_the_sphere_and_only_add_light(ctx):
    from runtime.passes.particles import particle_positions

    center, radius = (0.3, 2.0, -0.4), 0.2
    a, phase = particle_positions(256, center, radius)
    b, _ = particle_positions(256, center, radius)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (256, 3) and np.all(np.linalg.norm(a - np.asarray(center), axis=1) <= radius)
    assert np.all((0 <= phase) & (phase < 1)) and len(np.unique(np.round(a, 4), axis=0)) == 256
    scene = S.SOFT_SCENES["box_over_plane"]()
    plain = dataclasses.replace(scene.lights[0], particles=0)
    views = [S.View("lamp", (0.0, 1.8, 3.0), scene.lights[0].position, fov=50.0)]
    beauty = {}
    for particles in (0, 128):
        scene2 = dataclasses.replace(scene, lights=[dataclasses.replace(plain, particles=particles)], views=views)
        renderer = Renderer(ctx, scene2, (96, 54), shadows={"lamp": "none"})
        try:
            renderer.render(renderer.camera())
            beauty[particles] = renderer.aov("beauty")[..., :3]
            if particles:
                assert [name for name, _ in renderer.frame(renderer.camera())].index("particles") > \
                    [name for name, _ in renderer.frame(renderer.camera())].index("lighting")
        finally:
            renderer.release()
    added = beauty[128] - beauty[0]
    assert added.min() >= -1e-4 and added.max() > 1.0
    ys, xs = np.nonzero(added.sum(axis=2) > 1e-3)
    assert abs(xs.mean() - 48) < 4 and abs(ys.mean() - 27) < 4  # around the light, which the view looks at


def test_render_and_demo_write_the_four_textures_view(demo_pack, tmp_path):
    import subprocess
    import sys

    from PIL import Image

    from runtime.demo import run_headless
    from tests.conftest import REPO

    result = subprocess.run([sys.executable, "-m", "bake", "render", str(demo_pack), "--view", "main", "--size",
                             "128x72", "--aov", "debug4", "--out", str(tmp_path / "r")], capture_output=True,
                            text=True, cwd=REPO, timeout=300)
    assert result.returncode == 0, result.stderr
    image = np.asarray(Image.open(tmp_path / "r" / "debug4.png"))
    assert image.shape == (72, 128, 3)
    quadrants = [image[:36, :64], image[:36, 64:], image[36:, :64], image[36:, 64:]]
    assert all(q.max() > 0 for q in quadrants)  # key's hard mask, lamp's mask, gradient, lamp's visibility
    assert set(np.unique(quadrants[1])) <= {0, 128, 255}  # the soft mask's three classes
    assert quadrants[3].mean() > 128  # the lamp's visibility: mostly lit
    files = run_headless(demo_pack, tmp_path / "d", size=(64, 36), frames=0, debug4=True,
                         stream=io.StringIO())
    names = sorted(p.name for p in files)
    with open_pack(demo_pack) as pack:
        views = [v.name for v in load_scene(pack).views]
    assert names == sorted([f"view_{v}.png" for v in views] + [f"debug4_{v}.png" for v in views])


def test_bench_configurations_include_soft_and_pcss(demo_scene):
    from runtime.bench import configurations

    names = [c["name"] for c in configurations(demo_scene)]
    assert "lamp=soft" in names and "lamp=pcss" in names
    soft = next(c for c in configurations(demo_scene) if c["name"] == "lamp=soft")
    assert soft["shadows"] == {"lamp": "soft", "key": "none", "spot": "none", "sun": "none"}
    assert soft["soft_light"] == "lamp"


def test_soft_sub_steps_are_timed_on_their_own(ctx):
    from runtime.renderer import PassTimer

    scene = S.SOFT_SCENES["box_over_plane"]()
    renderer = Renderer(ctx, scene, (64, 36), shadows={"lamp": "soft"})
    try:
        camera = renderer.camera()
        timer = PassTimer(ctx, "wall")
        renderer.render(camera, timer)
        subs = [n for n in timer.times if n.startswith("shadow:lamp:soft:")]
        assert subs == [f"shadow:lamp:soft:{s}" for s in ("volume", "wedges", "mask", "gradient")]
        assert all(timer.times[n] > 0 for n in subs)
    finally:
        renderer.release()


def _fan_scene(strips: int):
    """``strips`` thin strips (2 m x 2 cm x 2 mm) crossing over the origin like the spokes of a wheel, 4 mm
    apart in height from 1 m, under the lamp (r = 0.3 m) 3 m above the origin: below the crossing the ground
    lies inside the wedges of both long edges of every strip, 2 x ``strips`` of them."""
    import trimesh

    parts = []
    for i in range(strips):
        strip = S.split_box((2.0, 0.002, 0.02), (0.0, 1.0 + 0.004 * i, 0.0))
        strip.apply_transform(trimesh.transformations.rotation_matrix(np.pi * i / strips, (0.0, 1.0, 0.0)))
        parts.append(strip)
    return S.soft_scene({"fan": trimesh.util.concatenate(parts)}, (0.0, 3.0, 0.0), 0.3,
                        (1.4, 2.4, 2.6), (0.0, 0.0, 0.0))


def _cpu_wedge_counts(points, caster, light, radius, margin=2e-3):
    """An independent count, in float64 on the CPU, of the wedges around each of ``points`` (N, 3): the
    silhouette edges of the light's centre (each owned by its light-facing triangle, or by its only one if open)
    and each wedge's four planes as shaders/shadows/soft/wedge.geom defines them. Returns the counts and a mask
    of the points within ``margin`` (metres) of a plane of some wedge (ambiguous, left out)."""
    pos, adj = np.asarray(caster.positions, np.float64), np.asarray(caster.adjacency, np.int64)
    c = np.asarray(light, np.float64)

    def facing(a, b, d):
        return np.einsum("ij,ij->i", np.cross(pos[b] - pos[a], pos[d] - pos[a]), c - pos[a]) > 0

    def unit(v):
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    def dot(u, v):
        return np.einsum("ij,ij->i", u, v)[:, None]

    lit = facing(adj[:, 0], adj[:, 2], adj[:, 4])
    edges = []
    for k in range(3):
        p, s, q, opposite = adj[:, 2 * k], adj[:, 2 * k + 1], adj[:, (2 * k + 2) % 6], adj[:, (2 * k + 4) % 6]
        owned = lit & ((s == opposite) | ~facing(q, p, s))
        edges.append(np.c_[p[owned], q[owned]])
    edges = np.concatenate(edges)
    e0, e1 = pos[edges[:, 0]], pos[edges[:, 1]]
    d = unit(e1 - e0)
    m = (c - e0) - dot(c - e0, d) * d
    h = np.linalg.norm(m, axis=1, keepdims=True)
    b, q = m / h, np.cross(d, m / h)
    sb = radius / h
    front, back = q * np.sqrt(1 - sb ** 2) - b * sb, -q * np.sqrt(1 - sb ** 2) - b * sb

    def side(e, t):
        a = unit(e - c)
        s = radius / np.linalg.norm(e - c, axis=1, keepdims=True)
        return unit(t - dot(t, a) * a) * np.sqrt(1 - s ** 2) + a * s

    planes = ((front, e0), (back, e0), (side(e0, d), e0), (side(e1, -d), e1))
    points = np.asarray(points, np.float64)
    inside = np.minimum.reduce([points @ n.T - np.einsum("ij,ij->i", e, n)[None] for n, e in planes])
    return (inside > margin).sum(1), (np.abs(inside) <= margin).any(1)


def test_wedge_counts_do_not_wrap(ctx, demo_scene):
    """The wedges are counted in float, exactly: on a fan of 150 strips crossing over the ground (up to 300
    wedges around a point, where the 8-bit stencil would have wrapped to 44) every ground pixel's count equals
    an independent CPU count of the wedges around its G-buffer point (pixels within 2 mm of a wedge's plane
    left out), and on the demo's views the counts are whole, non-negative numbers."""
    scene = _fan_scene(150)
    out = _render(ctx, scene, {"lamp": "soft"})
    counts, position = out["wedge_counts"], out["position"]
    ground = (position[..., 3] > 0.5) & (np.abs(position[..., 1]) < 1e-3)
    lamp = scene.light("lamp")
    expected, ambiguous = _cpu_wedge_counts(position[..., :3][ground], scene.casters[0], lamp.position, lamp.radius)
    eye, _ = _cpu_wedge_counts(np.array([scene.views[0].eye]), scene.casters[0], lamp.position, lamp.radius)
    assert eye[0] == 0  # z-fail counting: the eye outside every wedge
    got = counts[ground][~ambiguous]
    expected = expected[~ambiguous]
    print(f"\nfan: ground pixels {int(ground.sum())}, compared {len(got)}, most wedges {int(counts.max())}, "
          f"pixels over 255 {int((got > 255).sum())}")
    assert len(got) > 10000 and got.max() == 300 and (got > 255).sum() > 50
    np.testing.assert_array_equal(got, expected)
    demo = dataclasses.replace(demo_scene, lights=[demo_scene.light("lamp")])
    for view in DEMO_VIEWS:  # measured at most 84 (main) and 104 (sculpture)
        counts = _render(ctx, demo, {"lamp": "soft"}, view, size=(320, 180))["wedge_counts"]
        np.testing.assert_array_equal(counts, np.round(counts))
        assert counts.min() >= 0 and counts.max() >= 50, view
