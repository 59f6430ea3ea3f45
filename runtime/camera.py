"""Camera matrices: right-handed view looking down -Z, perspective with an infinite far plane.

Convention: matrices are float32 numpy (4, 4) arrays in the usual
mathematical (row-major) layout acting on column vectors, ``p_clip = M @ p``.
GLSL ``mat4`` is column-major, so upload ``M.T`` (``gl_bytes(M)`` does that);
``u_view_proj * vec4(p, 1.0)`` in a shader then equals ``M @ p`` here.

Projection: OpenGL clip space (NDC z in [-1, 1], window depth
``0.5 * z_ndc + 0.5``), far plane at infinity: a point at view depth -z maps to
window depth ``1 - near / z`` and a direction (w = 0) maps to depth exactly 1.
Pixel (i, j) = (row from the top, column) samples the centre of the pixel, as
GL rasterization does: NDC x = (2 (j + 0.5) / W) - 1, y = 1 - 2 (i + 0.5) / H.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from runtime.scene import View


def _normalize(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n == 0.0 or not np.isfinite(n):
        raise ValueError(f"cannot normalize {v}")
    return v / n


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """(4, 4) float32 world -> view: eye at the origin, target on -Z, up roughly +Y."""
    eye = np.asarray(eye, np.float64)
    forward = _normalize(np.asarray(target, np.float64) - eye)
    side = np.cross(forward, np.asarray(up, np.float64))
    if np.linalg.norm(side) < 1e-9:  # looking along up: pick another up
        side = np.cross(forward, np.array([0.0, 0.0, 1.0]) if abs(forward[1]) > 0.9 else np.array([0.0, 1.0, 0.0]))
    side = _normalize(side)
    true_up = np.cross(side, forward)
    m = np.identity(4)
    m[0, :3], m[1, :3], m[2, :3] = side, true_up, -forward
    m[:3, 3] = -m[:3, :3] @ eye
    return m.astype(np.float32)


def perspective_infinite(fov_y_deg: float, aspect: float, near: float) -> np.ndarray:
    """(4, 4) float32 view -> clip, vertical field of view in degrees, far plane at infinity."""
    if not (0.0 < fov_y_deg < 180.0) or near <= 0.0 or aspect <= 0.0:
        raise ValueError(f"bad projection fov={fov_y_deg} aspect={aspect} near={near}")
    f = 1.0 / np.tan(np.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = -1.0
    m[2, 3] = -2.0 * near
    m[3, 2] = -1.0
    return m.astype(np.float32)


def gl_bytes(m: np.ndarray) -> bytes:
    """Bytes of a (4, 4) matrix for a GLSL mat4 uniform (column-major)."""
    return np.ascontiguousarray(np.asarray(m, np.float32).T).tobytes()


@dataclass(frozen=True)
class Camera:
    """A pinhole camera for an image of ``size`` = (W, H) pixels.

    eye (3,) float64 world metres; view, proj, view_proj (4, 4) float32 (see module doc).
    """

    eye: np.ndarray
    view: np.ndarray
    proj: np.ndarray
    size: tuple[int, int]
    fov: float
    near: float

    @classmethod
    def from_view(cls, view: View, size: tuple[int, int]) -> Camera:
        return cls.look(view.eye, view.target, size, view.fov, view.near, view.up)

    @classmethod
    def look(cls, eye, target, size, fov=50.0, near=0.05, up=(0.0, 1.0, 0.0)) -> Camera:
        w, h = int(size[0]), int(size[1])
        return cls(
            eye=np.asarray(eye, np.float64),
            view=look_at(eye, target, up),
            proj=perspective_infinite(fov, w / h, near),
            size=(w, h),
            fov=float(fov),
            near=float(near),
        )

    @property
    def view_proj(self) -> np.ndarray:
        """(4, 4) float32 world -> clip."""
        return (self.proj.astype(np.float64) @ self.view.astype(np.float64)).astype(np.float32)

    @cached_property
    def view_planes(self) -> np.ndarray:
        """(5, 4) float64 planes (a, b, c, d) of the view region, inside where a x + b y + c z + d >= 0:
        the four side planes of the frustum (clip rows w ± x, w ± y) and the eye plane (w >= 0); computed
        once per camera (the culling tests every caster of every pass against them, runtime/culling.py)."""
        m = self.view_proj.astype(np.float64)
        planes = np.stack([m[3] + m[0], m[3] - m[0], m[3] + m[1], m[3] - m[1], m[3]])
        return planes / np.linalg.norm(planes[:, :3], axis=1, keepdims=True)

    def pixel_rays(self) -> np.ndarray:
        """(H, W, 3) float64 unit world directions through the pixel centres, top row first."""
        w, h = self.size
        j = (np.arange(w) + 0.5) / w * 2.0 - 1.0
        i = 1.0 - (np.arange(h) + 0.5) / h * 2.0
        x, y = np.meshgrid(j / self.proj[0, 0], i / self.proj[1, 1])
        d_view = np.stack([x, y, -np.ones_like(x)], axis=-1)
        rot = self.view[:3, :3].astype(np.float64)  # world -> view rotation
        d = d_view @ rot  # = (rot.T @ d_view.T).T
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def project(self, points) -> np.ndarray:
        """(N, 2) float64 pixel coordinates (x right, y down from the top edge) of world points."""
        p = np.asarray(points, np.float64).reshape(-1, 3)
        clip = np.c_[p, np.ones(len(p))] @ self.view_proj.astype(np.float64).T
        ndc = clip[:, :2] / clip[:, 3:4]
        w, h = self.size
        return np.c_[(ndc[:, 0] + 1.0) * 0.5 * w, (1.0 - ndc[:, 1]) * 0.5 * h]


def view_depth(position: np.ndarray, camera: Camera) -> np.ndarray:
    """(H, W) float32 view-space depth in metres (distance along the view axis); +inf where uncovered."""
    points = position[:, :, :3].astype(np.float64)
    view = camera.view.astype(np.float64)
    depth = -(points @ view[2, :3] + view[2, 3])
    return np.where(position[:, :, 3] > 0.0, depth, np.inf).astype(np.float32)
