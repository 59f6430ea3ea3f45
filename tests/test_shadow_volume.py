"""Stencil shadow volumes (z-fail) against Embree ray casts on generated scenes.

Criterion (docs/techniques.md, "How correctness is measured"): from the position AOV
a ray per covered pixel to the light; no mismatch farther than 1 px from a
reference shadow boundary and at most 0.5 % of covered pixels mismatched.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tests.support import raytrace
from tests.support import sv_scenes as S

SIZE = (256, 144)


def _tilted(mesh, angle_deg, axis, center):
    mesh = mesh.copy()
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.radians(angle_deg), axis))
    mesh.apply_translation(center)
    return mesh


def _beam_through_near_plane():
    # A long thin box along the view direction, beside the eye: it starts behind
    # the camera, crosses the near plane (and its volume does too) and runs into the scene.
    beam = trimesh.creation.box(extents=(0.25, 0.25, 6.0))
    beam.apply_translation((0.35, 1.3, 1.5))
    return beam


SCENES = {
    # name: (casters, light, eye, target, extra build kwargs)
    "convex": (
        lambda: {f"hull{k}": S.random_hull(seed, c) for k, (seed, c) in
                 enumerate([(1, (-1.2, 1.2, 0.0)), (2, (1.0, 1.6, 0.6)), (3, (0.2, 0.9, -1.3))])},
        (0.8, 4.5, 1.2), (3.0, 3.2, 4.2), (0.0, 0.4, 0.0), {},
    ),
    "concave": (
        lambda: {
            "torus": _tilted(trimesh.creation.torus(0.7, 0.22), 25, [1, 0, 0.3], (-1.0, 1.6, 0.9)),
            "knot": S.torus_knot(center=(1.2, 1.4, 0.0)),
            "lshape": S.l_shape(center=(-0.5, 0.25, -1.6)),
        },
        (0.3, 4.0, 1.5), (2.5, 3.5, 4.5), (0.0, 0.5, -0.2), {},
    ),
    "concave_as_open": (  # the closed casters drawn with the open-caster rule
        lambda: {
            "knot": S.torus_knot(center=(0.5, 1.4, 0.2)),
            "hull": S.random_hull(4, (-1.2, 1.0, -0.5)),
        },
        (0.3, 4.0, 1.5), (2.5, 3.5, 4.5), (0.0, 0.5, -0.2), {"force_open": ("knot", "hull")},
    ),
    "open_sheet_hemisphere": (
        lambda: {"sheet": S.sheet(center=(-0.9, 1.6, 0.0), tilt_deg=25.0),
                 "dome": S.hemisphere(0.7, (1.1, 1.0, 0.3))},
        (0.2, 4.0, 2.0), (2.2, 2.6, 4.0), (0.0, 0.6, 0.0), {},
    ),
    "open_from_below": (  # camera under the sheet and inside the dome's open base region
        lambda: {"sheet": S.sheet(size=2.5, center=(0.0, 2.2, 0.0), tilt_deg=10.0),
                 "dome": S.hemisphere(0.7, (1.6, 0.8, -0.6))},
        (0.5, 4.5, 0.5), (2.5, 1.0, 3.0), (0.0, 1.2, -0.5), {},
    ),
    "uv_seams_box": (
        lambda: {"box": S.split_box((1.2, 0.8, 1.0), (0.0, 1.2, 0.0)),
                 "box2": _tilted(S.split_box((0.6, 0.6, 0.6)), 35, [0.3, 1.0, 0.2], (1.3, 0.6, 0.8))},
        (-1.0, 4.0, 1.0), (3.0, 3.0, 4.0), (0.0, 0.5, 0.0), {},
    ),
    "camera_inside_volume": (
        lambda: {"roof": trimesh.creation.box(extents=(4.0, 0.2, 4.0)).apply_translation((0.0, 3.0, 0.0)),
                 "hull": S.random_hull(5, (2.5, 1.0, 2.5), 0.5)},
        (0.2, 6.0, 0.3), (0.3, 1.5, 0.4), (2.5, 0.0, 3.5), {},
    ),
    "light_close_to_caster": (
        lambda: {"box": S.split_box((1.0, 1.0, 1.0), (0.0, 0.5, 0.0)),
                 "hull": S.random_hull(6, (1.4, 0.8, -0.4), 0.4)},
        (0.54, 0.7, 0.1), (2.6, 3.0, 3.2), (0.0, 0.3, 0.0), {},  # 4 cm from a face
    ),
    "caster_crossing_near_plane": (
        lambda: {"beam": _beam_through_near_plane(), "hull": S.random_hull(7, (-0.6, 1.0, -0.5), 0.5)},
        (0.6, 4.0, 1.0), (0.0, 1.5, 4.0), (0.0, 0.5, 0.0), {"near": 0.05},
    ),
    "light_inside_closed_room": (  # the room encloses the light: it must use the open rule
        lambda: {"room": _room(), "hull": S.random_hull(8, (-0.8, 1.0, -0.6), 0.5),
                 "knot": S.torus_knot(radius=0.6, tube=0.12, center=(1.0, 1.6, 0.0))},
        (0.3, 3.4, 0.6), (3.2, 2.5, 3.2), (0.0, 0.8, -0.5), {"fov": 70.0, "enclosing": ("room",)},
    ),
    "light_inside_closed_hull": (  # seen from outside: the ground is dark (the shell itself only self-occludes)
        lambda: {"shell": S.random_hull(9, (0.0, 1.2, 0.0), 0.8), "hull": S.random_hull(10, (1.8, 0.8, 1.0), 0.4)},
        (0.05, 1.2, 0.05), (3.0, 3.0, 4.0), (0.0, 0.6, 0.0), {"enclosing": ("shell",), "shadowed": (0.5, 1.0)},
    ),
}


def _room():
    """A closed box around the scene, outward normals (seen from inside: back faces)."""
    return trimesh.creation.box(extents=(8.0, 4.0, 8.0)).apply_translation((0.0, 1.99, 0.0))


def _build(name):
    casters, light, eye, target, extra = SCENES[name]
    meshes = casters()
    force = extra.get("force_open", ())
    return S.build_scene(meshes, light, eye, target, near=extra.get("near", 0.05), fov=extra.get("fov", 50.0),
                         open_override={n: 1 for n in force})


@pytest.mark.parametrize("name", list(SCENES))
def test_volume_matches_ray_tracing(ctx, name):
    """Two references: (a) rays start ``bias`` toward the light (the volumes' own
    convention: occluders closer than the bias do not count); (b) physical rays
    (start 1e-5 m off), leaving out the pixels whose nearest occluder lies
    within 2 x bias, where the bias slab decides (reported as "slab")."""
    scene = _build(name)
    extra = SCENES[name][4]
    out = S.render_hard(ctx, scene, SIZE)
    pos = out["position"]
    covered = pos[..., 3] > 0.5
    light = scene.lights[0].position
    bias = out["bias"]
    r, rp = raytrace.hard_shadow_figures(pos, out["visibility"], scene.casters, light, bias)
    ref = raytrace.visibility(pos, scene.casters, light, eps=bias)
    shadowed = float(((ref < 0.5) & covered).sum()) / max(r["covered"], 1)
    print(f"\n[{name}] covered={r['covered']} shadowed={shadowed:.1%} bias={bias:.4g} m "
          f"open_rule={[c.name for c in scene.casters if not c.closed] + list(extra.get('enclosing', ()))}\n"
          f"    eps=bias:  mismatches={r['mismatches']} ({r['mismatch_fraction']:.4%}) "
          f"far_from_boundary={r['mismatches_far_from_boundary']} boundary_px={r['boundary_pixels']}\n"
          f"    physical:  mismatches={rp['mismatches']} ({rp['mismatch_fraction']:.4%}) "
          f"far_from_boundary={rp['mismatches_far_from_boundary']} slab_px={rp['ignored']} "
          f"(of which differ {rp['ignored_mismatches']})")
    lo, hi = extra.get("shadowed", (0.01, 0.9))
    assert r["covered"] > 0.3 * SIZE[0] * SIZE[1]
    assert lo < shadowed <= hi, "the scene must show the intended mix of lit and shadowed pixels"
    for figures in (r, rp):
        assert figures["mismatches_far_from_boundary"] == 0
        assert figures["mismatch_fraction"] <= 0.005
    # mask and visibility agree: R = 1 - visibility, G = falloff / (falloff + d) in shadow, 0 when lit
    mask = out["mask"]
    assert np.array_equal(mask[..., 0] > 0.5, out["visibility"] < 0.5)
    inside = (mask[..., 0] > 0.5) & covered
    d = np.linalg.norm(pos[..., :3] - np.asarray(light, np.float32), axis=-1)
    expected_g = out["falloff"] / (out["falloff"] + d)
    assert np.allclose(mask[..., 1][inside], expected_g[inside], atol=2e-3)
    assert np.all(mask[..., 1][~inside] == 0.0)
    assert np.all(out["visibility"][~covered] == 1.0)


def test_enclosure_selects_the_open_rule(ctx):
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows.base import encloses
    from runtime.passes.shadows.volume import ShadowVolumePass

    for name in ("light_inside_closed_room", "light_inside_closed_hull"):
        scene = _build(name)
        gpu = GpuScene(ctx, scene)
        gb = GBufferPass(ctx, gpu, (16, 16))
        sv = ShadowVolumePass(ctx, gpu, gb.resources, scene.lights[0])
        try:
            rule = {g.caster.name: sv.uses_open_rule(g) for g in gpu.casters}
        finally:
            sv.release(), gb.release(), gpu.release()
        assert {n for n, open_rule in rule.items() if open_rule} == set(SCENES[name][4]["enclosing"])
    box = S.caster_from_trimesh(trimesh.creation.box(extents=(1, 1, 1)), "b")
    assert encloses(box.positions, box.triangles, (0.1, 0.2, -0.3))
    assert not encloses(box.positions, box.triangles, (0.1, 0.7, -0.3))
    assert not encloses(box.positions, box.triangles, (0.6, 0.0, 0.0))


def test_camera_inside_volume_is_really_inside(ctx):
    """The scene meant to put the eye inside a shadow volume does (sanity of the setup)."""
    scene = _build("camera_inside_volume")
    eye = np.array(scene.views[0].eye)[None, :]
    mesh = raytrace.caster_mesh(scene.casters)
    light = np.asarray(scene.lights[0].position)
    d = light - eye[0]
    hits = mesh.ray.intersects_any(eye, (d / np.linalg.norm(d))[None, :])
    assert hits[0]


def test_caster_crosses_near_plane_setup():
    """The beam has vertices on both sides of the near plane (in view space)."""
    from runtime.camera import Camera

    scene = _build("caster_crossing_near_plane")
    cam = Camera.from_view(scene.views[0], SIZE)
    beam = next(c for c in scene.casters if c.name == "beam")
    z = (np.c_[beam.positions, np.ones(len(beam.positions))] @ cam.view.T)[:, 2]
    assert (z > -cam.near).any() and (z < -cam.near).any()


def _count_scene(force_open=()):
    outer = S.random_hull(11, (-1.2, 1.2, 0.0), 0.6)
    inner = outer.copy()
    inner.apply_translation(-inner.centroid)
    inner.apply_scale(0.5)
    inner.apply_translation(outer.centroid)
    a = trimesh.creation.box(extents=(0.9, 0.9, 0.9)).apply_translation((0.9, 1.3, 0.0))
    b = trimesh.creation.box(extents=(0.9, 0.9, 0.9)).apply_translation((1.3, 1.6, 0.4))
    casters = {"outer": outer, "inner": inner, "box_a": a, "box_b": b,
               "sheet": S.sheet(size=1.0, divisions=2, center=(0.0, 2.2, -1.4), tilt_deg=15.0)}
    return S.build_scene(casters, (0.0, 4.5, 0.5), (2.5, 3.5, 4.0), (0.0, 0.5, -0.3),
                         open_override={n: 1 for n in force_open})


@pytest.mark.parametrize("force_open", [(), ("box_a", "inner")], ids=["classic", "boxes_as_open"])
def test_stencil_counts_nested_and_overlapping(ctx, force_open):
    """Stencil after the volume draw = number of volumes around each G-buffer point."""
    scene = _count_scene(force_open)
    out = S.render_hard(ctx, scene, (160, 90))
    pos = out["position"]
    covered = pos[..., 3] > 0.5
    expected = raytrace.surface_counts(pos, scene.casters, scene.lights[0].position, eps=out["bias"])
    stencil = out["stencil"].astype(np.int64)
    near = raytrace.boundary(expected, covered)
    wrong = (stencil != expected) & covered
    values, counts = np.unique(expected[covered], return_counts=True)
    print(f"\n[counts {force_open}] expected histogram {dict(zip(values.tolist(), counts.tolist()))}, "
          f"wrong={int(wrong.sum())} far_from_boundary={int((wrong & ~near).sum())}")
    assert expected.max() >= 2 and (expected == 2).sum() > 50  # nested/overlap really happens
    if force_open:
        assert expected.max() >= 3
    assert int((wrong & ~near).sum()) == 0
    assert wrong.sum() <= 0.005 * covered.sum()


#: Scenes of SCENES lit by a directional light instead: (name, direction the light travels).
DIRECTIONAL = [
    ("convex", (-0.3, -1.0, -0.2)),
    ("concave", (0.4, -1.0, 0.3)),
    ("concave_as_open", (-0.5, -1.0, 0.2)),
    ("open_sheet_hemisphere", (0.3, -1.0, -0.4)),
    ("uv_seams_box", (0.6, -0.8, 0.1)),
    ("camera_inside_volume", (0.1, -1.0, 0.15)),
    ("caster_crossing_near_plane", (-0.2, -1.0, -0.5)),
    ("grazing", (1.0, -0.25, 0.3)),
]


@pytest.mark.parametrize("name, direction", DIRECTIONAL, ids=[name for name, _ in DIRECTIONAL])
def test_directional_volume_matches_ray_tracing(ctx, name, direction):
    """A directional light: the volumes extrude every vertex along the light's direction to one point at
    infinity (w = 0). Against Embree rays along -direction without end, with the same two references as
    the point light: mismatches only within 1 px of a boundary, at most 0.5 % of the covered pixels;
    shadow strength 1 (no distance to a light at infinity)."""
    from runtime.scene import Light

    scene = _build("uv_seams_box" if name == "grazing" else name)
    light = Light("sun", type="directional", direction=direction).normalized()
    scene.lights = [light]
    out = S.render_hard(ctx, scene, SIZE)
    pos = out["position"]
    covered = pos[..., 3] > 0.5
    r, rp = raytrace.hard_shadow_figures(pos, out["visibility"], scene.casters, light.homogeneous(), out["bias"])
    ref = raytrace.visibility(pos, scene.casters, light.homogeneous(), eps=out["bias"])
    shadowed = float(((ref < 0.5) & covered).sum()) / max(r["covered"], 1)
    print(f"\n[{name} directional] shadowed={shadowed:.1%} mismatches={r['mismatches']} "
          f"far={r['mismatches_far_from_boundary']} physical={rp['mismatches']} far={rp['mismatches_far_from_boundary']}")
    assert 0.01 < shadowed < 0.95, "the scene must show lit and shadowed pixels"
    for figures in (r, rp):
        assert figures["mismatches_far_from_boundary"] == 0
        assert figures["mismatch_fraction"] <= 0.005
    inside = (out["mask"][..., 0] > 0.5) & covered
    assert inside.any() and np.allclose(out["mask"][..., 1][inside], 1.0, atol=1e-3)
