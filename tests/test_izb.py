"""Irregular z-buffer shadows (``izb``) against Embree ray casts, the demo pack, and GL object leaks.

Criterion (docs/techniques.md, "How correctness is measured"), the volumes' own: from
the position AOV a ray per covered pixel to the light (rays start ``bias``
toward the light, the passes' convention); no mismatch farther than 1 px
from a reference shadow boundary and at most 0.5 % of covered pixels
mismatched.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.support import raytrace
from tests.test_shadow_volume import SCENES, _build
from tests.support.leaks import live_gl_objects

SIZE = (256, 144)
IZB_SCENES = list(SCENES)  # every scene of the volumes' test


def render_izb(ctx, scene, size=SIZE, **kwargs) -> dict:
    """G-buffer + IZB pass once: numpy copies (position, visibility, mask, light_depth) and settings."""
    from runtime.camera import Camera
    from runtime.gl.readback import read_texture
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows.izb import IrregularZBufferPass

    camera = Camera.from_view(scene.views[0], size)
    gpu = GpuScene(ctx, scene)
    gbuffer = shadow = None
    try:
        gbuffer = GBufferPass(ctx, gpu, size)
        shadow = IrregularZBufferPass(ctx, gpu, gbuffer.resources, scene.lights[0], **kwargs)
        gbuffer.run(camera)
        shadow.run(camera)
        return dict(position=gbuffer.read("position"),
                    visibility=read_texture(shadow.textures["visibility"])[..., 0],
                    mask=read_texture(shadow.textures["mask"]).astype(np.float32),
                    light_depth=shadow.read_light_depth(), bias=shadow.bias, falloff=shadow.falloff)
    finally:
        for p in (shadow, gbuffer, gpu):
            if p is not None:
                p.release()


@pytest.mark.parametrize("name", IZB_SCENES)
def test_izb_matches_ray_tracing(ctx, name):
    scene = _build(name)
    out = render_izb(ctx, scene)
    pos, vis = out["position"], out["visibility"]
    covered = pos[..., 3] > 0.5
    light = scene.lights[0].position
    r, rp = raytrace.hard_shadow_figures(pos, vis, scene.casters, light, out["bias"])
    print(f"\n[{name}] covered={r['covered']} bias={out['bias']:.4g} m\n"
          f"    eps=bias:  mismatches={r['mismatches']} ({r['mismatch_fraction']:.4%}) "
          f"far_from_boundary={r['mismatches_far_from_boundary']}\n"
          f"    physical:  mismatches={rp['mismatches']} ({rp['mismatch_fraction']:.4%}) "
          f"far_from_boundary={rp['mismatches_far_from_boundary']} slab_px={rp['ignored']}")
    assert r["covered"] > 0.3 * SIZE[0] * SIZE[1]
    shadowed = float(((vis < 0.5) & covered).sum()) / r["covered"]
    lo, hi = SCENES[name][4].get("shadowed", (0.01, 0.9))
    assert lo < shadowed <= hi
    for figures in (r, rp):
        assert figures["mismatches_far_from_boundary"] == 0
        assert figures["mismatch_fraction"] <= 0.005
    # mask, visibility and the stored occluder distances agree
    mask = out["mask"]
    assert np.array_equal(mask[..., 0] > 0.5, vis < 0.5)
    assert np.array_equal(np.isfinite(out["light_depth"]) & covered, vis < 0.5)
    inside = (mask[..., 0] > 0.5) & covered
    d = np.linalg.norm(pos[..., :3] - np.asarray(light, np.float32), axis=-1)
    assert np.all(out["light_depth"][inside] < d[inside] - 0.99 * out["bias"])
    assert np.allclose(mask[..., 1][inside], (out["falloff"] / (out["falloff"] + d))[inside], atol=2e-3)
    assert np.all(mask[..., 1][~inside] == 0.0)
    assert np.all(vis[~covered] == 1.0)


def test_izb_independent_of_light_resolution_and_banks(ctx):
    """The light texels only bucket the samples: resolution, CLUST and where the walk runs change
    the speed, not the result."""
    scene = _build("concave")
    base = render_izb(ctx, scene)["visibility"]
    for kwargs in ({"resolution": 64, "clust": 1}, {"resolution": 512, "clust": 32}, {"walk": "geometry"}):
        assert np.array_equal(render_izb(ctx, scene, **kwargs)["visibility"], base), kwargs


def test_izb_demo_pack(gl_context, demo_pack):
    from runtime.pack import open_pack
    from runtime.scene import load_scene

    with open_pack(demo_pack) as pack:
        _demo(gl_context, load_scene(pack))


def _demo(gl_context, scene):
    from runtime.renderer import Renderer

    renderer = Renderer(gl_context, scene, (256, 144), shadows={"key": "izb", "lamp": "none"})
    try:
        assert renderer.methods["key"] == "izb" and not any("izb" in n for n in renderer.notes)
        camera = renderer.camera("main")
        renderer.render(camera)
        vis = renderer.aov("visibility:key")
        pos = renderer.aov("position")
        key = next(light for light in scene.lights if light.name == "key")
        bias = renderer.shadow_passes["key"].bias
        r, _ = raytrace.hard_shadow_figures(pos, vis, renderer.scene.casters, key.position, bias)
        print(f"\n[demo main] covered={r['covered']} mismatches={r['mismatches']} "
              f"({r['mismatch_fraction']:.4%}) far_from_boundary={r['mismatches_far_from_boundary']}")
        assert 0.01 < float(((vis < 0.5) & (pos[..., 3] > 0.5)).sum()) / r["covered"] < 0.9
        assert r["mismatches_far_from_boundary"] == 0
        assert r["mismatch_fraction"] <= 0.005
    finally:
        renderer.release()


def test_izb_release_leaks_nothing(ctx):
    scene = _build("convex")
    baseline = live_gl_objects()
    for _ in range(10):
        render_izb(ctx, scene, size=(64, 36), resolution=64)
    ctx.finish()
    assert live_gl_objects() == baseline
