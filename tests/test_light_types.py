"""The demo's sun (extracted from its sky) and its spot light through every shadow method, switched live
on one renderer as the window switches them, against Embree; a spot whose cone outgrows its shadow map.

The reference is the hard shadow of the light's centre (the sun's disc is 0.7°: its penumbrae are a pixel
or two at this size), cast against the casters the frame draws (the LOD). A pixel disagrees when the
method's visibility and the reference differ by more than 0.5; pixels within 1 px of a reference boundary
are left out, and for the spot only pixels inside its outer cone count (visibility is defined there).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from penumbra_core.render_settings import SSRSettings
from runtime.pack import open_pack
from runtime.renderer import Renderer
from runtime.scene import SHADOW_METHODS, load_scene
from tests.support import raytrace

SIZE = (160, 90)
METHODS = [method for method in SHADOW_METHODS if method != "none"]
#: light -> the view where its shadows fall
VIEWS = {"sun": "curtain", "spot": "door"}


@pytest.fixture(scope="module")
def demo(demo_pack):
    with open_pack(demo_pack) as pack:
        return load_scene(pack)


def _disagreement(renderer, light, bias: float) -> tuple[float, int, float]:
    """(fraction of the counted pixels where the method and Embree disagree, counted pixels, the
    reference's shadowed fraction of them)."""
    position = renderer.aov("position").reshape(SIZE[1], SIZE[0], 4)
    visibility = renderer.aov(f"visibility:{light.name}").reshape(SIZE[1], SIZE[0])
    reference = raytrace.visibility(position, renderer.scene.casters, light.homogeneous(), eps=bias)
    covered = position[..., 3] > 0.5
    counted = raytrace.inside_outer_cone(position, light) & ~raytrace.boundary(reference, covered)
    wrong = counted & (np.abs(visibility - reference) > 0.5)
    total = max(int(counted.sum()), 1)
    return float(wrong.sum()) / total, int(counted.sum()), float((counted & (reference < 0.5)).sum()) / total


@pytest.mark.parametrize("light_name", list(VIEWS))
def test_every_method_shadows_the_demos_sun_and_spot(ctx, demo, light_name):
    from runtime.passes.shadows.volume import default_bias

    light = demo.light(light_name)
    assert light.type == {"sun": "directional", "spot": "spot"}[light_name]
    others = {other.name: "none" for other in demo.lights if other.name != light_name}
    scene = dataclasses.replace(demo, lights=list(demo.lights))
    renderer = Renderer(ctx, scene, SIZE, shadows={**others, light_name: "volume"}, ssr=SSRSettings(enabled=False))
    try:
        camera = renderer.camera(VIEWS[light_name])
        bias = default_bias(renderer.gpu_scene)
        figures = {}
        for method in METHODS:  # one renderer, the method switched live as the window's key does
            renderer.set_shadow_method(light_name, method)
            renderer.render(camera)
            figures[method] = _disagreement(renderer, light, bias)
    finally:
        renderer.release()
    print(f"\n[{light_name}] disagreeing pixels: " + ", ".join(f"{m} {f:.2%}" for m, (f, _, _) in figures.items())
          + f"; counted {figures['volume'][1]} px, {figures['volume'][2]:.0%} of them shadowed")
    for method, (fraction, counted, shadowed) in figures.items():
        assert counted > 1000 and 0.01 < shadowed < 0.95, method  # lit and shadowed pixels to get right
        # the shadow maps' bias leaks a little at contacts and grazing light; the others are exact
        assert fraction <= (0.02 if method in ("map", "pcss") else 0.005), (method, fraction)


def test_a_spot_whose_cone_outgrows_its_map_gets_a_new_pass(ctx, demo):
    """The window's cone slider: past what one perspective map covers, the renderer builds the pass anew
    (a cube) instead of failing, and the shadow stays right inside the wider cone."""
    from runtime.passes.shadows.volume import default_bias

    spot = demo.light("spot")
    others = {other.name: "none" for other in demo.lights if other.name != "spot"}
    scene = dataclasses.replace(demo, lights=list(demo.lights))
    for method in ("map", "izb"):
        renderer = Renderer(ctx, scene, SIZE, shadows={**others, "spot": method}, ssr=SSRSettings(enabled=False))
        try:
            camera = renderer.camera(VIEWS["spot"])
            renderer.render(camera)
            before = renderer.shadow_passes["spot"]
            wide = dataclasses.replace(spot, outer_cone=85.0, inner_cone=60.0)
            assert not before.accepts(wide)
            renderer.set_light(wide)
            assert renderer.shadow_passes["spot"] is not before and renderer.methods["spot"] == method
            renderer.render(camera)
            fraction, counted, shadowed = _disagreement(renderer, wide, default_bias(renderer.gpu_scene))
        finally:
            renderer.release()
        print(f"\n[spot {method}, 85° cone] disagreeing pixels {fraction:.2%} of {counted}, "
              f"{shadowed:.0%} shadowed")
        assert counted > 0.3 * SIZE[0] * SIZE[1] and 0.01 < shadowed < 0.95
        assert fraction <= (0.02 if method == "map" else 0.005)
