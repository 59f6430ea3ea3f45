"""The screen-space-reflection ground truth itself (tests/support/ssr_reference.py), independent of any SSR pass.

The mirror reference is checked against closed-form geometry (a box over a
mirror plane: the reflected ray is the line from the eye's mirror image
through the floor point, its hit a slab intersection); the glossy
reference against its limits (roughness → 0 is the mirror fetch, nothing to
hit is the environment, and a floor under the sky is the environment's own
prefiltered cube); the metrics against synthetic SSR frames whose figures
are known. G-buffers come from the real Renderer (``ssr_source``: the lit
frame with the skybox; ``beauty`` where the renderer has no such AOV).
"""

from __future__ import annotations

import numpy as np
import pytest

from runtime.camera import Camera
from runtime.scene import View
from tests.support import ssr_reference as R
from tests.support import ssr_scenes as S

SIZE = (256, 144)


def _render(ctx, scene, view=None):
    return S.render_aovs(ctx, scene, view, size=SIZE)


def _slab(origins, dirs, lo, hi):
    """Entry distance (N,) of rays into the axis-aligned box [lo, hi] (inf when missed or behind)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        t0 = (lo - origins) * inv
        t1 = (hi - origins) * inv
    near = np.nanmax(np.minimum(t0, t1), axis=1)
    far = np.nanmin(np.maximum(t0, t1), axis=1)
    return np.where((far >= near) & (near > 0), near, np.inf)


# ----------------------------------------------------------------------------- mirror: closed form

BOX_LO, BOX_HI = np.array([-0.3, 0.25, -0.9]), np.array([0.5, 0.85, -0.1])
BOX_VIEW = View("main", (0.4, 1.4, 3.0), (0.0, 0.4, -0.5), fov=50.0)


@pytest.fixture(scope="module")
def box_over_mirror(ctx):
    """A floating box over the mirror floor: its front and sides are seen in the mirror, its underside only there."""
    box = S.box_mesh("box", BOX_HI - BOX_LO, (BOX_LO + BOX_HI) / 2, "red")
    scene = S.ssr_scene("box_over_mirror", [box], [BOX_VIEW], floor_roughness=S.MIRROR_ROUGHNESS)
    out = _render(ctx, scene)
    floor = out["covered"] & (np.abs(out["position"][..., 1]) < 1e-5)
    ref = R.mirror_reference(out["position"], out["normal"], out["camera"], scene.meshes, covered=floor)
    return scene, out, floor, ref


def test_mirror_hits_equal_the_mirror_image_construction(box_over_mirror):
    scene, out, floor, ref = box_over_mirror
    cam = out["camera"]
    p = out["position"][..., :3][floor].astype(np.float64)
    eye = cam.eye
    mirrored_eye = eye * np.array([1.0, -1.0, 1.0])
    d = p - mirrored_eye  # the reflected ray is the line from the mirrored eye through p
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t = _slab(p, d, BOX_LO, BOX_HI)
    hit = np.isfinite(t)
    h = p + d * np.where(hit, t, 0)[:, None]
    # seen from the eye: h is visible when the eye's ray enters the box at h (nothing else stands above the floor)
    to_h = h - eye
    dist = np.linalg.norm(to_h, axis=1)
    t_eye = _slab(np.broadcast_to(eye, p.shape), to_h / dist[:, None], BOX_LO, BOX_HI)
    visible = hit & (t_eye >= dist - 1e-6)
    q = cam.project(h)
    inside = (q[:, 0] >= 0) & (q[:, 0] < SIZE[0]) & (q[:, 1] >= 0) & (q[:, 1] < SIZE[1])
    expected = np.where(~hit, R.MISS, np.where(visible & inside, R.ON_SCREEN, R.HIDDEN_OR_OFFSCREEN))

    classes = ref.classes[floor]
    # rays grazing a box edge may fall either way (float32 Embree against float64 slabs): a few at most
    disagree = classes != expected
    assert disagree.sum() <= 0.002 * floor.sum(), (disagree.sum(), floor.sum())
    counts = {c: int((classes == c).sum()) for c in (R.ON_SCREEN, R.HIDDEN_OR_OFFSCREEN, R.MISS)}
    print("\nclasses (on-screen, hidden/off-screen, miss):", counts)
    assert counts[R.ON_SCREEN] > 500 and counts[R.HIDDEN_OR_OFFSCREEN] > 100 and counts[R.MISS] > 5000

    both = (classes == R.ON_SCREEN) & (expected == R.ON_SCREEN)
    assert np.abs(ref.q[floor][both] - q[both]).max() < 2e-3  # pixels
    assert np.abs(ref.hit[floor][both] - h[both]).max() < 1e-5  # metres
    # hidden, in frame: the underside (y = 0.25), seen only in the mirror
    hidden = (classes == R.HIDDEN_OR_OFFSCREEN) & ~ref.outside[floor]
    assert hidden.sum() > 100
    assert np.abs(ref.hit[floor][hidden][:, 1] - BOX_LO[1]).max() < 1e-5


def test_on_screen_hits_are_the_gbuffer_surface_at_q(box_over_mirror):
    """Where the reference says ON_SCREEN, the G-buffer point of the pixel holding q is the hit (to ~a pixel)."""
    scene, out, floor, ref = box_over_mirror
    cam = out["camera"]
    on = ref.on_screen
    q = ref.q[on]
    pix = np.floor(q).astype(int)
    g = out["position"][pix[:, 1], pix[:, 0], :3].astype(np.float64)
    depth = R.view_depth(ref.hit[on], cam)
    footprint = depth * 2.0 * np.tan(np.radians(cam.fov) / 2) / SIZE[1]  # metres per pixel at the hit
    off = np.linalg.norm(g - ref.hit[on], axis=1) / footprint
    edge = R.depth_discontinuities(out["position"], cam)[pix[:, 1], pix[:, 0]]
    assert np.all(out["position"][pix[:, 1], pix[:, 0], 3] > 0.5)
    assert np.percentile(off[~edge], 99) < 2.0 and off[~edge].max() < 4.0, (np.percentile(off[~edge], 99), off.max())


def test_reflection_leaving_the_frame_is_off_screen(ctx):
    scene = S.screen_edge()
    out = _render(ctx, scene, "main")
    floor = out["covered"] & (np.abs(out["position"][..., 1]) < 1e-5)
    ref = R.mirror_reference(out["position"], out["normal"], out["camera"], scene, covered=floor)
    off = ref.hidden_or_offscreen & ref.outside
    left = off & (ref.q[..., 0] < 0)
    assert left.sum() > 20, left.sum()
    # those rays hit the edge box (x in [-2.5, -1.9]) at points projecting left of the frame
    hx = ref.hit[left][:, 0]
    assert np.all((hx > -2.5 - 1e-5) & (hx < -1.9 + 1e-5))
    assert np.all(out["camera"].project(ref.hit[left])[:, 0] < 0)
    # and the classes are consistent with q everywhere
    q_on = ref.q[ref.on_screen]
    assert np.all((q_on >= 0).all(axis=1) & (q_on[:, 0] < SIZE[0]) & (q_on[:, 1] < SIZE[1]))
    q_out = ref.q[off]
    with np.errstate(invalid="ignore"):
        assert np.all(~np.isfinite(q_out).all(axis=1) | (q_out < 0).any(axis=1)
                      | (q_out[:, 0] >= SIZE[0]) | (q_out[:, 1] >= SIZE[1]))
    # some of the edge box's mirror image is on screen too
    on_box = ref.on_screen & (ref.hit[..., 0] < -1.9 + 1e-5)
    assert on_box.sum() > 20


# ----------------------------------------------------------------------------- glossy: limits

@pytest.fixture(scope="module")
def mirror_frame(ctx):
    scene = S.mirror_floor()
    return scene, _render(ctx, scene, "main")


def test_glossy_at_zero_roughness_is_the_mirror_fetch(mirror_frame):
    scene, out = mirror_frame
    cam = out["camera"]
    floor = out["covered"] & (np.abs(out["position"][..., 1]) < 1e-5)
    glossy = R.glossy_reference(out["position"], out["normal"], np.zeros(SIZE[::-1]), cam, scene,
                                out["ssr_source"], scene.environment, samples=16, pixels=1500, covered=floor)
    ev = glossy.evaluated
    assert 1000 <= ev.sum() <= 1500
    ref = R.mirror_reference(out["position"], out["normal"], cam, scene, covered=ev)
    expected = np.full(SIZE[::-1] + (3,), np.nan)
    on = ref.on_screen
    expected[on] = R.sample_image(out["ssr_source"], ref.q[on])
    rest = ev & ~on
    expected[rest] = R.environment_radiance(scene.environment, ref.direction[rest])
    frac = glossy.on_screen_fraction[ev]
    np.testing.assert_array_equal(frac > 0.5, on[ev])
    pure = (frac < 1e-9) | (frac > 1 - 1e-9)  # the whole (tiny) lobe on one side of every edge
    assert pure.mean() > 0.97
    err = np.abs(glossy.reflection[ev] - expected[ev]).max(axis=1) / expected[ev].mean(axis=1)
    print(f"\nroughness 0: {on[ev].sum()} on-screen of {ev.sum()}; rel err median {np.median(err[pure]):.1e} "
          f"max {err[pure].max():.1e}")
    # α is clamped to 1e-4 as in the bake: the samples spread ~1e-3 rad about R, up to ~0.15 px at the hits,
    # which moves the bilinear fetch across sharp colour edges by up to a few per cent (3.4 % on the worst of
    # the 1328 pixels of pixel_subset's lattice)
    assert np.median(err[pure]) < 1e-4 and np.percentile(err[pure], 95) < 1e-3 and err[pure].max() < 4e-2


def _floor_without_triangles(size=(64, 36)):
    """A G-buffer of the plane y = 0 seen from (0, 1.5, 3) and no triangles: (camera, position, normal, floor)."""
    cam = Camera.look((0.0, 1.5, 3.0), (0.0, 0.0, 0.0), size, fov=50.0)
    rays = cam.pixel_rays()
    t = -cam.eye[1] / rays[..., 1]
    position = np.zeros(size[::-1] + (4,), np.float32)
    position[..., :3] = cam.eye + rays * np.where(t > 0, t, 0)[..., None]
    position[..., 3] = t > 0
    normal = np.zeros(size[::-1] + (4,), np.float32)
    normal[..., 1] = 1.0
    return cam, position, normal, t > 0


def test_glossy_without_geometry_is_the_constant_environment():
    """No triangles: every lobe sample misses and sees the constant; nothing is on screen."""
    cam, position, normal, floor = _floor_without_triangles()
    rough = np.full((36, 64), 0.3)
    source = np.full((36, 64, 3), 5.0, np.float32)  # never read
    for radiance in (0.7, (0.2, 0.5, 1.25)):
        glossy = R.glossy_reference(position, normal, rough, cam, [], source, radiance, samples=64, pixels=None)
        ev = glossy.evaluated
        assert ev.sum() == floor.sum()
        np.testing.assert_allclose(glossy.reflection[ev], np.broadcast_to(radiance, (ev.sum(), 3)), rtol=1e-12)
        assert np.all(glossy.on_screen_fraction[ev] == 0.0)
    glossy = R.glossy_reference(position, normal, rough, cam, [], source, 0.7, samples=64, intensity=2.0)
    np.testing.assert_allclose(glossy.reflection[glossy.evaluated], 1.4, rtol=1e-12)


def test_converging_reference_on_a_hot_spot():
    """A lobe that sees a small, bright source (the demo's: a floor's highlight seen from the box, 0.1 % of the
    lobe's directions carrying 20 % of it) is a heavy-tailed integrand, which one set of 256 samples leaves
    noisy (the demo's door view, 0.35-0.5: 16 % against 4096 samples twice). The converging reference
    (``tolerance``) takes further rounds where, and only where, its own spread, or a neighbour's, says so, and its ``standard_error`` says how far it still is: what
    ``reference_noise`` reports is within a factor 2 of its actual error against a 65 536-sample evaluation,
    for one set and converged alike (measured: 4.5 % / 4.6 % and 2.0 % / 1.5 %)."""
    cam, position, normal, floor = _floor_without_triangles()
    spot = np.array([0.0, 0.55, -1.0]) / np.linalg.norm([0.0, 0.55, -1.0])  # reflected toward the frame's middle
    cos_spot = np.cos(np.radians(2.0))

    def sky(d):  # 1 everywhere, 30 within 2° of ``spot``
        return np.where((d @ spot >= cos_spot)[..., None], 30.0, 1.0) * np.ones(3)

    rough = np.full((36, 64), 0.4)
    source = np.zeros((36, 64, 3), np.float32)  # never read: nothing is hit
    pixels = R.pixel_subset(floor, 100)

    def reference(**options):
        return R.glossy_reference(position, normal, rough, cam, [], source, sky, pixels=pixels, **options)

    truth = reference(samples=65536).reflection[pixels]
    one = reference(samples=256, seed=1)
    converged = reference(samples=64, seed=2, tolerance=0.02, max_samples=16384)
    bins = ((0.0, 1.0),)

    def error(ref):
        return float(np.abs(ref.reflection[pixels] - truth).sum() / np.abs(truth).sum())

    def noise(ref):
        return R.reference_noise(ref, rough, pixels, bins=bins)[bins[0]]

    counts = converged.sample_counts[pixels]
    sees_spot = truth[:, 0] > 1.1  # the spot adds a tenth of the sky or more
    print(f"\none set of 256: {100 * error(one):.1f} % (its noise {100 * noise(one):.1f} %); converged: "
          f"{100 * error(converged):.1f} % ({100 * noise(converged):.1f} %), samples {counts[sees_spot].mean():.0f} "
          f"a pixel that sees the spot ({sees_spot.sum()}), {counts[~sees_spot].mean():.0f} elsewhere")
    assert sees_spot.sum() >= 10 and (~sees_spot).sum() >= 10
    assert error(one) > 0.03
    assert error(converged) < 0.5 * error(one)
    for ref in (one, converged):
        assert 0.5 * error(ref) <= noise(ref) <= 2.0 * error(ref)
    far = truth[:, 0] <= np.percentile(truth[:, 0], 25)  # the quarter of the pixels the spot adds least to
    print(f"samples of the quarter the spot adds least to: {counts[far].mean():.0f}")
    assert far.sum() >= 10 and counts[far].mean() < 0.5 * counts[sees_spot].mean()
    assert counts.min() == R.MIN_ROUNDS * 64  # a flat lobe stops at the fewest rounds
    assert counts[sees_spot].mean() > 8 * R.MIN_ROUNDS * 64


def test_glossy_floor_under_the_sky_is_the_prefiltered_cube(ctx):
    """Floor alone: the lobe mean of the sky equals the environment's brute-force prefiltered mip at that roughness.

    This checks the sampling convention (directions and weights) against the cube, and the reference's
    convention under the horizon: traced against the floor itself, the lobe's tail below the floor's horizon
    takes the environment along it (``below_horizon="environment"``, the split sum's cube: the same figures
    as against no triangles at all), where ``"traced"`` sees the floor again (on screen, the share under the
    horizon).
    """
    env = S.sky_environment()
    levels = len(env.specular)
    scene = S.ssr_scene("floor_only", [], [View("main", (0.0, 2.5, 3.0), (0.0, 0.0, -1.0), fov=50.0)],
                        floor_roughness=0.4, environment=env)
    out = _render(ctx, scene)
    cam = out["camera"]
    for mip in (1, 2):
        rough = float(S.roughness_for_mip(mip, levels))  # the roughness the bake's mip holds (penumbra_core.ibl)
        runs = {(name, below): R.glossy_reference(out["position"], out["normal"], np.full(SIZE[::-1], rough), cam,
                                                  meshes, out["ssr_source"], env, samples=256, pixels=400,
                                                  axis="mirror", below_horizon=below)
                for name, meshes in (("nothing", []), ("floor", scene)) for below in ("environment", "traced")}
        glossy = runs[("floor", "environment")]
        ev = glossy.evaluated
        assert ev.sum() > 300
        assert np.all(glossy.on_screen_fraction[ev] == 0.0)
        np.testing.assert_array_equal(glossy.reflection[ev], runs[("nothing", "environment")].reflection[ev])
        np.testing.assert_array_equal(glossy.reflection[ev], runs[("nothing", "traced")].reflection[ev])
        traced = runs[("floor", "traced")]
        below = glossy.below_horizon_fraction[ev]
        assert below.max() > 0.01
        seen_again = traced.on_screen_fraction[ev]  # the floor seen again (off the frame on a few pixels)
        assert np.all(seen_again <= below + 1e-12) and np.mean(np.abs(seen_again - below) < 1e-12) > 0.98
        n = out["normal"][..., :3][ev].astype(np.float64)
        v = cam.eye - out["position"][..., :3][ev]
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        r = 2 * np.sum(n * v, axis=1, keepdims=True) * n - v
        cube = R.sample_cube(np.asarray(env.specular[mip], np.float64)[..., :3], r)
        err = np.abs(glossy.reflection[ev] - cube).sum() / cube.sum()
        err_traced = np.abs(traced.reflection[ev] - cube).sum() / cube.sum()
        print(f"\nroughness {rough:.3f}: lobe mean vs prefiltered mip {mip}: {err:.4f} (below the horizon traced: "
              f"{err_traced:.4f}; share under it up to {below.max():.3f})")
        assert err < 0.01


@pytest.fixture(scope="module")
def glossy_wall(ctx):
    scene = S.glossy_floor(0.25)
    out = _render(ctx, scene, "wall")
    floor = out["covered"] & (np.abs(out["position"][..., 1]) < 1e-5)
    glossy = R.glossy_reference(out["position"], out["normal"], out["roughness"], out["camera"], scene,
                                out["ssr_source"], scene.environment, samples=128, pixels=1500, covered=floor)
    return scene, out, floor, glossy


def test_lobe_fraction_is_one_onto_a_wall_in_view(glossy_wall):
    scene, out, floor, glossy = glossy_wall
    ev = glossy.evaluated
    frac = glossy.on_screen_fraction[ev]
    assert np.all((frac >= 0) & (frac <= 1))
    # floor within 0.5 m of the wall (z = -3.5), central half of the frame: the lobe above the floor's horizon
    # lands on the wall in view but for GGX's long tail (directions up to 90° from R reach the sky behind or
    # the wall above the frame); its share under the horizon is the environment's (below_horizon="environment")
    columns = np.abs(np.arange(SIZE[0]) + 0.5 - SIZE[0] / 2) < SIZE[0] / 4
    near_wall = ev & (out["position"][..., 2] < -3.0) & columns[None, :]
    assert near_wall.sum() > 50
    near = glossy.on_screen_fraction[near_wall] + glossy.below_horizon_fraction[near_wall]
    print(f"\nlobe fraction near the wall: min {near.min():.4f} median {np.median(near):.4f}; "
          f"all evaluated: mean {frac.mean():.3f}")
    # (measured on pixel_subset's lattice: min 0.987, median 0.9989)
    assert near.min() > 0.98 and np.median(near) > 0.998 and np.any(near > 1 - 1e-9)
    # far from the wall the lobe reaches above the frame: fractions strictly between 0 and 1 exist
    assert np.any((frac > 0.05) & (frac < 0.95))
    assert np.all(np.isfinite(glossy.reflection[ev]))


# ----------------------------------------------------------------------------- metrics on synthetic frames

def _perfect_ssr(out, ref):
    h, w = SIZE[1], SIZE[0]
    ssr = np.zeros((h, w, 4))
    hit = np.zeros((h, w, 4))
    on = ref.on_screen
    ssr[on, :3] = R.sample_image(out["ssr_source"], ref.q[on])
    ssr[on, 3] = 1.0
    hit[on, :3] = ref.hit[on]
    hit[on, 3] = 1.0
    return ssr, hit


def test_metrics_of_a_perfect_and_a_damaged_frame(mirror_frame):
    scene, out = mirror_frame
    cam = out["camera"]
    floor = out["covered"] & (np.abs(out["position"][..., 1]) < 1e-5)
    ref = R.mirror_reference(out["position"], out["normal"], cam, scene, covered=floor)
    ssr, hit = _perfect_ssr(out, ref)
    m = R.mirror_metrics(ssr, hit, out["ssr_source"], ref, cam, pixels_mask=floor, position=out["position"])
    assert m["precision"] == 1.0 and m["recall"] == 1.0 and m["colour_error"] < 1e-12
    assert m["on_screen"] == ref.on_screen.sum() > 300
    assert m["ceiling"] == m["on_screen"] / (m["on_screen"] + m["hidden_or_offscreen"])
    for a, b in (("edge", "inside"), ("discontinuity", "continuous")):
        assert m[a]["pixels"] + m[b]["pixels"] == m["pixels"] == floor.sum()
        assert m[a]["right"] + m[b]["right"] == m["right"]

    # damage: every other on-screen hit moved 3 px in y (wrong); colour × 1.1 on the rest; two false hits on misses
    idx = np.argwhere(ref.on_screen)
    moved = idx[::2]
    bad_ssr, bad_hit = ssr.copy(), hit.copy()
    q = ref.q[moved[:, 0], moved[:, 1]] + (0.0, 3.0)
    d_view = np.c_[(2 * q[:, 0] / SIZE[0] - 1) / cam.proj[0, 0], (1 - 2 * q[:, 1] / SIZE[1]) / cam.proj[1, 1],
                   -np.ones(len(q))]
    bad_hit[moved[:, 0], moved[:, 1], :3] = cam.eye + d_view @ cam.view[:3, :3].astype(np.float64)
    np.testing.assert_allclose(cam.project(bad_hit[moved[:, 0], moved[:, 1], :3]), q, atol=1e-3)
    kept = idx[1::2]
    bad_ssr[kept[:, 0], kept[:, 1], :3] *= 1.1
    misses = np.argwhere(ref.miss)[:2]
    bad_ssr[misses[:, 0], misses[:, 1], 3] = 0.9
    m = R.mirror_metrics(bad_ssr, bad_hit, out["ssr_source"], ref, cam, pixels_mask=floor)
    assert m["right"] == len(kept) and m["ssr_hits"] == len(idx) + 2
    assert m["false_hits_on_miss"] == 2
    assert m["precision"] == pytest.approx(len(kept) / (len(idx) + 2))
    assert m["recall"] == pytest.approx(len(kept) / len(idx))
    assert m["colour_error"] == pytest.approx(0.1, rel=1e-9)
    assert m["masks"]["wrong"].sum() == len(moved) + 2


def test_reflection_error_bins():
    rough = np.repeat(np.array([0.1, 0.25, 0.4, 0.7])[None, :], 3, axis=0)
    rough = np.round(rough * 255) / 255  # as the 8-bit material AOV stores it
    ref = np.random.default_rng(1).uniform(0.2, 1.0, (3, 4, 3))
    ref[0, 0] = np.nan  # not evaluated
    pixels = np.ones((3, 4), bool)
    errors = R.reflection_error(ref * np.array([1.05, 1.2, 1.3, 9.0])[None, :, None], ref, rough, pixels)
    assert [errors[b]["pixels"] for b in ((0.1, 0.2), (0.2, 0.35), (0.35, 0.5))] == [2, 3, 3]
    assert errors[(0.1, 0.2)]["error"] == pytest.approx(0.05)
    assert errors[(0.2, 0.35)]["error"] == pytest.approx(0.2)
    assert errors[(0.35, 0.5)]["error"] == pytest.approx(0.3)
    assert np.isnan(R.reflection_error(ref, ref, rough, pixels, bins=((0.8, 0.9),))[(0.8, 0.9)]["error"])


# ----------------------------------------------------------------------------- a baked scene: maps and an extracted sun

DEMO_SIZE = (256, 144)


def _demo_frame(ctx, scene, view):
    from tests.support.ssr_frame import Frame

    return Frame(ctx, scene, view, DEMO_SIZE)


@pytest.mark.parametrize("view", ["main", "door"])
def test_hit_shading_samples_the_maps_as_the_gbuffer_does(ctx, demo_scene, view):
    """Toward the camera, the re-shade of every covered pixel's own point must give back the lit frame: its
    material, maps and all, is the G-buffer's. Measured per material ≤ 0.7 % (main) and ≤ 1.6 % (door: the
    floor, whose 8-bit roughness map the G-buffer rounds); with the maps ignored, 155–380 % on the floor, the
    door and the curtain."""
    import dataclasses

    from tests.support.ssr_measure import pixel_materials

    frame = _demo_frame(ctx, demo_scene, view)
    try:
        covered = frame.covered
        rows, cols = np.nonzero(covered)
        q = np.c_[cols + 0.5, rows + 0.5]
        points = frame.aov["position"][..., :3][covered].astype(np.float64)
        toward_eye = points - np.asarray(frame.camera.eye)
        toward_eye /= np.linalg.norm(toward_eye, axis=1, keepdims=True)
        source = frame.aov["lit"][..., :3][covered].astype(np.float64)
        materials = pixel_materials(frame)[covered]
        bare = dataclasses.replace(demo_scene, materials={
            name: dataclasses.replace(m, base_color_map=None, metallic_roughness_map=None, normal_map=None)
            for name, m in demo_scene.materials.items()})
        errors = {}
        for label, scene in (("maps", demo_scene), ("factors only", bare)):
            shading = R.HitShading(scene, frame.aov["lit"], frame.aov["env_specular"], frame.camera, frame.tracer(),
                                   gbuffer=frame.aov)
            radiance = shading(q, points, toward_eye)
            errors[label] = {name: float(np.abs(radiance[materials == name] - source[materials == name]).sum()
                                         / np.abs(source[materials == name]).sum())
                             for name in sorted({m for m in materials if m is not None})}
        print(f"\n{view}: " + ", ".join(f"{name} {100 * e:.2f} % (factors only {100 * errors['factors only'][name]:.0f} %)"
                                        for name, e in errors["maps"].items()))
        assert max(errors["maps"].values()) <= 0.025
        mapped = [name for name, m in demo_scene.materials.items() if m.base_color_map and name in errors["maps"]]
        assert mapped and all(errors["factors only"][name] > 0.5 for name in mapped)
    finally:
        frame.release()


def test_missed_rays_see_the_probe_without_its_sun(ctx, demo_scene):
    """The bake moves the probe's sun into a directional light whose specular term is in the lit frame; a glossy
    lobe that meets nothing on screen therefore sees the probe without it, which is what the split sum's cube
    holds. On the pixels whose reference lobe is all environment the cube alone must match the reference (measured
    4.1 % on the reflections view); the raw skybox, sun and all, would count the sun a second time (measured
    67 %)."""
    from tests.support.ssr_measure import cube_reflection, frame_reference

    assert any(light.type == "directional" and light.name == "sun" for light in demo_scene.lights)
    frame = _demo_frame(ctx, demo_scene, "reflections")
    try:
        ref = frame_reference(frame)
        env = demo_scene.environment
        sky = R.glossy_reference(frame.aov["position"], frame.aov["normal"], frame.roughness, frame.camera,
                                 frame.tracer(), frame.aov["lit"],
                                 lambda d: env.intensity * R.sample_cube(np.asarray(env.skybox)[..., :3], d),
                                 samples=128, pixels=6000, covered=ref.evaluated, hit_radiance=frame.hit_shading())
        environment_only = ref.evaluated & (ref.on_screen_fraction < 0.01) & (ref.below_horizon_fraction < 0.05)
        cube = cube_reflection(frame)
        bins = ((0.0, 2.0),)
        error = R.reflection_error(cube, ref, frame.roughness, environment_only, bins=bins)[bins[0]]
        with_sun = R.reflection_error(cube, sky, frame.roughness, environment_only, bins=bins)[bins[0]]
        print(f"\n{error['pixels']} pixels: the cube against the reference {100 * error['error']:.1f} %, "
              f"against the skybox's lobe {100 * with_sun['error']:.1f} %")
        assert error["pixels"] >= 30
        assert error["error"] <= 0.08
        assert with_sun["error"] >= 0.3
    finally:
        frame.release()
