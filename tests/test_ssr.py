"""Screen-space reflections (runtime/passes/ssr/) against the Embree reference (tests/support/ssr_reference.py).

The frame is built pass by pass (G-buffer → lighting → skybox → SSR → composite) on the
generated scenes of tests/support/ssr_scenes.py, 256×144; shadows are left out (visibility 1),
they do not matter to the reflection. Bounds are the figures measured on llvmpipe (docs/ssr.md)
with a small margin; run with ``-s`` to see them.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from penumbra_core.render_settings import SSRSettings
from runtime.bench import orbited, tilted
from tests.support import ssr_measure as M
from tests.support import ssr_reference as R
from tests.support import ssr_scenes as S
from tests.support.ssr_frame import CUTOFF, Frame


@pytest.fixture(scope="module")
def frames(ctx):
    made = {}

    def get(scene_name, view):
        key = (scene_name, view)
        if key not in made:
            made[key] = Frame(ctx, S.SSR_SCENES[scene_name](), view)
        return made[key]

    yield get
    for frame in made.values():
        frame.release()


def _show(label, m):
    i = m["inside"]
    print(f"\n{label}: inside P {i['precision']:.4f} R {i['recall']:.4f} ceiling {i['ceiling']:.3f} "
          f"colour {i['colour_error']:.4f}; continuous P {m['continuous']['precision']:.4f} "
          f"R {m['continuous']['recall']:.4f}; discontinuity P {m['discontinuity']['precision']:.4f} "
          f"R {m['discontinuity']['recall']:.4f}")


# (scene, view) -> floor of (precision, recall) away from the outer 2 % (Hi-Z, defaults); measured on
# llvmpipe (docs/ssr.md) on the floor pixels: main 0.989 / 0.985, grazing 0.992 / 0.994, high 0.987 / 0.957
# (0.986 / 0.960 with trace.EDGE_PX 0.1 before issue 18's tenth pass, 0.983 / 0.960 before the convex-crease test
# inside the hit pixel, 0.972 / 0.953 before the silhouette fit of trace.frag's visible_crossing), thin slab
# 0.995 / 0.994 and 0.996 / 0.994, screen edge 0.994 / 0.988. Issue 8's targets: P >= 0.98, R >= 0.95 (high: the targets
# themselves).
MIRROR_BOUNDS = {
    ("mirror_floor", "main"): (0.985, 0.97),
    ("mirror_floor", "grazing"): (0.985, 0.98),
    ("mirror_floor", "high"): (0.98, 0.95),
    ("thin_slab", "main"): (0.99, 0.985),
    ("thin_slab", "oblique"): (0.99, 0.975),
    ("screen_edge", "main"): (0.99, 0.975),
}
#: Judged on the pixels that send the mirror ray (roughness below the lobe roughness: the floors; the
#: objects, 0.5, send a lobe ray). Away from depth discontinuities: recall measured 0.92 on screen_edge
#: (the floor by the cut boxes), 0.95-1.0 elsewhere.
CONTINUOUS_RECALL = {("screen_edge", "main"): 0.91}
NO_WIDE = (2.0, 0)  # SSRPass multi_wide: no pixel sends more rays for its lobe's width (multi.WIDE)
#: mirror_floor/high: P 0.987 / R 0.957 on the floor alone (695 hits inside the frame, 9 wrong; with trace.EDGE_PX
#: 0.1 0.986 / 0.960, 698 hits, 10 wrong; before the convex-crease test inside the hit pixel 0.983, 12 wrong; before
#: the silhouette fit 0.972 / 0.953, 20 wrong: rays grazing a box's silhouette within a pixel where the truth is the
#: sky). What is left: rays grazing a straight silhouette inside the pixel (the 3 x 3 fit cannot place it closer
#: than the pixel grid there), and most of the 31 missed land on box faces seen edge-on, which no pixel shows. Not
#: a thickness case: the back layer changes neither figure.
MIRROR_KNOWN_SHORT: set = set()


@pytest.mark.parametrize("scene_name,view", [
    pytest.param(*key, marks=pytest.mark.xfail(strict=False, reason="box silhouettes and faces seen edge-on within a pixel"))
    if key in MIRROR_KNOWN_SHORT else key for key in MIRROR_BOUNDS])
def test_mirror_against_reference(frames, scene_name, view):
    frame = frames(scene_name, view)
    ssr, hit, _ = frame.ssr()
    m = frame.metrics(ssr, hit, frame.mirror_reference())
    _show(f"{scene_name}/{view}", m)
    precision, recall = MIRROR_BOUNDS[(scene_name, view)]
    inside = m["inside"]
    assert inside["precision"] >= precision
    assert inside["recall"] >= recall
    # against the hit's radiance toward the ray (ssr_reference.HitShading): measured 0.0019 grazing, 0.0023
    # main, 0.0033 high since the trace re-shades the lights too (0.009 / 0.036 / 0.046 before); issue 8's <= 2 %
    assert inside["colour_error"] <= 0.02
    # away from depth discontinuities SSR is (nearly) exact; at them it is right 94-98 % of the time
    assert m["continuous"]["precision"] >= 0.99
    assert m["continuous"]["recall"] >= CONTINUOUS_RECALL.get((scene_name, view), 0.94)
    assert m["discontinuity"]["precision"] >= 0.93


def test_mirror_precision_holds_around_the_high_view(ctx):
    """mirror_floor/high meets the targets near the view as well as at it: its ~700 hits put a box's edges behind
    many reflected rays, so that 7 wrong hits more fail P >= 0.98. Orbited by -1.5 … 1.75° about its target and
    tilted by +0.5° and -2°, each view's precision is >= 0.978 and the precision pooled over the views >= 0.981,
    the recall >= 0.95 (measured: orbited -1.5 / -0.5 / 0.5 / 1.5 / 1.75° 0.9815 / 0.9856 / 0.9830 / 0.9843 /
    0.9799, tilted 0.9813 / 0.9824, R 0.951-0.969; with trace.EDGE_PX 0.1 before issue 18's tenth pass 0.9787 /
    0.9814 / 0.9802 / 0.9829 / 0.9772 and 0.9771 / 0.9798: a crossing up to 0.1 px beyond the hit pixel's square
    counted, past a box's edge; before visible_crossing()'s convex-crease test inside the hit pixel 0.9745 /
    0.9703 / 0.9747 / 0.9774 / 0.9513 orbited: rays passing just beyond a box's edge crossed its face's plane
    inside the edge pixel; 1.75° before the curvature's other axis at a limb 0.9593: a ball's limb pixel, with
    no neighbour on the ray's axis, taken for flat)."""
    scene = S.SSR_SCENES["mirror_floor"]()
    right = hits = 0
    for turn, degrees in (*((orbited, d) for d in (-1.5, -0.5, 0.5, 1.5, 1.75)), (tilted, 0.5), (tilted, -2.0)):
        view = dataclasses.replace(turn(scene.view("high"), degrees), name="turned")
        frame = Frame(ctx, dataclasses.replace(scene, views=[view]), "turned")
        try:
            ssr, hit, _ = frame.ssr()
            m = frame.metrics(ssr, hit, frame.mirror_reference())["inside"]
        finally:
            frame.release()
        print(f"\nmirror_floor/high {turn.__name__} {degrees:+g}°: inside P {m['precision']:.4f} R {m['recall']:.4f}")
        assert m["precision"] >= 0.978 and m["recall"] >= 0.95
        right, hits = right + m["right"], hits + m["ssr_hits"]
    print(f"pooled P {right / hits:.4f}")
    assert right / hits >= 0.981


def test_tilted_turns_the_eye_about_its_target():
    """runtime.bench.tilted: the eye keeps its distance to the target and turns by the angle asked, in the
    vertical plane through the view's offset (orbited turns about the vertical axis instead); positive raises
    it. The views around a test view (scripts/ssr_views.py) are these turns."""
    view = S.SSR_SCENES["mirror_floor"]().view("high")
    offset = np.subtract(view.eye, view.target)
    for degrees in (-3.0, 0.5, 2.0):
        turned = np.subtract(tilted(view, degrees).eye, view.target)
        angle = np.degrees(np.arccos(np.dot(offset, turned) / (np.linalg.norm(offset) * np.linalg.norm(turned))))
        assert np.linalg.norm(turned) == pytest.approx(np.linalg.norm(offset), rel=1e-12)
        assert angle == pytest.approx(abs(degrees), abs=1e-9)
        assert np.dot(turned, (-offset[2], 0.0, offset[0])) == pytest.approx(0.0, abs=1e-9)  # no sideways turn
        assert (turned[1] > offset[1]) == (degrees > 0)
    with pytest.raises(ValueError, match="straight above"):
        tilted(dataclasses.replace(view, eye=(0.0, 5.0, -0.3)), 1.0)


def test_views_script_marks_the_views_that_miss(ctx):
    """scripts/ssr_views.py at mirror_floor/high: turned by 0° it is the test view (the same P / R as the frame of
    the view itself); a turned view is marked where its own figures miss a target (orbited by -1.25° it did when
    this was written: P 0.974, the box edges of test_mirror_precision_holds_around_the_high_view), and the
    summary counts the views that meet each target."""
    from scripts import ssr_views

    scene = S.SSR_SCENES["mirror_floor"]()
    at_view = ssr_views.measure_turned(ctx, scene, "high", "tilt", 0.0)
    frame = Frame(ctx, scene, "high")
    try:
        ssr, hit, _ = frame.ssr()
        own = frame.metrics(ssr, hit, frame.mirror_reference())["inside"]
    finally:
        frame.release()
    assert at_view.measurement.mirror["precision"] == own["precision"]
    assert at_view.measurement.mirror["recall"] == own["recall"]
    assert at_view.mirror_met() and at_view.glossy_met() is None  # no glossy pixel on the mirror floor
    turned = ssr_views.measure_turned(ctx, scene, "high", "orbit", -1.25)
    print(f"\n{ssr_views.format_line(at_view)}\n{ssr_views.format_line(turned)}")
    mirror = turned.measurement.mirror
    meets = mirror["precision"] >= M.MIN_PRECISION and mirror["recall"] >= M.MIN_RECALL
    assert turned.mirror_met() == meets and ("misses mirror" in ssr_views.format_line(turned)) == (not meets)
    worse = dataclasses.replace(turned, measurement=dataclasses.replace(
        turned.measurement, mirror={**mirror, "precision": M.MIN_PRECISION - 1e-4}))
    assert "misses mirror" in ssr_views.format_line(worse) and "misses" not in ssr_views.format_line(at_view)
    assert ssr_views.summary([at_view, worse]) == [
        "mirror_floor/high tilt: mirror P ≥ 0.98, R ≥ 0.95 on 1 of 1 views",
        "mirror_floor/high orbit: mirror P ≥ 0.98, R ≥ 0.95 on 0 of 1 views"]
    # a bin is judged as the tests judge it: from MIN_BIN_PIXELS judged pixels up
    for count in (M.MIN_BIN_PIXELS - 1, M.MIN_BIN_PIXELS):
        row = M.GlossyRow("0.1–0.2", count, 2 * M.MAX_GLOSSY_ERROR, 1.0, 0.5, 0.5, 0, float("nan"))
        glossy = dataclasses.replace(at_view, measurement=dataclasses.replace(
            at_view.measurement, bins={**at_view.measurement.bins, (0.1, 0.2): row}))
        line = ssr_views.format_line(glossy)
        judged = count >= M.MIN_BIN_PIXELS
        assert glossy.glossy_met() is (False if judged else None), line
        assert ("misses glossy" in line) == judged and ("not judged" in line) == (not judged), line


def test_hits_are_the_visible_surface_at_their_pixel(ctx, frames):
    """Every hit lies on the surface the G-buffer shows where it projects: its view depth within the depth
    range of that pixel's tangent plane over the pixel (Hi-Z level 0: nearest, farthest), or of a
    neighbour's (a crossing may lie up to PLANE_PX beyond the hit pixel, on the same surface), give or
    take a pixel footprint. A ray that ran into an object's hidden side is no hit. Every ray counts: the
    full-resolution ones and the half-resolution pass's (the balls' and boxes' lobe rays)."""
    from runtime.passes.ssr.hiz import HiZPyramid

    for scene_name, view in (("mirror_floor", "main"), ("mirror_floor", "high"), ("screen_edge", "main")):
        frame = frames(scene_name, view)
        ssr, hit, _ = frame.ssr()
        hiz = HiZPyramid(ctx, frame.camera.size)
        try:
            hiz.build(frame.resources["position"], frame.resources["normal"], frame.camera)
            ph, w = hiz.padded[1], frame.camera.size[0]
            h = frame.camera.size[1]
            near, far = hiz.read(0, 0)[ph - h:, :w], hiz.read(0, 1)[ph - h:, :w]
        finally:
            hiz.release()
        hits = ssr[..., 3] > 0.5
        points = frame.hit_points()
        q = R.project(points, frame.camera)
        depth = R.view_depth(points, frame.camera)
        slack = 1.5 * depth / (frame.camera.proj[1, 1] * 0.5 * h)  # 1.5 pixel footprints
        on_surface = np.zeros(len(q), bool)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                x = np.clip(np.floor(q[:, 0]).astype(int) + dx, 0, w - 1)
                y = np.clip(np.floor(q[:, 1]).astype(int) + dy, 0, h - 1)
                covered = frame.covered[y, x]
                on_surface |= covered & (depth >= near[y, x] - slack) & (depth <= far[y, x] + slack)
        print(f"\n{scene_name}/{view}: {on_surface.mean():.4f} of {len(points)} hits on the visible surface "
              f"({hits.sum()} at full resolution)")
        assert on_surface.mean() >= 0.999
        # the reference agrees: of the rays whose true hit is hidden or off screen, next to none hit
        ref = frame.mirror_reference()
        assert (hits & ref.hidden_or_offscreen).sum() <= 0.02 * hits.sum()


def test_hiz_and_linear_agree(frames):
    frame = frames("mirror_floor", "main")
    a_hiz, h_hiz, _ = frame.ssr(trace="hiz")
    a_lin, h_lin, _ = frame.ssr(trace="linear")
    hit_hiz, hit_lin = a_hiz[..., 3] > 0.5, a_lin[..., 3] > 0.5
    both = hit_hiz & hit_lin
    either = hit_hiz | hit_lin
    q_hiz, q_lin = R.project(h_hiz[..., :3], frame.camera), R.project(h_lin[..., :3], frame.camera)
    close = np.linalg.norm(q_hiz - q_lin, axis=-1)[both] <= 1.5
    print(f"\nhiz vs linear: hits {hit_hiz.sum()} / {hit_lin.sum()}, agree {both.sum() / either.sum():.4f}, "
          f"same landing {close.mean():.4f}")
    assert both.sum() / either.sum() >= 0.95
    assert close.mean() >= 0.99
    ref = frame.mirror_reference()
    for a, h in ((a_hiz, h_hiz), (a_lin, h_lin)):
        inside = frame.metrics(a, h, ref)["inside"]
        assert inside["precision"] >= 0.985 and inside["recall"] >= 0.97


@pytest.mark.parametrize("scene_name, view", [("mirror_floor", "grazing"), ("roughness_strips", "grazing"),
                                              ("curved_receivers", "above")])
def test_hiz_walk_levels_change_only_the_iterations(frames, monkeypatch, scene_name, view):
    """The Hi-Z walk skips only cells the ray cannot cross, so how far it climbs after a passed cell
    (trace.HIZ_UP_LEVELS, HIZ_ALIGNED_CLIMB) changes how many iterations a ray takes, not where it lands: with a
    budget no ray reaches (SSR_MAX_STEPS), the default walk's ssr and ssr_hit, and the other climb's, are those of
    a walk that never leaves level 0 (HIZ_UP_LEVELS 0: every pixel along the ray tested in turn), bit for bit. At the default budget
    (96 iterations) at most a few rays run out before their hit."""
    from penumbra_core.render_settings import SSR_MAX_STEPS
    from runtime.passes.ssr import trace as T

    frame = frames(scene_name, view)
    default = T.HIZ_UP_LEVELS
    monkeypatch.setattr(T, "HIZ_UP_LEVELS", 0)
    a_0, h_0, _ = frame.ssr(steps=SSR_MAX_STEPS)
    monkeypatch.setattr(T, "HIZ_UP_LEVELS", default)
    a_d, h_d, _ = frame.ssr(steps=SSR_MAX_STEPS)
    a_b, h_b, _ = frame.ssr()
    monkeypatch.setattr(T, "HIZ_ALIGNED_CLIMB", not T.HIZ_ALIGNED_CLIMB)  # the other climb
    a_o, h_o, _ = frame.ssr(steps=SSR_MAX_STEPS)
    hits = h_0[..., 3] > 0
    budget = np.any(h_b != h_0, axis=-1)
    print(f"\n{scene_name}/{view}: {hits.sum()} hits; at the default budget {budget.sum()} pixels differ")
    assert default >= 1 and hits.sum() > 1000
    assert np.array_equal(a_d, a_0) and np.array_equal(h_d, h_0)
    assert np.array_equal(a_o, a_0) and np.array_equal(h_o, h_0)
    assert budget.sum() <= 0.005 * hits.sum()  # measured: 0 / 3 / 7 pixels (of 3937 / 6053 / 2374 hits)


def test_misses_background_and_rough_pixels_have_zero_confidence(frames):
    frame = frames("mirror_floor", "main")
    ssr, hit, ray = frame.ssr()
    assert np.all(ssr[~frame.covered] == 0.0) and np.all(hit[~frame.covered] == 0.0)
    rough = frame.covered & (frame.roughness >= CUTOFF)
    assert np.all(ssr[rough][:, 3] == 0.0)
    a = ssr[..., 3]
    assert a.min() >= 0.0 and a.max() <= 1.0
    miss = a == 0.0
    assert np.all(ssr[miss] == 0.0) and np.all(ray[miss] == 0.0)
    ref = frame.mirror_reference()
    # rays that truly see the sky: almost never a hit (measured 0.26 % of them)
    false_on_miss = (a > 0.5) & ref.miss
    print(f"\nfalse hits on true misses: {false_on_miss.sum()} of {ref.miss.sum()}")
    assert false_on_miss.sum() <= 0.005 * ref.miss.sum()
    # the ray length is the distance to the reported hit
    hits = a > 0.5
    length = np.linalg.norm(hit[..., :3] - frame.aov["position"][..., :3], axis=-1)
    np.testing.assert_allclose(ray[hits], length[hits], rtol=1e-3, atol=1e-4)


def test_rough_pixels_send_no_ray(frames):
    frame = frames("glossy_floor_0.4", "main")
    ssr, _, _ = frame.ssr(roughness_cutoff=0.3)
    assert (frame.roughness > 0.3).any()
    assert np.all(ssr[frame.roughness >= 0.3][:, 3] == 0.0)


def test_thin_slab_thickness(frames):
    """The slab is 2 cm thick. Rays that pass behind it cross neither its front nor its back in screen
    space; with the default 15 cm they stop there (blocked: a miss, never a wrong colour), with 1 cm
    they march on. Measured P 0.995 / R 0.995 with both (the tangent-plane test, not the thickness,
    finds the hits): precision stays >= 0.99 either way, and no hit lands on the wrong one of slab
    and wall."""
    frame = frames("thin_slab", "main")
    ref = frame.mirror_reference()
    figures = {}
    for thickness in (0.15, 0.01):
        ssr, hit, _ = frame.ssr(thickness=thickness)
        m = frame.metrics(ssr, hit, ref)
        figures[thickness] = m["inside"]
        print(f"\nthin slab, thickness {thickness}: P {m['inside']['precision']:.4f} R {m['inside']['recall']:.4f} "
              f"false hits on hidden {m['inside']['false_hits_on_hidden']}")
    for thickness, inside in figures.items():
        assert inside["precision"] >= 0.99
    # no ray reports a hit on the slab where the reference hits the wall behind it (or the reverse)
    ssr, hit, _ = frame.ssr()
    slab_z = -0.5
    on_slab_ssr = np.abs(hit[..., 2] - slab_z) < 0.02
    on_slab_ref = np.abs(ref.hit[..., 2] - slab_z) < 0.02
    both = (ssr[..., 3] > 0.5) & ref.on_screen
    assert (both & (on_slab_ssr != on_slab_ref)).sum() <= 0.005 * both.sum()


def test_screen_edge(frames):
    frame = frames("screen_edge", "main")
    ref = frame.mirror_reference()
    ssr, hit, _ = frame.ssr()
    a = ssr[..., 3]
    # rays whose true hit lies outside the frame are misses (they leave the screen)
    outside = ref.outside & ref.traced
    assert outside.any()
    print(f"\nscreen edge: {outside.sum()} rays land outside the frame, {(a[outside] > 0.5).sum()} SSR hits there")
    assert (a[outside] > 0.5).sum() <= 0.01 * outside.sum()
    # the confidence fades at the border: no mirror-ray hit lands within 1 % of it, hits near it have A < 1
    # (the glossy pixels' lobe rays fade over LOBE_EDGE_FADE, 1 %)
    q = R.project(hit[..., :3], frame.camera)
    hits = (a > 0.5) & frame.mirror_traced
    w, h = frame.camera.size
    margin = np.minimum(np.minimum(q[..., 0], w - q[..., 0]) / w, np.minimum(q[..., 1], h - q[..., 1]) / h)
    assert not np.any(hits & (margin < 0.01))
    near = hits & (margin < 0.025)
    assert np.all(a[near] < 1.0)


def test_ssr_off_beauty_equals_lit(frames):
    for scene_name in ("mirror_floor", "glossy_floor_0.25"):
        frame = frames(scene_name, "main")
        beauty, reflection = frame.composite(None)
        lit = frame.aov["lit"]
        np.testing.assert_allclose(beauty[..., :3], lit, rtol=1e-5, atol=1e-6)
        assert np.array_equal(beauty[~frame.covered][:, :3], lit[~frame.covered])
        assert np.all(reflection[~frame.covered] == 0.0)
        # the reflection is the cube term: env_specular = (F0 A + B) × reflection
        assert np.all(reflection[frame.covered][:, 3] == 0.0)


def test_composite_with_ssr(frames):
    frame = frames("mirror_floor", "main")
    beauty, reflection = frame.composite(SSRSettings())
    lit = frame.aov["lit"]
    assert np.array_equal(beauty[~frame.covered][:, :3], lit[~frame.covered])
    # where SSR has no say (mask 0), beauty is lit
    none = frame.covered & (reflection[..., 3] == 0.0)
    np.testing.assert_allclose(beauty[none][:, :3], lit[none], rtol=1e-5, atol=1e-6)
    # on the mirror floor (metal, F0 ≈ base colour) with a full mask the beauty is about the hit colour
    ssr, _, _ = frame.ssr()
    mirror = frame.traced & (frame.roughness < 0.05) & (reflection[..., 3] > 0.99) & (ssr[..., 3] > 0.99)
    assert mirror.sum() > 500
    np.testing.assert_allclose(reflection[mirror][:, :3], ssr[mirror][:, :3], rtol=0.02, atol=1e-3)
    assert np.all(np.isfinite(beauty))


# (roughness, view) -> bound of the glossy reflection error (defaults: one lobe ray a pixel from roughness
# 0.1, the 4 x 4 resolve, the reference's lobe about the split sum's dominant direction; docs/ssr.md).
# Measured on pixel_subset's lattice (every position of the 4 x 4 sample pattern): 0.1: 0.022 / 0.018
# (main / high), 0.25: 0.031 / 0.024, 0.4: 0.037 / 0.031, 0.5: 0.047 / 0.033 (wall / high); on the earlier
# square lattice, before the horizon share and the 2-pixel stride, 0.025 / 0.019, 0.039 / 0.036,
# 0.039 / 0.037, 0.044 / 0.037. Issue 18's target: <= 0.05 in every bin from 0.1 to 0.5.
GLOSSY_BOUNDS = {
    (0.1, "main"): 0.028, (0.1, "high"): 0.023,
    (0.25, "main"): 0.037, (0.25, "high"): 0.030,
    (0.4, "main"): 0.043, (0.4, "high"): 0.038,
    (0.5, "wall"): 0.05, (0.5, "high"): 0.038,
}


@pytest.mark.parametrize("roughness,view", list(GLOSSY_BOUNDS))
def test_glossy_reflection_against_reference(frames, roughness, view):
    frame = frames(f"glossy_floor_{roughness:g}", view)
    floor = frame.covered & (np.abs(frame.roughness - roughness) < 0.01) \
        & (np.abs(frame.aov["position"][..., 1]) < 1e-3)  # floor pixels (the objects are 0.5 too)
    ref = R.glossy_reference(frame.aov["position"], frame.aov["normal"], frame.roughness, frame.camera,
                             frame.scene, frame.aov["lit"], frame.scene.environment, samples=128, pixels=1500,
                             covered=floor, hit_radiance=frame.hit_shading())
    judged = ref.evaluated & (ref.below_horizon_fraction < 0.05)
    errors, masks = {}, {}
    for name, settings in (("cube", None), ("premultiplied", SSRSettings()),
                           ("original", SSRSettings(mip_filter="original"))):
        _, reflection = frame.composite(settings)
        errors[name] = R.reflection_error(reflection, ref, frame.roughness, judged, bins=((0.05, 0.6),))[(0.05, 0.6)]
        masks[name] = float(reflection[..., 3][judged].mean())
    # the reference's share on screen is above the floor's horizon (under it the split sum's cube stands, as in
    # the resolve: ssr_reference.glossy_reference, below_horizon="environment")
    fraction = float(ref.on_screen_fraction[judged].mean())
    print(f"\nglossy {roughness} {view}: " + ", ".join(f"{k} {v['error']:.4f}" for k, v in errors.items())
          + f" ({errors['cube']['pixels']} px); mask {masks['premultiplied']:.3f} vs on-screen lobe above the "
            f"horizon {fraction:.3f}")
    assert errors["cube"]["pixels"] >= 100
    assert errors["premultiplied"]["error"] <= GLOSSY_BOUNDS[(roughness, view)]
    assert errors["premultiplied"]["error"] <= errors["original"]["error"] + 1e-3
    assert errors["premultiplied"]["error"] < 0.3 * errors["cube"]["error"]
    # mask calibration: the mask is the on-screen share of the lobe above the horizon (measured within 0.039)
    assert abs(masks["premultiplied"] - fraction) <= 0.045


def test_lobe_rays_against_the_mirror_ray_alone(frames):
    """The departure from the single-ray technique, on the rough floor: with one mirror ray a pixel the
    mask is a fraction of the lobe's on-screen share (0.265 against 0.314) and the error 6.3 %; one lobe
    ray a pixel, resolved over the 4 x 4 block, brings both near the reference (mask 0.309, error 3.1 %).
    The stride growing with roughness changes the result by < 0.5 % of the reference."""
    roughness = 0.4
    frame = frames(f"glossy_floor_{roughness:g}", "high")
    floor = frame.covered & (np.abs(frame.roughness - roughness) < 0.01) & (np.abs(frame.aov["position"][..., 1]) < 1e-3)
    ref = R.glossy_reference(frame.aov["position"], frame.aov["normal"], frame.roughness, frame.camera,
                             frame.scene, frame.aov["lit"], frame.scene.environment, samples=128, pixels=1500,
                             covered=floor, hit_radiance=frame.hit_shading())
    judged = ref.evaluated & (ref.below_horizon_fraction < 0.05)
    fraction = float(ref.on_screen_fraction[judged].mean())
    result = {}
    for name, options in (("mirror", {"lobe_rays": 0}), ("lobe", {}), ("lobe, stride 1", {"hiz_stride_per_roughness": 0.0})):
        _, reflection = frame.composite(SSRSettings(), pass_options=options)
        error = R.reflection_error(reflection, ref, frame.roughness, judged, bins=((0.05, 0.6),))[(0.05, 0.6)]["error"]
        result[name] = (error, float(reflection[..., 3][judged].mean()))
    print("\n" + ", ".join(f"{k}: error {e:.4f} mask {m:.3f}" for k, (e, m) in result.items()) + f"; reference {fraction:.3f}")
    assert result["mirror"][1] < fraction - 0.04 and result["mirror"][0] > 1.5 * result["lobe"][0]
    assert abs(result["lobe"][1] - fraction) <= 0.05 and result["lobe"][0] <= 0.043
    assert abs(result["lobe"][0] - result["lobe, stride 1"][0]) <= 0.005


def test_mirror_pixels_keep_their_mirror_ray(frames):
    """Pixels below the lobe roughness (the mirror floor) send the mirror ray whether or not the glossy
    pixels (the balls and boxes, 0.5) send lobe rays: their ssr / ssr_hit are the same to the bit; the
    glossy pixels' hold the full-resolution lobe ray's hit with them (0 where the lobe ray is the
    half-resolution pass's), the mirror ray's without."""
    frame = frames("mirror_floor", "main")
    a0, h0, _ = frame.ssr(pass_options={"lobe_rays": 0})
    a1, h1, _ = frame.ssr()
    mirror, glossy = frame.mirror_traced, frame.traced & ~frame.mirror_traced
    assert mirror.sum() > 10000 and glossy.sum() > 1000
    np.testing.assert_array_equal(a0[mirror], a1[mirror])
    np.testing.assert_array_equal(h0[mirror], h1[mirror])
    assert np.any(a0[glossy] != a1[glossy])


def _nearest_plane_depth(frame, min_fraction, far=False):
    """Per pixel, the nearest view depth of its tangent plane at the 4 corners of its square (the eye rays
    through the corners met with the plane), clamped to [min_fraction × centre depth, centre depth];
    with ``far`` the farthest, clamped to [centre depth, centre depth / min_fraction]."""
    cam = frame.camera
    w, h = cam.size
    view = cam.view.astype(np.float64)
    p = frame.aov["position"][..., :3].astype(np.float64) @ view[:3, :3].T + view[:3, 3]
    n = frame.aov["normal"][..., :3].astype(np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12) @ view[:3, :3].T
    zc = -p[..., 2]
    pn = np.einsum("...k,...k->...", p, n)
    j, i = np.meshgrid(np.arange(w), np.arange(h))
    inv_max, inv_min = np.full((h, w), -np.inf), np.full((h, w), np.inf)
    for dx in (0.0, 1.0):
        for dy in (0.0, 1.0):
            d = np.stack([(2.0 * (j + dx) / w - 1.0) / cam.proj[0, 0], (1.0 - 2.0 * (i + dy) / h) / cam.proj[1, 1],
                          -np.ones((h, w))], axis=-1)  # eye ray through the corner, D.z = -1
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = np.einsum("...k,...k->...", d, n) / pn  # 1 / depth there
            inv_max, inv_min = np.maximum(inv_max, inv), np.minimum(inv_min, inv)
    with np.errstate(divide="ignore", invalid="ignore"):
        if far:  # beyond the clamp (or receding to infinity, 1 / depth <= 0): the clamp
            return np.where(inv_min > min_fraction / zc, 1.0 / inv_min, zc / min_fraction)
        return np.clip(1.0 / inv_max, min_fraction * zc, zc)


def test_hiz_pyramid_is_the_min_and_max_of_view_depth(ctx, frames):
    """Level 0: the nearest and farthest depth of each pixel's tangent plane over its square (what the
    trace may skip by: a ray in front of the nearest, or beyond the farthest + thickness); each level
    above: the min / max of the 2×2 below."""
    from runtime.passes.ssr.hiz import BACKGROUND_DEPTH, MIN_DEPTH_FRACTION, HiZPyramid

    frame = frames("mirror_floor", "main")
    hiz = HiZPyramid(ctx, frame.camera.size)
    try:
        hiz.build(frame.resources["position"], frame.resources["normal"], frame.camera)
        w, h = frame.camera.size
        level0 = hiz.read(0)
        pw, ph = hiz.padded
        depth = R.view_depth(frame.aov["position"][..., :3], frame.camera)
        nearest = _nearest_plane_depth(frame, MIN_DEPTH_FRACTION)
        expected = np.where(frame.covered, nearest, BACKGROUND_DEPTH)
        np.testing.assert_allclose(level0[ph - h:, :w], expected, rtol=1e-4)  # top row first: padding on top
        covered = level0[ph - h:, :w][frame.covered]
        assert np.all(covered <= depth[frame.covered] * (1 + 1e-5))  # never beyond the pixel's centre
        assert (covered < depth[frame.covered] * (1 - 1e-3)).mean() > 0.5  # tilted planes reach nearer
        far0 = hiz.read(0, 1)
        farthest = _nearest_plane_depth(frame, MIN_DEPTH_FRACTION, far=True)
        np.testing.assert_allclose(far0[ph - h:, :w], np.where(frame.covered, farthest, 0.0), rtol=1e-4)
        assert np.all(far0[ph - h:, :w][frame.covered] >= depth[frame.covered] * (1 - 1e-5))
        assert np.all(level0[:ph - h] == np.float32(BACKGROUND_DEPTH)) and np.all(level0[:, w:] == np.float32(BACKGROUND_DEPTH))
        previous = level0
        previous_far = far0
        for level in range(1, hiz.levels):
            current, current_far = hiz.read(level), hiz.read(level, 1)
            k = previous.reshape(current.shape[0], 2, current.shape[1], 2).min(axis=(1, 3))
            np.testing.assert_array_equal(current, k)
            k = previous_far.reshape(current.shape[0], 2, current.shape[1], 2).max(axis=(1, 3))
            np.testing.assert_array_equal(current_far, k)
            previous, previous_far = current, current_far
    finally:
        hiz.release()


@pytest.mark.parametrize("mip_filter", ["premultiplied", "original"])
def test_mip_chains_are_the_mirror_rays_blurred_level_by_level(ctx, frames, mip_filter):
    """The reflection mip chains (runtime/passes/ssr/mips.py; level 0 from a fragment pass into both chains'
    level 0, the levels above from the compute blur): level 0 is, per pixel, (c A, A) (premultiplied) or (c, A)
    and (s, L A, A, A s) from the trace's mirror ray (c, A), its length L and the reflecting surface s, to
    RGBA16F's rounding (one ulp); each level above the separable [1 3 3 1] / 8 blur of the one below (its 4 x 4 source
    texels clamped to the edge; the original rule: a 2 x 2 block of mask 0 copied), to float16 accumulation."""
    from runtime.passes.ssr import SSRPass

    frame = frames("mirror_floor", "main")
    ssr = SSRPass(ctx, frame.resources, SSRSettings(mip_filter=mip_filter))
    try:
        ssr.run(frame.camera)
        mips = ssr.mips
        w, h = frame.camera.size

        def level(chain, k):
            lw, lh = mips.level_size(k)
            return np.frombuffer(chain.read(level=k), np.float16).reshape(lh, lw, 4).astype(np.float32)

        mirror = np.frombuffer(ssr.resources["ssr"].read(), np.float32).reshape(h, w, 4)
        length = ssr.read_ray()[::-1]  # GL rows, as the chains
        material = frame.aov["material"][::-1]
        covered = frame.aov["position"][::-1, :, 3] > 0.5
        surface = (covered & (material[..., 1] < SSRSettings().roughness_cutoff)).astype(np.float32)
        m = mirror[..., 3]
        colour0 = np.dstack([mirror[..., :3] * m[..., None], m]) if mip_filter == "premultiplied" else mirror
        aux0 = np.dstack([surface, length * m, m, m * surface])
        assert (m > 0.5).sum() > 1000  # the mirror floor's hits
        half_ulp = 2.0 ** -10  # llvmpipe's float -> half conversion rounds toward zero: within one half-float ulp
        np.testing.assert_allclose(level(mips.colour, 0), colour0, rtol=half_ulp, atol=2.0 ** -24)
        np.testing.assert_allclose(level(mips.aux, 0), aux0, rtol=half_ulp, atol=2.0 ** -24)
        weights = np.array([0.125, 0.375, 0.375, 0.125], np.float32)
        for k in range(1, mips.levels):
            (lw, lh), (iw, ih) = mips.level_size(k), mips.level_size(k - 1)
            ys, xs = np.mgrid[0:lh, 0:lw]
            for chain in (mips.colour, mips.aux):
                below = level(chain, k - 1)
                blurred = np.zeros((lh, lw, 4), np.float32)
                box = np.zeros((lh, lw, 4), np.float32)
                for j in range(4):
                    for i in range(4):
                        texel = below[np.clip(2 * ys + j - 1, 0, ih - 1), np.clip(2 * xs + i - 1, 0, iw - 1)]
                        blurred += weights[i] * weights[j] * texel
                        if i in (1, 2) and j in (1, 2):
                            box += 0.25 * texel
                if chain is mips.colour and mip_filter == "original":
                    blurred = np.where(box[..., 3:] == 0.0, box, blurred)
                np.testing.assert_allclose(level(chain, k), blurred, rtol=2e-3, atol=1e-4)
    finally:
        ssr.release()


def test_renderer_aovs(ctx, frames):
    """The renderer wires the SSR passes: its AOVs are those of the passes built here, on the same frame."""
    from runtime.renderer import Renderer

    scene = S.mirror_floor()
    renderer = Renderer(ctx, scene, S.SIZE, ssr=SSRSettings())
    try:
        assert {"ssr", "ssr_hit", "reflection", "ssr_source"} <= set(renderer.aov_names())
        renderer.render(renderer.camera("main"))
        frame = frames("mirror_floor", "main")
        ssr, hit, _ = frame.ssr()
        _, reflection = frame.composite(SSRSettings())
        np.testing.assert_allclose(renderer.aov("ssr_source")[..., :3], frame.aov["lit"], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(renderer.aov("ssr"), ssr, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(renderer.aov("ssr_hit"), hit, rtol=1e-5, atol=1e-6)
        assert renderer.aov("reflection").shape == (S.SIZE[1], S.SIZE[0], 3)
        np.testing.assert_allclose(renderer.aov("reflection"), reflection[..., :3], rtol=1e-3, atol=1e-4)
        assert (ssr[..., 3] > 0.5).sum() > 1000
    finally:
        renderer.release()


def test_ssr_follows_the_lights(ctx):
    """The SSR pass re-shades its hits with the renderer's lights: it reads the lighting's ``direct`` and each
    light's visibility, takes a moved light (``Renderer.set_light``: its hits' radiance changes, and equals a
    renderer built with the moved light) and a replaced shadow pass's visibility (``set_shadow_method``)."""
    import dataclasses

    from runtime.renderer import Renderer

    scene = S.mirror_floor()
    size = (128, 72)
    renderer = Renderer(ctx, scene, size, ssr=SSRSettings())
    moved = dataclasses.replace(scene.lights[0], position=(-2.0, 2.0, 1.0))
    fresh = Renderer(ctx, dataclasses.replace(scene, lights=[moved]), size, ssr=SSRSettings())
    try:
        ssr = renderer.pass_named("ssr")
        assert {"direct", "visibility:key"} <= set(ssr.inputs)
        camera = renderer.camera("main")
        renderer.render(camera)
        before = renderer.aov("ssr")
        renderer.set_light(moved)
        assert ssr.lights == [moved]
        renderer.render(camera)
        after = renderer.aov("ssr")
        hits = after[..., 3] > 0.5
        assert hits.sum() > 300 and np.abs(after[hits] - before[hits]).max() > 0.01
        fresh.render(camera)
        np.testing.assert_allclose(after, fresh.aov("ssr"), rtol=1e-5, atol=1e-6)
        renderer.set_shadow_method("key", "volume")
        assert ssr.visibility[0] is renderer.resources["visibility:key"]
        renderer.render(camera)
    finally:
        fresh.release()
        renderer.release()


@pytest.mark.parametrize("scene_name,view", [("mirror_floor", "main"), ("roughness_strips", "high")])
def test_back_layer_is_the_nearest_surface_behind(ctx, frames, scene_name, view):
    """The second depth layer (runtime/passes/ssr/back_depth.py) against Embree: from each visible point, the
    eye ray continued (1 mm on) meets the surface behind. Where that surface faces away from the eye (its
    triangle's vertex normals, outward: the object's back) the layer holds its depth; where it faces the eye
    (another object's front: the visible one ended within the layer's separation, as at the shelf's front edge
    on strips/high with the floor 1.7 m behind) the visible depth x (1 + SEPARATION), or the surface's own depth
    where a back face lies on it (a box's bottom on the floor, which the layer prefers); each within 1 % of the
    depth on 99 % of the pixels (the layer rasterizes the same triangles). Where it meets nothing, 0."""
    from runtime.gl.readback import read_texture
    from runtime.passes.ssr.back_depth import SEPARATION, BackDepthLayer

    frame = frames(scene_name, view)
    layer = BackDepthLayer(ctx, frame.gpu_scene, frame.camera.size)
    try:
        layer.run(frame.resources["position"], frame.camera)
        back = read_texture(layer.texture)[..., 0].astype(np.float64)
    finally:
        layer.release()
    front = frame.aov["position"][..., :3][frame.covered].astype(np.float64)
    view = front - np.asarray(frame.camera.eye, np.float64)
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    tracer = R._tracer(frame.scene)
    t, triangle = tracer.first_hit(front + 1e-3 * view, view)
    behind = np.isfinite(t)
    normals = np.concatenate([np.asarray(m.normals, np.float64) for m in frame.scene.meshes])
    faces_away = np.einsum("nc,nc->n", normals[tracer.faces[np.maximum(triangle, 0)]].sum(axis=1), view) > 0.0
    surface = R.view_depth(front + view * np.where(behind, t + 1e-3, 0.0)[:, None], frame.camera)
    ended = R.view_depth(front, frame.camera) * (1.0 + SEPARATION)
    got = back[frame.covered]
    at_surface = np.abs(got - surface) <= 0.01 * surface
    at_front = np.abs(got - ended) <= 0.01 * ended
    close = np.where(faces_away, at_surface, at_surface | at_front)
    print(f"\nback layer: {behind.sum()} of {behind.size} visible points have a surface behind "
          f"({(behind & ~faces_away).sum()} facing the eye, {(behind & ~faces_away & at_front).sum()} of them ended "
          f"at the front); {close[behind].mean():.4f} within 1 %, {(got[~behind] == 0).mean():.4f} of the rest 0")
    assert behind.sum() > 1000 and (~behind).sum() > 1000  # the balls and boxes; the floor
    assert close[behind].mean() >= 0.99
    assert (got[~behind] == 0.0).mean() >= 0.99
    if scene_name == "roughness_strips":  # the shelf's and the boxes' edges seen from above
        assert (behind & ~faces_away & at_front & ~at_surface).sum() > 10


def test_back_layer_keeps_the_mirror_figures(frames):
    """With the back layer the trace knows each ball's and box's back instead of assuming 15 cm: floor rays
    that pass under a ball's visible front run into its hidden side instead of reporting what lies behind
    (measured on mirror_floor/main: P 0.987 -> 0.990, R 0.981 both ways), and a ray behind the 2 cm slab
    still passes it (thin_slab/main: P / R 0.9945 / 0.9940 both ways)."""
    for scene_name, view in (("mirror_floor", "main"), ("thin_slab", "main")):
        frame = frames(scene_name, view)
        ref = frame.mirror_reference()
        figures = {}
        for back_layer in (False, True):
            ssr, hit, _ = frame.ssr(back_layer=back_layer)
            figures[back_layer] = frame.metrics(ssr, hit, ref)["inside"]
        print(f"\n{scene_name}/{view}: P / R {figures[False]['precision']:.4f} / {figures[False]['recall']:.4f} "
              f"with the thickness, {figures[True]['precision']:.4f} / {figures[True]['recall']:.4f} with the back layer")
        assert figures[True]["precision"] >= figures[False]["precision"] - 0.001
        assert figures[True]["recall"] >= figures[False]["recall"] - 0.001
        if scene_name == "mirror_floor":
            assert figures[True]["precision"] >= figures[False]["precision"] + 0.002


# ----------------------------------------------------------------------------- pixel classes (issue 18's cost)

def _same_surface_turn(frame):
    """(H, W) GL rows (bottom first): the multi classes' turn of the surface per pixel (shaders/ssr/hiz_level0.frag
    ``same_surface_turn``), max over x and y of |n_e - n| for the quad partner e along the axis when it shows
    the same surface (covered, within two pixel footprints of the pixel's tangent plane, normals within
    acos(SAME_NORMAL_COS)), else for the pixel on the other side when that does; 0 where neither does."""
    from runtime.passes.ssr import hiz

    w, h = frame.camera.size
    n = frame.aov["normal"][::-1, :, :3].astype(np.float64)
    x = frame.aov["position"][::-1, :, :3].astype(np.float64)
    covered = frame.covered[::-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    view = np.asarray(frame.camera.view, np.float64)
    depth = -(x @ view[:3, :3].T + view[:3, 3])[..., 2]
    footprint = depth * 2.0 / (h * float(frame.camera.proj[1, 1]))
    turn = np.zeros((h, w))
    ys, xs = np.mgrid[0:h, 0:w]
    for axis in (0, 1):  # along x (columns), along y (rows)
        coord, size = (xs, w) if axis == 0 else (ys, h)
        best = np.zeros((h, w))
        found = np.zeros((h, w), bool)
        for side in (coord ^ 1, coord - np.where(coord % 2 == 0, 1, -1)):  # the partner, then the other side
            inside = (side >= 0) & (side < size)
            side = np.clip(side, 0, size - 1)
            qy, qx = (ys, side) if axis == 0 else (side, xs)
            n_q, x_q = n[qy, qx], x[qy, qx]
            same = inside & covered[qy, qx] & (np.abs(np.einsum("hwc,hwc->hw", x_q - x, n)) <= 2.0 * footprint) \
                & (np.einsum("hwc,hwc->hw", n_q, n) >= hiz.SAME_NORMAL_COS) & ~found
            best = np.where(same, np.linalg.norm(n_q - n, axis=-1), best)
            found |= same
        turn = np.maximum(turn, np.where(covered, best, 0.0))
    return turn


def _expected_classes(frame, cutoff=CUTOFF):
    """The pixel classes of runtime/passes/ssr/classes.py from the G-buffer, in numpy: none (background,
    roughness >= cutoff), mirror (< lobe roughness), half (>= half roughness, the normal turning by at
    most HALF_TURN * alpha against its 2 x 2 quad's covered neighbours along x and y, in GL window
    pixels), multi_fast / multi (the surface turning by more than multi.TURN[1] / [0] * alpha against the
    neighbours that show it: :func:`_same_surface_turn`; multi_fast also where alpha < multi.LOBE_PX times one
    pixel's footprint at unit depth), else glossy. Top row first."""
    from runtime.passes.ssr import classes as C
    from runtime.passes.ssr import multi as MT
    from runtime.passes.ssr import trace as T

    w, h = frame.camera.size
    n = frame.aov["normal"][::-1, :, :3].astype(np.float32)  # GL rows (bottom first): the quads' pairing
    covered = frame.covered[::-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    x, y = np.arange(w) ^ 1, np.arange(h) ^ 1
    turn_x = np.where(covered[:, x], np.linalg.norm(n - n[:, x], axis=-1), 0.0)  # a background neighbour: 0
    turn_y = np.where(covered[y], np.linalg.norm(n - n[y], axis=-1), 0.0)
    turn = np.maximum(turn_x, turn_y)[::-1]
    same_turn = _same_surface_turn(frame)[::-1]
    r = frame.roughness
    alpha = r * r
    half = (r >= T.HALF_ROUGHNESS) & (turn <= T.HALF_TURN * alpha)
    pixel_angle = 2.0 / (h * float(frame.camera.proj[1, 1]))
    expected = np.where((same_turn > MT.TURN[1] * alpha) | (alpha < MT.LOBE_PX * pixel_angle), C.MULTI_FAST,
                        np.where(same_turn > MT.TURN[0] * alpha, C.MULTI, C.GLOSSY))
    expected = np.where(half, C.HALF, expected)
    expected = np.where(r < T.LOBE_ROUGHNESS, C.MIRROR, expected)
    return np.where(frame.covered & (r < cutoff), expected, C.NONE).astype(np.float32)


@pytest.fixture(scope="module")
def classified(ctx, frames):
    """(scene, view) -> (frame, classes, half classes, (origin, ray, value) of the half-resolution pass,
    mirror flag) of the default SSR pass."""
    from runtime.passes.ssr import SSRPass

    made = {}

    def get(scene_name, view):
        if (scene_name, view) not in made:
            frame = frames(scene_name, view)
            ssr = SSRPass(ctx, frame.resources, SSRSettings())
            try:
                ssr.run(frame.camera)
                made[(scene_name, view)] = (frame, ssr.classes.read(), ssr.classes.read(half=True), ssr.read_half(),
                                            int(np.frombuffer(ssr.classes.flags.read(), np.uint32)[0]))
            finally:
                ssr.release()
        return made[(scene_name, view)]

    return get


CLASS_VIEWS = [("curved_receivers", "main"), ("roughness_strips", "high"), ("mirror_floor", "main"),
               ("roughness_strips", "grazing")]


@pytest.mark.parametrize("scene_name,view", CLASS_VIEWS)
def test_pixel_classes_follow_roughness_and_the_surface_turn(classified, scene_name, view):
    """The class buffer (depth codes) holds each pixel's class as the G-buffer decides it (numpy), up to
    float rounding at the turn threshold; the half-resolution buffer is HALF exactly where a pixel of
    the texel's 2 x 2 block is; the mirror flag is set exactly when a pixel sends the mirror ray."""
    from runtime.passes.ssr import classes as C

    frame, codes, half_codes, _, flag = classified(scene_name, view)
    expected = _expected_classes(frame)
    agree = np.isclose(codes, expected, atol=1e-3)
    shares = {C.NAMES[c]: float(C.is_class(codes, c).mean()) for c in C.NAMES}
    print(f"\n{scene_name}/{view}: classes agree on {agree.mean():.5f}; shares {shares}")
    assert agree.mean() >= 0.999 and np.all(agree[~frame.covered])
    assert shares["half"] > 0.01 and shares["glossy"] > 0.01
    if scene_name == "curved_receivers":
        assert shares["multi"] > 0.01 and shares["multi_fast"] > 0.01
    if scene_name == "roughness_strips":  # the 0.13 strip: multi_fast for its lobe's width alone (flat)
        assert shares["multi_fast"] > 0.01 and shares["multi"] == 0.0
    assert flag == int(shares["mirror"] > 0)
    h, w = codes.shape
    gl = C.is_class(codes[::-1], C.HALF)  # GL rows: texel t holds pixels 2t + {0, 1}^2
    blocks = np.zeros(half_codes.shape, bool)
    for dy in (0, 1):
        for dx in (0, 1):
            blocks[: (h - dy + 1) // 2, : (w - dx + 1) // 2] |= gl[dy::2, dx::2]
    assert np.array_equal(np.isclose(half_codes[::-1], C.HALF, atol=1e-3), blocks)


@pytest.mark.parametrize("scene_name,view", CLASS_VIEWS[:2])
def test_half_resolution_texels_trace_a_half_pixel_of_their_block(classified, scene_name, view):
    """Each texel whose block holds a HALF pixel traces one (its ray record is set), from the world
    point of the first HALF pixel of its block in the order that starts at another corner on each
    texel of a 2 x 2 of texels ((0,0), (1,1), (1,0), (0,1)); no other texel traces; and within
    every 2 x 2 of texels whose blocks are all HALF the four rays leave from four different corners."""
    from runtime.passes.ssr import classes as C

    frame, codes, half_codes, (origin, ray, _), _ = classified(scene_name, view)
    h, w = codes.shape
    gl_half = C.is_class(codes[::-1], C.HALF)
    position = frame.aov["position"][::-1, :, :3]
    origin, ray = origin[::-1], ray[::-1]
    traced = ray[..., 3] != 0.0
    assert np.array_equal(traced, np.isclose(half_codes[::-1], C.HALF, atol=1e-3))
    corners = [(0, 0), (1, 1), (1, 0), (0, 1)]
    chosen = np.full(traced.shape, -1)
    for ty, tx in zip(*np.nonzero(traced)):
        first = (ty & 1) * 2 + (tx & 1)
        for k in range(4):
            cx, cy = corners[(first + k) & 3]
            x, y = 2 * tx + cx, 2 * ty + cy
            if x < w and y < h and gl_half[y, x]:
                chosen[ty, tx] = (first + k) & 3
                np.testing.assert_array_equal(origin[ty, tx], position[y, x])
                break
    assert np.all(chosen[traced] >= 0)
    full = np.isclose(half_codes[::-1], C.HALF, atol=1e-3)
    quads = 0
    for ty in range(0, chosen.shape[0] - 1, 2):
        for tx in range(0, chosen.shape[1] - 1, 2):
            block = gl_half[2 * ty:2 * ty + 4, 2 * tx:2 * tx + 4]
            if block.shape == (4, 4) and block.all():
                quads += 1
                assert sorted(chosen[ty:ty + 2, tx:tx + 2].ravel()) == [0, 1, 2, 3]
    assert quads > 20 and full.any()


def test_multi_pass_with_one_ray_is_the_one_ray_estimator(ctx, frames):
    """The multi classes (runtime/passes/ssr/multi.py): their first ray is the one a glossy pixel sends (the
    neighbours' resolve reads the same rays with and without the multi pass: sample_ray and sample_value
    bit for bit, on every pixel), and with one ray a pixel (``multi_rays=(1, 1)``, no more on wide lobes) the
    pass's own sums and ``resolve_multi`` give the reflection of the single-ray resolve (``multi_rays=(0, 0)``:
    those pixels are glossy), to float rounding on the multi pixels and exactly elsewhere."""
    from runtime.passes.ssr import SSRPass
    from runtime.passes.ssr import classes as C

    frame = frames("curved_receivers", "above")
    samples, codes = {}, None
    for rays in ((0, 0), (4, 16)):
        ssr = SSRPass(ctx, frame.resources, SSRSettings(), multi_rays=rays)
        try:
            ssr.run(frame.camera)
            samples[rays] = ssr.read_samples()
            if rays != (0, 0):
                codes = ssr.classes.read()
        finally:
            ssr.release()
    several = C.is_class(codes, C.MULTI, C.MULTI_FAST)
    assert several.sum() > 1000
    for one, many in zip(samples[(0, 0)], samples[(4, 16)]):
        assert np.array_equal(one, many)
    _, single = frame.composite(SSRSettings(), pass_options={"multi_rays": (0, 0)})
    _, one_ray = frame.composite(SSRSettings(), pass_options={"multi_rays": (1, 1), "multi_wide": NO_WIDE})
    assert np.array_equal(single[~several], one_ray[~several])
    np.testing.assert_allclose(one_ray[several], single[several], rtol=1e-5, atol=1e-6)
    assert single[several][:, 3].max() > 0.5  # the pixels' rays hit things


def _multi_sums(ctx, frame, **options):
    """(sum (H, W, 4), weight (H, W), class codes (H, W)), GL rows: the multi pass's sums with these SSRPass options."""
    from runtime.passes.ssr import SSRPass

    ssr = SSRPass(ctx, frame.resources, SSRSettings(), **options)
    try:
        ssr.run(frame.camera)
        w, h = ssr.multi.sum.size
        return (np.frombuffer(ssr.multi.sum.read(), np.float32).reshape(h, w, 4),
                np.frombuffer(ssr.multi.weight.read(), np.float32).reshape(h, w), ssr.classes.read()[::-1])
    finally:
        ssr.release()


def test_multi_pass_sends_more_rays_on_wide_lobes(ctx, frames):
    """multi.WIDE: a pixel of either multi class whose roughness is WIDE[0] or more has the sums of the pass whose
    classes send at least WIDE[1] rays (max(multi.RAYS[i], WIDE[1])); every other pixel those of the pass without
    WIDE, bit for bit (the k-th ray of a pixel is the same whatever its count). On the curved receivers seen from above, the torus at 0.33 and
    the cylinder at 0.48 are such pixels."""
    from runtime.passes.ssr import classes as C
    from runtime.passes.ssr import multi as MT

    frame = frames("curved_receivers", "above")
    assert 0.0 < MT.WIDE[0] <= 1.0 and MT.WIDE[1] > max(MT.RAYS[0], 1)
    sum_wide, weight_wide, codes = _multi_sums(ctx, frame)
    sum_narrow, weight_narrow, _ = _multi_sums(ctx, frame, multi_wide=NO_WIDE)
    many = tuple(max(rays, MT.WIDE[1]) for rays in MT.RAYS)
    sum_many, weight_many, _ = _multi_sums(ctx, frame, multi_rays=many, multi_wide=NO_WIDE)
    roughness = frame.roughness[::-1]  # GL rows, as the sums
    multi = C.is_class(codes, C.MULTI, C.MULTI_FAST)
    wide = multi & (roughness >= MT.WIDE[0])
    assert (wide & C.is_class(codes, C.MULTI)).sum() > 200 and (multi & ~wide).sum() > 200
    assert np.array_equal(sum_wide[wide], sum_many[wide]) and np.array_equal(weight_wide[wide], weight_many[wide])
    assert np.array_equal(sum_wide[~wide], sum_narrow[~wide])
    assert np.array_equal(weight_wide[~wide], weight_narrow[~wide])
    changed = wide & np.any(sum_narrow != sum_many, axis=-1)
    assert changed.sum() > 100  # the extra rays add hits


def test_multi_pass_stops_after_misses(ctx, frames):
    """The stop after misses (multi.MISS_STOP): against the multi pass without it (``multi_miss_stop=(0, 0)``),
    a multi pixel's own sums change exactly where none of its first n rays (n its class's stop) added a hit
    to the sum, which the pass with n rays a pixel and no stop shows (``multi_rays=MISS_STOP``: the k-th ray
    of a pixel is the same whatever its count); there the sum is 0 and the weight that of the first n rays
    times rays / n, and every other pixel keeps its sums bit for bit (without multi.WIDE's rays on wide lobes, so
    that each class's pixels send its count)."""
    from runtime.passes.ssr import classes as C
    from runtime.passes.ssr import multi as MT

    frame = frames("curved_receivers", "above")
    sums = {}
    for name, rays, stop in (("full", MT.RAYS, (0, 0)), ("stopped", MT.RAYS, MT.MISS_STOP),
                             ("first", MT.MISS_STOP, (0, 0))):
        total, weight, codes = _multi_sums(ctx, frame, multi_rays=rays, multi_miss_stop=stop, multi_wide=NO_WIDE)
        sums[name] = (total, weight)
    stops = np.zeros(codes.shape, bool)
    scale = np.zeros(codes.shape)
    for code, rays, n in zip((C.MULTI, C.MULTI_FAST), MT.RAYS, MT.MISS_STOP):
        pixels = C.is_class(codes, code) & (0 < n < rays)
        stops |= pixels & (sums["first"][0][..., 3] == 0.0)
        scale[pixels] = rays / n
    assert stops.sum() > 300  # in both classes
    assert all((stops & C.is_class(codes, c)).any() for c in (C.MULTI, C.MULTI_FAST))
    (sum_full, weight_full), (sum_stop, weight_stop) = sums["full"], sums["stopped"]
    assert np.array_equal(sum_stop[~stops], sum_full[~stops])
    assert np.array_equal(weight_stop[~stops], weight_full[~stops])
    assert np.all(sum_stop[stops] == 0.0)
    np.testing.assert_allclose(weight_stop[stops], sums["first"][1][stops] * scale[stops], rtol=1e-6)
    assert np.any(weight_stop[stops] != weight_full[stops])  # the stop changed something


@pytest.mark.parametrize("scene_name,view", [("roughness_strips", "high"), ("curved_receivers", "main")])
def test_half_resolution_layout_traces_the_same_rays(ctx, frames, monkeypatch, scene_name, view):
    """The half-resolution trace's sample-major layout (trace.HALF_TILE, shaders/ssr/half_layout.glsl)
    only changes which fragment traces which texel: against the texel layout (HALF_TILE 0) the same
    texels trace, each the same ray (origin, hit or direction, density, value bit for bit: without an
    environment no lookup depends on the SIMD neighbours), and the half class buffer reads back the
    same. The sample-major tiles (those whose pixels are all HALF: 4-5 of the 8 x 4 complete 16-texel
    tiles of the 256 x 144 frame's 128 x 72 texels) sit beside partly HALF ones and a partial row."""
    from runtime.passes.ssr import SSRPass
    from runtime.passes.ssr import trace as T

    frame = frames(scene_name, view)
    made = {}
    for tile in (0, T.HALF_TILE):
        monkeypatch.setattr(T, "HALF_TILE", tile)
        ssr = SSRPass(ctx, frame.resources, SSRSettings())
        try:
            ssr.run(frame.camera)
            made[tile] = (ssr.classes.read(half=True), *ssr.read_half())
            full = int((np.frombuffer(ssr.classes.tiles.read(alignment=1), np.uint8) > 127).sum())
        finally:
            ssr.release()
    (codes, origin, ray, value), (codes_t, origin_t, ray_t, value_t) = made[0], made[T.HALF_TILE]
    traced = ray[..., 3] != 0.0
    assert T.HALF_TILE >= 4 and full >= 3 and traced.sum() > 500 and np.array_equal(codes, codes_t)
    assert np.array_equal(ray, ray_t) and np.array_equal(origin[traced], origin_t[traced])
    assert np.array_equal(value[traced], value_t[traced])


def test_composite_of_pixels_without_rays_is_the_ssr_off_composite(frames):
    """The composite draws each class's pixels with that class's program: the pixels that send no ray
    (background, roughness >= cutoff) get exactly what SSR off gives them."""
    frame = frames("roughness_strips", "high")
    beauty_off, reflection_off = frame.composite(None)
    beauty, reflection = frame.composite(SSRSettings())
    none = ~frame.traced
    assert none.sum() > 1000 and (frame.covered & none).sum() > 1000  # the matte floor, the background
    assert np.array_equal(beauty[none], beauty_off[none]) and np.array_equal(reflection[none], reflection_off[none])
    assert np.all(np.isfinite(beauty)) and np.all(reflection[frame.traced][:, 3] >= 0.0)
