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
    return floor_rect_mesh(name, (-h, h), (-h, h), y, material)


def floor_rect_mesh(name: str, x_range, z_range, y: float, material: str) -> RenderMesh:
    """The rectangle x_range × z_range (metres, (lo, hi) each) in the plane y, two triangles, normal exactly +Y."""
    (x0, x1), (z0, z1) = x_range, z_range
    pos = [(x0, y, z0), (x1, y, z0), (x1, y, z1), (x0, y, z1)]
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


def cylinder_mesh(name: str, base_center, radius: float, height: float, material: str,
                  segments: int = 48) -> RenderMesh:
    """An upright (axis +Y) closed cylinder: base centre (3,) metres, ``radius``, ``height`` metres.

    The side has exact radial normals (smooth, ``segments`` quads); the two caps have vertices of
    their own with the normals ±Y (a sharp rim), as a real cylinder's G-buffer would show.
    """
    c = np.asarray(base_center, np.float64)
    phi = 2.0 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.cos(phi), np.zeros(segments), np.sin(phi)], axis=1)
    pos, normals, faces = [], [], []
    pos += list(c + radius * ring) + list(c + radius * ring + (0.0, height, 0.0))  # side: bottom, top
    normals += list(ring) + list(ring)
    for k in range(segments):
        k1 = (k + 1) % segments
        faces += [(k, segments + k1, k1), (k, segments + k, segments + k1)]  # CCW from outside
    for y, sign in ((0.0, -1.0), (height, 1.0)):  # caps: a centre and a ring each
        centre = len(pos)
        pos.append(c + (0.0, y, 0.0))
        pos += list(c + radius * ring + (0.0, y, 0.0))
        normals += [(0.0, sign, 0.0)] * (segments + 1)
        for k in range(segments):
            a, b = centre + 1 + k, centre + 1 + (k + 1) % segments
            faces.append((centre, b, a) if sign > 0 else (centre, a, b))
    return _render_mesh(name, pos, normals, faces, material)


def torus_mesh(name: str, center, major_radius: float, minor_radius: float, material: str, *,
               axis=(0.0, 0.0, 1.0), major_segments: int = 64, minor_segments: int = 32) -> RenderMesh:
    """A torus centred on ``center`` (3,) metres, its ring in the plane normal to the unit ``axis`` (3,).

    ``major_radius`` from the centre to the tube's axis, ``minor_radius`` the tube's (metres); exact
    smooth normals (from the tube's axis to the vertex); default axis +Z: the ring stands upright
    facing ±Z.
    """
    axis = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    helper = np.array([0.0, 1.0, 0.0]) if abs(axis[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(helper, axis)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    u = 2.0 * np.pi * np.arange(major_segments) / major_segments
    v = 2.0 * np.pi * np.arange(minor_segments) / minor_segments
    uu, vv = np.meshgrid(u, v, indexing="ij")
    radial = np.cos(uu)[..., None] * e1 + np.sin(uu)[..., None] * e2  # toward the tube's axis point
    normal = np.cos(vv)[..., None] * radial + np.sin(vv)[..., None] * axis
    pos = np.asarray(center, np.float64) + major_radius * radial + minor_radius * normal
    faces = []
    for i in range(major_segments):
        for j in range(minor_segments):
            a = i * minor_segments + j
            b = ((i + 1) % major_segments) * minor_segments + j
            c = ((i + 1) % major_segments) * minor_segments + (j + 1) % minor_segments
            d = i * minor_segments + (j + 1) % minor_segments
            faces += [(a, b, c), (a, c, d)]
    pos, normal = pos.reshape(-1, 3), normal.reshape(-1, 3)
    faces = np.asarray(faces)
    # wind every triangle counter-clockwise seen from outside (along its vertices' normals)
    tri = pos[faces]
    flip = np.einsum("ij,ij->i", np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), normal[faces].sum(axis=1)) < 0
    faces[flip] = faces[flip][:, ::-1]
    return _render_mesh(name, pos, normal, faces, material)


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
def sky_environment(size: int = 64, levels: int = 5, intensity: float = 1.0) -> Environment:
    """:func:`sky_radiance` as an Environment (runtime/ibl.py layout), cached.

    skybox and specular mip 0: the radiance at the texel centres of a
    ``size``² cube; mip m ≥ 1 (roughness m/(levels−1)): the brute-force GGX
    prefilter ∫ L D(h) n·l dω / ∫ D(h) n·l dω over the mip-0 texels (n = v =
    r, α = max(roughness², 1e-4)); irradiance E/π by brute force; the BRDF
    LUT of tests/support/pbr_env.py. The default 64² with 5 levels (smallest mip 4²) holds each
    mip to < 1 % of a Monte-Carlo integral of its own lobe; 32² with 6 levels (mips down to 1²)
    was 5–8 % off from roughness 0.37 up, more than the SSR errors the tests judge.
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
        mip = np.empty((len(out_dirs), 3))
        for start in range(0, len(out_dirs), 1024):  # in chunks: the weight matrix of a 64² cube is large
            n_dot_l = out_dirs[start:start + 1024] @ src_dirs.T
            n_dot_h = np.sqrt(np.clip((1.0 + n_dot_l) / 2.0, 0.0, 1.0))
            w = np.where(n_dot_l > 0, d_ggx(n_dot_h, alpha) * n_dot_l, 0.0) * omega
            mip[start:start + 1024] = (w @ src) / w.sum(axis=1, keepdims=True)
            del n_dot_l, n_dot_h, w
        mips.append(mip.reshape(6, n, n, 3))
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
              light=(1.5, 4.0, 7.0), materials: dict[str, Material] | None = None,
              floor: list[RenderMesh] | None = None) -> Scene:
    """A Scene: :func:`floor_mesh` ("floor", material "floor") + ``objects`` (each also a caster).

    Object materials: every name of :data:`COLORS` as a dielectric of roughness
    0.5, plus ``materials``. ``light``: the point light's position (None: no light).
    ``floor``: None → :func:`floor_mesh`; else these meshes instead of it (e.g. strips of several
    materials); like the default floor they are no casters (the references trace every mesh).
    """
    mats = {key: Material(key, base_color=rgb, metallic=0.0, roughness=0.5) for key, rgb in COLORS.items()}
    mats["floor"] = Material("floor", base_color=tuple(floor_color), metallic=float(floor_metallic),
                             roughness=float(floor_roughness))
    mats.update(materials or {})
    meshes = ([floor_mesh()] if floor is None else list(floor)) + list(objects)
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
    # 12 cm above the floor, looking along it under the floating box and at the balls' contacts:
    # the floor mirrors their undersides, which the frame does not show (the hidden-underside case)
    View("under", (-1.4, 0.12, 3.0), (0.2, 0.15, -0.6), fov=50.0),
]


def mirror_floor(floor_roughness: float = MIRROR_ROUGHNESS) -> Scene:
    """A mirror floor with three boxes (one floating: its underside is seen only in the mirror) and two balls.

    Views: ``main`` (1.5 m up, looking down the floor), ``grazing`` (20 cm
    above the floor, the reflection rays almost parallel to it), ``high``
    (looking steeply down), ``under`` (12 cm up, looking under the floating
    box and the balls: most of what the floor mirrors there is hidden).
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


#: white metal of the strips and the curved receivers (F0 = base colour 0.95)
WHITE_METAL = (0.95, 0.95, 0.95)
#: the floor strips' perceptual roughness, left to right (0.02: the mirror strip)
STRIP_ROUGHNESS = (0.02, 0.13, 0.2, 0.33, 0.48)
STRIP_WIDTH = 0.9  # metres
#: the matte floor around the strips and under the curved receivers (at or above the SSR cutoff: no ray)
MATTE_FLOOR = Material("matte_floor", base_color=(0.45, 0.42, 0.4), metallic=0.0, roughness=0.8)


def strip_material_name(roughness: float) -> str:
    return f"strip_{roughness:g}"


def _white_metal(name: str, roughness: float) -> Material:
    return Material(name, base_color=WHITE_METAL, metallic=1.0, roughness=float(roughness))


STRIP_VIEWS = [
    View("main", (0.0, 1.4, 4.0), (0.0, 0.3, -1.0), fov=55.0),
    View("grazing", (0.4, 0.25, 4.5), (0.0, 0.3, -2.0), fov=55.0),  # 25 cm above the floor
    View("wall_base", (-0.6, 0.9, 3.0), (-2.45, 0.1, -1.0), fov=55.0),  # along the side wall's foot
    View("high", (0.3, 3.2, 2.6), (0.0, 0.0, -1.2), fov=55.0),
]


def roughness_strips() -> Scene:
    """A floor of side-by-side white-metal strips (F0 0.95) of roughness :data:`STRIP_ROUGHNESS`, with things to mirror.

    Strips (materials ``strip_<r>``): :data:`STRIP_WIDTH` m wide along −Z, centred on x = 0
    (x ∈ [−2.25, 2.25]), 40 m long; the floor beyond them is :data:`MATTE_FLOOR` (no ray).
    Objects: a side wall of coloured panels along the strips' left edge (its front face at
    x = −2.45, standing on the matte floor), a back wall of panels (z = −4), three boxes on the
    strips, a shelf (a 4 cm slab floating 0.8 m up) and a thin pole (4 cm square) standing on it.
    Views: ``main`` (1.4 m up), ``grazing`` (eye 25 cm above the floor), ``wall_base`` (looking
    along the side wall's foot, where the strips meet it), ``high`` (steeply down).
    """
    half = STRIP_WIDTH * len(STRIP_ROUGHNESS) / 2.0
    floor_parts = [floor_rect_mesh("matte_left", (-20.0, -half), (-20.0, 20.0), 0.0, "matte_floor"),
                   floor_rect_mesh("matte_right", (half, 20.0), (-20.0, 20.0), 0.0, "matte_floor")]
    for k, r in enumerate(STRIP_ROUGHNESS):
        x0 = -half + k * STRIP_WIDTH
        floor_parts.append(floor_rect_mesh(f"strip_{k}", (x0, x0 + STRIP_WIDTH), (-20.0, 20.0), 0.0,
                                           strip_material_name(r)))
    side_colours = ("red", "yellow", "blue", "green", "magenta", "orange")
    side_wall = [box_mesh(f"side_{k}", (0.2, 2.0, 1.5), (-half - 0.3, 1.0, 3.0 - (k + 0.5) * 1.5),
                          side_colours[k % len(side_colours)]) for k in range(6)]
    objects = (side_wall + _panel_wall(z=-4.0, height=2.5, width=9.0, panels=6) + [
        box_mesh("red_box", (0.5, 0.5, 0.5), (-0.9, 0.25, -0.8), "red", yaw_deg=20.0),
        box_mesh("cyan_box", (0.4, 0.9, 0.4), (1.35, 0.45, -1.6), "cyan"),
        box_mesh("white_box", (0.6, 0.3, 0.6), (0.45, 0.15, 0.4), "white", yaw_deg=-30.0),
        box_mesh("shelf", (1.1, 0.04, 0.45), (0.2, 0.8, -2.4), "orange"),
        box_mesh("pole", (0.04, 0.8, 0.04), (0.2, 1.22, -2.4), "green"),
    ])
    materials = {strip_material_name(r): _white_metal(strip_material_name(r), r) for r in STRIP_ROUGHNESS}
    materials["matte_floor"] = MATTE_FLOOR
    return ssr_scene("roughness_strips", objects, STRIP_VIEWS, floor_roughness=MATTE_FLOOR.roughness,
                     materials=materials, floor=floor_parts)


CURVED_ROUGHNESS = (0.1, 0.2, 0.33, 0.48)

CURVED_VIEWS = [
    View("main", (0.0, 1.3, 3.6), (0.0, 0.4, -0.6), fov=50.0),
    View("low", (1.8, 0.45, 2.8), (-0.2, 0.4, -0.6), fov=50.0),
    View("above", (-1.2, 2.4, 2.6), (0.1, 0.2, -0.8), fov=50.0),
]


def curved_material_name(shape: str, roughness: float) -> str:
    return f"{shape}_{roughness:g}"


def curved_receivers() -> Scene:
    """Glossy curved receivers in white metal on a matte floor, amid coloured boxes and panels.

    Front row: four spheres (radius 0.32 m) of roughness :data:`CURVED_ROUGHNESS`, left to right;
    back row: upright cylinders (radius 0.22 m, 0.9 m tall) at 0.2 and 0.48 and upright tori
    (ring radius 0.3 m, tube 0.1 m, facing the camera at a 35° yaw) at 0.1 and 0.33. Each receiver
    has a material of its own (``sphere_<r>``, ``cylinder_<r>``, ``torus_<r>``), the floor is
    :data:`MATTE_FLOOR` (no ray). Around them: a back wall of coloured panels (z = −2.6), a red and
    a blue box left and right, a yellow side panel on the right (x = 3), so there is something on
    screen to reflect. Views: ``main`` (1.3 m up), ``low`` (45 cm up, from the right), ``above``.
    """
    objects, materials = [], {"matte_floor": MATTE_FLOOR}
    for k, r in enumerate(CURVED_ROUGHNESS):
        name = curved_material_name("sphere", r)
        materials[name] = _white_metal(name, r)
        objects.append(sphere_mesh(name, (-1.35 + 0.9 * k, 0.32, 0.3), 0.32, name))
    yaw = np.radians(35.0)
    torus_axis = (np.sin(yaw), 0.0, np.cos(yaw))
    back = (("torus", 0.1, -1.35), ("cylinder", 0.2, -0.45), ("torus", 0.33, 0.45), ("cylinder", 0.48, 1.35))
    for shape, r, x in back:
        name = curved_material_name(shape, r)
        materials[name] = _white_metal(name, r)
        if shape == "cylinder":
            objects.append(cylinder_mesh(name, (x, 0.0, -0.9), 0.22, 0.9, name))
        else:
            objects.append(torus_mesh(name, (x, 0.4, -0.9), 0.3, 0.1, name, axis=torus_axis))
    objects += _panel_wall(z=-2.6, height=2.2, width=7.0, panels=7) + [
        box_mesh("red_box", (0.5, 0.7, 0.5), (-2.4, 0.35, 0.0), "red", yaw_deg=15.0),
        box_mesh("blue_box", (0.5, 0.5, 0.5), (2.3, 0.25, -0.3), "blue", yaw_deg=-20.0),
        box_mesh("yellow_panel", (0.1, 1.4, 1.6), (3.0, 0.7, -0.4), "yellow"),
    ]
    return ssr_scene("curved_receivers", objects, CURVED_VIEWS, floor_roughness=MATTE_FLOOR.roughness,
                     materials=materials, floor=[floor_mesh(material="matte_floor")])


#: name -> builder of a Scene
SSR_SCENES = {
    "mirror_floor": mirror_floor,
    "thin_slab": thin_slab,
    "screen_edge": screen_edge,
    **{f"glossy_floor_{r:g}": (lambda r=r: glossy_floor(r)) for r in GLOSSY_ROUGHNESS},
    "roughness_strips": roughness_strips,
    "curved_receivers": curved_receivers,
}
#: name -> the views of that scene
SSR_VIEWS = {
    "mirror_floor": tuple(v.name for v in MIRROR_VIEWS),
    "thin_slab": ("main", "oblique"),
    "screen_edge": ("main",),
    **{f"glossy_floor_{r:g}": tuple(v.name for v in GLOSSY_VIEWS) for r in GLOSSY_ROUGHNESS},
    "roughness_strips": tuple(v.name for v in STRIP_VIEWS),
    "curved_receivers": tuple(v.name for v in CURVED_VIEWS),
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
