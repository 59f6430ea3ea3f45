"""Generated scenes for the GL pass tests: a ground receiver plus casters, from trimesh meshes."""

from __future__ import annotations

import numpy as np
import trimesh

from runtime.scene import Caster, Light, Material, RenderMesh, Scene, View

try:  # the bake's adjacency builder, when present
    from bake.adjacency import build_adjacency as _bake_build_adjacency
except ImportError:  # pragma: no cover - fallback below
    _bake_build_adjacency = None


def build_adjacency_fallback(faces: np.ndarray) -> np.ndarray:
    """(T, 6) uint32 GL_TRIANGLES_ADJACENCY by pairing half-edges a->b with b->a (first match)."""
    faces = np.asarray(faces, np.int64)
    t = len(faces)
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    opp = faces[:, [2, 0, 1]].reshape(-1)
    v = int(faces.max()) + 1 if t else 1
    key, rev = a * v + b, b * v + a
    order = np.argsort(key, kind="stable")
    sk = key[order]
    pos = np.clip(np.searchsorted(sk, rev), 0, len(sk) - 1)
    found = sk[pos] == rev
    adj = np.where(found, opp[order[pos]], opp).reshape(t, 3)
    out = np.empty((t, 6), np.uint32)
    out[:, 0::2] = faces
    out[:, 1::2] = adj
    return out


def build_adjacency(faces):
    return (_bake_build_adjacency or build_adjacency_fallback)(faces)


def caster_from_trimesh(mesh: trimesh.Trimesh, name: str) -> Caster:
    """Weld by exact float32 position, drop degenerate faces, build adjacency."""
    pos = np.asarray(mesh.vertices, np.float32)
    uniq, inverse = np.unique(pos, axis=0, return_inverse=True)
    faces = inverse.reshape(-1)[np.asarray(mesh.faces)]
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])
    faces = faces[keep]
    adj = build_adjacency(faces)
    open_edges = int((adj[:, 1::2] == adj[:, 0::2][:, [2, 0, 1]]).sum())
    return Caster(name, uniq.astype(np.float32), adj, uniq.mean(0).astype(np.float32), open_edges)


def render_mesh_from_trimesh(mesh: trimesh.Trimesh, name: str, material: str = "grey") -> RenderMesh:
    pos = np.asarray(mesh.vertices, np.float32)
    normals = np.asarray(mesh.vertex_normals, np.float32)
    n = len(pos)
    tangents = np.tile(np.array([1, 0, 0, 1], np.float32), (n, 1))
    return RenderMesh(name, pos, normals, tangents, np.zeros((n, 2), np.float32),
                      np.asarray(mesh.faces, np.uint32), material)


def ground(size: float = 12.0, y: float = 0.0, divisions: int = 8) -> trimesh.Trimesh:
    """A square grid in the plane y, normal +Y, counter-clockwise seen from above."""
    xs = np.linspace(-size / 2, size / 2, divisions + 1)
    gx, gz = np.meshgrid(xs, xs)
    verts = np.c_[gx.ravel(), np.full(gx.size, y), gz.ravel()]
    faces = []
    n = divisions + 1
    for i in range(divisions):
        for j in range(divisions):
            a, b, c, d = i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1
            faces += [[a, c, b], [b, c, d]]
    return trimesh.Trimesh(verts, np.array(faces), process=False)


def split_box(extents=(1.0, 1.0, 1.0), center=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    """A box with 24 vertices (4 per face, as with UV seams), 12 triangles."""
    box = trimesh.creation.box(extents=extents)
    box.apply_translation(center)
    verts, faces = [], []
    normals = box.face_normals
    used = np.zeros(len(box.faces), bool)
    for f in range(len(box.faces)):
        if used[f]:
            continue
        # the other triangle of the same side
        g = next(k for k in range(len(box.faces)) if k != f and not used[k] and np.allclose(normals[k], normals[f]))
        used[f] = used[g] = True
        corners = np.unique(np.r_[box.faces[f], box.faces[g]])
        base = len(verts)
        verts.extend(box.vertices[corners])
        remap = {int(c): base + i for i, c in enumerate(corners)}
        faces.append([remap[int(i)] for i in box.faces[f]])
        faces.append([remap[int(i)] for i in box.faces[g]])
    return trimesh.Trimesh(np.array(verts), np.array(faces), process=False)


def sheet(size=1.5, divisions=4, center=(0.0, 1.5, 0.0), tilt_deg=20.0) -> trimesh.Trimesh:
    """An open square grid sheet (single-sided), tilted about X."""
    m = ground(size, 0.0, divisions)
    m.apply_transform(trimesh.transformations.rotation_matrix(np.radians(tilt_deg), [1, 0, 0]))
    m.apply_translation(center)
    return m


def hemisphere(radius=0.8, center=(0.0, 1.2, 0.0)) -> trimesh.Trimesh:
    """An icosphere's upper half (y >= 0 faces), open at its base."""
    s = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    keep = s.vertices[s.faces].mean(axis=1)[:, 1] > 0.0
    m = trimesh.Trimesh(s.vertices, s.faces[keep], process=False)
    m.remove_unreferenced_vertices()
    m.apply_translation(center)
    return m


def random_hull(seed: int, center, scale=0.8) -> trimesh.Trimesh:
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(24, 3)) * scale * np.array([1.0, 0.7, 1.0])
    hull = trimesh.convex.convex_hull(pts)
    hull.apply_translation(center)
    return hull


def l_shape(center=(0.0, 0.0, 0.0), depth=0.5) -> trimesh.Trimesh:
    """A concave L-shaped prism (x right, y up), extruded along z and centred on ``center``."""
    poly = np.array([[-0.8, -0.2], [0.8, -0.2], [0.8, 0.2], [-0.4, 0.2], [-0.4, 1.4], [-0.8, 1.4]])
    tris = np.array([[3, 4, 5], [3, 5, 0], [3, 0, 1], [3, 1, 2]])  # fan from the inner corner
    m = trimesh.creation.extrude_triangulation(poly, tris, depth)
    m.apply_translation(np.asarray(center) - (0.0, 0.0, depth / 2))
    _outward(m)
    return m


def torus_knot(p=2, q=3, radius=0.9, tube=0.18, segments=160, sides=10, center=(0.0, 1.5, 0.0)) -> trimesh.Trimesh:
    """A closed tube around the (p, q) torus knot curve."""
    t = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    r = radius * (0.6 + 0.4 * np.cos(q * t))
    c = np.c_[r * np.cos(p * t), 0.4 * radius * np.sin(q * t), r * np.sin(p * t)]
    tangent = np.roll(c, -1, 0) - np.roll(c, 1, 0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.cross(tangent, [0.0, 1.0, 0.0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    binormal = np.cross(tangent, normal)
    a = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    verts = (c[:, None, :] + tube * (np.cos(a)[None, :, None] * normal[:, None, :]
                                     + np.sin(a)[None, :, None] * binormal[:, None, :])).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(segments), np.arange(sides), indexing="ij")
    i1, j1 = (i + 1) % segments, (j + 1) % sides
    v00, v10, v01, v11 = i * sides + j, i1 * sides + j, i * sides + j1, i1 * sides + j1
    faces = np.r_[np.c_[v00.ravel(), v10.ravel(), v11.ravel()], np.c_[v00.ravel(), v11.ravel(), v01.ravel()]]
    m = trimesh.Trimesh(verts, faces, process=False)
    _outward(m)
    m.apply_translation(center)
    return m


def _outward(m: trimesh.Trimesh) -> None:
    if m.volume < 0:
        m.faces = m.faces[:, ::-1].copy()


def build_scene(casters: dict[str, trimesh.Trimesh], light, eye, target, fov=50.0, near=0.05,
                ground_mesh: trimesh.Trimesh | None = None, open_override: dict | None = None) -> Scene:
    """Scene with a ground receiver (render only) and casters (render + caster)."""
    g = ground_mesh if ground_mesh is not None else ground()
    meshes = [render_mesh_from_trimesh(g, "ground")]
    caster_list = []
    for name, mesh in casters.items():
        meshes.append(render_mesh_from_trimesh(mesh, name))
        c = caster_from_trimesh(mesh, name)
        if open_override and name in open_override:
            c = Caster(c.name, c.positions, c.adjacency, c.center, open_override[name])
        caster_list.append(c)
    return Scene(
        name="generated",
        meshes=meshes,
        materials={"grey": Material("grey")},
        casters=caster_list,
        full_casters=caster_list,
        lights=[Light("key", position=tuple(float(x) for x in light))],
        views=[View("main", tuple(map(float, eye)), tuple(map(float, target)), fov=fov, near=near)],
    )


def add_instances(scene: Scene, mesh: RenderMesh, caster: Caster, matrices) -> None:
    """Add instances of the object-space ``mesh`` and ``caster`` to ``scene``, one per (4, 4) float64 matrix of
    ``matrices`` (det > 0), as a pack's instances load (runtime/scene.py): each placed copy (``place_mesh`` /
    ``place_caster``, named ``<mesh name>-<i>``) appended to ``meshes`` and ``casters`` (the same list as
    ``full_casters``), and one InstanceGroup each to ``mesh_instances`` and ``caster_instances`` (=
    ``full_caster_instances``)."""
    import dataclasses

    from runtime.scene import InstanceGroup, place_caster, place_mesh

    matrices = np.stack([np.asarray(m, np.float64) for m in matrices])
    first_mesh, first_caster = len(scene.meshes), len(scene.casters)
    for i, m in enumerate(matrices):
        name = f"{mesh.name}-{i}"
        scene.meshes.append(dataclasses.replace(place_mesh(mesh, m), name=name))
        scene.casters.append(dataclasses.replace(place_caster(caster, m), name=name))
    scene.full_casters = scene.casters
    count = len(matrices)
    scene.mesh_instances.append(InstanceGroup(mesh, matrices, tuple(range(first_mesh, first_mesh + count))))
    scene.caster_instances.append(InstanceGroup(caster, matrices, tuple(range(first_caster, first_caster + count))))
    scene.full_caster_instances = scene.caster_instances


def render_hard(ctx, scene: Scene, size=(256, 144), light_index: int = 0, view_index: int = 0) -> dict:
    """Run G-buffer + shadow volume passes once; return numpy copies and the pass settings.

    Keys: position (H, W, 4) float32, visibility (H, W) float32, mask (H, W, 2)
    float32, stencil (H, W) uint8, bias (metres), falloff, camera.
    """
    from runtime.camera import Camera
    from runtime.gl.readback import read_texture
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows.volume import ShadowVolumePass

    camera = Camera.from_view(scene.views[view_index], size)
    gpu = GpuScene(ctx, scene)
    gbuffer = shadow = None
    try:
        gbuffer = GBufferPass(ctx, gpu, size)
        shadow = ShadowVolumePass(ctx, gpu, gbuffer.resources, scene.lights[light_index])
        gbuffer.run(camera)
        shadow.run(camera)
        return dict(
            position=gbuffer.read("position"),
            normal=gbuffer.read("normal").astype(np.float32),
            visibility=read_texture(shadow.textures["visibility"])[..., 0],
            mask=read_texture(shadow.textures["mask"]).astype(np.float32),
            stencil=shadow.read_stencil(),
            bias=shadow.bias,
            falloff=shadow.falloff,
            camera=camera,
        )
    finally:
        for p in (shadow, gbuffer, gpu):
            if p is not None:
                p.release()


def soft_scene(casters: dict[str, trimesh.Trimesh], light, radius: float, eye, target, fov=50.0, near=0.05,
               ground_mesh: trimesh.Trimesh | None = None, name: str = "lamp", shadow: str = "soft") -> Scene:
    """:func:`build_scene` lit by one sphere light ``name`` of ``radius`` metres at ``light`` (method ``shadow``)."""
    scene = build_scene(casters, light, eye, target, fov=fov, near=near, ground_mesh=ground_mesh)
    scene.lights = [Light(name, type="sphere", position=tuple(float(x) for x in light), radius=float(radius),
                          shadow=shadow)]
    return scene


#: Generated soft-shadow scenes (tests/test_soft_shadow.py, scripts/soft_sweep.py): name -> builder of a Scene
#: lit by one sphere light "lamp" (flat-shaded boxes: split_box, so the shading normal is the face's).
SOFT_SCENES = {
    # a box floating over the ground: straight edges, one convex caster
    "box_over_plane": lambda: soft_scene({"box": split_box((1.0, 0.2, 1.0), (0.0, 1.0, 0.0))},
                                         (1.2, 3.0, 0.6), 0.25, (1.4, 2.4, 2.6), (-0.5, 0.0, -0.3)),
    # two boxes at different heights whose shadows overlap (and the high one shades the low one)
    "two_overlapping": lambda: soft_scene({"high": split_box((0.8, 0.2, 0.8), (-0.2, 1.6, 0.1)),
                                           "low": split_box((0.7, 0.2, 0.7), (0.3, 0.6, -0.2))},
                                          (1.0, 3.4, 0.6), 0.3, (1.4, 2.4, 2.6), (-0.3, 0.0, -0.3)),
    # a thin pole standing on the ground: its penumbrae overlap, no umbra far from its foot
    "thin_pole": lambda: soft_scene({"pole": split_box((0.08, 1.6, 0.08), (0.0, 0.8, 0.0))},
                                    (1.2, 2.8, 0.6), 0.25, (0.6, 2.6, 2.8), (-0.9, 0.0, -0.4)),
    # a caster far above the receiver (closer to the light than to the ground): wide penumbra
    "far_above": lambda: soft_scene({"box": split_box((0.8, 0.2, 0.8), (0.0, 2.2, 0.0))},
                                    (0.8, 4.0, 0.3), 0.25, (1.2, 2.4, 2.8), (-0.4, 0.0, -0.2)),
    # the box of box_over_plane under a light almost three times as large
    "large_light": lambda: soft_scene({"box": split_box((1.0, 0.2, 1.0), (0.0, 1.0, 0.0))},
                                      (1.2, 3.2, 0.6), 0.7, (1.4, 2.4, 2.6), (-0.5, 0.0, -0.3)),
    # a detailed mesh with many silhouette edges (a closed torus-knot tube, 3200 triangles) over the ground
    "knot": lambda: soft_scene({"knot": torus_knot(center=(0.0, 1.3, 0.0))},
                               (0.9, 3.4, 0.5), 0.3, (1.6, 2.6, 3.0), (-0.3, 0.0, -0.3)),
    # a large light (r = 0.5 m) close to the caster: 0.3 m from the sphere's surface to the box's top
    "large_light_close": lambda: soft_scene({"box": split_box((0.8, 0.2, 0.8), (0.0, 1.0, 0.0))},
                                            (0.3, 1.9, 0.2), 0.5, (1.4, 2.4, 2.6), (-0.3, 0.0, -0.3)),
    # a receiver far below the caster (4 m under it, the caster 1.6 m under the light): a wide penumbra
    "far_below": lambda: soft_scene({"box": split_box((1.0, 0.2, 1.0), (0.0, 1.0, 0.0))},
                                    (0.6, 2.6, 0.3), 0.2, (3.0, 2.0, 6.5), (-0.8, -4.0, -1.0),
                                    ground_mesh=ground(24.0, -4.0, 8)),
}


def render_shadows(ctx, scene: Scene, methods: dict[str, str], view: str | None = None, size=(240, 135),
                   params: dict[str, dict] | None = None) -> dict:
    """G-buffer plus one shadow pass per light of ``methods`` (light -> method), no lighting or later passes
    (the shadow measurements need nothing else). ``params``: method -> constructor keywords
    (``runtime.passes.shadows.SHADOW_PASSES``), or attributes set after construction for ``soft``.

    Returns numpy copies: position, normal, ``visibility:<light>``, ``mask:<light>``, bias (the volumes'),
    notes (the passes'), and ``passes``: light -> the live pass, released with everything else by the
    ``release`` callable in the dict (call it when done).
    """
    from runtime.camera import Camera
    from runtime.gl.readback import read_texture
    from runtime.gpu_scene import GpuScene
    from runtime.passes.gbuffer import GBufferPass
    from runtime.passes.shadows import SHADOW_PASSES
    from runtime.passes.shadows.volume import default_bias

    params = params or {}
    chosen = scene.view(view) if view is not None else scene.views[0]
    camera = Camera.from_view(chosen, size)
    gpu = GpuScene(ctx, scene)
    made = []
    try:
        gbuffer = GBufferPass(ctx, gpu, size)
        made.append(gbuffer)
        gbuffer.run(camera)
        out = {"position": gbuffer.read("position"), "normal": gbuffer.read("normal").astype(np.float32),
               "bias": default_bias(gpu), "notes": [], "passes": {}, "camera": camera}
        for light in scene.lights:
            method = methods.get(light.name, light.shadow)
            cls = SHADOW_PASSES[method]
            options = dict(params.get(method, {}))
            attributes = options if method == "soft" else {}
            shadow = cls(ctx, gpu, gbuffer.resources, light, **({} if method == "soft" else options))
            made.append(shadow)
            for key, value in attributes.items():
                setattr(shadow, key, value)
            shadow.run(camera)
            out[f"visibility:{light.name}"] = read_texture(shadow.textures["visibility"])[..., 0]
            out[f"mask:{light.name}"] = read_texture(shadow.textures["mask"]).astype(np.float32)
            out["notes"] += list(getattr(shadow, "notes", []))
            out["passes"][light.name] = shadow
    except BaseException:
        for p in reversed(made):
            p.release()
        gpu.release()
        raise

    def release():
        for p in reversed(made):
            p.release()
        gpu.release()

    out["release"] = release
    return out
