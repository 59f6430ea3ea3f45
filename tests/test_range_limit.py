"""A light's shadow passes limited to the screen rectangle of its range (runtime/passes/shadows/base.py).

Every method draws one frame of six lights, point and spot (sphere lights for the soft methods), with small
ranges in view, across the left edge of the image, off screen to the side, behind the eye, and one without a
range, once with the limit (``ShadowPass.range_limit``) and once without. The lit image must be the same bit
for bit. Inside each light's rectangle, wherever the point lies within the range, every shadow output must
be that of the whole-image frame. Everywhere else it must hold its documented lit value (base.py
``OUTSIDE_VALUES``: mask 0, visibility 1; beyond the range inside the rectangle too, by the per-pixel range
test). soft's steps before the gradient hold their real values over the rectangle grown by the gradient's
reach. A light whose rectangle is empty draws no caster. The rectangle itself is checked against the
projection of points sampled on and in the range sphere.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from penumbra_core.records import Light
from tests.support import sv_scenes as S

SIZE = (128, 72)
EYE, TARGET = (0.0, 2.5, 5.0), (0.0, 0.3, 0.0)
METHODS = ("volume", "soft", "wedge", "izb", "map", "pcss")
LIGHTS = (
    Light("near", position=(0.6, 1.4, -0.2), range=1.6),  # in view, among the boxes
    Light("edge", position=(-3.6, 1.0, 0.6), range=1.5),  # across the left edge of the image
    Light("away", position=(-11.0, 1.0, 0.0), range=1.0),  # off screen to the side
    Light("behind", position=(0.0, 1.5, 9.0), range=1.5),  # behind the eye plane
    Light("cone", type="spot", position=(1.6, 1.6, -0.6), direction=(-0.3, -1.0, 0.1), outer_cone=35.0,
          inner_cone=20.0, range=1.8),
    Light("free", position=(2.5, 3.5, 1.5), intensity=20.0),  # no range: the whole image
)
#: Empty rectangles, by light name (checked below against the sampled sphere).
OFF_SCREEN = ("away", "behind")


def scene_for(method: str):
    casters = {
        "a": S.split_box((0.5, 0.5, 0.5), (0.3, 0.25, -0.4)),
        "b": S.split_box((0.4, 0.8, 0.4), (-2.8, 0.4, 0.3)),
        "c": S.split_box((0.6, 0.3, 0.6), (1.0, 0.9, 0.1)),
    }
    scene = S.build_scene(casters, (0.0, 3.0, 0.0), EYE, TARGET, ground_mesh=S.ground(30.0, 0.0, 16))
    lights = []
    for light in LIGHTS:
        if method in ("soft", "wedge", "pcss"):  # the soft methods: the area version (a spot keeps its type)
            light = dataclasses.replace(light, radius=0.15, type="spot" if light.is_spot else "sphere")
        lights.append(dataclasses.replace(light, shadow=method))
    scene.lights = lights
    return scene


def _frame(renderer, limit: bool) -> dict:
    for shadow in renderer.shadow_passes.values():
        shadow.range_limit = limit
    renderer.render(renderer.camera())
    out = {"lit": renderer.aov("lit").copy()}
    for name, shadow in renderer.shadow_passes.items():
        out[name] = {local: renderer.aov(f"{local}:{name}").copy() for local in shadow.textures}
        out[name]["rect"] = shadow.rect
        out[name]["draws"] = shadow.draw_calls
    return out


def _inside(rect, size) -> np.ndarray:
    """(H, W) bool, top row first: the pixels of a GL scissor box (origin bottom left; None = all)."""
    w, h = size
    mask = np.zeros((h, w), bool)
    if rect is None:
        mask[:] = True
        return mask
    x, y, rw, rh = rect
    mask[h - (y + rh): h - y, x: x + rw] = True
    return mask


@pytest.mark.parametrize("method", METHODS)
def test_the_range_limit_changes_no_lit_pixel(ctx, method):
    """Lit image bit for bit, limit on vs off; inside each rectangle, within the range, every shadow output bit
    for bit; elsewhere the documented lit values; no caster drawn for a light whose rectangle is empty."""
    from penumbra_core.render_settings import SSRSettings
    from runtime.passes.shadows.base import OUTSIDE_VALUES, grow_rect
    from runtime.renderer import Renderer

    scene = scene_for(method)
    renderer = Renderer(ctx, scene, SIZE, ssr=SSRSettings(enabled=False), bloom=0.0, ambient=(0.0, 0.0, 0.0))
    try:
        off = _frame(renderer, False)
        on = _frame(renderer, True)  # after a whole-image frame: what lies outside must be cleared
        again = _frame(renderer, True)
        position = renderer.aov("position").astype(np.float64)
        reach = {name: p.reach_px() for name, p in renderer.shadow_passes.items()}
    finally:
        renderer.release()
    assert np.array_equal(on["lit"], off["lit"]) and np.array_equal(again["lit"], off["lit"])
    assert np.abs(off["lit"]).max() > 0.0
    covered = position[..., 3] > 0.5
    shadowed_in_rect = 0
    for light in scene.lights:
        a, b = on[light.name], off[light.name]
        assert b["rect"] is None
        rect = a["rect"]
        if light.name == "free":
            assert rect is None
        if light.name in OFF_SCREEN:
            assert rect is not None and rect[2] * rect[3] == 0 and a["draws"] == 0, (light.name, rect)
        elif light.range > 0:
            assert rect is not None and 0 < rect[2] * rect[3] < SIZE[0] * SIZE[1], (light.name, rect)
        inside = _inside(rect, SIZE)
        grown = _inside(grow_rect(rect, reach[light.name], SIZE), SIZE)
        d = np.linalg.norm(position[..., :3] - np.asarray(light.position, np.float64), axis=-1)
        within = ~covered | (d <= light.range) if light.range > 0 else np.ones_like(covered)
        beyond = covered & (d > light.range * (1.0 + 1e-3)) if light.range > 0 else np.zeros_like(covered)
        for local, values in a.items():
            if local in ("rect", "draws"):
                continue
            # soft's steps before the gradient: real values over the rectangle grown by its reach, no range test
            before_gradient = method == "soft" and local in ("mask", "hard", "hard_visibility")
            region = grown if before_gradient else inside
            same = region if before_gradient else region & within
            lit = ~region if before_gradient else ~region | (region & beyond)
            assert np.array_equal(values[same], b[local][same]), (light.name, local)
            assert np.all(values[lit] == OUTSIDE_VALUES.get(local, 0.0)), (light.name, local)
            assert np.array_equal(again[light.name][local], values), (light.name, local)
        shadowed_in_rect += int((b["visibility"][inside & within & covered] < 0.5).sum()) if rect is not None else 0
    assert shadowed_in_rect > 20  # the rectangles hold shadows, so the comparison inside means something


def _sphere_pixels(center, radius, camera) -> np.ndarray:
    """(N, 2) int pixel (x, y) bottom-left origin of points sampled on and in the sphere that lie in front of
    the eye and on screen (the independent reference of the rectangle)."""
    k = np.arange(4000) + 0.5
    z = 1.0 - 2.0 * k / len(k)
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    unit = np.c_[np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z]
    points = np.concatenate([center + radius * s * unit for s in (1.0, 0.7, 0.3)])
    clip = np.c_[points, np.ones(len(points))] @ camera.view_proj.astype(np.float64).T
    front = clip[:, 3] > 1e-9
    ndc = clip[front, :2] / clip[front, 3:4]
    w, h = camera.size
    px = np.floor(np.c_[(ndc[:, 0] + 1) * 0.5 * w, (ndc[:, 1] + 1) * 0.5 * h]).astype(np.int64)
    on = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
    return px[on]


@pytest.mark.parametrize("light", [light for light in LIGHTS if light.range > 0], ids=lambda light: light.name)
def test_the_rectangle_holds_the_sphere(light):
    """Every on-screen pixel of a sampled point of the range sphere lies in :func:`range_scissor`'s
    rectangle, and the rectangle is not much larger than the samples' box (+ its margin and the cube's)."""
    from runtime.camera import Camera
    from runtime.culling import range_scissor

    camera = Camera.look(EYE, TARGET, SIZE)
    rect = range_scissor(light, camera)
    pixels = _sphere_pixels(np.asarray(light.position, np.float64), light.range, camera)
    if light.name in OFF_SCREEN:
        assert len(pixels) == 0 and rect is not None and rect[2] * rect[3] == 0
        return
    assert rect is not None and len(pixels) > 0
    x, y, w, h = rect
    assert np.all((pixels[:, 0] >= x) & (pixels[:, 0] < x + w) & (pixels[:, 1] >= y) & (pixels[:, 1] < y + h))
    span = pixels.max(0) - pixels.min(0) + 1
    lo = pixels.min(0)
    clipped = (x == 0 or x + w == SIZE[0]), (y == 0 or y + h == SIZE[1])  # clamped to the image
    assert (clipped[0] or x >= lo[0] - 3) and (clipped[1] or y >= lo[1] - 3)  # tight: the margin and rounding
    assert (clipped[0] or w <= span[0] + 6) and (clipped[1] or h <= span[1] + 6)


def test_the_blur_baseline_over_a_rectangle(ctx):
    """BlurPass with a rectangle: inside it the whole image's blur bit for bit, outside it 1."""
    from runtime.gl.readback import read_texture
    from runtime.passes.shadows.base import OUTSIDE_VALUES
    from runtime.passes.shadows.blur import BlurPass

    rng = np.random.default_rng(4)
    source = ctx.texture(SIZE, 1, rng.random((SIZE[1], SIZE[0])).astype(np.float32).tobytes(), dtype="f4")
    blur = BlurPass(ctx, SIZE, sigma_px=2.0)
    try:
        rect = (20, 9, 50, 30)
        blur.run(source)
        whole = read_texture(blur.textures["visibility"])[..., 0].copy()
        blur.run(source, rect)
        limited = read_texture(blur.textures["visibility"])[..., 0].copy()
        blur.run(source, (0, 0, 0, 0))
        empty = read_texture(blur.textures["visibility"])[..., 0].copy()
    finally:
        blur.release()
        source.release()
    inside = _inside(rect, SIZE)
    assert np.array_equal(limited[inside], whole[inside])
    assert np.all(limited[~inside] == OUTSIDE_VALUES["visibility"]) and np.all(empty == 1.0)
