"""Generated in-memory scenes for the screen-space reflection tests (runtime.scene.Scene, as sv_scenes).

Every scene stands on a large flat floor (40 m square, y = 0, four vertices
with the exact normal +Y, so the G-buffer normal is (0, 1, 0) to the bit)
under a smooth analytic sky (:func:`sky_radiance`, a full Environment with a
brute-force prefiltered chain, so missed rays see radiance and the cube
fallback is right). Objects are boxes with per-face normals (24 vertices,
flat faces) and smooth spheres of distinct colours (dielectric, roughness
0.5); the floor is a metal whose roughness is the scene's (the G-buffer
stores the material's roughness in 8 bits: 0.02 → 5/255). One point light
``key`` behind and above the cameras (its mirror highlight stays out of
view), shadow method ``none`` by default (every object is also a caster, so
``shadows={"key": "volume"}`` works).

:data:`SSR_SCENES` maps a name to a builder; each scene has named views
(:data:`SSR_VIEWS` lists them). :func:`render_aovs` renders one view and
returns the AOVs the reference reads.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import trimesh

from runtime.scene import Environment, Light, Material, RenderMesh, Scene, View
from tests.support.geometry import box_faces
from tests.support.sv_scenes import caster_from_trimesh

try:  # the cube conventions (runtime/ibl.py, moving to the shared package)
    from penumbra_core.ibl import face_directions, roughness_for_mip
except ImportError:  # pragma: no cover - before the move
    from runtime.ibl import face_directions, roughness_for_mip

SH_Y00 = 0.28209479177387814

SIZE = (256, 144)
MIRROR_ROUGHNESS = 0.02
GLOSSY_ROUGHNESS = (0.1, 0.25, 0.4, 0.5)

#: distinct linear base colours of the objects
COLORS = {
    "red": (0.8, 0.1, 0.08), "green": (0.1, 0.7, 0.15), "blue": (0.1, 0.2, 0.85),
    "yellow": (0.85, 0.75, 0.1), "cyan": (0.1, 0.7, 0.75), "magenta": (0.75, 0.1, 0.6),
    "white": (0.85, 0.85, 0.85), "orange": (0.9, 0.4, 0.05),
}


# ----------------------------------------------------------------------------- meshes

def _render_mesh(name, positions, normals, faces, material) -> RenderMesh:
    pos = np.asarray(positions, np.float32)
    n = len(pos)
    tangents = np.tile(np.array([1, 0, 0, 1], np.float32), (n, 1))
    return RenderMesh(name, pos, np.asarray(normals, np.float32), tangents, np.zeros((n, 2), np.float32),
                      np.asarray(faces, np.uint32).reshape(-1, 3), material)


def floor_mesh(name: str = "floor", size: float = 40.0, y: float = 0.0, material: str = "floor") -> RenderMesh:
    """A square of side ``size`` metres in the plane y, two triangles, normal exactly +Y (CCW from above)."""
    h = size / 2.0
    pos = [(-h, y, -h), (h, y, -h), (h, y, h), (-h, y, h)]
    return _render_mesh(name, pos, np.tile([0.0, 1.0, 0.0], (4, 1)), [(0, 2, 1), (0, 3, 2)], material)


def box_mesh(name: str, extents, center, material: str, yaw_deg: float = 0.0) -> RenderMesh:
    """A box (extents (3,) metres, rotated ``yaw_deg`` about +Y, centred on ``center``), 24 vertices, face normals."""
    ext = np.asarray(extents, np.float64) / 2.0
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    corners, normals, _, faces = box_faces()
    pos = [rot @ (corner * ext) + np.asarray(center, np.float64) for corner in corners]
    return _render_mesh(name, pos, [rot @ n for n in normals], faces, material)


def sphere_mesh(name: str, center, radius: float, material: str, subdivisions: int = 3) -> RenderMesh:
    """An icosphere of ``radius`` metres with exact (smooth) sphere normals at its vertices."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    pos = np.asarray(sphere.vertices, np.float64)
    normals = pos / np.linalg.norm(pos, axis=1, keepdims=True)
    return _render_mesh(name, pos + np.asarray(center, np.float64), normals, sphere.faces, material)


def d_ggx(n_dot_h, alpha):
    """GGX normal distribution D(h), α = perceptual roughness²."""
    a2 = alpha * alpha
    return a2 / (np.pi * (n_dot_h * n_dot_h * (a2 - 1.0) + 1.0) ** 2)


def _trimesh(mesh: RenderMesh) -> trimesh.Trimesh:
    return trimesh.Trimesh(np.asarray(mesh.positions, np.float64), np.asarray(mesh.indices, np.int64),
                           process=False)


# ----------------------------------------------------------------------------- environment

def sky_radiance(d: np.ndarray) -> np.ndarray:
    """(..., 3) float64 linear radiance of a smooth sky along unit directions (..., 3).

    Pale horizon to blue zenith, a dark ground below the horizon, and a gentle
    azimuthal tint (warmer toward +X, cooler toward −Z) so that different
    directions have different colours; no sun, nothing brighter than ~1.2.
    """
    d = np.asarray(d, np.float64)
    y = d[..., 1:2]
    zenith, horizon, ground = np.array([0.2, 0.4, 0.95]), np.array([0.95, 0.9, 0.8]), np.array([0.15, 0.12, 0.1])
    up = np.clip(y, 0.0, 1.0) ** 0.6
    sky = horizon * (1.0 - up) + zenith * up
    below = np.clip(-y * 3.0, 0.0, 1.0)
    base = sky * (1.0 - below) + ground * below
    tint = 1.0 + 0.25 * d[..., 0:1] * np.array([1.0, 0.2, -0.6]) + 0.15 * d[..., 2:3] * np.array([0.4, 0.3, 1.0])
    return base * tint


@lru_cache(maxsize=4)
def sky_environment(size: int = 32, levels: int = 6, intensity: float = 1.0) -> Environment:
    """:func:`sky_radiance` as an Environment (runtime/ibl.py layout), cached.

    skybox and specular mip 0: the radiance at the texel centres of a
    ``size``² cube; mip m ≥ 1 (roughness m/(levels−1)): the brute-force GGX
    prefilter ∫ L D(h) n·l dω / ∫ D(h) n·l dω over the mip-0 texels (n = v =
    r, α = max(roughness², 1e-4)); irradiance E/π by brute force; the BRDF
    LUT of tests/support/pbr_env.py.
    """
    src_dirs = face_directions(size).reshape(-1, 3)
    src = sky_radiance(src_dirs)
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    t, s = np.meshgrid(c, c, indexing="ij")
    omega = np.tile(((2.0 / size) ** 2 / (1.0 + s * s + t * t) ** 1.5).reshape(-1), 6)
    mips = [src.reshape(6, size, size, 3)]
    for m in range(1, levels):
        n = max(size >> m, 1)
        alpha = max(float(roughness_for_mip(m, levels)) ** 2, 1e-4)
        out_dirs = face_directions(n).reshape(-1, 3)
        n_dot_l = out_dirs @ src_dirs.T
        n_dot_h = np.sqrt(np.clip((1.0 + n_dot_l) / 2.0, 0.0, 1.0))
        w = np.where(n_dot_l > 0, d_ggx(n_dot_h, alpha) * n_dot_l, 0.0) * omega
        mips.append(((w @ src) / w.sum(axis=1, keepdims=True)).reshape(6, n, n, 3))
    irr_size = 8
    irr_dirs = face_directions(irr_size).reshape(-1, 3)
    irr = (np.clip(irr_dirs @ src_dirs.T, 0.0, None) * omega) @ src / np.pi
    sh = np.zeros((9, 3), np.float32)
    sh[0] = (SH_Y00 * omega) @ src
    from tests.support.pbr_env import brdf_lut

    def rgba(a):
        return np.concatenate([a, np.ones(a.shape[:-1] + (1,))], axis=-1).astype(np.float16)

    return Environment(skybox=rgba(mips[0]), irradiance_sh=sh, irradiance=rgba(irr.reshape(6, irr_size, irr_size, 3)),
                       specular=tuple(rgba(m) for m in mips), brdf_lut=brdf_lut(), intensity=float(intensity))


# ----------------------------------------------------------------------------- scenes

def ssr_scene(name: str, objects: list[RenderMesh], views: list[View], *, floor_roughness: float,
              floor_color=(0.95, 0.95, 0.95), floor_metallic: float = 1.0, environment: Environment | None = None,
              light=(1.5, 4.0, 7.0), materials: dict[str, Material] | None = None) -> Scene:
    """A Scene: :func:`floor_mesh` ("floor", material "floor") + ``objects`` (each also a caster).

    Object materials: every name of :data:`COLORS` as a dielectric of roughness
    0.5, plus ``materials``. ``light``: the point light's position (None: no light).
    """
    mats = {key: Material(key, base_color=rgb, metallic=0.0, roughness=0.5) for key, rgb in COLORS.items()}
    mats["floor"] = Material("floor", base_color=tuple(floor_color), metallic=float(floor_metallic),
                             roughness=float(floor_roughness))
    mats.update(materials or {})
    meshes = [floor_mesh()] + list(objects)
    casters = [caster_from_trimesh(_trimesh(m), m.name) for m in objects]
    lights = [] if light is None else [Light("key", position=tuple(float(x) for x in light), intensity=30.0,
                                             shadow="none")]
    return Scene(name=name, meshes=meshes, materials=mats, casters=casters, full_casters=casters, lights=lights,
                 views=list(views), environment=sky_environment() if environment is None else environment)


def _objects_on_floor() -> list[RenderMesh]:
    return [
        box_mesh("red_box", (0.6, 0.6, 0.6), (-1.2, 0.3, -0.3), "red", yaw_deg=25.0),
        box_mesh("green_box", (0.4, 1.2, 0.4), (0.9, 0.6, -0.8), "green"),
        box_mesh("blue_floating", (0.7, 0.15, 0.7), (0.1, 1.0, -1.4), "blue", yaw_deg=-15.0),
        sphere_mesh("yellow_ball", (0.1, 0.35, 0.5), 0.35, "yellow"),
        sphere_mesh("cyan_ball", (1.6, 0.25, 0.6), 0.25, "cyan"),
    ]


def _panel_wall(z: float = -3.5, height: float = 3.0, width: float = 10.0, panels: int = 5) -> list[RenderMesh]:
    """A back wall of ``panels`` coloured boxes side by side (0.2 m thick, front face at ``z``)."""
    names = ("white", "orange", "magenta", "cyan", "yellow", "green", "red", "blue")
    step = width / panels
    return [box_mesh(f"wall_{k}", (step, height, 0.2), (-width / 2 + (k + 0.5) * step, height / 2, z - 0.1),
                     names[k % len(names)]) for k in range(panels)]


MIRROR_VIEWS = [
    View("main", (0.0, 1.3, 3.0), (0.0, 0.35, -0.5), fov=50.0),
    View("grazing", (0.3, 0.2, 3.5), (0.0, 0.25, 0.0), fov=50.0),
    View("high", (0.6, 3.6, 3.2), (0.0, 0.0, -0.3), fov=50.0),
]


def mirror_floor(floor_roughness: float = MIRROR_ROUGHNESS) -> Scene:
    """A mirror floor with three boxes (one floating: its underside is seen only in the mirror) and two balls.

    Views: ``main`` (1.5 m up, looking down the floor), ``grazing`` (20 cm
    above the floor, the reflection rays almost parallel to it), ``high``
    (looking steeply down).
    """
    return ssr_scene("mirror_floor", _objects_on_floor(), MIRROR_VIEWS, floor_roughness=floor_roughness)


def thin_slab(thickness: float = 0.02) -> Scene:
    """A slab ``thickness`` m thick (1.0 × 0.8 m, floating 0.35–1.15 m) 1 m in front of a wall, on the mirror floor.

    Mirror rays that pass behind the slab in screen space (within a depth-buffer
    thickness larger than 2 cm) must not report it: they hit the wall.
    Views: ``main`` (facing the slab), ``oblique`` (45° to its side).
    """
    objects = [box_mesh("slab", (1.0, 0.8, thickness), (0.0, 0.75, -0.5), "red"),
               box_mesh("wall", (6.0, 3.0, 0.2), (0.0, 1.5, -1.6), "white")]
    views = [View("main", (0.0, 1.1, 3.0), (0.0, 0.5, -0.5), fov=50.0),
             View("oblique", (2.4, 1.1, 2.0), (0.0, 0.5, -0.6), fov=50.0)]
    return ssr_scene("thin_slab", objects, views, floor_roughness=MIRROR_ROUGHNESS)


def screen_edge() -> Scene:
    """A tall box cut by the left edge of the frame (view ``main``), another cut by the right edge.

    Part of the first box's mirror image falls on pixels whose true hit lies
    outside the frame (class HIDDEN_OR_OFFSCREEN with q.x < 0).
    Views: ``main``.
    """
    objects = [box_mesh("edge_box", (0.6, 1.6, 0.6), (-2.2, 0.8, 0.0), "orange"),
               box_mesh("corner_box", (0.5, 0.5, 0.5), (1.5, 0.25, 1.0), "magenta", yaw_deg=20.0),
               sphere_mesh("ball", (0.0, 0.4, -0.5), 0.4, "cyan")]
    views = [View("main", (0.0, 1.2, 3.5), (0.0, 0.5, 0.0), fov=40.0)]
    return ssr_scene("screen_edge", objects, views, floor_roughness=MIRROR_ROUGHNESS)


GLOSSY_VIEWS = [
    View("main", (0.0, 1.5, 4.0), (0.0, 0.4, -1.0), fov=50.0),
    View("wall", (-2.6, 1.1, -1.2), (-2.6, 0.3, -3.5), fov=50.0),
    View("high", (0.0, 3.0, 1.5), (0.0, 0.0, -2.2), fov=50.0),
]


def glossy_floor(roughness: float) -> Scene:
    """:func:`mirror_floor`'s objects on a floor of perceptual ``roughness``, with a striped back wall (z = −3.5).

    Views: ``main`` (as the mirror floor's, the wall at the top of the frame),
    ``wall`` (1.2 m up, 2.3 m from the wall's white and orange panels,
    nothing in between, looking at their foot: floor pixels near the wall
    reflect onto it in view) and ``high`` (3 m up, looking steeply down at the
    floor between the objects and the wall: steep reflection rays, so that
    even the widest lobes stay above the floor's horizon).
    """
    return ssr_scene(f"glossy_floor_{roughness:g}", _objects_on_floor() + _panel_wall(), GLOSSY_VIEWS,
                     floor_roughness=roughness)


#: name -> builder of a Scene
SSR_SCENES = {
    "mirror_floor": mirror_floor,
    "thin_slab": thin_slab,
    "screen_edge": screen_edge,
    **{f"glossy_floor_{r:g}": (lambda r=r: glossy_floor(r)) for r in GLOSSY_ROUGHNESS},
}
#: name -> the views of that scene
SSR_VIEWS = {
    "mirror_floor": tuple(v.name for v in MIRROR_VIEWS),
    "thin_slab": ("main", "oblique"),
    "screen_edge": ("main",),
    **{f"glossy_floor_{r:g}": tuple(v.name for v in GLOSSY_VIEWS) for r in GLOSSY_ROUGHNESS},
}


# ----------------------------------------------------------------------------- rendering

def render_aovs(ctx, scene: Scene, view: str | None = None, size=SIZE, aovs=(), **renderer_options) -> dict:
    """Render one view with :class:`runtime.renderer.Renderer`; return numpy copies of the AOVs the references read.

    Keys: position (H, W, 4) float32, normal (H, W, 4) float32, material
    (H, W, 2) float32 (metallic, roughness), roughness (H, W) float32,
    covered (H, W) bool, ssr_source (H, W, 3) float32 linear HDR, camera,
    source_aov (the name ``ssr_source`` was read from: ``"ssr_source"``, or
    ``"beauty"`` when the renderer has no such AOV yet — the lit frame with
    the skybox, the same thing before any reflection composite), plus every
    name in ``aovs`` that the renderer offers (the others are left out).
    ``renderer_options`` go to the Renderer (e.g. ``ssr=SSRSettings(...)``, ``shadows=...``).
    """
    from runtime.renderer import Renderer

    renderer = Renderer(ctx, scene, size, **renderer_options)
    try:
        camera = renderer.camera(view)
        renderer.render(camera)
        names = set(renderer.aov_names())
        out = {name: renderer.aov(name) for name in ("position", "normal", "material")}
        out["source_aov"] = "ssr_source" if "ssr_source" in names else "beauty"
        try:
            source = renderer.aov(out["source_aov"])
        except Exception:  # an AOV listed but not readable: fall back to the lit frame
            out["source_aov"] = "beauty"
            source = renderer.aov("beauty")
        out["ssr_source"] = np.asarray(source, np.float32)[..., :3]
        for name in aovs:
            if name in names:
                out[name] = renderer.aov(name)
        out["roughness"] = out["material"][..., 1]
        out["covered"] = out["position"][..., 3] > 0.5
        out["camera"] = camera
        return out
    finally:
        renderer.release()
