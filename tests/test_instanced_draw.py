"""Instanced draws (G-buffer and ``volume`` shadows) against the expanded world-space copies of the same instances.

The instanced path places vertices in the vertex shader (float32 matrix × position), the expanded one on the
CPU (float64, rounded once to float32), so world positions differ by float32 rounding (a few ulp) and are
compared within a measured epsilon; shadow visibility may then differ only at shadow boundaries, checked
against Embree ray casts as tests/test_shadow_volume.py does.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from runtime.camera import Camera
from runtime.pack import open_pack
from runtime.passes.gbuffer import GBufferPass
from runtime.passes.shadows.volume import ShadowVolumePass
from runtime.scene import View, load_scene
from tests.support import raytrace
from tests.test_instances import packs  # noqa: F401 (the module-scoped fixture: the instanced pack)

SIZE = (160, 96)
#: A view of the crates' corner only: some instances of every group lie outside it.
ASIDE = View(name="aside", eye=(-3.5, 1.5, 1.0), target=(-2.0, 0.3, -1.0), fov=35.0)


def _frame(ctx, path, instanced: bool, view: View | None = None) -> dict:
    from penumbra_core.render_settings import SSRSettings
    from runtime.renderer import Renderer

    with open_pack(path) as pack:
        scene = load_scene(pack)
        renderer = Renderer(ctx, scene, SIZE, shadows={"key": "volume", "lamp": "none"}, casters="full",
                            ssr=SSRSettings(enabled=False), bloom=0.0, instanced=instanced)
        try:
            camera = renderer.camera() if view is None else Camera.from_view(view, SIZE)
            renderer.render(camera)
            gbuffer = next(p for p in renderer.passes if isinstance(p, GBufferPass))
            volume = renderer.shadow_passes["key"]
            assert isinstance(volume, ShadowVolumePass)
            return {"scene": scene, "position": gbuffer.read("position"), "normal": gbuffer.read("normal"),
                    "visibility": renderer.aov("visibility:key").copy(), "bias": volume.bias,
                    "gbuffer_draws": gbuffer.draw_calls, "gbuffer_culled": gbuffer.culled,
                    "volume_draws": volume.draw_calls, "volume_culled": volume.culled,
                    "bytes": renderer.gpu_scene.buffer_bytes(),
                    "members_uploaded": [e.vbo is not None for g in renderer.gpu_scene.mesh_instances
                                         + renderer.gpu_scene.caster_instances for e in g.expanded]}
        finally:
            renderer.release()


def _expected_gbuffer_draws(scene, culled_meshes: set[str]) -> int:
    """One draw per non-instance mesh in view, one per (shared mesh, material) among its instances in view."""
    members = {i for g in scene.mesh_instances for i in g.members}
    single = sum(1 for i, m in enumerate(scene.meshes) if i not in members and m.name not in culled_meshes)
    shared = sum(len({scene.meshes[i].material for i in g.members if scene.meshes[i].name not in culled_meshes})
                 for g in scene.mesh_instances)
    return single + shared


def _culled_meshes(scene, camera) -> set[str]:
    from runtime import culling

    return {m.name for m in scene.meshes if not culling.box_in_view(culling.box_of(m.positions), camera)}


@pytest.mark.parametrize("view", [None, ASIDE], ids=["scene-view", "aside"])
def test_instanced_gbuffer_and_volume_match_the_expanded_copies(ctx, packs, view):  # noqa: F811
    shared, _ = packs
    ours, theirs = _frame(ctx, shared.pack, True, view), _frame(ctx, shared.pack, False, view)
    scene = ours["scene"]
    assert [len(g.members) for g in scene.mesh_instances] == [3, 2]  # ball ×3, crate ×2 (the mirror: its own)
    camera = Camera.from_view(view or scene.views[0], SIZE)

    # Draw calls: instanced = one per shared geometry (per material among its instances); expanded = one per mesh.
    culled = _culled_meshes(scene, camera)
    assert ours["gbuffer_culled"] == theirs["gbuffer_culled"] == len(culled)
    assert theirs["gbuffer_draws"] == len(scene.meshes) - len(culled)
    assert ours["gbuffer_draws"] == _expected_gbuffer_draws(scene, culled) <= theirs["gbuffer_draws"]
    assert ours["volume_culled"] == theirs["volume_culled"]
    caster_members = {i for g in scene.full_caster_instances for i in g.members}
    drawn = len(scene.full_casters) - theirs["volume_culled"]
    assert theirs["volume_draws"] == drawn
    assert ours["volume_draws"] <= drawn - len(caster_members) + 2 * len(scene.full_caster_instances)
    if view is None:  # every instance in view: fewer draws
        assert ours["gbuffer_draws"] < theirs["gbuffer_draws"] and ours["volume_draws"] < theirs["volume_draws"]
    else:  # some instances culled one by one
        assert ours["gbuffer_culled"] > 0 and any(
            0 < sum(scene.meshes[i].name in culled for i in g.members) < len(g.members) for g in scene.mesh_instances)

    # GPU memory: instanced, the instances' expanded copies are never uploaded.
    assert not any(ours["members_uploaded"]) and all(theirs["members_uploaded"])
    assert ours["bytes"] < theirs["bytes"]

    # G-buffer: same coverage except where a silhouette moved by float32 rounding; positions within 1e-5 m.
    a, b = ours["position"], theirs["position"]
    both = (a[..., 3] > 0.5) & (b[..., 3] > 0.5)
    coverage_differs = (a[..., 3] > 0.5) != (b[..., 3] > 0.5)
    assert both.mean() > 0.3 and coverage_differs.sum() <= 0.002 * both.sum()
    err = np.abs(a[..., :3] - b[..., :3]).max(-1)
    same_surface = err < 1e-3  # a few pixels at depth ties between touching objects pick the other one
    assert (~same_surface & both).sum() <= 0.002 * both.sum()
    assert err[both & same_surface].max() <= 1e-5
    normal_err = np.abs(ours["normal"][..., :3] - theirs["normal"][..., :3]).max(-1)
    assert normal_err[both & same_surface].max() <= 2e-3  # float16 targets: a unit normal's last bits

    # Visibility: where the two G-buffers agree, mismatches only at shadow boundaries (against Embree).
    vis_a, vis_b = ours["visibility"], theirs["visibility"]
    differ = (vis_a < 0.5) != (vis_b < 0.5)
    position = np.where((both & same_surface)[..., None], a, 0.0).astype(np.float32)
    covered = position[..., 3] > 0.5
    light = scene.light("key").position
    reference = raytrace.visibility(position, scene.full_casters, light, eps=ours["bias"])
    near = raytrace.boundary(reference > 0.5, covered)
    shadowed = ((reference < 0.5) & covered).mean()
    print(f"\n[{view.name if view else 'scene'}] draws gbuffer {ours['gbuffer_draws']} vs {theirs['gbuffer_draws']}, "
          f"volume {ours['volume_draws']} vs {theirs['volume_draws']}; max |dp| {err[both & same_surface].max():.3g} m; "
          f"coverage differs {int(coverage_differs.sum())} px; visibility differs {int((differ & covered).sum())} px "
          f"(far from boundary {int((differ & covered & ~near).sum())}); shadowed {shadowed:.1%}")
    assert int((differ & covered & ~near).sum()) == 0
    for figures in raytrace.hard_shadow_figures(a, vis_a, scene.full_casters, light, ours["bias"]):
        assert figures["mismatches_far_from_boundary"] == 0 and figures["mismatch_fraction"] <= 0.005
    assert (differ & covered).sum() <= 0.002 * covered.sum()
    if view is None:
        assert 0.02 < shadowed < 0.9  # the balls and crates do cast


# --- Every shadow method, instanced vs expanded, on a generated scene of instances -------------------------------

#: The generated scene's views: everything in view; a corner, where the instances on the far side are culled
#: (outside the view, and their shadows fall away from it).
VIEWS = {"all": View("all", eye=(0.0, 7.5, 7.0), target=(0.0, 0.0, 0.3), fov=55.0),
         "aside": View("aside", eye=(0.5, 3.0, 0.5), target=(4.0, 0.0, 2.0), fov=40.0)}
METHOD_SIZE = (160, 90)
LAMP = (0.0, 4.0, 0.0)
SUN = (-0.35, -1.0, -0.25)  # the way the directional light travels: the shadows of the instances behind the
#                             aside view's camera fall away from it
AREA_METHODS = ("soft", "wedge", "pcss")


def _rotation(yaw_deg: float, pitch_deg: float = 0.0) -> np.ndarray:
    (a, b) = np.radians([yaw_deg, pitch_deg])
    yaw = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    pitch = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(b), -np.sin(b)], [0.0, np.sin(b), np.cos(b)]])
    return yaw @ pitch


def _placement(position, yaw_deg: float, pitch_deg: float, scale: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = scale * _rotation(yaw_deg, pitch_deg)
    m[:3, 3] = position
    return m


def instanced_scene(method: str, kind: str = "point"):
    """A lamp over a ring of 8 torus-knot instances (closed), 2 open sheets, 2 alpha-tested quads (MASK,
    a checker with a hole: cut out by map, pcss and izb; opaque for the volume methods) and one box that is no
    instance; lit by a point light (``kind`` "point"; a sphere light of 0.25 m for the soft methods) or a
    directional one ("directional"; a disc of 2 degrees for the soft methods) or a spot at the lamp aiming down
    ("spot"; of 0.25 m for the soft methods), its cone wider than the ground seen from it."""
    from runtime.scene import Light, Material, Scene
    from tests.support import sv_scenes as S
    from tests.test_alpha import checker, mask_material, quad_mesh
    import trimesh

    knot = S.torus_knot(radius=0.45, tube=0.1, segments=60, sides=8, center=(0.0, 0.0, 0.0))
    sheet = S.sheet(size=0.8, divisions=2, center=(0.0, 0.0, 0.0), tilt_deg=0.0)
    quad = dataclasses.replace(quad_mesh("cutout"), positions=quad_mesh().positions - np.float32([0.0, 1.0, 0.0]))
    knot_mesh, sheet_mesh = S.render_mesh_from_trimesh(knot, "knot"), S.render_mesh_from_trimesh(sheet, "sheet")
    quad_caster = S.caster_from_trimesh(trimesh.Trimesh(quad.positions, quad.indices, process=False), "quad")
    shared = [  # (object-space mesh, caster, instance matrices)
        (knot_mesh, S.caster_from_trimesh(knot, "knot"),
         [_placement((2.6 * np.cos(a), 0.55, 2.6 * np.sin(a)), 37.0 * i, 15.0 * (i % 3), 0.9 + 0.05 * i)
          for i, a in enumerate(np.radians(np.arange(8) * 45.0 + 10.0))]),
        (sheet_mesh, S.caster_from_trimesh(sheet, "sheet"),
         [_placement((-1.1, 1.6, -1.2), 20.0, 25.0, 1.0), _placement((1.3, 1.4, -1.0), -30.0, -20.0, 0.8)]),
        (quad, quad_caster,
         [_placement((-1.2, 2.0, 1.0), 10.0, 10.0, 0.55), _placement((1.1, 1.8, 1.1), -25.0, 0.0, 0.5)]),
    ]
    box = S.split_box((0.5, 0.5, 0.5), (0.0, 0.25, 1.6))
    scene = Scene(name="instances", meshes=[S.render_mesh_from_trimesh(S.ground(16.0, 0.0, 8), "ground"),
                                            S.render_mesh_from_trimesh(box, "box")],
                  materials={"grey": Material("grey"), "cutout": mask_material()}, textures={"checker": checker()},
                  casters=[S.caster_from_trimesh(box, "box")], views=list(VIEWS.values()))
    for mesh, caster, matrices in shared:
        S.add_instances(scene, mesh, caster, matrices)
    area = method in AREA_METHODS
    if kind == "spot":  # the cone holds the whole ground (75 degrees from 4 m: 14.9 m; its farthest corner 11.3 m)
        light = Light("key", type="spot", position=LAMP, direction=(0.0, -1.0, 0.0), inner_cone=60.0,
                      outer_cone=75.0, radius=0.25 if area else 0.0, shadow=method)
    elif kind == "directional":
        light = Light("key", type="directional", direction=SUN, angular_radius=2.0 if area else 0.0, shadow=method)
    elif area:
        light = Light("key", type="sphere", position=LAMP, radius=0.25, shadow=method)
    else:
        light = Light("key", type="point", position=LAMP, shadow=method)
    scene.lights = [light]
    return scene


def _shadow_frame(ctx, gpu, gbuffer, light, method: str, camera, instanced: bool, params: dict) -> dict:
    from runtime.gl.readback import read_texture
    from runtime.passes.shadows import SHADOW_PASSES

    shadow = SHADOW_PASSES[method](ctx, gpu, gbuffer.resources, light, instanced=instanced, **params)
    try:
        uploaded = [e.vbo is not None for g in gpu.mesh_instances + gpu.caster_instances for e in g.expanded]
        nbytes = gpu.buffer_bytes()
        shadow.run(camera)
        return {"visibility": read_texture(shadow.textures["visibility"])[..., 0].copy(),
                "mask": read_texture(shadow.textures["mask"]).astype(np.float32), "draws": shadow.draw_calls,
                "culled": shadow.culled, "uploaded": uploaded, "bytes": nbytes,
                "bias": float(getattr(shadow, "bias", 0.0) or 0.0)}
    finally:
        shadow.release()


def render_pair(ctx, scene, method: str, view: str, params: dict | None = None) -> dict:
    """One G-buffer (instanced) and the shadow of ``method`` (with ``params``) drawn from it twice: instanced (built first, so
    the expanded copies are not on the GPU yet) and expanded. Both read the same G-buffer, so whatever differs
    comes from the shadow pass's own placement of the casters."""
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass

    camera = Camera.from_view(scene.view(view), METHOD_SIZE)
    gpu = GpuScene(ctx, scene)
    gbuffer = None
    try:
        gbuffer = GBufferPass(ctx, gpu, METHOD_SIZE, instanced=True)
        gbuffer.run(camera)
        out = {"position": gbuffer.read("position"), "gbuffer_culled": gbuffer.culled}
        for instanced in (True, False):
            out["instanced" if instanced else "expanded"] = _shadow_frame(ctx, gpu, gbuffer, scene.lights[0], method,
                                                                          camera, instanced, params or {})
        return out
    finally:
        if gbuffer is not None:
            gbuffer.release()
        gpu.release()


#: |instanced - expanded| allowed in visibility and mask away from the reference's boundaries. 0: identical;
#: wedge sums per-fragment coverages of edges whose end points moved by float32 rounding (measured: 2.7e-4).
TOLERANCE = {"volume": 0.0, "soft": 0.0, "wedge": 1e-3, "izb": 0.0, "map": 0.0, "pcss": 0.0}
#: Pixels that may differ beyond TOLERANCE far from a boundary, as a fraction of the covered ones, and only on a
#: caster's own surface: wedge's coverage of a receiver lying on the caster next to its silhouette edge flips
#: with the edge's last float32 bit (measured: 1 of 13,356 px in the "all" view of the directional light; the same
#: pixel flips when the expanded copies are placed in float32 on the CPU instead of float64, so it is the method's
#: conditioning there, not the instanced draw). 0 for every other method.
SELF_SHADOW_SPECKLES = {"wedge": 0.0005}
CUT_OUT = ("izb", "map", "pcss")  # the methods that cut the alpha-tested casters out


def _references(scene, method: str, position: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """The Embree hard visibility of the light's centre (direction) and the reference's classes (H, W): 1 lit,
    0 in shadow, and for the area methods 0.5 where some of K = 16 points of the light (a sphere light: on its
    surface; a disc: on its rim, and the centre) are hidden and others not (the penumbra). The alpha-tested quads
    are cut out for the methods that cut them out (tests/support/raytrace.py ``alpha_tested_visibility``)."""
    from tests.test_alpha import checker, cut

    light = scene.lights[0]
    quads = [m for m in scene.meshes if m.material == "cutout"]
    if method in CUT_OUT:
        opaque = [c for c in scene.casters if not c.name.startswith("quad")]
        alpha = [(m.positions, m.uvs, m.indices, cut(checker())) for m in quads]
    else:
        opaque, alpha = scene.casters, []

    def hard(toward) -> np.ndarray:
        return raytrace.alpha_tested_visibility(position, opaque, alpha, toward, eps=eps)

    centre = hard(np.asarray(light.homogeneous(), np.float64))
    if method not in AREA_METHODS:
        return centre, centre
    k = np.arange(15) + 0.5
    z, phi = 1.0 - 2.0 * k / 15.0, np.pi * (1.0 + 5.0 ** 0.5) * k  # a Fibonacci sphere
    spread = np.c_[np.sqrt(1.0 - z * z) * np.cos(phi), z, np.sqrt(1.0 - z * z) * np.sin(phi)]
    if light.is_directional:
        d = -np.asarray(light.normalized().direction, np.float64)
        spread -= np.outer(spread @ d, d)  # onto the disc's plane, out to its rim
        spread /= np.linalg.norm(spread, axis=1, keepdims=True)
        points = [np.r_[d + np.tan(np.radians(light.angular_radius)) * s, 0.0] for s in spread]
    else:
        points = [np.r_[np.asarray(light.position) + light.radius * s, 1.0] for s in spread]
    lit = np.stack([centre] + [hard(p) for p in points])
    classes = np.where(lit.min(0) > 0.5, 1.0, np.where(lit.max(0) < 0.5, 0.0, 0.5))
    return centre, classes


@pytest.mark.parametrize("kind", ["point", "directional", "spot"])
@pytest.mark.parametrize("view", tuple(VIEWS))
@pytest.mark.parametrize("method", ("volume", "soft", "wedge", "izb", "map", "pcss"))
def test_every_method_draws_instances_as_the_expanded_copies(ctx, method, view, kind):
    """Instanced vs expanded shadow of each method from one G-buffer: the expanded copies never uploaded for the
    instanced pass, fewer draws, the same culled instances, visibility and mask equal (within TOLERANCE) except
    within 1 px of a boundary of the Embree reference; the hard methods against Embree directly."""
    _check_instanced_method(ctx, method, view, kind)


@pytest.mark.parametrize("kind", ["point", "directional", "spot"])
@pytest.mark.parametrize("view", tuple(VIEWS))
def test_izb_geometry_walk_draws_instances_as_the_expanded_copies(ctx, view, kind):
    """izb with its list walk in the geometry shader (``walk="geometry"``), instanced vs expanded: as above."""
    _check_instanced_method(ctx, "izb", view, kind, {"walk": "geometry"})


def _check_instanced_method(ctx, method: str, view: str, kind: str, params: dict | None = None) -> None:
    scene = instanced_scene(method, kind)
    out = render_pair(ctx, scene, method, view, params)
    ours, theirs = out["instanced"], out["expanded"]

    # The instanced pass never made the expanded copies' buffers; the expanded one uploaded what it draws.
    assert not any(ours["uploaded"]) and any(theirs["uploaded"]) and ours["bytes"] < theirs["bytes"]
    # The same instances culled one by one; fewer draws (one per group and rule among the drawn instances).
    assert ours["culled"] == theirs["culled"]
    assert (ours["culled"] == 0) if view == "all" else (ours["culled"] > 0)
    assert ours["draws"] < theirs["draws"]

    position = out["position"]
    covered = position[..., 3] > 0.5
    eps = ours["bias"] or 1e-3
    centre, classes = _references(scene, method, position, eps)
    near = raytrace.boundary(classes, covered) | raytrace.boundary(centre, covered)
    tolerance = TOLERANCE[method]
    differ = np.abs(ours["visibility"] - theirs["visibility"]) > tolerance
    differ |= (np.abs(ours["mask"] - theirs["mask"]) > tolerance).any(-1)
    print(f"\n[{method} {view} {kind} {params or ''}] draws {ours['draws']} vs {theirs['draws']}, culled {ours['culled']}; "
          f"bytes {ours['bytes']} vs {theirs['bytes']}; differ > {tolerance}: {int((differ & covered).sum())} px "
          f"(far from a boundary {int((differ & covered & ~near).sum())}); max |dv| "
          f"{float(np.abs(ours['visibility'] - theirs['visibility']).max()):.3g}; "
          f"shadowed {float(((centre < 0.5) & covered).mean()):.1%}")
    far = differ & covered & ~near
    on_caster = position[..., 1] > 1e-3  # the ground is the plane y = 0; every caster lies above it
    assert not (far & ~on_caster).any()
    assert far.sum() <= SELF_SHADOW_SPECKLES.get(method, 0.0) * covered.sum()
    assert (differ & covered).sum() <= 0.002 * covered.sum()
    assert ((centre < 0.5) & covered).sum() > 100  # something is shadowed in every view

    if method in ("volume", "izb", "map"):  # the hard methods: the instanced shadow against Embree itself
        figures = raytrace.compare_hard(ours["visibility"], centre, covered)
        print(f"    against Embree: {figures}")
        assert figures["mismatches_far_from_boundary"] == 0, figures
        assert figures["mismatch_fraction"] <= 0.005, figures


def test_a_frame_of_instanced_passes_never_holds_the_expanded_copies(ctx):
    """A whole frame (Renderer, SSR off) with one light per shadow method: no instance's expanded copy is ever
    uploaded, and GpuScene.buffer_bytes() is the non-instanced objects plus each shared geometry once with its
    rows; the same frame drawn expanded holds every copy."""
    from penumbra_core.render_settings import SSRSettings
    from runtime.renderer import Renderer

    base = instanced_scene("volume")
    lights = []
    for i, method in enumerate(("volume", "soft", "wedge", "izb", "map", "pcss")):
        light = instanced_scene(method).lights[0]
        lights.append(dataclasses.replace(light, name=f"light-{method}", position=(0.3 * i - 0.8, 4.0, 0.2 * i)))
    scene = dataclasses.replace(base, lights=lights)
    held = {}
    for instanced in (True, False):
        renderer = Renderer(ctx, scene, METHOD_SIZE, ssr=SSRSettings(enabled=False), bloom=0.0, instanced=instanced)
        try:
            renderer.render(renderer.camera())
            gpu = renderer.gpu_scene
            members = [e for g in gpu.mesh_instances + gpu.caster_instances for e in g.expanded]
            uploaded = [e.vbo is not None for e in members]
            single = [m for m in gpu.meshes + gpu.casters if not any(m is e for e in members)]
            shared = sum(g.nbytes for g in gpu.mesh_instances + gpu.caster_instances)
            held[instanced] = gpu.buffer_bytes()
            if instanced:
                assert not any(uploaded)
                assert held[instanced] == shared + sum(m.vbo.size + m.ibo.size for m in single)
            else:
                assert all(uploaded)
        finally:
            renderer.release()
    print(f"\nbuffer bytes: instanced {held[True]}, expanded {held[False]}")
    assert held[True] < held[False]


# --- SSR's back layer, instanced vs expanded ------------------------------------------------------------------------

def _back_layers(ctx, scene, camera, size) -> dict:
    """SSR's second depth layer (runtime/passes/ssr/back_depth.py) of ``scene`` drawn instanced (built first, so
    the expanded copies are not on the GPU yet) and expanded, both from one instanced G-buffer: per path the
    (H, W) float32 depths, the draws and whether each instance's expanded copy was uploaded."""
    from runtime.gl.readback import read_texture
    from runtime.gpu_scene import GpuScene
    from runtime.passes.ssr.back_depth import BackDepthLayer

    gpu = GpuScene(ctx, scene)
    gbuffer, layers, out = None, [], {}
    try:
        gbuffer = GBufferPass(ctx, gpu, size, instanced=True)
        gbuffer.run(camera)
        for instanced in (True, False):
            layer = BackDepthLayer(ctx, gpu, size, instanced=instanced)
            layers.append(layer)
            uploaded = [e.vbo is not None for g in gpu.mesh_instances for e in g.expanded]
            layer.run(gbuffer.resources["position"], camera)
            out["instanced" if instanced else "expanded"] = {
                "depth": read_texture(layer.texture)[..., 0].copy(), "draws": layer.draw_calls, "uploaded": uploaded}
        return out
    finally:
        for layer in layers:
            layer.release()
        if gbuffer is not None:
            gbuffer.release()
        gpu.release()


def _check_back_layers(scene, out: dict, label: str) -> tuple[np.ndarray, np.ndarray]:
    ours, theirs = out["instanced"], out["expanded"]
    a, b = ours["depth"], theirs["depth"]
    print(f"\n[back layer {label}] draws {ours['draws']} vs {theirs['draws']}; {int((b > 0).sum())} px with a surface "
          f"behind; differ {int((a != b).sum())} px, max |d| {float(np.abs(a - b).max()):.3g} m")
    assert not any(ours["uploaded"]) and all(theirs["uploaded"])  # the instanced layer never made the copies
    members = sum(len(g.members) for g in scene.mesh_instances)
    assert ours["draws"] == len(scene.meshes) - members + len(scene.mesh_instances) < theirs["draws"] \
        == len(scene.meshes)
    return a, b


@pytest.mark.parametrize("view", [None, ASIDE], ids=["scene-view", "aside"])
def test_back_depth_layer_draws_instances_as_the_expanded_copies(ctx, packs, view):  # noqa: F811
    """The instanced pack's back layer, instanced vs expanded: fewer draws, no expanded copy uploaded, and the same
    depths up to float32 placement (the instanced vertex stage multiplies by the rotated instance matrix in float32,
    the copies were placed in float64 and rounded once, as for the G-buffer above: bit-identical depths are not to
    be had for rotated instances; the next test has them for matrices that float32 applies exactly)."""
    shared, _ = packs
    with open_pack(shared.pack) as pack:
        scene = load_scene(pack)
    a, b = _check_back_layers(scene, _back_layers(ctx, scene, Camera.from_view(view or scene.views[0], SIZE), SIZE),
                              view.name if view else "scene")
    both, either = (a > 0) & (b > 0), (a > 0) | (b > 0)
    assert (b > 0).mean() > 0.02  # the balls and crates have backs in view (measured 3.6 % of the scene view)
    assert (either & ~both).sum() <= 0.002 * either.sum()  # a back's coverage moved by float32 rounding
    assert np.abs(a - b)[both].max() <= 1e-5 * max(float(b.max()), 1.0)


def test_back_depth_layer_of_exactly_placed_instances_is_bit_for_bit(ctx):
    """Instances whose matrices float32 applies exactly (quarter-turn rotations, scales 1 and 0.5, translations in
    quarter metres: each world coordinate is one product by a power of two plus a translation, rounded once in
    either path): the instanced back layer is bit for bit the expanded one."""
    from runtime.scene import Light, Material, Scene
    from tests.support import sv_scenes as S

    knot = S.torus_knot(radius=0.45, tube=0.12, segments=60, sides=8, center=(0.0, 0.0, 0.0))
    box = S.split_box((0.6, 0.6, 0.6), (0.0, 0.0, 0.0))
    quarter = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # yaw 90 degrees, exact

    def place(position, turns: int, scale: float) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3] = scale * np.linalg.matrix_power(quarter, turns)
        m[:3, 3] = position
        return m

    scene = Scene(name="exact", meshes=[S.render_mesh_from_trimesh(S.ground(12.0, 0.0, 4), "ground")],
                  materials={"grey": Material("grey")}, textures={},
                  views=[View("v", eye=(0.0, 4.5, 5.5), target=(0.0, 0.5, 0.0), fov=50.0)],
                  lights=[Light("key", type="point", position=(0.0, 4.0, 0.0), shadow="none")])
    for mesh, matrices in ((knot, [place((-1.5, 0.75, -0.5), 0, 1.0), place((1.25, 0.5, 0.25), 1, 0.5),
                                   place((0.0, 0.75, -1.75), 3, 1.0)]),
                           (box, [place((-0.5, 0.5, 1.25), 2, 1.0), place((1.75, 0.25, -1.5), 1, 0.5)])):
        name = "knot" if mesh is knot else "box"
        S.add_instances(scene, S.render_mesh_from_trimesh(mesh, name), S.caster_from_trimesh(mesh, name), matrices)
    a, b = _check_back_layers(scene, _back_layers(ctx, scene, Camera.from_view(scene.views[0], SIZE), SIZE), "exact")
    assert (b > 0).mean() > 0.02
    assert np.array_equal(a, b)
