"""The shadow-map baseline (cube distance map + PCF) against Embree ray casts, beside the volumes.

docs/techniques.md, "How correctness is measured": from the position AOV a ray per
covered pixel to the light; the fraction of mismatched pixels after
thresholding visibility at 0.5, with those within 1 px of a reference shadow
boundary counted apart. The map is a baseline: these tests print its figures
next to the shadow volumes' on the same frame and assert only that they are
sane; the volumes' own bounds live in test_shadow_volume.py.
"""

from __future__ import annotations

import moderngl
import numpy as np
import pytest
import trimesh

from tests.support import raytrace
from tests.support import sv_scenes as S
from tests.support.leaks import live_gl_objects

SIZE = (256, 144)


def _placed(mesh, center, angle_deg=0.0, axis=(1.0, 0.0, 0.0)):
    mesh = mesh.copy()
    if angle_deg:
        mesh.apply_transform(trimesh.transformations.rotation_matrix(np.radians(angle_deg), axis))
    mesh.apply_translation(center)
    return mesh


SCENES = {
    # name: (casters, light, eye, target)
    "box_sphere_torus": (  # the box stands on the ground: contact shadow
        lambda: {
            "box": S.split_box((0.9, 1.0, 0.9), (-1.3, 0.5, 0.2)),
            "sphere": _placed(trimesh.creation.icosphere(subdivisions=3, radius=0.55), (1.1, 0.9, -0.5)),
            "torus": _placed(trimesh.creation.torus(0.6, 0.18), (0.1, 1.7, 1.0), 30.0, (1.0, 0.0, 0.4)),
        },
        (-0.2, 4.5, -1.0), (3.2, 3.2, 4.8), (0.0, 0.5, 0.0),
    ),
    "concave": (
        lambda: {
            "knot": S.torus_knot(center=(1.0, 1.4, 0.0)),
            "lshape": S.l_shape(center=(-0.8, 0.2, -1.2)),
            "hull": S.random_hull(3, (-1.2, 1.3, 0.9), 0.5),
        },
        (0.3, 4.0, 1.5), (2.5, 3.5, 4.5), (0.0, 0.5, -0.2),
    ),
    "open_sheet_hemisphere": (
        lambda: {"sheet": S.sheet(center=(-0.9, 1.6, 0.0), tilt_deg=25.0),
                 "dome": S.hemisphere(0.7, (1.1, 1.0, 0.3))},
        (0.2, 4.0, 2.0), (2.2, 2.6, 4.0), (0.0, 0.6, 0.0),
    ),
}


def _build(name):
    casters, light, eye, target = SCENES[name]
    return S.build_scene(casters(), light, eye, target)


class Frame:
    """One G-buffer with both shadow passes of light 0 on it (released by :meth:`release`)."""

    def __init__(self, ctx, scene, size=SIZE, volume=True, **map_kwargs):
        from runtime.camera import Camera
        from runtime.gpu_scene import GpuScene
        from runtime.passes.gbuffer import GBufferPass
        from runtime.passes.shadows.map import ShadowMapPass
        from runtime.passes.shadows.volume import ShadowVolumePass

        self.camera = Camera.from_view(scene.views[0], size)
        self.gpu = GpuScene(ctx, scene)
        self.gbuffer = self.volume = self.map = None
        try:
            self.gbuffer = GBufferPass(ctx, self.gpu, size)
            self.map = ShadowMapPass(ctx, self.gpu, self.gbuffer.resources, scene.lights[0], **map_kwargs)
            if volume:
                self.volume = ShadowVolumePass(ctx, self.gpu, self.gbuffer.resources, scene.lights[0])
        except BaseException:
            self.release()
            raise

    def run(self):
        self.gbuffer.run(self.camera)
        if self.volume is not None:
            self.volume.run(self.camera)
        self.map.run(self.camera)

    def read(self, shadow_pass, name):
        from runtime.gl.readback import read_texture

        return read_texture(shadow_pass.textures[name]).astype(np.float32)

    def release(self):
        for p in (self.map, self.volume, self.gbuffer, self.gpu):
            if p is not None:
                p.release()


@pytest.mark.parametrize("name", list(SCENES))
def test_map_against_ray_tracing_beside_volumes(ctx, name):
    scene = _build(name)
    frame = Frame(ctx, scene)
    try:
        frame.run()
        pos = frame.gbuffer.read("position")
        vis_map = frame.read(frame.map, "visibility")[..., 0]
        mask = frame.read(frame.map, "mask")
        vis_volume = frame.read(frame.volume, "visibility")[..., 0]
        bias, falloff, m = frame.volume.bias, frame.map.falloff, frame.map
        assert ctx.error == "GL_NO_ERROR"
    finally:
        frame.release()
    covered = pos[..., 3] > 0.5
    light = np.asarray(scene.lights[0].position, np.float64)
    ref = raytrace.visibility(pos, scene.casters, light, eps=bias)  # the volume test's reference
    rm = raytrace.compare_hard(vis_map, ref, covered)
    rv = raytrace.compare_hard(vis_volume, ref, covered)
    umbra, lit = (ref < 0.5) & covered, (ref > 0.5) & covered
    umbra_agree = float((vis_map[umbra] < 0.5).mean())
    lit_agree = float((vis_map[lit] >= 0.5).mean())
    penumbra = float(((vis_map > 0.0) & (vis_map < 1.0) & covered).sum()) / rm["covered"]
    print(f"\n[{name}] covered={rm['covered']} shadowed={umbra.sum() / rm['covered']:.1%} "
          f"boundary_px={rm['boundary_pixels']}\n"
          f"  map    R={m.resolution} pcf={m.pcf_radius}x{m.taps}: mismatches={rm['mismatches']} "
          f"({rm['mismatch_fraction']:.3%}) far_from_boundary={rm['mismatches_far_from_boundary']} "
          f"umbra_agree={umbra_agree:.2%} lit_agree={lit_agree:.2%} fractional_px={penumbra:.2%}\n"
          f"  volume bias={bias:.3g} m: mismatches={rv['mismatches']} ({rv['mismatch_fraction']:.3%}) "
          f"far_from_boundary={rv['mismatches_far_from_boundary']}")
    assert rm["covered"] > 0.3 * SIZE[0] * SIZE[1]
    assert 0.01 < umbra.sum() / rm["covered"] < 0.9, "the scene must show both lit and shadowed pixels"
    # Sane, not tight: a baseline, measured (bounds generous on purpose).
    assert rm["mismatch_fraction"] < 0.05
    assert umbra_agree > 0.9 and lit_agree > 0.9
    # Outputs mean what the volume pass's mean: R = 1 - visibility (a PCF fraction),
    # G = falloff / (falloff + d) where R > 0, else 0; background lit with mask 0.
    r, g = mask[..., 0], mask[..., 1]
    assert np.all((r >= 0.0) & (r <= 1.0))
    assert np.allclose(r, 1.0 - vis_map, atol=1e-3)
    d = np.linalg.norm(pos[..., :3] - light.astype(np.float32), axis=-1)
    inside = (r > 0.0) & covered
    assert np.allclose(g[inside], (falloff / (falloff + d))[inside], atol=2e-3)
    assert np.all(g[~inside] == 0.0)
    assert np.all(vis_map[~covered] == 1.0) and np.all(mask[~covered] == 0.0)


def test_no_casters_means_lit_everywhere(ctx):
    scene = S.build_scene({}, (0.5, 4.0, 1.0), (3.0, 3.0, 4.0), (0.0, 0.0, 0.0))
    assert not scene.casters
    frame = Frame(ctx, scene, volume=False)
    try:
        frame.run()
        covered = frame.gbuffer.read("position")[..., 3] > 0.5
        vis = frame.read(frame.map, "visibility")[..., 0]
        mask = frame.read(frame.map, "mask")
        cube = frame.map.read_cube()
    finally:
        frame.release()
    assert covered.mean() > 0.3
    assert np.all(vis == 1.0) and np.all(mask == 0.0)
    assert np.all(np.isinf(cube))


def _texel_directions(resolution: int) -> np.ndarray:
    """(6, R, R, 3) float64 directions through the texel centres, [face, row, column] (cube.glsl)."""
    A = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.float64)
    U = np.array([[0, 0, -1], [0, 0, 1], [1, 0, 0], [1, 0, 0], [1, 0, 0], [-1, 0, 0]], np.float64)
    V = np.array([[0, -1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1], [0, -1, 0], [0, -1, 0]], np.float64)
    c = (np.arange(resolution) + 0.5) / resolution * 2.0 - 1.0
    tc, sc = np.meshgrid(c, c, indexing="ij")  # row -> t, column -> s
    return A[:, None, None] + sc[None, ..., None] * U[:, None, None] + tc[None, ..., None] * V[:, None, None]


def test_cube_holds_the_distance_to_the_nearest_caster(ctx):
    """Every texel = ray-traced distance from the light through its centre (+inf: no caster)."""
    scene = _build("box_sphere_torus")
    res = 48
    frame = Frame(ctx, scene, volume=False, resolution=res)
    try:
        frame.map.draw_cube()
        cube = frame.map.read_cube().astype(np.float64)
    finally:
        frame.release()
    light = np.asarray(scene.lights[0].position, np.float64)
    dirs = _texel_directions(res).reshape(-1, 3)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    mesh = raytrace.caster_mesh(scene.casters)
    loc, ray, _ = mesh.ray.intersects_location(np.tile(light, (len(dirs), 1)), dirs, multiple_hits=False)
    expected = np.full(len(dirs), np.inf)
    expected[ray] = np.linalg.norm(loc - light, axis=1)
    expected = expected.reshape(6, res, res)
    hit = np.isfinite(expected)
    # texels next to a silhouette (in their own face) may go either way
    edge = np.stack([raytrace.boundary(hit[f].astype(np.float64)) for f in range(6)])
    both = hit & np.isfinite(cube)
    error = np.abs(cube[both & ~edge] - expected[both & ~edge])
    print(f"\n[cube {res}] caster texels={int(hit.sum())} "
          f"coverage disagreements={int((hit != np.isfinite(cube)).sum())} (edge-only allowed) "
          f"max |distance error| off edges={error.max():.2e} m")
    assert hit.sum() > 50
    assert np.all((hit == np.isfinite(cube)) | edge)
    assert np.all(error <= 1e-4 * (1.0 + expected[both & ~edge]))


def test_sets_its_own_gl_state(ctx):
    """Leftover state from other passes (depth test, culling, blending, stencil, depth clamp) changes nothing."""
    from runtime.gl import stencil

    scene = _build("box_sphere_torus")
    frame = Frame(ctx, scene, volume=False, resolution=256)
    try:
        frame.run()
        clean = frame.read(frame.map, "mask")
        ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE | moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        ctx.blend_equation = moderngl.MAX
        ctx.front_face = "cw"
        stencil.set_stencil_test(True)
        stencil.set_depth_clamp(True)
        frame.map.run(frame.camera)
        dirty = frame.read(frame.map, "mask")
    finally:
        stencil.set_stencil_test(False)
        stencil.set_depth_clamp(False)
        ctx.front_face = "ccw"
        ctx.blend_equation = moderngl.FUNC_ADD
        ctx.enable_only(moderngl.NOTHING)
        frame.release()
    assert 0.0 < clean[..., 0].mean() < 1.0
    assert np.array_equal(clean, dirty)


def test_construct_run_release_does_not_leak(ctx):
    from runtime.camera import Camera
    from runtime.gl.readback import read_texture
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows.map import ShadowMapPass

    scene = _build("open_sheet_hemisphere")
    cam = Camera.from_view(scene.views[0], SIZE)
    base = live_gl_objects()
    gpu = GpuScene(ctx, scene)
    gb = GBufferPass(ctx, gpu, SIZE)
    try:
        gb.run(cam)
        gb.textures  # creates the G-buffer's (owned, lazily made) depth view before counting
        with_scene = live_gl_objects()
        means = []
        for _ in range(20):
            sm = ShadowMapPass(ctx, gpu, gb.resources, scene.lights[0], resolution=128)
            try:
                sm.run(cam)
                means.append(float(read_texture(sm.textures["visibility"]).mean()))
            finally:
                sm.release()
            assert sm.textures == {}
            assert live_gl_objects() == with_scene
        assert ctx.error == "GL_NO_ERROR"
        assert 0.0 < means[0] < 1.0 and len(set(means)) == 1  # fixed PCF pattern: identical frames
    finally:
        gb.release()
        gpu.release()
    assert live_gl_objects() == base
