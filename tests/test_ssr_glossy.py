"""Issue 18's targets for the SSR estimator, on the scenes of tests/support/ssr_scenes.py (256×144).

- every roughness bin 0.1–0.5 on every view of ``roughness_strips`` and ``curved_receivers``:
  ``reflection`` error ≤ 5 % against the glossy reference (tests/support/ssr_measure.py);
- no-hit exactness: where SSR found nothing (mask 0) the reflection is the cube's, ≤ 1 % per bin
  (curved receivers; the strips, whose rough pixels resolve the half-resolution rays) and per sphere;
- mirror precision ≥ 0.98 and recall ≥ 0.95 (inside) on the mirror pixels of every view of
  ``mirror_floor`` and ``roughness_strips``;
- spheres under the probe (``bake_room(sun=False)``): SSR on is no worse than SSR off (+0.5 points)
  against the reference that knows the neighbouring spheres, isolated (2.5 m apart) and side by side
  (1 m apart, 0.42 m radius);
- the baked demo's five views (maps, four lights, a dark probe with its sun extracted), the same bins: where
  they miss the target, SSR's error stays under half the cube's alone;
- the lights' re-shade toward the ray on its own: without an environment, each hit of every trace path against
  ``ssr_reference.HitShading`` (≤ 1 % on flat hits, and far better than without it).

Where the SSR misses a target the case is marked ``xfail(strict=False)`` with its figure and why
(docs/ssr.md, "Where SSR cannot be right"). Run with ``-s`` for the tables.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.support import path_tracer_scenes as PS
from tests.support import ssr_measure as M
from tests.support import ssr_scenes as S

GLOSSY_SCENES = ("roughness_strips", "curved_receivers")
MIRROR_SCENES = ("mirror_floor", "roughness_strips")
MAX_NOHIT_ERROR = 0.01
MAX_SSR_PENALTY = 0.005  # SSR-on error may exceed SSR-off error by half a point
#: the spheres' reference: samples per strategy, and for each neighbour hit
SPHERE_SAMPLES, NEIGHBOUR_SAMPLES = 256, 32


def _xfail(reason: str):
    return pytest.mark.xfail(strict=False, reason=f"SSR: {reason}")


# (scene, view, bin) -> the error where it is above 5 % (docs/ssr.md), against the hits' radiance toward the rays
# (ssr_reference.HitShading; docs/ssr.md "The hit's radiance toward the ray"); the curved receivers' bins pass
# since the multi classes, curved/above 0.2-0.35 since the lights' re-shade (5.5 -> 4.8 %), strips/wall_base
# 0.2-0.35 (5.3 -> 4.5 %) since a ray in front of a pixel's depth passes it, strips/grazing 0.1-0.2 (5.0 -> 4.1 %)
# since glossy lobes narrower than 3 pixels are multi_fast ("Thin objects and oblique glossy floors"),
# curved/above 0.35-0.5 (5.01 -> 4.92 %) since a light's highlight at a hit is averaged over a cone of 1.0 alpha
GLOSSY_XFAIL: dict = {}
NOHIT_XFAIL: dict = {}
MIRROR_XFAIL: dict = {}  # mirror_floor/high: P 0.972 / R 0.953 before the silhouette fit, 0.983 / 0.953 now
#: (spacing, row label, roughness) -> why SSR on is worse than off there
SPHERE_XFAIL: dict = {}  # the white metal at 0.05 side by side: +2.5 points before the hits were re-shaded toward the ray, +0.2 now
SPHERE_NOHIT_XFAIL: dict = {}
SPACINGS = (2.5, 1.0)  # isolated; side by side


def _cases(scenes, xfail, with_bins=True):
    out = []
    for scene in scenes:
        for view in S.SSR_VIEWS[scene]:
            for b in (M.GLOSSY_BINS if with_bins else (None,)):
                key = (scene, view, b) if with_bins else (scene, view)
                marks = [_xfail(xfail[key])] if key in xfail else []
                out.append(pytest.param(*key, marks=marks, id="-".join([scene, view] + ([f"{b[0]}-{b[1]}"] if b else []))))
    return out


@pytest.fixture(scope="module")
def measured(ctx):
    """(scene, view) -> ssr_measure.ViewMeasurement of today's defaults, each measured once (tables printed)."""
    made, scenes = {}, {}

    def get(scene_name, view):
        if (scene_name, view) not in made:
            scene = scenes.setdefault(scene_name, S.SSR_SCENES[scene_name]())
            made[(scene_name, view)] = m = M.measure_view(ctx, scene, view)
            print("\n" + M.glossy_table([m]) + ("\n" + M.mirror_table([m]) if m.mirror else ""))
        return made[(scene_name, view)]

    return get


@pytest.mark.parametrize("scene_name,view,roughness_bin", _cases(GLOSSY_SCENES, GLOSSY_XFAIL))
def test_glossy_bin_error(measured, scene_name, view, roughness_bin):
    row = measured(scene_name, view).bins[roughness_bin]
    if row.pixels < M.MIN_BIN_PIXELS:
        pytest.skip(f"{row.pixels} judged pixels (the lobe dips under the horizon on the others)")
    assert row.error_ssr <= M.MAX_GLOSSY_ERROR, row


@pytest.mark.parametrize("scene_name,view,roughness_bin", _cases(GLOSSY_SCENES, NOHIT_XFAIL))
def test_nohit_reflection_is_the_cube(measured, scene_name, view, roughness_bin):
    row = measured(scene_name, view).bins[roughness_bin]
    if row.nohit_pixels == 0:
        pytest.skip("SSR found something on every pixel of the bin")
    assert row.nohit_error <= MAX_NOHIT_ERROR, row


@pytest.mark.parametrize("scene_name,view", _cases(MIRROR_SCENES, MIRROR_XFAIL, with_bins=False))
def test_mirror_precision_and_recall(measured, scene_name, view):
    mirror = measured(scene_name, view).mirror
    assert mirror is not None and mirror["pixels"] > 300
    assert mirror["precision"] >= M.MIN_PRECISION and mirror["recall"] >= M.MIN_RECALL, mirror


# ----------------------------------------------------------------------------- the demo's own views

DEMO_VIEWS = ("main", "sculpture", "curtain", "door", "reflections")
_DEMO_WHY = ("the demo's reflections are nearly all on screen (its probe is dark: the cube alone is 79-97 % off) "
             "and high in contrast: a checker floor, lit highlights, a self-occluding gold knot, where 16 rays a "
             "pixel's lobe (its 4 x 4 block's, or the 4 x 4 half-resolution texels around it) leave "
             "noise, and the knot's hidden backs are taken for hits (docs/ssr.md, 'The demo's own views')")
#: (view, bin) -> the error measured at 256 x 144 where it is above 5 %
DEMO_GLOSSY_XFAIL = {
    ("main", (0.1, 0.2)): "6.8 %", ("main", (0.2, 0.35)): "24.8 %", ("main", (0.35, 0.5)): "24.0 %",
    ("sculpture", (0.2, 0.35)): "16.0 %", ("curtain", (0.2, 0.35)): "12.0 %",
    ("door", (0.2, 0.35)): "12.8 %", ("door", (0.35, 0.5)): "26.6 % (the reference itself ± 5.9 %)",
    ("reflections", (0.1, 0.2)): "7.1 %", ("reflections", (0.2, 0.35)): "19.4 %",
    ("reflections", (0.35, 0.5)): "29.1 %",
}


def _demo_cases():
    return [pytest.param(view, b, id=f"{view}-{b[0]}-{b[1]}",
                         marks=[_xfail(f"{DEMO_GLOSSY_XFAIL[(view, b)]}: {_DEMO_WHY}")]
                         if (view, b) in DEMO_GLOSSY_XFAIL else [])
            for view in DEMO_VIEWS for b in M.GLOSSY_BINS]


#: the demo's lobes see hot spots and highlights: its reference converges (ssr_measure.CONVERGED) in rounds of this
#: many samples, on at most this many pixels a view (half the suite's scenes': the reference then takes 31 s on main
#: against 57 s, and no bin moves by more than a point)
DEMO_ROUND_SAMPLES, DEMO_PIXELS = 64, 3000
#: a still image (``penumbra render --ssr-frames``): frames averaged, and the share of one frame's error it keeps
STILL_FRAMES, STILL_KEEPS = 16, 0.8
#: the demo views whose 0.1-0.2 bin a still image brings within the target (measured 2.1-4.5 %)
STILL_WITHIN_TARGET = DEMO_VIEWS


@pytest.fixture(scope="module")
def demo_measured(ctx, demo_scene):
    """view -> (one frame, a still image of STILL_FRAMES frames): ssr_measure.ViewMeasurement of the baked demo
    (maps, lights, the probe and its sun) at 256 x 144, both against the same converged reference."""
    from tests.support.ssr_frame import Frame

    made = {}

    def get(view):
        if view not in made:
            frame = Frame(ctx, demo_scene, view)
            try:
                made[view] = tuple(M.measure_frame(frame, scene_name="demo", view_name=view, ssr_frames=frames,
                                                   samples=DEMO_ROUND_SAMPLES, pixels=DEMO_PIXELS,
                                                   reference=M.CONVERGED)
                                   for frames in (1, STILL_FRAMES))
            finally:
                frame.release()
            print("\n" + M.glossy_table(list(made[view])))
        return made[view]

    return get


@pytest.mark.parametrize("view,roughness_bin", _demo_cases())
def test_demo_glossy_bin_error(demo_measured, view, roughness_bin):
    row = demo_measured(view)[0].bins[roughness_bin]
    if row.pixels < M.MIN_BIN_PIXELS:
        pytest.skip(f"{row.pixels} judged pixels")
    assert row.error_ssr <= M.MAX_GLOSSY_ERROR, row


@pytest.mark.parametrize("view", DEMO_VIEWS)
def test_demo_ssr_halves_the_cube_alone_error(demo_measured, view):
    """Short of the target, what the demo's reflections hold: in every bin SSR's error is under half the cube's
    alone (measured: at most 0.38 of it, reflections 0.35-0.5), and where it finds nothing it is the cube."""
    for b, row in demo_measured(view)[0].bins.items():
        if row.pixels >= M.MIN_BIN_PIXELS:
            assert row.error_ssr <= 0.5 * row.error_cube, (b, row)
        if row.nohit_pixels:
            assert row.nohit_error <= MAX_NOHIT_ERROR, (b, row)


@pytest.mark.parametrize("view", DEMO_VIEWS)
def test_demo_still_image_converges(demo_measured, view):
    """Sixteen frames of moved lobe samples averaged (runtime/passes/ssr/still.py) against one, on the same frame
    and converged reference (256 x 144): every bin's error falls to at most 0.8 of one frame's (measured
    0.30-0.72) and the 0.1-0.2 bin is within 5 % on every view (2.1-4.5 %). What stays is mostly not noise: the
    knot's tube crossings, the box seen from the door (10 %, the reference ± 6 % there)."""
    one, still = demo_measured(view)
    for b, row in still.bins.items():
        if row.pixels < M.MIN_BIN_PIXELS:
            continue
        assert row.error_ssr <= STILL_KEEPS * one.bins[b].error_ssr, (b, row, one.bins[b])
    if view in STILL_WITHIN_TARGET:
        assert still.bins[M.GLOSSY_BINS[0]].error_ssr <= M.MAX_GLOSSY_ERROR, still.bins[M.GLOSSY_BINS[0]]


# ----------------------------------------------------------------------------- spheres under the probe

@pytest.fixture(scope="module")
def room():
    return M.sphere_room(64)


@pytest.fixture(scope="module")
def sphere_rows(ctx, room):
    """(spacing, row label, roughness) -> ssr_measure.SphereRow."""
    out = {}
    for spacing in SPACINGS:
        rows = M.measure_spheres(ctx, room, samples=SPHERE_SAMPLES, neighbour_samples=NEIGHBOUR_SAMPLES,
                                 spacing=spacing)
        print(f"\nspheres {spacing} m apart\n" + M.sphere_table(rows))
        out.update({(spacing, r.label, round(r.roughness, 2)): r for r in rows})  # 8-bit roughness: 13/255 -> 0.05
    return out


def _sphere_cases(xfail):
    return [pytest.param(spacing, label, r, marks=[_xfail(xfail[key])] if (key := (spacing, label, r)) in xfail else [],
                         id=f"{spacing}m-{label.replace(' ', '_')}-{r}")
            for spacing in SPACINGS for label, _, _ in M.SPHERE_ROWS for r in M.SPHERE_ROUGHNESS]


@pytest.mark.parametrize("spacing,label,roughness", _sphere_cases(SPHERE_XFAIL))
def test_sphere_ssr_on_no_worse_than_off(sphere_rows, spacing, label, roughness):
    row = sphere_rows[(spacing, label, round(roughness, 2))]
    assert row.pixels > 100
    assert row.error_on <= row.error_off + MAX_SSR_PENALTY, row


@pytest.mark.parametrize("spacing,label,roughness", _sphere_cases(SPHERE_NOHIT_XFAIL))
def test_sphere_nohit_reflection_is_the_cube(sphere_rows, spacing, label, roughness):
    row = sphere_rows[(spacing, label, round(roughness, 2))]
    if row.nohit_pixels == 0:
        pytest.skip("SSR found something on every pixel of the sphere")
    assert row.nohit_error <= MAX_NOHIT_ERROR, row


def test_neighbour_aware_reference(ctx, room):
    """Far apart, the neighbour-aware reference is the plain one (bit for bit on every pixel none of whose
    samples meets a neighbour, and nearly every pixel); 1 m apart it differs exactly on the pixels whose
    samples meet a neighbour."""
    environment, env = room
    samples, neighbour = 64, 16
    for spacing in (12.0, 1.0):
        frame = PS.sphere_grid_frame(ctx, environment, (1.0,), (0.3, 0.6), base_color=(1.0, 1.0, 1.0),
                                     pixels_per_sphere=12 if spacing > 1 else 32, stride=2, spacing=spacing)
        plain, _ = PS.reference(frame, env, samples)
        aware, _, hits = PS.neighbour_aware_reference(frame, env, samples, neighbour)
        alone = hits == 0
        changed = np.any(aware != plain, axis=1)
        print(f"\nspacing {spacing}: {frame.sphere.size} px, {(~alone).sum()} see a neighbour, {changed.sum()} changed")
        assert np.array_equal(aware[alone], plain[alone])
        if spacing > 1:
            assert alone.mean() >= 0.95
            # the few samples that meet the far neighbour: the sphere's mean moves by < 1 %
            assert abs(aware.mean() / plain.mean() - 1.0) < 0.01
        else:
            assert (~alone).mean() > 0.1
            assert np.array_equal(changed, ~alone)


def test_first_sphere_hit():
    centres = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [5.0, 0.0, 0.0]])
    origins = np.array([[0.42, 0.0, 0.0], [0.0, 0.5, 0.0]])
    dirs = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    which, t = PS.first_sphere_hit(origins, dirs, centres, 0.42, exclude=0)
    np.testing.assert_array_equal(which, [[1, -1], [-1, -1]])  # the nearer of the two in line; none above
    assert t[0, 0] == pytest.approx(2.0 - 0.42 - 0.42)
    assert np.isinf(t[0, 1]) and np.isinf(t[1]).all()


def test_ssr_cost_script_runs():
    """scripts.ssr_cost (the matte scene's SSR cost, docs/ssr.md) runs, tiny, and reports every step."""
    from runtime.bench import BEYOND_SSR_OFF
    from scripts import ssr_cost

    rows = ssr_cost.measure((1,), size=(64, 36), frames=1, log=lambda line: None)
    assert len(rows) == 1 and rows[0]["spheres"] == 1
    beyond = {f"{name} (beyond SSR off)" for name in BEYOND_SSR_OFF}
    assert set(rows[0]["steps_ms"]) == {*ssr_cost.SSR_STEPS, *beyond} - {"ssr:back"}
    assert rows[0]["frame_off_ms"] > 0 and rows[0]["frame_on_ms"] > 0
    # each SSR step is timed; a pass's extra over the SSR-off frame is a difference of two one-frame timings,
    # which a busy machine can make negative
    assert all(ms > 0 for step, ms in rows[0]["steps_ms"].items() if step not in beyond)


def test_lobe_below_horizon_share(ctx, tmp_path):
    """shaders/ssr/lobe.glsl ``lobe_below_horizon`` (the share of the split sum's lobe under the receiver's
    horizon, which the resolve leaves to the cube) against a Monte-Carlo count over the glossy reference's
    own lobe samples (ssr_reference.lobe_directions, 4096 rotated Hammersley points a case)."""
    from runtime.shaderlib import load_compute
    from tests.support import ssr_reference as R

    rng = np.random.default_rng(7)
    count = 96
    roughness = rng.uniform(0.1, 0.6, count)
    elevation = np.radians(rng.uniform(0.5, 60.0, count))  # of the axis above the horizon
    n = np.tile([0.0, 1.0, 0.0], (count, 1))
    azimuth = rng.uniform(0.0, 2.0 * np.pi, count)
    axis = np.stack([np.cos(elevation) * np.cos(azimuth), np.sin(elevation), np.cos(elevation) * np.sin(azimuth)], 1)
    l, weight = R.lobe_directions(axis, roughness, 4096, rng)
    expected = (weight * (np.einsum("pkc,pc->pk", l, n) <= 0.0)).sum(axis=1)
    shader = tmp_path / "below.comp"
    shader.write_text('#version 450 core\n#include "ssr/lobe.glsl"\nlayout(local_size_x = 1) in;\n'
                      'layout(std430, binding = 0) readonly buffer In { vec4 cases[]; };\n'
                      'layout(std430, binding = 1) writeonly buffer Out { float share[]; };\n'
                      'void main() { uint i = gl_GlobalInvocationID.x; vec4 c = cases[2u * i], m = cases[2u * i + 1u];\n'
                      '    share[i] = lobe_below_horizon(c.xyz, m.xyz, c.w); }\n')
    program = load_compute(ctx, shader)
    cases = np.zeros((count, 2, 4), np.float32)
    cases[:, 0, :3], cases[:, 0, 3], cases[:, 1, :3] = axis, roughness ** 2, n
    source, result = ctx.buffer(cases.tobytes()), ctx.buffer(reserve=4 * count)
    try:
        source.bind_to_storage_buffer(0)
        result.bind_to_storage_buffer(1)
        program.run(count)
        share = np.frombuffer(result.read(), np.float32)
    finally:
        for obj in (source, result, program):
            obj.release()
    error = np.abs(share - expected)
    print(f"\nshare under the horizon: {expected.min():.4f}–{expected.max():.4f}; |shader − Monte Carlo| mean "
          f"{error.mean():.4f}, max {error.max():.4f}")
    assert expected.max() > 0.2 and expected.min() < 0.01
    assert error.max() < 0.015 and error.mean() < 0.004  # measured: 0.0117, 0.0032 (8 strata)


# ----------------------------------------------------------------------------- the lights' re-shade toward the ray

#: the direct-only re-shade test's lights: one of each type, a range window on the point light, each with a
#: visibility of its own (light name -> visibility at pixel (x, y) of a W × H frame)
RESHADE_LIGHTS = (
    ("key", dict(type="point", position=(1.5, 4.0, 7.0), intensity=30.0, range=12.0),
     lambda x, y, w, h: 0.3 + 0.7 * x / w),
    ("lamp", dict(type="sphere", position=(-1.0, 1.6, 1.2), intensity=4.0, radius=0.1),
     lambda x, y, w, h: 1.0 - 0.6 * y / h),
    ("spot", dict(type="spot", position=(2.5, 3.0, 2.0), direction=(-0.5, -0.6, -0.6), intensity=40.0,
                  inner_cone=15.0, outer_cone=40.0), lambda x, y, w, h: np.full_like(x, 0.5)),
    ("sun", dict(type="directional", direction=(0.3, -0.8, -0.5), intensity=1.5), lambda x, y, w, h: np.ones_like(x)),
)
RESHADE_VIEWS = (("curved_receivers", "main"), ("curved_receivers", "above"), ("roughness_strips", "main"))
MAX_RESHADE_ERROR = 0.01  # Σ|SSR − reference| / Σ|reference| over a path's hits


def _reshade_hits(ctx, scene_name, view, toward_ray_lights, light_cone=0.0):
    """{path: (colour (N, 3), q (N, 2), hit points (N, 3), directions (N, 3))} of the SSR's on-screen hits by
    trace path ("full": the mirror and glossy pixels' rays, "multi": the multi pass's first rays, "half": the
    half-resolution rays), and the HitShading of the frame, on ``scene_name`` lit by RESHADE_LIGHTS alone;
    ``light_cone``: the pass's (0: each light at the hit point itself, what HitShading evaluates)."""
    import dataclasses

    from penumbra_core.render_settings import SSRSettings
    from runtime.passes.ssr import SSRPass
    from runtime.passes.ssr import classes as C
    from runtime.scene import Light
    from tests.support import ssr_reference as R
    from tests.support.ssr_frame import Frame

    base = S.SSR_SCENES[scene_name]()
    lights = [Light(name, shadow="none", **record) for name, record, _ in RESHADE_LIGHTS]
    scene = dataclasses.replace(base, environment=None, lights=lights)
    w, h = S.SIZE
    x, y = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    visibility = {name: pattern(x, y, w, h).astype(np.float32) for name, _, pattern in RESHADE_LIGHTS}
    frame = Frame(ctx, scene, view, ambient=(0.0, 0.0, 0.0), visibility=visibility)
    ssr = None
    try:
        ssr = SSRPass(ctx, frame.resources, SSRSettings(), lights=scene.lights, toward_ray_lights=toward_ray_lights,
                      light_cone=light_cone)
        ssr.use_environment(None, (0.0, 0.0, 0.0))
        ssr.run(frame.camera)
        colour = ssr.read_aov(ssr.outputs[0], frame.camera)
        hit = ssr.read_aov(ssr.outputs[1], frame.camera)
        codes = ssr.classes.read()
        origin, ray, value = ssr.read_half()
        position = frame.aov["position"][..., :3]
        out = {}
        multi = C.is_class(codes, C.MULTI, C.MULTI_FAST)
        for path, pixels in (("full", ~multi), ("multi", multi)):
            sel = pixels & (colour[..., 3] > 0.5)
            out[path] = (colour[sel][:, :3], hit[sel][:, :3], position[sel])
        sel = (ray[..., 3] > 0.0) & (value[..., 3] > 0.5)  # no environment: value = A · colour
        out["half"] = (value[sel][:, :3] / value[sel][:, 3:], ray[sel][:, :3], origin[sel])
        hit_shading = frame.hit_shading()
        result = {}
        for path, (got, points, starts) in out.items():
            d = points.astype(np.float64) - starts
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            q = R.project(points, frame.camera)
            result[path] = (got.astype(np.float64), hit_shading(q, points, d), R.sample_image(frame.aov["lit"], q),
                            hit_shading.on_flat_triangle(points, d))
        return result
    finally:
        if ssr is not None:
            ssr.release()
        frame.release()


def test_hit_reshade_of_the_lights(ctx):
    """The lights' re-shade toward the ray on its own (no environment, ambient 0: the frame is the lights'
    alone): each on-screen hit's radiance, on every trace path, against ssr_reference.HitShading (numpy: lit −
    the lights' term lit holds + Σ lights BRDF × irradiance × visibility toward −d at the exact hit, the hit
    triangle's material and interpolated normal), with a point light with a range window, a sphere light, a
    spot and a directional light, each with a visibility image of its own; the same hits without the re-shade
    (their radiance toward the camera) are far off. The trace's averaging of a highlight over the ray's cone is
    off here (``light_cone=0``: the hit point's own BRDF, what HitShading evaluates); the per-bin tests measure
    it."""
    per_path: dict = {}
    for toward_ray_lights in (True, False):
        for scene_name, view in RESHADE_VIEWS:
            for path, arrays in _reshade_hits(ctx, scene_name, view, toward_ray_lights).items():
                per_path.setdefault((path, toward_ray_lights), []).append(arrays)
    figures = {}
    for (path, toward_ray_lights), parts in sorted(per_path.items()):
        got, ref, lit, flat = (np.concatenate(a) for a in zip(*parts))
        for surface, sel in (("flat", flat), ("curved", ~flat)):
            error = np.abs(got[sel] - ref[sel]).sum() / np.abs(ref[sel]).sum()
            change = np.abs(ref[sel] - lit[sel]).sum() / np.abs(ref[sel]).sum()
            per_hit = np.abs(got[sel] - ref[sel]).sum(axis=1) / np.maximum(np.abs(ref[sel]).sum(axis=1), 1e-6)
            print(f"\n{path}, {surface} (re-shade {'on' if toward_ray_lights else 'off'}): {sel.sum()} hits, error "
                  f"{100 * error:.2f} %, the lights' change {100 * change:.1f} %, per hit p50 / p90 / p99 "
                  + " / ".join(f"{100 * v:.2f}" for v in np.percentile(per_hit, [50, 90, 99])) + " %")
            figures[(path, surface, toward_ray_lights)] = (int(sel.sum()), error, change)
    for path in ("full", "multi", "half"):
        hits, error, change = figures[(path, "flat", True)]
        _, error_off, _ = figures[(path, "flat", False)]
        assert hits >= 100, path
        assert change > 0.03, path  # the lights' change toward the ray is large: the test can fail
        assert error <= MAX_RESHADE_ERROR and error_off > 10 * error, (path, error, error_off)
        # on curved surfaces the hit's normal is the trace's osculating sphere, not the mesh's
        _, error, _ = figures[(path, "curved", True)]
        _, error_off, _ = figures[(path, "curved", False)]
        assert error < 0.5 * error_off, path
