"""Ground truth for screen-space reflections: Embree mirror rays, a GGX-lobe reference, and the metrics.

Independent of the GL code: only the G-buffer AOVs (``position``, ``normal``,
``material``), the lit frame the reflection rays read (``ssr_source``) and
the scene's own triangles and environment are shared with the render.

Conventions (all functions):

- world space: right-handed, +Y up, metres (runtime/scene.py);
- pixel coordinates ``q`` are float64 (x, y): x to the right, y down from the
  top edge, continuous, pixel (row i, column j) covering [j, j + 1) × [i, i + 1)
  and its centre at (j + 0.5, i + 0.5) — what :meth:`runtime.camera.Camera.project`
  returns; images are (H, W, C) numpy arrays, top row first;
- colours are linear HDR RGB radiance (no tonemap, no sRGB), float;
- the reflection ray of a pixel starts at its G-buffer point p with direction
  R = reflect(−V, N) = 2 (N·V) N − V, N the G-buffer normal (renormalised, it is
  stored in half floats), V = normalize(eye − p); Embree casts it from p moved
  ``eps`` metres along N so that the pixel's own triangle is not hit, and the
  hit is then located exactly on the un-offset line p + t·R.

Visibility of a hit point h (:func:`visible_on_screen`): h is *on screen*
when it lies in front of the near plane, projects to q inside the frame
(0 ≤ x < W, 0 ≤ y < H), and the primary ray from the eye toward h (starting
at the near plane, as GL clips) meets nothing before
``|h − eye| · (1 − rel) − abs`` with (rel, abs) = ``visibility_tolerance``
(default (1e-3, 1e-4): 5 mm at 5 m, well under the 2 cm slab of the thin-slab
scene). That is the "visible surface at q" test done with the exact point
rather than the G-buffer's pixel-centre sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from bake.ibl.ggx import hammersley, tangent_frames  # the bake's point set and frames: not what is under test
from tests.support.raytrace import dilate
from tests.support.surface_textures import Surface, SurfaceTextures

#: classes of :attr:`MirrorReference.classes`
NOT_TRACED = -1  # not in ``covered`` (background, or left out by the caller)
MISS = 0  # the mirror ray leaves the scene: it sees the environment
ON_SCREEN = 1  # the first hit is visible in the frame: screen space can find it
HIDDEN_OR_OFFSCREEN = 2  # the first hit exists but is occluded from the eye, behind the camera or outside the frame

DEFAULT_EPS = 1e-4  # metres along N
DEFAULT_VISIBILITY_TOLERANCE = (1e-3, 1e-4)  # (relative to the eye distance, metres)
_CHUNK_RAYS = 1 << 18
#: a converging glossy reference (``tolerance``): the fewest rounds of samples each pixel takes (its standard
#: error is estimated from their spread), and the most by default
MIN_ROUNDS = 4
MAX_ROUNDS = 16
#: ... and a pixel takes further rounds while any pixel within this many pixels of it still asks for them
NEIGHBOUR_REACH = 4


# ----------------------------------------------------------------------------- geometry and Embree

def scene_mesh(meshes) -> trimesh.Trimesh:
    """All render triangles as one trimesh (world space, float64, not processed).

    ``meshes``: a :class:`trimesh.Trimesh` (returned as is), a
    :class:`runtime.scene.Scene` (its ``meshes``) or a sequence of
    :class:`runtime.scene.RenderMesh` (positions (V, 3), indices (T, 3)).
    An empty sequence gives an empty mesh (every ray misses).
    """
    if isinstance(meshes, trimesh.Trimesh):
        return meshes
    if hasattr(meshes, "meshes") and not isinstance(meshes, (list, tuple)):
        meshes = meshes.meshes
    verts, faces, base = [], [], 0
    for m in meshes:
        p = np.asarray(m.positions, np.float64)
        verts.append(p)
        faces.append(np.asarray(m.indices, np.int64).reshape(-1, 3) + base)
        base += len(p)
    if not verts:
        return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), process=False)
    return trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)


class Tracer:
    """Embree (embreex) first-hit and occlusion queries against one triangle mesh.

    Hit distances are refined in float64 against the plane of the triangle
    Embree reports (Embree itself works in float32).
    """

    def __init__(self, meshes):
        mesh = scene_mesh(meshes)
        self.vertices = np.asarray(mesh.vertices, np.float64)
        self.faces = np.asarray(mesh.faces, np.int64)
        self.empty = len(self.faces) == 0
        if self.empty:
            return
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self.scene = rtcore_scene.EmbreeScene()
        TriangleMesh(scene=self.scene, vertices=self.vertices.astype(np.float32),
                     indices=self.faces.astype(np.int32))
        v = self.vertices[self.faces]
        self.v0 = v[:, 0]
        self.face_normals = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])

    def first_hit(self, origins: np.ndarray, dirs: np.ndarray, points: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
        """(t (N,) float64 metres along the unit ``dirs``, inf on a miss; triangle index (N,) int64, −1 on a miss).

        Embree casts from ``origins``; with ``points`` (N, 3) the distance is
        measured from ``points`` instead (the same line, un-offset: the first
        triangle hit from the offset origin, located exactly on the ray
        through the surface point, so the self-hit offset biases nothing).
        """
        n = len(origins)
        base = origins if points is None else np.asarray(points, np.float64)
        t = np.full(n, np.inf)
        prim = np.full(n, -1, np.int64)
        if self.empty or n == 0:
            return t, prim
        for s in range(0, n, _CHUNK_RAYS):
            sl = slice(s, min(s + _CHUNK_RAYS, n))
            o, d = origins[sl], dirs[sl]
            out = self.scene.run(o.astype(np.float32), d.astype(np.float32), output=1)
            pid = np.asarray(out["primID"], np.int64)
            tf = np.asarray(out["tfar"], np.float64) + np.einsum("ij,ij->i", o - base[sl], d)
            o = base[sl]
            hit = pid >= 0
            tt = np.full(len(o), np.inf)
            if hit.any():
                fn = self.face_normals[pid[hit]]
                den = np.einsum("ij,ij->i", d[hit], fn)
                num = np.einsum("ij,ij->i", self.v0[pid[hit]] - o[hit], fn)
                ok = np.abs(den) > 1e-12 * np.linalg.norm(fn, axis=1)
                exact = np.where(ok, num / np.where(ok, den, 1.0), tf[hit])
                # keep Embree's distance if the refinement disagrees grossly (degenerate triangle)
                tt[hit] = np.where(np.abs(exact - tf[hit]) <= 1e-3 * np.maximum(tf[hit], 1.0), exact, tf[hit])
            t[sl] = tt
            prim[sl] = pid
        return t, prim

    def occluded(self, origins: np.ndarray, dirs: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """(N,) bool: something lies on the segment origin → origin + length·dir (unit ``dirs``)."""
        n = len(origins)
        out = np.zeros(n, bool)
        if self.empty or n == 0:
            return out
        test = lengths > 0
        idx = np.flatnonzero(test)
        for s in range(0, len(idx), _CHUNK_RAYS):
            sel = idx[s:s + _CHUNK_RAYS]
            hit = self.scene.run(origins[sel].astype(np.float32), dirs[sel].astype(np.float32),
                                 dists=lengths[sel].astype(np.float32), query="OCCLUDED")
            out[sel] = np.asarray(hit) != -1
        return out


def _tracer(meshes_world) -> Tracer:
    return meshes_world if isinstance(meshes_world, Tracer) else Tracer(meshes_world)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-30)


def _forward(camera) -> np.ndarray:
    return -camera.view[2, :3].astype(np.float64)


def _pixel_directions(camera, q: np.ndarray) -> np.ndarray:
    """(N, 3) unit world directions from the eye through pixel coordinates q (N, 2) (continuous; centres at
    + 0.5), as :meth:`runtime.camera.Camera.pixel_rays` at the centres."""
    w, h = camera.size
    x = (np.asarray(q[:, 0], np.float64) / w * 2.0 - 1.0) / camera.proj[0, 0]
    y = (1.0 - np.asarray(q[:, 1], np.float64) / h * 2.0) / camera.proj[1, 1]
    d = np.stack([x, y, -np.ones_like(x)], axis=-1) @ camera.view[:3, :3].astype(np.float64)
    return _unit(d)


def view_depth(points: np.ndarray, camera) -> np.ndarray:
    """(...,) float64 view depth (metres along the view axis, positive in front) of world points (..., 3)."""
    view = camera.view.astype(np.float64)
    return -(np.asarray(points, np.float64) @ view[2, :3] + view[2, 3])


def project(points: np.ndarray, camera) -> np.ndarray:
    """(..., 2) float64 pixel coordinates (module docstring) of world points (..., 3); NaN behind the eye."""
    p = np.asarray(points, np.float64)
    shape = p.shape[:-1]
    flat = p.reshape(-1, 3)
    clip = np.c_[flat, np.ones(len(flat))] @ camera.view_proj.astype(np.float64).T
    w = clip[:, 3:4]
    ndc = clip[:, :2] / np.where(w > 0, w, np.nan)
    width, height = camera.size
    q = np.c_[(ndc[:, 0] + 1.0) * 0.5 * width, (1.0 - ndc[:, 1]) * 0.5 * height]
    return q.reshape(shape + (2,))


def visible_on_screen(points: np.ndarray, camera, meshes_world, *,
                      visibility_tolerance=DEFAULT_VISIBILITY_TOLERANCE) -> tuple[np.ndarray, np.ndarray]:
    """Whether world points (N, 3) are the visible surface in the frame, and their pixel coordinates.

    Returns (on_screen (N,) bool, q (N, 2) float64; NaN for points behind the
    eye). The test is the module docstring's: in front of the near plane,
    inside the frame, and no triangle on the primary ray before the point
    (less the tolerance). ``meshes_world``: as :func:`scene_mesh`, or a :class:`Tracer`.
    """
    tracer = _tracer(meshes_world)
    p = np.asarray(points, np.float64).reshape(-1, 3)
    rel, abs_tol = visibility_tolerance
    depth = view_depth(p, camera)
    q = project(p, camera)
    width, height = camera.size
    with np.errstate(invalid="ignore"):
        inside = ((depth > camera.near * (1.0 + 1e-6)) & (q[:, 0] >= 0) & (q[:, 0] < width)
                  & (q[:, 1] >= 0) & (q[:, 1] < height))
    idx = np.flatnonzero(inside)
    visible = np.zeros(len(p), bool)
    if len(idx):
        eye = np.asarray(camera.eye, np.float64)
        d = p[idx] - eye
        dist = np.linalg.norm(d, axis=1)
        d /= dist[:, None]
        start = camera.near / np.maximum(d @ _forward(camera), 1e-12)  # the near plane along the ray
        length = dist * (1.0 - rel) - abs_tol - start
        visible[idx] = ~tracer.occluded(eye + d * start[:, None], d, length)
    return visible, q


def sample_image(image: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Bilinear lookup of an (H, W, C) image at pixel coordinates q (..., 2) → (..., C) float64.

    Texel centres at (j + 0.5, i + 0.5) (what GL's linear filtering does with
    normalised coordinates q / (W, H)); clamped to the edge texels.
    """
    img = np.asarray(image, np.float64)
    h, w = img.shape[:2]
    x = np.clip(np.asarray(q[..., 0], np.float64) - 0.5, 0.0, w - 1.0)
    y = np.clip(np.asarray(q[..., 1], np.float64) - 0.5, 0.0, h - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.int64), max(w - 2, 0))
    y0 = np.minimum(np.floor(y).astype(np.int64), max(h - 2, 0))
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    return ((1 - fy) * ((1 - fx) * img[y0, x0] + fx * img[y0, x1])
            + fy * ((1 - fx) * img[y1, x0] + fx * img[y1, x1]))


# ----------------------------------------------------------------------------- mirror reference

@dataclass(frozen=True)
class MirrorReference:
    """Per pixel, the true mirror ray's first hit (see :func:`mirror_reference`).

    classes (H, W) int8: :data:`ON_SCREEN`, :data:`HIDDEN_OR_OFFSCREEN`, :data:`MISS`, :data:`NOT_TRACED`;
    q (H, W, 2) float64 pixel coordinates of the hit (NaN where no hit, or the hit is behind the eye);
    hit (H, W, 3) float64 world metres of the hit (NaN where no hit);
    distance (H, W) float64 metres from the G-buffer point p to the hit along R (inf on a miss, NaN where not traced);
    direction (H, W, 3) float64 unit R (NaN where not traced);
    outside (H, W) bool: a hit that projects outside the frame or lies behind the near plane.
    """

    classes: np.ndarray
    q: np.ndarray
    hit: np.ndarray
    distance: np.ndarray
    direction: np.ndarray
    outside: np.ndarray

    @property
    def traced(self) -> np.ndarray:
        return self.classes != NOT_TRACED

    @property
    def on_screen(self) -> np.ndarray:
        return self.classes == ON_SCREEN

    @property
    def hidden_or_offscreen(self) -> np.ndarray:
        return self.classes == HIDDEN_OR_OFFSCREEN

    @property
    def miss(self) -> np.ndarray:
        return self.classes == MISS


def _gbuffer_rays(position, normal, camera, mask, eps):
    p = np.asarray(position)[..., :3][mask].astype(np.float64)
    n = _unit(np.asarray(normal)[..., :3][mask].astype(np.float64))
    v = _unit(np.asarray(camera.eye, np.float64)[None, :] - p)
    r = _unit(2.0 * np.einsum("ij,ij->i", n, v)[:, None] * n - v)
    return p, n, r, p + eps * n


def mirror_reference(position: np.ndarray, normal: np.ndarray, camera, meshes_world, *,
                     covered: np.ndarray | None = None, eps: float = DEFAULT_EPS,
                     visibility_tolerance=DEFAULT_VISIBILITY_TOLERANCE) -> MirrorReference:
    """The true reflection ray of every pixel in ``covered``, cast with Embree, and its class.

    position (H, W, 4) float32 world xyz metres + coverage alpha (the
    ``position`` AOV); normal (H, W, >= 3) world unit normal facing the
    camera (the ``normal`` AOV); camera a :class:`runtime.camera.Camera` of
    size (W, H); meshes_world: the scene's render triangles (a Scene, its
    ``meshes``, a trimesh, or a :class:`Tracer`); covered (H, W) bool, the
    pixels to trace (default: position alpha > 0.5; pass e.g. coverage &
    roughness < cutoff).

    Ray: origin p + eps·N, direction R = reflect(−V, N) (module docstring);
    the hit is then located exactly on the line p + t·R (float64, on the
    plane of the triangle Embree found), so the offset biases nothing.
    Class ON_SCREEN: the first hit h is the visible surface at its projection
    q inside the frame (:func:`visible_on_screen`); HIDDEN_OR_OFFSCREEN: a hit
    that is occluded from the eye, outside the frame or behind the near
    plane (``outside`` tells the last two apart); MISS: no triangle hit.
    """
    position = np.asarray(position)
    h, w = position.shape[:2]
    mask = position[..., 3] > 0.5 if covered is None else np.asarray(covered, bool) & (position[..., 3] > 0.5)
    tracer = _tracer(meshes_world)
    classes = np.full((h, w), NOT_TRACED, np.int8)
    q = np.full((h, w, 2), np.nan)
    hit = np.full((h, w, 3), np.nan)
    distance = np.full((h, w), np.nan)
    direction = np.full((h, w, 3), np.nan)
    outside = np.zeros((h, w), bool)
    if mask.any():
        p, _, r, origin = _gbuffer_rays(position, normal, camera, mask, eps)
        t, _ = tracer.first_hit(origin, r, points=p)
        found = np.isfinite(t)
        points = p + r * np.where(found, t, 0.0)[:, None]
        vis = np.zeros(len(t), bool)
        qq = np.full((len(t), 2), np.nan)
        out = np.zeros(len(t), bool)
        if found.any():
            vis[found], qq[found] = visible_on_screen(points[found], camera, tracer,
                                                      visibility_tolerance=visibility_tolerance)
            width, height = camera.size
            depth = view_depth(points[found], camera)
            with np.errstate(invalid="ignore"):
                inside = ((depth > camera.near * (1.0 + 1e-6)) & (qq[found, 0] >= 0) & (qq[found, 0] < width)
                          & (qq[found, 1] >= 0) & (qq[found, 1] < height))
            out[found] = ~inside
        cls = np.where(~found, MISS, np.where(vis, ON_SCREEN, HIDDEN_OR_OFFSCREEN)).astype(np.int8)
        classes[mask] = cls
        q[mask] = qq
        hit[mask] = np.where(found[:, None], points, np.nan)
        distance[mask] = t
        direction[mask] = r
        outside[mask] = out
    return MirrorReference(classes, q, hit, distance, direction, outside)


# ----------------------------------------------------------------------------- mirror metrics

def depth_discontinuities(position: np.ndarray, camera, *, jump_fraction: float = 0.05,
                          grow: int = 2) -> np.ndarray:
    """(H, W) bool: pixels within ``grow`` px (square neighbourhood) of a depth jump.

    A jump sits between two 4-neighbours whose view depths differ by more
    than ``jump_fraction`` × the smaller one, or where one is covered and the
    other is background (position alpha); both pixels of the pair count.
    """
    position = np.asarray(position)
    covered = position[..., 3] > 0.5
    depth = np.where(covered, view_depth(position[..., :3], camera), np.inf)
    change = np.zeros(covered.shape, bool)
    for axis in (0, 1):
        a = depth[:-1, :] if axis == 0 else depth[:, :-1]
        b = depth[1:, :] if axis == 0 else depth[:, 1:]
        ca = covered[:-1, :] if axis == 0 else covered[:, :-1]
        cb = covered[1:, :] if axis == 0 else covered[:, 1:]
        with np.errstate(invalid="ignore"):
            jump = (ca != cb) | (ca & cb & (np.abs(a - b) > jump_fraction * np.minimum(a, b)))
        if axis == 0:
            change[:-1, :] |= jump
            change[1:, :] |= jump
        else:
            change[:, :-1] |= jump
            change[:, 1:] |= jump
    return dilate(change, grow)


def screen_margin(size: tuple[int, int], margin_fraction: float = 0.02) -> np.ndarray:
    """(H, W) bool: pixels whose centre lies within ``margin_fraction`` × W of the left/right edge or × H of the top/bottom."""
    w, h = size
    x = np.arange(w) + 0.5
    y = np.arange(h) + 0.5
    mx, my = margin_fraction * w, margin_fraction * h
    return ((y[:, None] < my) | (y[:, None] > h - my)) | ((x[None, :] < mx) | (x[None, :] > w - mx))


def _lookup(mask: np.ndarray, q: np.ndarray) -> np.ndarray:
    """mask (H, W) at the pixels containing q (..., 2) (clamped into the frame); False where q is NaN."""
    h, w = mask.shape
    ok = np.isfinite(q).all(axis=-1)
    x = np.clip(np.floor(np.where(ok, q[..., 0], 0.0)).astype(np.int64), 0, w - 1)
    y = np.clip(np.floor(np.where(ok, q[..., 1], 0.0)).astype(np.int64), 0, h - 1)
    return ok & mask[y, x]


def _stats(sel, ssr_hit_mask, right, ref, colour_err, colour_ref) -> dict:
    hits = int((ssr_hit_mask & sel).sum())
    n_right = int((right & sel).sum())
    on = int((ref.on_screen & sel).sum())
    hidden = int((ref.hidden_or_offscreen & sel).sum())
    miss = int((ref.miss & sel).sum())
    rs = right & sel
    err = float(colour_err[rs].mean() / max(colour_ref[rs].mean(), 1e-12)) if n_right else float("nan")
    return dict(
        precision=n_right / hits if hits else float("nan"),
        recall=n_right / on if on else float("nan"),
        ceiling=on / (on + hidden) if on + hidden else float("nan"),
        colour_error=err,
        pixels=int(sel.sum()), ssr_hits=hits, right=n_right, wrong=hits - n_right,
        on_screen=on, hidden_or_offscreen=hidden, miss=miss,
        false_hits_on_miss=int((ssr_hit_mask & sel & ref.miss).sum()),
        false_hits_on_hidden=int((ssr_hit_mask & sel & ref.hidden_or_offscreen).sum()),
    )


def mirror_metrics(ssr: np.ndarray, ssr_hit: np.ndarray, ssr_source: np.ndarray, reference: MirrorReference,
                   camera, *, pixels_mask: np.ndarray, margin_fraction: float = 0.02,
                   position: np.ndarray | None = None, tolerance_px: float = 1.5,
                   jump_fraction: float = 0.05, discontinuity_px: int = 2, hit_radiance=None) -> dict:
    """Figures of a mirror SSR frame against :func:`mirror_reference`, on the pixels of ``pixels_mask``.

    Inputs: ssr (H, W, 4) float (RGB linear colour fetched at the hit, A the
    hit confidence), ssr_hit (H, W, 4) (RGB world xyz metres of the hit, A the
    same confidence), ssr_source (H, W, 3) linear HDR frame the rays read,
    reference from :func:`mirror_reference` with the same G-buffer and
    camera, pixels_mask (H, W) bool: the pixels judged (e.g. covered &
    roughness < cutoff; pixels the reference did not trace are left out).
    ``position`` (H, W, 4), the ``position``
    AOV, is needed only for the depth-discontinuity split (without it those
    two groups are absent). ``hit_radiance``: as :func:`glossy_reference`'s, S below (None: ssr_source).

    Definitions:

    - an *SSR hit* is a pixel with A > 0.5; it is *right* when the reference
      is ON_SCREEN there and ``camera.project(ssr_hit.xyz)`` lies within
      ``tolerance_px`` (1.5) px (Euclidean) of the reference q; every other
      SSR hit is wrong (including those whose reference is a miss or hidden);
    - precision = right / SSR hits; recall = right / ON_SCREEN references;
      ceiling = ON_SCREEN / (ON_SCREEN + HIDDEN_OR_OFFSCREEN): the recall a
      perfect screen-space tracer could reach among rays that hit something;
    - colour_error, on right hits only: mean over pixels of the per-pixel
      mean-over-channels |ssr.rgb − S(q)|, divided by the mean over the same
      pixels of mean-over-channels S(q), S = ssr_source bilinear at the
      reference q (:func:`sample_image`); i.e. a relative mean absolute error
      normalised by the mean brightness, not per pixel (dark pixels do not blow it up);
    - NaN for a ratio whose denominator is 0.

    Splits (each a dict of the same figures), made by the *landing point* of a
    pixel's ray so that a pixel's numerator and denominator agree: the
    reference q where the reference is ON_SCREEN, else the SSR hit's
    projection where the SSR reports a hit, else the pixel itself.
    ``edge``/``inside``: landing point within ``margin_fraction`` of the frame
    (× W left/right, × H top/bottom) or not (:func:`screen_margin`);
    ``discontinuity``/``continuous``: landing pixel within ``discontinuity_px``
    (2) px of a depth jump > ``jump_fraction`` (5 %) of the depth, or a
    coverage edge (:func:`depth_discontinuities`), or not.

    Returns the figures of all pixels at the top level (precision, recall,
    ceiling, colour_error, pixels, ssr_hits, right, wrong, on_screen,
    hidden_or_offscreen, miss, false_hits_on_miss, false_hits_on_hidden),
    plus keys ``edge``, ``inside``, ``discontinuity``, ``continuous`` (dicts)
    and ``masks``: dict of (H, W) bool images ``right``, ``wrong``, ``missed``
    (ON_SCREEN references the SSR did not get right).
    """
    sel = np.asarray(pixels_mask, bool) & reference.traced
    ssr = np.asarray(ssr, np.float64)
    ssr_hit = np.asarray(ssr_hit, np.float64)
    hit_mask = (ssr[..., 3] > 0.5) & sel
    q_ssr = project(ssr_hit[..., :3], camera)
    with np.errstate(invalid="ignore"):
        offset = np.linalg.norm(q_ssr - reference.q, axis=-1)
        right = hit_mask & reference.on_screen & (offset <= tolerance_px)
    sample = np.zeros(ssr.shape[:2] + (3,))
    if reference.on_screen.any():
        on = reference.on_screen
        sample[on] = sample_image(np.asarray(ssr_source)[..., :3], reference.q[on]) if hit_radiance is None \
            else hit_radiance(reference.q[on], reference.hit[on], reference.direction[on])
    colour_err = np.abs(ssr[..., :3] - sample).mean(axis=-1)
    colour_ref = sample.mean(axis=-1)

    h, w = sel.shape
    own = np.stack(np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5), axis=-1)
    landing = np.where(reference.on_screen[..., None], reference.q,
                       np.where(hit_mask[..., None] & np.isfinite(q_ssr).all(-1, keepdims=True), q_ssr, own))
    out = _stats(sel, hit_mask, right, reference, colour_err, colour_ref)
    at_edge = _lookup(screen_margin(camera.size, margin_fraction), landing)
    out["edge"] = _stats(sel & at_edge, hit_mask, right, reference, colour_err, colour_ref)
    out["inside"] = _stats(sel & ~at_edge, hit_mask, right, reference, colour_err, colour_ref)
    if position is not None:
        near = _lookup(depth_discontinuities(position, camera, jump_fraction=jump_fraction,
                                             grow=discontinuity_px), landing)
        out["discontinuity"] = _stats(sel & near, hit_mask, right, reference, colour_err, colour_ref)
        out["continuous"] = _stats(sel & ~near, hit_mask, right, reference, colour_err, colour_ref)
    out["masks"] = dict(right=right, wrong=hit_mask & ~right, missed=sel & reference.on_screen & ~right)
    return out


# ----------------------------------------------------------------------------- environment radiance

def _cube_texel_direction(face, x, y, n, axes):
    s = (x + 0.5) / n * 2.0 - 1.0
    t = (y + 0.5) / n * 2.0 - 1.0
    return axes[face, 0] + s[..., None] * axes[face, 1] + t[..., None] * axes[face, 2]


def _cube_face_coords(d, axes):
    face = np.argmax(d @ axes[:, 0].T, axis=-1)
    ma = np.einsum("...k,...k->...", d, axes[face, 0])
    s = np.einsum("...k,...k->...", d, axes[face, 1]) / ma
    t = np.einsum("...k,...k->...", d, axes[face, 2]) / ma
    return face, s, t


def sample_cube(faces: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Seamless bilinear lookup of a (6, N, N, C) cube (runtime/ibl.py layout) along directions (..., 3) → (..., C) float64.

    Like GL with ``GL_TEXTURE_CUBE_MAP_SEAMLESS``: the four texels around the
    direction's face position; a texel that falls off the face is replaced by
    the nearest texel of the face its (extrapolated) direction belongs to.
    """
    try:
        from penumbra_core.ibl import FACE_AXES
    except ImportError:  # pragma: no cover - before runtime/ibl.py moved
        from runtime.ibl import FACE_AXES

    f = np.asarray(faces, np.float64)
    n = f.shape[1]
    d = np.asarray(dirs, np.float64)
    shape = d.shape[:-1]
    d = _unit(d.reshape(-1, 3))
    face, s, t = _cube_face_coords(d, FACE_AXES)
    x = (s + 1.0) * 0.5 * n - 0.5
    y = (t + 1.0) * 0.5 * n - 0.5
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]

    def texel(xi, yi):
        off = (xi < 0) | (xi >= n) | (yi < 0) | (yi >= n)
        fc, xc, yc = face.copy(), np.clip(xi, 0, n - 1), np.clip(yi, 0, n - 1)
        if off.any():
            dd = _cube_texel_direction(face[off], xi[off].astype(np.float64), yi[off].astype(np.float64), n, FACE_AXES)
            f2, s2, t2 = _cube_face_coords(_unit(dd), FACE_AXES)
            fc[off] = f2
            xc[off] = np.clip(np.floor((s2 + 1.0) * 0.5 * n).astype(np.int64), 0, n - 1)
            yc[off] = np.clip(np.floor((t2 + 1.0) * 0.5 * n).astype(np.int64), 0, n - 1)
        return f[fc, yc, xc]

    value = ((1 - fy) * ((1 - fx) * texel(x0, y0) + fx * texel(x0 + 1, y0))
             + fy * ((1 - fx) * texel(x0, y0 + 1) + fx * texel(x0 + 1, y0 + 1)))
    return value.reshape(shape + (f.shape[3],))


def environment_radiance(environment, dirs: np.ndarray, intensity: float | None = None) -> np.ndarray:
    """(..., 3) float64 linear radiance of the environment along unit directions (..., 3).

    ``environment``: a :class:`runtime.scene.Environment` (the specular chain's
    mip 0, :func:`sample_cube`, times ``intensity``, default the
    environment's own ``intensity``: what a missed reflection ray sees), a
    callable dirs (..., 3) → (..., 3) radiance, or a constant (scalar or
    RGB); ``intensity`` defaults to 1 for the last two.

    Mip 0 is the skybox itself unless the bake extracted a sun from the probe:
    then it is the probe without the sun (docs/ibl.md, "Sun extraction"), whose share
    of a reflection is the directional light's specular term in the lit frame,
    not the environment's. The skybox keeps the sun for the background only.
    """
    d = np.asarray(dirs, np.float64)
    if hasattr(environment, "specular"):
        scale = environment.intensity if intensity is None else intensity
        return scale * sample_cube(np.asarray(environment.specular[0])[..., :3], d)
    scale = 1.0 if intensity is None else intensity
    if callable(environment):
        return scale * np.asarray(environment(d), np.float64)
    return scale * np.broadcast_to(np.asarray(environment, np.float64), d.shape[:-1] + (3,)).copy()


# ----------------------------------------------------------------------------- glossy reference

def lobe_directions(r: np.ndarray, roughness: np.ndarray, samples: int, rng: np.random.Generator | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """GGX lobe samples about unit R (P, 3) at perceptual ``roughness`` (P,), the prefilter's scheme.

    As the bake's ``specular_samples`` (bake/ibl) with N = V = R: half vectors h
    distributed as D(h)(N·h) from a Hammersley set (ξ₁ restricted to
    (0, 1/(1 + α²)) so that every L = reflect(−R, h) has N·L > 0), α =
    max(roughness², 1e-4); weight N·L normalised to sum 1 per pixel. With
    ``rng`` each pixel's set gets its own Cranley–Patterson rotation
    (stratified, unbiased); without, every pixel uses the bake's exact set.
    Returns (L (P, K, 3) unit, weight (P, K)).
    """
    r = np.asarray(r, np.float64)
    alpha = np.maximum(np.asarray(roughness, np.float64) ** 2, 1e-4)[:, None]
    xi = np.broadcast_to(hammersley(samples)[None], (len(r), samples, 2))
    if rng is not None:
        xi = np.mod(xi + rng.random((len(r), 1, 2)), 1.0)
    a2 = alpha * alpha
    u = xi[..., 0] * (1.0 / (1.0 + a2))
    cos2 = (1.0 - u) / (1.0 + (a2 - 1.0) * u)
    hz = np.sqrt(cos2)
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos2))
    phi = 2.0 * np.pi * xi[..., 1]
    hx, hy = sin_t * np.cos(phi), sin_t * np.sin(phi)
    cx, cy, cz = 2 * hz * hx, 2 * hz * hy, 2 * hz * hz - 1
    t, b = tangent_frames(r)  # the bake's prefilter frames
    l = cx[..., None] * t[:, None, :] + cy[..., None] * b[:, None, :] + cz[..., None] * r[:, None, :]
    weight = cz / cz.sum(axis=1, keepdims=True)
    return _unit(l), weight


def pixel_subset(covered: np.ndarray, pixels) -> np.ndarray:
    """(H, W) bool: the pixels to evaluate.

    ``pixels``: None → all of ``covered``; an int k → a deterministic lattice
    of covered pixels, every m-th pixel along each row with the rows shifted by
    2 (row i, column j: (j − 2i) mod m = m // 2), m the smallest odd number
    giving at most k; an (H, W) bool mask → that mask & covered.

    Every row is kept and m is odd, so the lattice meets every position of the
    glossy SSR's 4 × 4 sample pattern (shaders/ssr/lobe.glsl ``pixel_sample``)
    equally often. The square lattice used before (rows and columns ≡ s//2 mod
    s) kept, at s = 2, 4 of the 16 positions, and the error measured there is
    not the frame's (curved_receivers/above, 0.1–0.2: 4.1 % on it, 9.2 % on
    every pixel).
    """
    covered = np.asarray(covered, bool)
    if pixels is None:
        return covered.copy()
    if isinstance(pixels, (int, np.integer)):
        k = int(pixels)
        if covered.sum() <= k:
            return covered.copy()
        h, w = covered.shape
        i, j = np.arange(h)[:, None], np.arange(w)[None, :]
        m = max(1, int(covered.sum() // max(k, 1)))
        m += 1 - m % 2
        while True:
            lattice = covered & ((j - 2 * i) % m == m // 2)
            if lattice.sum() <= k:
                return lattice
            m += 2
    return np.asarray(pixels, bool) & covered


@dataclass(frozen=True)
class GlossyReference:
    """The lobe-weighted screen-space-consistent radiance (see :func:`glossy_reference`).

    reflection (H, W, 3) float64 linear radiance (NaN where not evaluated);
    on_screen_fraction (H, W) float64 ∈ [0, 1]: the lobe weight whose ray hits a visible on-screen point (NaN where not evaluated);
    below_horizon_fraction (H, W) float64: the lobe weight with L·N ≤ 0 (N the G-buffer normal);
    evaluated (H, W) bool; samples: per pixel;
    on_screen_radiance (H, W, 3) float64: the on-screen samples' part of ``reflection`` (Σ w·L over them;
    ``reflection`` minus it is the environment's part), NaN where not evaluated;
    standard_error (H, W, 3) float64: each evaluated pixel's standard error of ``reflection`` (per channel;
    see :func:`glossy_reference`'s ``tolerance``), NaN elsewhere; sample_counts (H, W) int64: the lobe samples
    each pixel took (0 where not evaluated).
    """

    reflection: np.ndarray
    on_screen_fraction: np.ndarray
    below_horizon_fraction: np.ndarray
    evaluated: np.ndarray
    samples: int
    on_screen_radiance: np.ndarray | None = None
    standard_error: np.ndarray | None = None
    sample_counts: np.ndarray | None = None


def dominant_direction(n: np.ndarray, r: np.ndarray, roughness: np.ndarray) -> np.ndarray:
    """(P, 3) unit: the split sum's lookup direction (shaders/lighting/ibl.glsl
    ``specular_dominant_direction``, Lagarde & de Rousiers 2014): normalize(mix(n, r, s (√s + α))),
    s = 1 − α, α = roughness² (perceptual roughness (P,), unit n and r (P, 3))."""
    alpha = np.asarray(roughness, np.float64)[:, None] ** 2
    s = 1.0 - alpha
    return _unit(n + (r - n) * (s * (np.sqrt(s) + alpha)))


def glossy_reference(position: np.ndarray, normal: np.ndarray, roughness: np.ndarray, camera, meshes_world,
                     ssr_source: np.ndarray, environment, *, samples: int = 256, intensity: float | None = None,
                     pixels=2000, covered: np.ndarray | None = None, seed: int = 0, eps: float = DEFAULT_EPS,
                     visibility_tolerance=DEFAULT_VISIBILITY_TOLERANCE, axis: str | None = None,
                     below_horizon: str = "environment", hit_radiance=None, tolerance: float | None = None,
                     max_samples: int | None = None) -> GlossyReference:
    """Reference for the ``reflection`` AOV: the GGX-lobe mean of the radiance screen space could see.

    position (H, W, 4), normal (H, W, >= 3): the G-buffer AOVs; roughness
    (H, W) perceptual roughness (``material[..., 1]``); camera; meshes_world
    as :func:`mirror_reference`; ssr_source (H, W, >= 3) linear HDR frame;
    environment as :func:`environment_radiance` (with ``intensity``).

    Per evaluated pixel (``pixels``, see :func:`pixel_subset`, within
    ``covered``, default position alpha > 0.5): ``samples`` directions L about
    the lobe's axis from :func:`lobe_directions` (the prefilter's D(h)-sampled
    half vectors with N = V = axis and weights N·L; a per-pixel
    Cranley–Patterson rotation from ``seed``). The axis is the split sum's:
    ``axis="dominant"`` (:func:`dominant_direction`) or ``"mirror"`` (R);
    default the lighting's (``runtime.passes.lighting.DOMINANT_DIRECTION``),
    so that a pixel whose rays all miss has the prefiltered cube's own lobe.
    Each direction is a ray from p + eps·N (the G-buffer normal) cast with
    Embree. Its radiance is ssr_source bilinear at the hit's q where the hit
    is visible on screen (:func:`visible_on_screen`), else the environment
    along L (a miss, or a hit screen space cannot see). reflection = Σ w·L_i;
    on_screen_fraction = Σ w over on-screen samples, to compare with the SSR
    mask.

    Samples below the G-buffer normal's horizon (L·N ≤ 0; their weight is
    ``below_horizon_fraction``): ``below_horizon="environment"`` (default) takes
    the environment along L for them, untraced — what the split sum's prefiltered
    cube counts there, and so what the ``reflection`` AOV stands for (the split
    sum's lobe over the radiance the rays see; no ray leaves a surface into it);
    ``"traced"`` traces them like the others (they hit the pixel's own surface,
    on screen: the receiver seen again, which no estimator of the split sum's
    lobe counts). docs/ssr-measurements.md, "Issue 18", measures the difference.

    ``hit_radiance``: a callable (q (N, 2), hit points (N, 3), unit directions (N, 3)) → (N, 3) radiance
    of the on-screen hits toward the rays (:class:`HitShading`); None: ssr_source at q (their radiance
    toward the camera).

    Convergence (``tolerance``, a relative standard error): a lobe that sees hot spots or highlights is a
    heavy-tailed integrand, and one set of ``samples`` points leaves its pixel tens of per cent off (the
    demo's door view, roughness 0.35–0.5: two 256-sample references differ by 20 % per bin). With a
    tolerance each pixel takes rounds of ``samples`` points, each set with its own rotation, at least
    :data:`MIN_ROUNDS`. Its standard error is the larger of its round means' spread and its samples' own
    (iid) variance (:func:`_round_error`), and it takes further rounds while that error, or that of a pixel
    within :data:`NEIGHBOUR_REACH` pixels of it, exceeds ``tolerance`` × its mean (over the channels' sum)
    and its samples are fewer than ``max_samples`` (default :data:`MAX_ROUNDS` rounds). ``standard_error``
    then holds each pixel's (per channel); without a tolerance it is the one set's error estimated as if its
    points were independent (an upper bound for a stratified set).
    """
    if below_horizon not in ("environment", "traced"):
        raise ValueError(f"below_horizon {below_horizon!r}: expected 'environment' or 'traced'")
    position = np.asarray(position)
    h, w = position.shape[:2]
    base = position[..., 3] > 0.5
    if covered is not None:
        base &= np.asarray(covered, bool)
    evaluated = pixel_subset(base, pixels)
    tracer = _tracer(meshes_world)
    source = np.asarray(ssr_source)[..., :3]
    reflection = np.full((h, w, 3), np.nan)
    on_radiance = np.full((h, w, 3), np.nan)
    fraction = np.full((h, w), np.nan)
    below = np.full((h, w), np.nan)
    error = np.full((h, w, 3), np.nan)
    counts = np.zeros((h, w), np.int64)
    if not evaluated.any():
        return GlossyReference(reflection, fraction, below, evaluated, samples, on_radiance, error, counts)
    p, n, r, origin = _gbuffer_rays(position, normal, camera, evaluated, eps)
    rough = np.asarray(roughness, np.float64)[evaluated]
    if axis is None:
        from runtime.passes.lighting import DOMINANT_DIRECTION
        axis = "dominant" if DOMINANT_DIRECTION else "mirror"
    if axis not in ("dominant", "mirror"):
        raise ValueError(f"axis {axis!r}: expected 'dominant' or 'mirror'")
    if axis == "dominant":
        r = dominant_direction(n, r, rough)
    rng = np.random.default_rng(seed)

    def lobe_round(index: np.ndarray) -> tuple[np.ndarray, ...]:
        """One set of ``samples`` points for the pixels ``index`` (into p): (rgb (P, 3), on-screen rgb (P, 3),
        on-screen weight (P,), weight under the horizon (P,), the set's iid standard error (P, 3))."""
        out = [np.empty((len(index), 3)), np.empty((len(index), 3)), np.empty(len(index)), np.empty(len(index)),
               np.empty((len(index), 3))]
        per_chunk = max(1, _CHUNK_RAYS // samples)
        for start in range(0, len(index), per_chunk):
            s = slice(start, min(start + per_chunk, len(index)))
            px = index[s]
            m = len(px)
            l, wt = lobe_directions(r[px], rough[px], samples, rng)
            o = np.broadcast_to(origin[px, None, :], l.shape).reshape(-1, 3)
            pp = np.broadcast_to(p[px, None, :], l.shape).reshape(-1, 3)
            lf = l.reshape(-1, 3)
            under = np.einsum("pkc,pc->pk", l, n[px]).reshape(-1) <= 0.0
            t, _ = tracer.first_hit(o, lf, points=pp)
            if below_horizon == "environment":
                t[under] = np.inf
            found = np.isfinite(t)
            on = np.zeros(len(t), bool)
            q = np.full((len(t), 2), np.nan)
            if found.any():
                on[found], q[found] = visible_on_screen(pp[found] + lf[found] * t[found, None], camera, tracer,
                                                        visibility_tolerance=visibility_tolerance)
            radiance = np.empty((len(t), 3))
            if on.any():
                radiance[on] = sample_image(source, q[on]) if hit_radiance is None else \
                    hit_radiance(q[on], pp[on] + lf[on] * t[on, None], lf[on])
            if (~on).any():
                radiance[~on] = environment_radiance(environment, lf[~on], intensity)
            radiance = radiance.reshape(m, samples, 3)
            on = on.reshape(m, samples)
            mean = np.einsum("pk,pkc->pc", wt, radiance)
            out[0][s] = mean
            out[1][s] = np.einsum("pk,pkc->pc", wt * on, radiance)
            out[2][s] = (wt * on).sum(axis=1)
            out[3][s] = (wt * under.reshape(m, samples)).sum(axis=1)
            # the weighted mean's variance as if the points were independent: Σ w² (L − mean)² · K / (K − 1)
            spread = np.einsum("pk,pkc->pc", wt * wt, (radiance - mean[:, None, :]) ** 2)
            out[4][s] = np.sqrt(spread * samples / max(samples - 1, 1))
        return tuple(out)

    everyone = np.arange(len(p))
    if tolerance is None:
        rgb, on_rgb, frac, under_w, se = lobe_round(everyone)
        rounds = np.ones(len(p), np.int64)
    else:
        most = max(MIN_ROUNDS, (max_samples or MAX_ROUNDS * samples) // samples)
        totals = [np.zeros((len(p), 3)), np.zeros((len(p), 3)), np.zeros(len(p)), np.zeros(len(p))]
        squares = np.zeros((len(p), 3))  # Σ over rounds of the round mean²
        iid = np.zeros((len(p), 3))  # Σ over rounds of the round's iid variance
        rounds = np.zeros(len(p), np.int64)
        rows, cols = np.nonzero(evaluated)  # the order of p
        active = everyone
        while len(active):
            values = lobe_round(active)
            for total, value in zip(totals, values[:4]):
                total[active] += value
            squares[active] += values[0] ** 2
            iid[active] += values[4] ** 2
            rounds[active] += 1
            se = _round_error(totals[0][active], squares[active], iid[active], rounds[active])
            relative = np.sqrt((se ** 2).sum(axis=1)) / np.maximum(np.abs(totals[0][active]).sum(axis=1)
                                                                  / rounds[active], 1e-30)
            unsettled = np.zeros((h, w), bool)  # the pixels whose own spread asks for more, and their neighbours:
            unsettled[rows[active[relative > tolerance]], cols[active[relative > tolerance]]] = True
            # a bright direction that one pixel's rounds found is in its neighbours' lobes too, rarer
            near = dilate(unsettled, NEIGHBOUR_REACH)[rows, cols]
            active = everyone[(rounds < MIN_ROUNDS) | (near & (rounds < most))]
        k = rounds[:, None].astype(np.float64)
        rgb, on_rgb = totals[0] / k, totals[1] / k
        frac, under_w = totals[2] / rounds, totals[3] / rounds
        se = _round_error(totals[0], squares, iid, rounds)
    reflection[evaluated] = rgb
    on_radiance[evaluated] = on_rgb
    fraction[evaluated] = np.clip(frac, 0.0, 1.0)
    below[evaluated] = np.clip(under_w, 0.0, 1.0)
    error[evaluated] = se
    counts[evaluated] = rounds * samples
    return GlossyReference(reflection, fraction, below, evaluated, samples, on_radiance, error, counts)


def _round_error(total: np.ndarray, squares: np.ndarray, iid: np.ndarray, rounds: np.ndarray) -> np.ndarray:
    """(P, 3) standard error of the mean of ``rounds`` (P,) round means (their sum ``total`` (P, 3), the sum of
    their squares ``squares``, of their iid variances ``iid``): the larger of the rounds' spread and of the
    pooled iid estimate. The spread alone misses a rare bright direction that no round has drawn yet, and a
    round that drew it shows it in its iid variance."""
    k = rounds[:, None].astype(np.float64)
    mean = total / k
    spread = np.maximum(squares / k - mean ** 2, 0.0) / np.maximum(k - 1, 1)
    return np.sqrt(np.maximum(spread, iid / (k * k)))


def in_roughness_bin(roughness, lo: float, hi: float):
    """Whether perceptual ``roughness`` (an array, or one value) lies in the bin (lo, hi): lo − 1/510 ≤ roughness
    < hi − 1/510, half an 8-bit step below each edge, so that a material roughness equal to lo lands in its bin
    whichever way the G-buffer rounds it."""
    half = 0.5 / 255.0
    return (roughness >= lo - half) & (roughness < hi - half)


def reference_noise(reference: "GlossyReference", roughness: np.ndarray, pixels: np.ndarray,
                    bins=((0.1, 0.2), (0.2, 0.35), (0.35, 0.5))) -> dict:
    """The reference's own expected share of :func:`reflection_error`, per bin: Σ √(2/π) · standard error
    (the mean absolute value of a normal error) / Σ |reference|, over the bin's pixels and channels, with
    the bins and pixels of :func:`reflection_error`. A figure measured against the reference is uncertain by
    about this much. Returns {(lo, hi): float} (NaN for an empty bin)."""
    ref = reference.reflection
    rough = np.asarray(roughness, np.float64)
    sel = np.asarray(pixels, bool) & np.isfinite(ref).all(axis=-1) & np.isfinite(reference.standard_error).all(axis=-1)
    out = {}
    for lo, hi in bins:
        b = sel & in_roughness_bin(rough, lo, hi)
        out[(lo, hi)] = float(np.sqrt(2.0 / np.pi) * reference.standard_error[b].sum()
                              / max(np.abs(ref[b]).sum(), 1e-30)) if b.any() else float("nan")
    return out


# ----------------------------------------------------------------------------- glossy error

def reflection_error(reflection: np.ndarray, reference, roughness: np.ndarray, pixels: np.ndarray,
                     bins=((0.1, 0.2), (0.2, 0.35), (0.35, 0.5))) -> dict:
    """Relative error of a ``reflection`` AOV against the glossy reference, per roughness bin.

    reflection (H, W, >= 3) linear RGB; reference a :class:`GlossyReference`
    or its (H, W, 3) ``reflection``; roughness (H, W) perceptual (the material
    AOV, 8-bit steps); pixels (H, W) bool, the pixels judged (intersected
    with the finite reference pixels). A pixel is in bin (lo, hi) as
    :func:`in_roughness_bin` says. error = Σ |a − b| / Σ |b| over the bin's
    pixels and the three channels (a mean absolute error relative to the mean
    reference, not per pixel); NaN for an empty bin.
    Returns {(lo, hi): {"error": float, "pixels": int}}.
    """
    ref = reference.reflection if isinstance(reference, GlossyReference) else np.asarray(reference, np.float64)
    a = np.asarray(reflection, np.float64)[..., :3]
    rough = np.asarray(roughness, np.float64)
    sel = np.asarray(pixels, bool) & np.isfinite(ref).all(axis=-1) & np.isfinite(a).all(axis=-1)
    out = {}
    for lo, hi in bins:
        b = sel & in_roughness_bin(rough, lo, hi)
        count = int(b.sum())
        if count:
            err = float(np.abs(a[b] - ref[b]).sum() / max(np.abs(ref[b]).sum(), 1e-30))
        else:
            err = float("nan")
        out[(lo, hi)] = {"error": err, "pixels": count}
    return out


# ----------------------------------------------------------------------------- the hit's radiance toward the ray

class HitShading:
    """The radiance an on-screen hit sends back along the ray that found it (what a reflection sees).

    ``ssr_source`` at the hit is its radiance toward the *camera*; toward the reflecting point (−d, d
    the ray's unit direction) its view-dependent terms differ. Per hit (world point x, q its pixel
    coordinates, d): L = max(source(q) − env_specular(q) − direct(q) + M(x, −d), 0) + S(x, −d) + Σ lights D(x, −d),
    where (all three bilinear at q, as the source) env_specular is the lighting's environment-specular term
    (toward the camera), direct the lights' term the source holds (:meth:`_direct_image`: Σ lights D toward the
    camera at each pixel's G-buffer point, normal and material, as the lighting pass shades it, evaluated here in
    numpy; bilinear, it is what the bilinear source holds of them however sharp a highlight), S the same
    split-sum term (docs/runtime.md: occlusion 1, prefiltered cube
    along the dominant direction at the shader's lod, trilinear, times F0·A + B from the LUT at n·v)
    and D a light's BRDF × n·l (tests/support/pbr_env.py ``cook_torrance_cos``) times its irradiance
    (:meth:`_irradiance`: 1 / d², a spot's cone falloff and the range window of penumbra_core.records; a
    directional light's colour × intensity) and its visibility at q's pixel (``visibility``, default 1) —
    evaluated here from the scene itself: the hit triangle's mesh (Embree) for the material, its maps sampled
    at the hit's uv as the G-buffer samples them (trilinear over the footprint of the pixel at q:
    tests/support/surface_textures.py), and the normal interpolated from its vertex normals (the normal map
    applied), turned toward the camera; M is the environment's
    multiple-scattering and diffuse terms' change from v_cam to −d (:meth:`_ibl_change`: their (1 − E(n·v)) and
    (1 − e_d(n·v)) weights, the irradiance cube standing for the diffuse cubes). Every light type (point and
    sphere lights from their centre, as the lighting pass shades them). Without an environment the frame must
    be lit by the lights alone (ambient (0, 0, 0): env_specular 0, else ValueError): L = source(q) − direct(q) +
    Σ lights D(x, −d).

    scene: a runtime Scene (meshes, materials, lights, environment); ssr_source, env_specular
    (H, W, >= 3) linear HDR; camera: its eye; gbuffer: the frame's ``position``, ``normal``, ``material`` and
    ``albedo`` AOVs (name → (H, W, >= 3), top row first; needed with lights); visibility: light name → (H, W) the
    light's visibility, top row first (absent: 1); lut: the split-sum LUT (S, S, 2) of the lights' albedos (default the environment's;
    without one the lighting pass's own, ``runtime.passes.lighting.fallback_lut``). Call with q (N, 2),
    points (N, 3), dirs (N, 3) unit → (N, 3) float64 radiance.
    """

    def __init__(self, scene, ssr_source: np.ndarray, env_specular: np.ndarray, camera, tracer=None, *,
                 gbuffer: dict | None = None, visibility: dict | None = None, lut: np.ndarray | None = None):
        self.scene, self.camera = scene, camera
        self.source = np.asarray(ssr_source)[..., :3]
        self.env_specular = np.asarray(env_specular)[..., :3]
        if scene.environment is None and np.abs(self.env_specular).max() > 0.0:
            raise ValueError("HitShading: without an environment the frame must be lit by its lights alone "
                             "(ambient (0, 0, 0)); its env_specular is not 0")
        if lut is None:
            from runtime.passes.lighting import fallback_lut
            lut = fallback_lut() if scene.environment is None else scene.environment.brdf_lut
        self.lut = np.asarray(lut)
        self.visibility = {name: np.asarray(v, np.float64) for name, v in (visibility or {}).items()}
        self.tracer = tracer if tracer is not None else Tracer(scene)
        self.normals = np.concatenate([np.asarray(m.normals, np.float64) for m in scene.meshes])
        self.faces = self.tracer.faces
        self.textures = SurfaceTextures(scene)
        self.lights = [light.normalized() for light in scene.lights]
        if self.lights and gbuffer is None:
            raise ValueError("HitShading: a scene with lights needs the frame's gbuffer (the lights' term of the source)")
        self.direct_image = self._direct_image(gbuffer) if self.lights else np.zeros_like(self.source, np.float64)

    def _surface(self, q, points, dirs) -> Surface:
        """The G-buffer's :class:`tests.support.surface_textures.Surface` at hit points (N, 3) found along unit
        directions (N, 3), seen at pixel coordinates q (N, 2): the hit triangle's (Embree) material with its maps
        at the hit's uv, filtered over the pixel's footprint at q, and the normal interpolated from its vertex
        normals (the normal map applied), turned toward the camera."""
        t, tri = self.tracer.first_hit(points - dirs * 1e-3, dirs)
        tri = np.where(tri >= 0, tri, 0)
        faces = self.faces[tri]
        corners = self.tracer.vertices[faces]
        bary = trimesh.triangles.points_to_barycentric(corners, points)
        n = _unit(np.einsum("pk,pkc->pc", bary, self.normals[faces]))
        eye = np.asarray(self.camera.eye, np.float64)
        back = np.einsum("pc,pc->p", n, eye - points) < 0
        footprint = np.zeros((len(points), 2, 2))
        if self.textures.mapped(tri).any():
            plane_n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
            uv = self.textures.uv_at(faces, bary)
            for axis in range(2):
                d = _pixel_directions(self.camera, q + np.eye(2)[axis])
                along = np.einsum("pc,pc->p", plane_n, points - eye) / np.einsum("pc,pc->p", plane_n, d)
                step_bary = trimesh.triangles.points_to_barycentric(corners, eye + d * along[:, None])
                footprint[:, axis] = self.textures.uv_at(faces, step_bary) - uv
        return self.textures.surface(tri, faces, bary, n, back, footprint)

    def on_flat_triangle(self, points, dirs, tolerance: float = 1e-3) -> np.ndarray:
        """(N,) bool: the hit points (N, 3) (found along the unit directions dirs (N, 3)) lie on a flat triangle
        (its three vertex normals equal: a box's face, a panel, the floor) within ``tolerance`` metres of its
        plane, where a trace's hit normal is exact (a curved surface's is the trace's local model)."""
        points, dirs = np.asarray(points, np.float64), np.asarray(dirs, np.float64)
        t, tri = self.tracer.first_hit(points - dirs * 1e-3, dirs)
        found = tri >= 0
        normals = self.normals[self.faces[np.where(found, tri, 0)]]
        flat = found & np.all(np.abs(normals - normals[:, :1]) < 1e-6, axis=(1, 2))
        return flat & (np.abs(np.where(found, t, np.inf) - 1e-3) < tolerance)

    def _ibl_change(self, surface: Surface, v, v_camera):
        """(N, 3) the multiple-scattering and diffuse terms toward v minus toward v_camera: the irradiance cube
        E/π at n (bilinear, mip 0) times F_ms (E(v_camera) − E(v)) + (1 − metallic) base colour (e_d(v_camera) −
        e_d(v)) (docs/runtime.md; the diffuse cubes' kernel taken as the irradiance cube's)."""
        from tests.support.pbr_env import albedos, lut_lookup, moments_lookup

        env = self.scene.environment
        lut = np.asarray(env.brdf_lut)
        n, rough, metallic, base = surface.normal, surface.roughness, surface.metallic, surface.base_color
        moments = moments_lookup(lut, rough)
        a = {}
        for key, w in (("v", v), ("c", v_camera)):
            mu = np.maximum(np.einsum("pc,pc->p", n, w), 1e-4)
            a[key] = albedos(base, metallic, lut_lookup(lut, mu, rough), moments)
        irradiance = env.intensity * sample_cube(np.asarray(env.irradiance)[..., :3], n)
        weight = a["v"]["f_ms"] * (a["c"]["e_v"] - a["v"]["e_v"])[:, None] \
            + (1.0 - metallic)[:, None] * base * (a["c"]["e_d"] - a["v"]["e_d"])[:, None]
        return weight * irradiance

    def _env_specular(self, surface: Surface, v):
        from tests.support.pbr_env import lut_lookup
        from penumbra_core.ibl import specular_lookup_lod

        env = self.scene.environment
        n, rough = surface.normal, surface.roughness
        r = _unit(2.0 * np.einsum("pc,pc->p", n, v)[:, None] * n - v)
        r = dominant_direction(n, r, rough)
        mips = env.specular
        lod = specular_lookup_lod(rough, len(mips), int(np.asarray(mips[0]).shape[1]))
        lo = np.clip(np.floor(lod).astype(int), 0, len(mips) - 1)
        hi = np.minimum(lo + 1, len(mips) - 1)
        prefiltered = np.zeros((len(n), 3))
        for level in np.unique(np.concatenate([lo, hi])):
            faces = np.asarray(mips[level])[..., :3]
            weight = np.where(lo == level, 1.0 - (lod - lo), 0.0) + np.where((hi == level) & (hi != lo), lod - lo, 0.0)
            weight = np.where((lo == level) & (hi == lo), 1.0, weight)
            on = weight > 0
            if on.any():
                prefiltered[on] += weight[on, None] * sample_cube(faces, r[on])
        ab = lut_lookup(np.asarray(env.brdf_lut), np.maximum(np.einsum("pc,pc->p", n, v), 1e-4), rough)
        m = surface.metallic[:, None]
        f0 = 0.04 * (1.0 - m) + surface.base_color * m
        return env.intensity * prefiltered * (f0 * ab[:, :1] + ab[:, 1:])

    def _irradiance(self, light, points, q):
        """(unit directions toward ``light`` (N, 3), (N, 3) its irradiance at normal incidence times its
        visibility at q's pixel)."""
        from penumbra_core.records import range_window, spot_falloff

        radiance = np.asarray(light.color, np.float64) * light.intensity
        if light.is_directional:
            l = np.broadcast_to(-np.asarray(light.direction, np.float64), points.shape)
            attenuation = np.ones(len(points))
        else:
            to_light = np.asarray(light.position, np.float64) - points
            d = np.linalg.norm(to_light, axis=1)
            l = to_light / d[:, None]
            attenuation = range_window(d, float(light.range)) / d ** 2
            if light.is_spot:
                attenuation = attenuation * spot_falloff(-(l @ np.asarray(light.direction, np.float64)),
                                                         light.inner_cone, light.outer_cone)
        if light.name in self.visibility:
            vis = self.visibility[light.name]
            h, w = vis.shape
            px = np.clip(np.floor(q).astype(int), 0, [w - 1, h - 1])
            attenuation = attenuation * vis[px[:, 1], px[:, 0]]  # q: pixel coordinates, top row first
        return l, attenuation[:, None] * radiance

    def _direct_image(self, gbuffer) -> np.ndarray:
        """(H, W, 3) the lights' term of the source at every covered pixel: Σ lights D toward the camera at the
        pixel's G-buffer point, normal (normalised) and material (metallic, roughness: ``material`` R, G; base colour
        ``albedo``), with the light's visibility at the pixel (0 on the background)."""
        from tests.support.pbr_env import cook_torrance_cos

        position = np.asarray(gbuffer["position"], np.float64)
        h, w = position.shape[:2]
        covered = position[..., 3] > 0.5
        points = position[..., :3][covered]
        n = _unit(np.asarray(gbuffer["normal"], np.float64)[..., :3][covered])
        v = _unit(np.asarray(self.camera.eye, np.float64)[None] - points)
        material = np.asarray(gbuffer["material"], np.float64)[covered]
        base = np.asarray(gbuffer["albedo"], np.float64)[..., :3][covered]
        rows, cols = np.nonzero(covered)
        centres = np.c_[cols + 0.5, rows + 0.5]
        out = np.zeros((h, w, 3))
        for light in self.lights:
            l, irradiance = self._irradiance(light, points, centres)
            out[covered] += cook_torrance_cos(n, v, l, base, material[:, 0], material[:, 1], self.lut) * irradiance
        return out

    def _direct(self, surface: Surface, v, points, q):
        from tests.support.pbr_env import cook_torrance_cos

        out = np.zeros((len(points), 3))
        for light in self.lights:
            l, irradiance = self._irradiance(light, points, q)
            brdf = cook_torrance_cos(surface.normal, v, l, surface.base_color, surface.metallic, surface.roughness,
                                     self.lut)
            out += brdf * irradiance
        return out

    def __call__(self, q, points, dirs) -> np.ndarray:
        q, points, dirs = (np.asarray(a, np.float64) for a in (q, points, dirs))
        lit = sample_image(self.source, q)
        if len(points) == 0:
            return lit
        surface = self._surface(q, points, dirs)
        v_ray = -dirs
        v_cam = _unit(np.asarray(self.camera.eye, np.float64)[None] - points)
        rest = lit - sample_image(self.direct_image, q)
        lights = self._direct(surface, v_ray, points, q)
        if self.scene.environment is None:
            return rest + lights
        out = (np.maximum(rest - sample_image(self.env_specular, q) + self._ibl_change(surface, v_ray, v_cam), 0.0)
               + self._env_specular(surface, v_ray) + lights)
        return out
