"""Shadow volumes and wedges clamped to the receivers (runtime/culling.py ``clamp_planes``, ``ShadowPass.clamp``)
against the same passes extruded to infinity and against Embree ray casts.

Clamping moves the far end of every volume (and wedge) from infinity to a plane that every counted point lies
inside; exactly, nothing inside changes. In float32 the side quads' screen edges are rasterized from other end
points (the same lines, rounded differently), so a pixel whose centre lies on a shadow's outline may flip: the
criterion is that of the instanced draws (tests/test_instanced_draw.py), differences only within 1 px of a
boundary of the Embree reference, and the clamped shadow against Embree as every hard-shadow test does.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from runtime.camera import Camera
from runtime.passes.shadows.base import NO_CLAMP
from tests.support import raytrace
from tests.support import sv_scenes as S

SIZE = (256, 144)


def render_clamped(ctx, scene, method: str, size=SIZE, params: dict | None = None) -> dict:
    """One G-buffer of ``scene`` and the shadow of its first light by ``method`` drawn from it with clamping off
    and on: per setting visibility (H, W), mask (H, W, 2) and the clamping planes chosen (caster name ->
    plane); and position, bias."""
    from runtime.gl.readback import read_texture
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows import SHADOW_PASSES

    camera = Camera.from_view(scene.views[0], size)
    gpu = GpuScene(ctx, scene)
    gbuffer = None
    try:
        gbuffer = GBufferPass(ctx, gpu, size)
        gbuffer.run(camera)
        out = {"position": gbuffer.read("position"), "camera": camera}
        for clamp in (False, True):
            shadow = SHADOW_PASSES[method](ctx, gpu, gbuffer.resources, scene.lights[0], **(params or {}))
            try:
                shadow.clamp = clamp
                shadow.run(camera)
                out[clamp] = {"visibility": read_texture(shadow.textures["visibility"])[..., 0].copy(),
                              "mask": read_texture(shadow.textures["mask"]).astype(np.float32),
                              "planes": {g.caster.name: shadow.clamp_plane(g.bounds) for g in gpu.casters}}
                out["bias"] = float(getattr(shadow, "bias", 0.0))
            finally:
                shadow.release()
        return out
    finally:
        if gbuffer is not None:
            gbuffer.release()
        gpu.release()


def _differences(scene, light, out):
    """(covered, reference, near, differ, clamped) of a :func:`render_clamped` result: the G-buffer's covered
    pixels, the Embree visibility of ``light`` (its centre), the pixels within 1 px of its boundary, the pixels
    whose visibility or mask differ between the infinite and the clamped pass, and the clamped casters' count."""
    covered = out["position"][..., 3] > 0.5
    reference = raytrace.visibility(out["position"], scene.casters, light.homogeneous(), eps=out["bias"])
    near = raytrace.boundary(reference > 0.5, covered)
    off, on = out[False], out[True]
    differ = ((off["visibility"] != on["visibility"]) | (off["mask"] != on["mask"]).any(-1)) & covered
    return covered, reference, near, differ, sum(plane != NO_CLAMP for plane in on["planes"].values())


def _hard_check(label, scene, light, out) -> int:
    """Clamped vs infinite volumes of one scene: mismatches only within 1 px of an Embree boundary, the clamped
    shadow against Embree as tests/test_shadow_volume.py asserts; returns how many casters were clamped."""
    covered, reference, near, differ, clamped = _differences(scene, light, out)
    off, on = out[False], out[True]
    assert all(plane == NO_CLAMP for plane in off["planes"].values())
    figures = raytrace.compare_hard(on["visibility"], reference, covered)
    print(f"\n[{label}] clamped {clamped} of {len(on['planes'])} casters; differ {int(differ.sum())} px (far from a "
          f"boundary {int((differ & ~near).sum())}) of {int(covered.sum())}; against Embree {figures}")
    assert int((differ & ~near).sum()) == 0
    assert differ.sum() <= 0.002 * covered.sum()
    assert figures["mismatches_far_from_boundary"] == 0 and figures["mismatch_fraction"] <= 0.005
    return clamped


@pytest.mark.parametrize("kind", ["point", "directional"])
def test_clamped_volumes_count_as_the_infinite_ones(ctx, kind):
    """Every scene of tests/test_shadow_volume.py (and the directional ones), volumes clamped vs extruded to
    infinity from one G-buffer; most casters of these scenes get a plane (the ground's underside, the view's
    sides), so the test has something to compare."""
    from runtime.scene import Light
    from tests.test_shadow_volume import DIRECTIONAL, SCENES, _build

    clamped = total = 0
    names = [(n, None) for n in SCENES] if kind == "point" else DIRECTIONAL
    for name, direction in names:
        scene = _build("uv_seams_box" if name == "grazing" else name)
        if direction is not None:
            scene.lights = [Light("sun", type="directional", direction=direction).normalized()]
        out = render_clamped(ctx, scene, "volume")
        clamped += _hard_check(f"{name} {kind}", scene, scene.lights[0], out)
        total += len(scene.casters)
    assert clamped >= total // 2


@pytest.mark.parametrize("method", ["volume", "wedge"])
def test_range_clamp_leaves_the_lit_image(ctx, method):
    """A point light with a range (its window 0 from there on), ``clamp_to_range`` on: the volumes may end at the
    range box. The
    visibility changes only beyond the range (where the light adds nothing) or within 1 px of a boundary, and
    the lit image of a whole frame only within 1 px of a shadow boundary; some volume ends at a range plane."""
    from penumbra_core.render_settings import SSRSettings
    from runtime.renderer import Renderer
    from tests.test_shadow_volume import _build

    scene = _build("concave")
    # its box ends 0.6 m above the ground, under the torus; wedge: a sphere light of 0.15 m
    light = dataclasses.replace(scene.lights[0], range=3.4, **({"type": "sphere", "radius": 0.15}
                                                                 if method == "wedge" else {}))
    scene.lights = [light]
    frames = {}
    renderer = Renderer(ctx, scene, SIZE, shadows={"key": method}, ssr=SSRSettings(enabled=False), bloom=0.0)
    try:
        camera = renderer.camera()
        shadow = renderer.shadow_passes["key"]
        shadow.clamp_to_range = True  # volume: off by default (it did not pay); exact where the light reaches
        for clamp in (False, True):
            shadow.clamp = clamp
            renderer.render(camera)
            frames[clamp] = {"lit": renderer.aov("lit").copy(), "visibility": renderer.aov("visibility:key").copy()}
        range_planes = {tuple(p) for p in shadow.clamp_candidates()[-6:]}  # the range box's six faces
        ends = [shadow.clamp_plane(g.bounds) for g in renderer.gpu_scene.casters]
        position = renderer.aov("position")
    finally:
        renderer.release()
    covered = position[..., 3] > 0.5
    reference = raytrace.visibility(position, scene.casters, light.position, eps=shadow.bias)
    near = raytrace.boundary(reference > 0.5, covered)
    beyond = np.linalg.norm(position[..., :3] - np.asarray(light.position), axis=-1) >= light.range
    vis_differ = (frames[False]["visibility"] != frames[True]["visibility"]) & covered
    lit_differ = (frames[False]["lit"] != frames[True]["lit"]).any(-1)
    print(f"\n[{method}, range {light.range} m] ends {ends}; visibility differs {int(vis_differ.sum())} px "
          f"({int((vis_differ & beyond).sum())} beyond the range, far from a boundary within it "
          f"{int((vis_differ & ~beyond & ~near).sum())}); lit differs {int(lit_differ.sum())} px "
          f"(far from a boundary {int((lit_differ & ~near).sum())}); beyond the range {beyond[covered].mean():.1%}")
    assert any(end in range_planes for end in ends)
    assert 0.1 < beyond[covered].mean() < 0.95
    assert int((vis_differ & ~beyond & ~near).sum()) == 0
    assert int((lit_differ & ~near).sum()) == 0 and lit_differ.sum() <= 0.002 * covered.sum()


@pytest.mark.parametrize("method", ["wedge", "soft"])
@pytest.mark.parametrize("name", ["box_over_plane", "knot", "far_below", "large_light_close"])
def test_clamped_wedges_match_the_infinite_ones(ctx, method, name):
    """``wedge`` and ``soft`` with their volumes and wedges clamped vs extruded to infinity: visibility and mask
    equal except within 1 px of a boundary of the light centre's hard shadow (Embree), where the hard step's
    outline pixel may flip (measured: one pixel of far_below's, in ``wedge``)."""
    scene = S.SOFT_SCENES[name]()
    out = render_clamped(ctx, scene, method, size=(240, 135))
    covered, _, near, differ, clamped = _differences(scene, scene.lights[0], out)
    off, on = out[False], out[True]
    print(f"\n[{method} {name}] clamped {clamped} of {len(on['planes'])}; differ {int(differ.sum())} px (far from a "
          f"boundary {int((differ & ~near).sum())}); max |dv| {float(np.abs(off['visibility'] - on['visibility']).max()):.3g}")
    assert clamped == len(on["planes"])  # over a ground, every caster here gets one
    assert int((differ & ~near).sum()) == 0 and differ.sum() <= 0.002 * covered.sum()


def test_clamp_planes_choose_a_plane_every_light_ray_leaves_through():
    """runtime/culling.py ``clamp_planes``: the floor under a box lit from above is chosen (the nearest of the
    planes the rays leave through); a box crossing the plane, or lit from below it, gets none; a directional
    light the same by its direction; None boxes get zeros."""
    from runtime import culling
    from runtime.scene import Light

    floor = np.array([[0.0, 1.0, 0.0, 0.1]])  # y >= -0.1
    far_wall = np.array([[0.0, 0.0, 1.0, 50.0]])  # z >= -50: the rays reach it much later
    planes = np.concatenate([far_wall, floor])
    above = Light("l", position=(0.0, 5.0, 0.0))
    box = np.array([[-0.5, 1.0, -0.5], [0.5, 2.0, 0.5]])
    crossing = np.array([[-0.5, -1.0, -0.5], [0.5, 2.0, 0.5]])
    got = culling.clamp_planes([box, crossing, None], above, planes, clearance=0.01)
    assert np.array_equal(got[0], floor[0]) and not got[1].any() and not got[2].any()
    below = Light("l", position=(0.0, -5.0, 0.0))  # its rays through the box head up: not out through the floor
    assert not culling.clamp_planes([box], below, floor, 0.01).any()
    sun = Light("s", type="directional", direction=(0.2, -1.0, 0.1)).normalized()
    assert np.array_equal(culling.clamp_planes([box], sun, planes, 0.01)[0], floor[0])
    up = Light("s", type="directional", direction=(0.0, 1.0, 0.0))
    assert not culling.clamp_planes([box], up, floor, 0.01).any()
    assert not culling.clamp_planes([box], above, floor, clearance=1.2).any()  # the box is only 1.1 m inside
    # box_planes: inside the box grown by the margin, outside beyond it
    faces = culling.box_planes(box, 0.25)
    assert (faces[:, :3] @ np.array([0.0, 1.5, 0.0]) + faces[:, 3] > 0).all()
    assert (faces[:, :3] @ np.array([0.0, 2.3, 0.0]) + faces[:, 3] < 0).any()
    assert (faces[:, :3] @ np.array([0.0, 2.2, 0.0]) + faces[:, 3] >= 0).all()
