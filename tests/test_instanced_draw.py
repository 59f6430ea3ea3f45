"""Instanced draws (G-buffer and ``volume`` shadows) against the expanded world-space copies of the same instances.

The instanced path places vertices in the vertex shader (float32 matrix × position), the expanded one on the
CPU (float64, rounded once to float32), so world positions differ by float32 rounding (a few ulp) and are
compared within a measured epsilon; shadow visibility may then differ only at shadow boundaries, checked
against Embree ray casts as tests/test_shadow_volume.py does.
"""

from __future__ import annotations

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
