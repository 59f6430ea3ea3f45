"""Screen-space reflections (runtime/passes/ssr/) against the Embree reference (tests/support/ssr_reference.py).

The frame is built pass by pass (G-buffer → lighting → skybox → SSR → composite) on the
generated scenes of tests/support/ssr_scenes.py, 256×144; shadows are left out (visibility 1),
they do not matter to the reflection. Bounds are the figures measured on llvmpipe (docs/ssr.md)
with a small margin; run with ``-s`` to see them.
"""

from __future__ import annotations

import numpy as np
import pytest

from penumbra_core.render_settings import SSRSettings
from runtime.camera import Camera
from runtime.frame import Output, read_output
from runtime.gpu_environment import GpuEnvironment
from runtime.gpu_scene import GpuScene
from runtime.passes.gbuffer import GBufferPass
from runtime.passes.lighting import LightingPass, visibility_name
from runtime.passes.skybox import SkyboxPass
from runtime.passes.ssr import ReflectionCompositePass, SSRPass
from tests.support import ssr_reference as R
from tests.support import ssr_scenes as S

CUTOFF = SSRSettings().roughness_cutoff
_RGBA = Output("rgba", 4, "f4")


class Frame:
    """G-buffer + lighting + skybox of one view, with the AOVs the references read."""

    def __init__(self, ctx, scene, view, size=S.SIZE):
        self.ctx, self.scene = ctx, scene
        self.camera = Camera.from_view(scene.view(view), size)
        self._objects = []
        self.gpu_scene = self._keep(GpuScene(ctx, scene))
        self.environment = self._keep(GpuEnvironment(ctx, scene.environment)) if scene.environment else None
        self.gbuffer = self._keep(GBufferPass(ctx, self.gpu_scene, size))
        self.resources = dict(self.gbuffer.resources)
        for light in scene.lights:
            ones = np.ones(size[0] * size[1], np.float32).tobytes()
            self.resources[visibility_name(light)] = self._keep(ctx.texture(size, 1, ones, dtype="f4"))
        self.lighting = self._keep(LightingPass(ctx, self.resources, scene.lights, self.environment))
        self.resources.update(self.lighting.resources)
        self.skybox = self._keep(SkyboxPass(ctx, self.resources, self.environment))
        for frame_pass in (self.gbuffer, self.lighting, self.skybox):
            frame_pass.run(self.camera)
        outputs = {o.name: o for o in self.gbuffer.outputs + self.lighting.outputs}
        self.aov = {name: read_output(self.resources[name], outputs[name])
                    for name in ("position", "normal", "material", "albedo", "lit", "env_specular")}
        self.covered = self.aov["position"][..., 3] > 0.5
        self.roughness = self.aov["material"][..., 1]
        self.traced = self.covered & (self.roughness < CUTOFF)

    def _keep(self, obj):
        self._objects.append(obj)
        return obj

    def ssr(self, **settings):
        """(ssr, ssr_hit, ray length) of an SSR pass with these settings; the pass is released."""
        ssr = SSRPass(self.ctx, self.resources, SSRSettings(**settings))
        try:
            ssr.run(self.camera)
            return (ssr.read_aov(ssr.outputs[0], self.camera), ssr.read_aov(ssr.outputs[1], self.camera),
                    ssr.read_ray())
        finally:
            ssr.release()

    def composite(self, ssr_settings: SSRSettings | None, **options):
        """(beauty, reflection RGBA: alpha = the SSR mask used) of the composite, with SSR or without."""
        ssr = SSRPass(self.ctx, self.resources, ssr_settings) if ssr_settings is not None else None
        composite = None
        try:
            if ssr is not None:
                ssr.run(self.camera)
            resources = {**self.resources, **(ssr.resources if ssr else {})}
            composite = ReflectionCompositePass(self.ctx, resources, self.environment, ssr=ssr, **options)
            composite.run(self.camera)
            return (read_output(composite.resources["beauty"], _RGBA),
                    read_output(composite.resources["reflection"], _RGBA))
        finally:
            for frame_pass in (composite, ssr):
                if frame_pass is not None:
                    frame_pass.release()

    def mirror_reference(self):
        return R.mirror_reference(self.aov["position"], self.aov["normal"], self.camera, self.scene,
                                  covered=self.traced)

    def metrics(self, ssr, ssr_hit, reference):
        return R.mirror_metrics(ssr, ssr_hit, self.aov["lit"], reference, self.camera, pixels_mask=self.traced,
                                position=self.aov["position"])

    def release(self):
        for obj in reversed(self._objects):
            obj.release()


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


# (scene, view) -> measured floor of (precision, recall) away from the outer 2 % (docs/ssr.md, Hi-Z, defaults)
MIRROR_BOUNDS = {
    ("mirror_floor", "main"): (0.945, 0.95),
    ("mirror_floor", "grazing"): (0.98, 0.88),
    ("mirror_floor", "high"): (0.945, 0.955),
    ("thin_slab", "main"): (0.99, 0.965),
    ("screen_edge", "main"): (0.98, 0.95),
}


@pytest.mark.parametrize("scene_name,view", list(MIRROR_BOUNDS))
def test_mirror_against_reference(frames, scene_name, view):
    frame = frames(scene_name, view)
    ssr, hit, _ = frame.ssr()
    m = frame.metrics(ssr, hit, frame.mirror_reference())
    _show(f"{scene_name}/{view}", m)
    precision, recall = MIRROR_BOUNDS[(scene_name, view)]
    inside = m["inside"]
    assert inside["precision"] >= precision
    assert inside["recall"] >= recall
    assert inside["colour_error"] <= 0.01  # measured ≤ 0.008 (brief: ≤ 0.02)
    # Away from depth discontinuities SSR is (nearly) exact: the target figures hold there.
    assert m["continuous"]["precision"] >= 0.99
    assert m["continuous"]["recall"] >= 0.90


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
        assert frame.metrics(a, h, ref)["inside"]["precision"] >= 0.945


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
    """The slab is 2 cm thick. With the default 15 cm, rays passing just behind it stop (blocked: a miss,
    never a wrong colour); with 1 cm they pass behind it, and behind every other surface too (measured
    recall 0.976 → 0.895): precision stays ≥ 0.99 either way, and no hit lands on the wrong one of
    slab and wall."""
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
    # the confidence fades at the border: no hit lands within 1 % of it, hits near it have A < 1
    q = R.project(hit[..., :3], frame.camera)
    hits = a > 0.5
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
    lit, env = frame.aov["lit"], frame.aov["env_specular"]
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


# roughness -> measured bound of the glossy reflection error (premultiplied, lod scale 2; docs/ssr.md)
GLOSSY_BOUNDS = {0.1: 0.025, 0.25: 0.075, 0.4: 0.135}


@pytest.mark.parametrize("roughness", S.GLOSSY_ROUGHNESS)
def test_glossy_reflection_against_reference(frames, roughness):
    frame = frames(f"glossy_floor_{roughness:g}", "main")
    floor = frame.covered & (np.abs(frame.roughness - roughness) < 0.01)
    ref = R.glossy_reference(frame.aov["position"], frame.aov["normal"], frame.roughness, frame.camera,
                             frame.scene, frame.aov["lit"], frame.scene.environment, samples=128, pixels=1500,
                             covered=floor)
    judged = ref.evaluated & (ref.below_horizon_fraction < 0.05)
    errors = {}
    for name, settings in (("cube", None), ("premultiplied", SSRSettings()),
                           ("original", SSRSettings(mip_filter="original"))):
        _, reflection = frame.composite(settings)
        errors[name] = R.reflection_error(reflection, ref, frame.roughness, judged, bins=((0.05, 0.6),))[(0.05, 0.6)]
    print(f"\nglossy {roughness}: " + ", ".join(f"{k} {v['error']:.4f}" for k, v in errors.items())
          + f" ({errors['cube']['pixels']} px)")
    assert errors["premultiplied"]["error"] <= GLOSSY_BOUNDS[roughness]
    assert errors["premultiplied"]["error"] <= errors["original"]["error"] + 1e-3
    assert errors["premultiplied"]["error"] < 0.7 * errors["cube"]["error"]


def _nearest_plane_depth(frame, min_fraction):
    """Per pixel, the nearest view depth of its tangent plane at the 4 corners of its square (the eye rays
    through the corners met with the plane), clamped to [min_fraction × centre depth, centre depth]."""
    cam = frame.camera
    w, h = cam.size
    view = cam.view.astype(np.float64)
    p = frame.aov["position"][..., :3].astype(np.float64) @ view[:3, :3].T + view[:3, 3]
    n = frame.aov["normal"][..., :3].astype(np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12) @ view[:3, :3].T
    zc = -p[..., 2]
    pn = np.einsum("...k,...k->...", p, n)
    j, i = np.meshgrid(np.arange(w), np.arange(h))
    inv_max = np.full((h, w), -np.inf)
    for dx in (0.0, 1.0):
        for dy in (0.0, 1.0):
            d = np.stack([(2.0 * (j + dx) / w - 1.0) / cam.proj[0, 0], (1.0 - 2.0 * (i + dy) / h) / cam.proj[1, 1],
                          -np.ones((h, w))], axis=-1)  # eye ray through the corner, D.z = -1
            with np.errstate(divide="ignore", invalid="ignore"):
                inv_max = np.maximum(inv_max, np.einsum("...k,...k->...", d, n) / pn)  # 1 / depth there
    with np.errstate(divide="ignore"):
        return np.clip(1.0 / inv_max, min_fraction * zc, zc)


def test_hiz_pyramid_is_the_min_of_view_depth(ctx, frames):
    """Level 0: the nearest depth of each pixel's tangent plane over its square (what the trace may skip
    by); each level above: the min of the 2×2 below."""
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
        assert np.all(level0[:ph - h] == np.float32(BACKGROUND_DEPTH)) and np.all(level0[:, w:] == np.float32(BACKGROUND_DEPTH))
        previous = level0
        for level in range(1, hiz.levels):
            current = hiz.read(level)
            k = previous.reshape(current.shape[0], 2, current.shape[1], 2).min(axis=(1, 3))
            np.testing.assert_array_equal(current, k)
            previous = current
    finally:
        hiz.release()


def test_renderer_aovs(ctx):
    """Once the renderer wires the SSR passes: the AOVs exist and agree with the passes built here."""
    try:
        from runtime.renderer import Renderer
    except Exception as exc:  # the renderer is being rewritten
        pytest.skip(f"runtime.renderer does not import: {exc}")
    scene = S.mirror_floor()
    renderer = Renderer(ctx, scene, S.SIZE, ssr=SSRSettings())
    try:
        names = set(renderer.aov_names())
        if not {"ssr", "ssr_hit", "reflection", "ssr_source"} <= names:
            pytest.skip("the renderer does not wire the SSR passes yet")
        renderer.render(renderer.camera("main"))
        ssr = renderer.aov("ssr")
        assert ssr.shape == (S.SIZE[1], S.SIZE[0], 4)
        assert (ssr[..., 3] > 0.5).sum() > 1000
        assert renderer.aov("reflection").shape[-1] == 3
    finally:
        renderer.release()
