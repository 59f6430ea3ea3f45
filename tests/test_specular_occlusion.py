"""Specular occlusion (issue 10, ask 6): measured on the demo's door and curtain, not shipped.

Horizon fading (Filament; Frostbite) scales the environment specular by
(clamp(1 + R·n_g, 0, 1))², taking out the part of the lobe that a normal map
tips below the geometric surface. The reference (tests/support/specular_occlusion.py)
ray casts that part exactly. On the demo it is negligible: the door's and the
curtain's normal maps tip the normal by at most 30°, the views are not
grazing, and R never goes below the horizon, so the fade is 1 at every pixel
and would change nothing; what does darken the curtain's lobe is its own folds
(a concave caster), which no horizon term sees. docs/runtime.md
("Specular occlusion") has the figures.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from penumbra_core.render_settings import SSRSettings
from runtime.pack import open_pack
from runtime.renderer import Renderer
from runtime.scene import load_scene
from tests.support.path_tracer import Environment, albedo
from tests.support.specular_occlusion import (SurfacePixels, horizon_fade, luminance, object_pixels,
                                              relative_errors, specular_reference)

SIZE = (256, 144)


def _quad_pixels(shading_normal, view, roughness: float, count: int = 64) -> tuple[SurfacePixels, trimesh.Trimesh]:
    """``count`` pixels at the centre of a 20 m quad in z = 0 (geometric normal +z)."""
    quad = trimesh.Trimesh([[-10, -10, 0], [10, -10, 0], [10, 10, 0], [-10, 10, 0]], [[0, 1, 2], [0, 2, 3]],
                           process=False)
    rows = lambda x: np.repeat(np.asarray(x, np.float64)[None], count, axis=0)  # noqa: E731
    n = np.asarray(shading_normal, np.float64)
    v = np.asarray(view, np.float64)
    pixels = SurfacePixels(index=np.arange(count), position=rows([0, 0, 0]), shading_normal=rows(n / np.linalg.norm(n)),
                           geometric_normal=rows([0, 0, 1]), view=rows(v / np.linalg.norm(v)),
                           base_color=rows([1, 1, 1]), metallic=np.ones(count), roughness=np.full(count, roughness))
    return pixels, quad


def _uniform_environment(size: int = 8) -> Environment:
    return Environment(np.ones((6, size, size, 3), np.float32))


def test_reference_gives_the_specular_albedo_in_a_uniform_environment():
    """n_s = n_g: nothing is occluded and S is the lobe's directional albedo (F0 = 1: A + B), which
    the dense integration of tests/support/path_tracer.py computes independently."""
    mu = 0.6
    view = [np.sqrt(1 - mu * mu), 0.0, mu]
    for roughness in (0.3, 0.8):
        pixels, quad = _quad_pixels([0, 0, 1], view, roughness)
        ref = specular_reference(pixels, quad, _uniform_environment(), samples=512)
        table = albedo(roughness ** 2)
        expected = table.a(mu) + table.b(mu)
        measured = luminance(ref["unoccluded"]).mean()
        assert measured == pytest.approx(expected, rel=0.01), (roughness, measured, expected)
        assert np.array_equal(ref["occluded"], ref["unoccluded"])
        assert np.array_equal(ref["horizon"], ref["unoccluded"])


def test_reference_takes_out_the_lobe_below_the_geometric_surface():
    """A normal tipped 60° from the surface: the kept fraction of the lobe matches a brute-force
    quadrature of the same lobe over a 1000 × 2000 grid of directions."""
    tilt = np.radians(60.0)
    n_s = np.array([np.sin(tilt), 0.0, np.cos(tilt)])
    view = np.array([0.0, 0.0, 1.0])
    roughness = 0.7
    pixels, quad = _quad_pixels(n_s, view, roughness)
    ref = specular_reference(pixels, quad, _uniform_environment(), samples=1024)
    kept = luminance(ref["horizon"]).mean() / luminance(ref["unoccluded"]).mean()
    assert np.array_equal(ref["occluded"], ref["horizon"])  # a plane blocks exactly its lower half-space

    theta = (np.arange(1000) + 0.5) / 1000 * np.pi
    phi = (np.arange(2000) + 0.5) / 2000 * 2 * np.pi
    t, p = np.meshgrid(theta, phi, indexing="ij")
    l = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    d_omega = (np.sin(t) * (np.pi / 1000) * (2 * np.pi / 2000)).reshape(-1)
    h = l + view
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    alpha = roughness ** 2
    cos_h = h @ n_s
    cos_l = l @ n_s
    cos_v = view @ n_s
    lam = lambda c: 0.5 * (-1 + np.sqrt(1 + alpha ** 2 * (1 - c * c) / np.maximum(c * c, 1e-30)))  # noqa: E731
    d = alpha ** 2 / (np.pi * (cos_h ** 2 * (alpha ** 2 - 1) + 1) ** 2)
    lobe = np.where(cos_l > 0, d / (4 * cos_v * (1 + lam(cos_v) + lam(np.maximum(cos_l, 1e-9)))), 0.0) * d_omega
    expected = lobe[l[:, 2] > 0].sum() / lobe.sum()
    assert 0.2 < expected < 0.95  # the configuration really occludes part of the lobe
    assert kept == pytest.approx(expected, abs=0.02), (kept, expected)


@pytest.fixture(scope="module")
def demo_figures(ctx, demo_pack):
    with open_pack(demo_pack) as pack:
        scene = load_scene(pack)
    # what the lighting integrates: the remainder once the sky's sun is a light of its own (mip 0 of the
    # specular cubes, roughness 0), not the skybox that still shows the sun
    environment = Environment(scene.environment.specular[0].astype(np.float32))
    figures = {}
    for view, name in (("door", "door"), ("curtain", "curtain")):
        renderer = Renderer(ctx, scene, SIZE, ssr=SSRSettings(enabled=False))
        try:
            camera = renderer.camera(view)
            renderer.render(camera)
            aovs = {aov: renderer.aov(aov) for aov in ("position", "normal", "albedo", "material", "env_specular")}
        finally:
            renderer.release()
        pixels, own = object_pixels(scene.meshes, name, camera.eye, aovs)
        ref = specular_reference(pixels, own, environment, samples=256, intensity=scene.environment.intensity)
        specular = aovs["env_specular"].reshape(-1, 3)[pixels.index].astype(np.float64)
        fade = horizon_fade(pixels)
        unoccluded = luminance(ref["unoccluded"]).sum()
        figures[name] = {
            "pixels": len(pixels.index),
            "kept by the horizon": luminance(ref["horizon"]).sum() / unoccluded,
            "kept": luminance(ref["occluded"]).sum() / unoccluded,
            "faded pixels": float((fade < 1).mean()),
            "no fade": relative_errors(specular, ref["occluded"]),
            "fade": relative_errors(specular * fade[:, None], ref["occluded"]),
            "split sum": relative_errors(specular, ref["unoccluded"]),
            "noise": float(luminance(ref["error"]).mean() / luminance(ref["occluded"]).mean()),
        }
    print()
    for name, row in figures.items():
        print(name, row)
    return figures


def test_horizon_fading_would_change_nothing_on_the_demo(demo_figures):
    for name in ("door", "curtain"):
        row = demo_figures[name]
        assert row["pixels"] > 300
        # measured: the horizon keeps 99.98 % (door) and 99.3 % (curtain) of the lobe
        assert row["kept by the horizon"] > 0.98, (name, row)
        # measured: no pixel is faded, so the error is the same with and without the fade
        assert row["faded pixels"] < 0.01, (name, row)
        assert abs(row["fade"]["mean"] - row["no fade"]["mean"]) < 0.005, (name, row)


def test_the_curtains_folds_occlude_its_lobe(demo_figures):
    """What is left: the folds (measured: 23 % of the lobe, +32 % bias against the occluded
    reference, +1.5 % against the unoccluded one, which is the split sum's own)."""
    row = demo_figures["curtain"]
    assert row["kept"] < row["kept by the horizon"] - 0.05, row
    assert row["no fade"]["bias"] > row["split sum"]["bias"] + 0.05, row
