"""The demo location shows its shadows in the final image (issue 11).

For a light and a view: the pixels its shadow covers are those with
``visibility:<light>`` < 0.5 (for the key's hard shadow) or in (0.02, 0.98)
(the lamp's penumbra); the shadow *reads* at a pixel when ``ldr`` there
differs by at least 0.15 (0..1 sRGB, largest channel) from the same frame
with that light's shadow off (``--shadow <light>=none``). The figures are
fractions of the whole frame; docs/aovs.md ("The demo location") lists them
for every view.
"""

from __future__ import annotations

import numpy as np
import pytest

from runtime.renderer import Renderer

SIZE = (240, 135)
VIEWS = ("main", "sculpture", "curtain", "door", "reflections")
READS = 0.15  # sRGB difference at which a shadow reads
TARGET = 0.05  # fraction of the frame


def contrast(ctx, scene, light: str, view: str, region: str) -> tuple[float, float]:
    """(fraction of the frame in the region, fraction in it where ldr differs by >= READS)."""
    frames = {}
    for shadows in ({}, {light: "none"}):
        renderer = Renderer(ctx, scene, SIZE, shadows=shadows)
        try:
            renderer.render(renderer.camera(view))
            frames[bool(shadows)] = (renderer.aov("ldr")[..., :3].astype(np.float32) / 255.0,
                                     renderer.aov(f"visibility:{light}").reshape(SIZE[1], SIZE[0]))
        finally:
            renderer.release()
    (ldr, visibility), (unshadowed, _) = frames[False], frames[True]
    covered = visibility < 0.5 if region == "shadow" else (visibility > 0.02) & (visibility < 0.98)
    reads = covered & (np.abs(ldr - unshadowed).max(axis=-1) >= READS)
    return float(covered.mean()), float(reads.mean())


@pytest.fixture(scope="module")
def figures(ctx, demo_scene):
    table = {(light, view): contrast(ctx, demo_scene, light, view, region)
             for light, region in (("key", "shadow"), ("lamp", "penumbra")) for view in VIEWS}
    print("\nlight view          covered  reads")
    for (light, view), (covered, reads) in table.items():
        print(f"{light:<5} {view:<12} {covered * 100:7.1f}% {reads * 100:6.1f}%")
    return table


def test_the_key_lights_hard_shadows_read_in_ldr(figures):
    best = max(VIEWS, key=lambda view: figures["key", view][1])
    assert figures["key", best][1] >= TARGET, figures
    # measured 9.1 % (sculpture), 7.3 % (reflections) at 240x135 on llvmpipe
    assert figures["key", "sculpture"][1] >= TARGET


def test_the_lamps_penumbra_reads_in_ldr(figures):
    # measured 7.8 % on the sculpture view at 240x135 on llvmpipe
    assert figures["lamp", "sculpture"][1] >= TARGET, figures


def test_both_shadows_on_one_receiver(ctx, demo_scene):
    """The sculpture view: the key's hard shadow of the sculpture and the lamp's soft shadow of the
    knot overlap on the floor (a pixel in the key's umbra and the lamp's penumbra)."""
    renderer = Renderer(ctx, demo_scene, SIZE)
    try:
        renderer.render(renderer.camera("sculpture"))
        key = renderer.aov("visibility:key").reshape(SIZE[1], SIZE[0])
        lamp = renderer.aov("visibility:lamp").reshape(SIZE[1], SIZE[0])
        normal = renderer.aov("normal")[..., :3].reshape(SIZE[1], SIZE[0], 3)
    finally:
        renderer.release()
    floor = normal[..., 1] > 0.95
    both = floor & (key < 0.5) & (lamp > 0.02) & (lamp < 0.98)
    assert both.mean() > 0.01, both.mean()
