"""The "four textures" debug view (AOV ``debug4``): four buffers of the last frame in quadrants.

The debug mode that shows the shadow masks of both algorithms (docs/techniques.md, "The demo location"). With
H = the first light drawn with a hard method (``volume``, ``map``, ``izb``)
and S = the first light drawn with ``soft`` (else ``wedge``, else ``pcss``):

| quadrant | buffer |
|---|---|
| top left | H's ``mask`` R: 1 (white) in its hard shadow, 0 lit |
| top right | S's ``mask`` R: for ``soft`` the gradient's input, 1 umbra, 0.5 penumbra (the wedges), 0 lit; for ``wedge`` its coverage buffer, 0.5 + 0.5 x the wedges' summed occluded fraction (grey: no correction; brighter: the wedges darken around the hard shadow; darker: they lighten inside it) |
| bottom left | S's gradient (``soft`` only), on penumbra pixels: red R_light, green R_shadow, each / the search radius; blue where no umbra was within reach and the hard-mask disk decided; for ``wedge`` its hard shadow (white where the centre's winding number is not 0) |
| bottom right | S's ``visibility`` (1 white lit ... 0 black) |

A missing light leaves its quadrants black. Each quadrant is its buffer
resampled (nearest) to half the frame's size; values are written as 8-bit
grey (value x 255, clamped, no transfer curve). The result is (H, W, 3)
uint8 (written as ``debug4.png``).
"""

from __future__ import annotations

import numpy as np

from runtime.gl.readback import read_texture

HARD_METHODS = ("volume", "map", "izb")
SOFT_METHODS = ("soft", "wedge", "pcss")


def _pick(renderer, methods) -> str | None:
    for wanted in methods:
        for light in renderer.scene.lights:
            if renderer.methods.get(light.name) == wanted:
                return light.name
    return None


def _quadrant(image: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    h, w = shape
    rows = (np.arange(h) * image.shape[0]) // h
    cols = (np.arange(w) * image.shape[1]) // w
    picked = np.asarray(image, np.float32)[rows][:, cols]
    if picked.ndim == 2:
        picked = np.repeat(picked[:, :, None], 3, axis=2)
    return np.clip(np.nan_to_num(picked, nan=0.0) * 255.0 + 0.5, 0, 255).astype(np.uint8)


def quadrant_buffers(renderer) -> dict[str, np.ndarray | None]:
    """The four buffers as float (H, W) or (H, W, 3) arrays, None where the light is missing."""
    width, height = renderer.size
    hard, soft = _pick(renderer, HARD_METHODS), _pick(renderer, SOFT_METHODS)
    out: dict[str, np.ndarray | None] = {"top_left": None, "top_right": None, "bottom_left": None,
                                         "bottom_right": None}
    if hard is not None:
        out["top_left"] = renderer.aov(f"mask:{hard}")[:, :, 0]
    if soft is not None:
        out["top_right"] = renderer.aov(f"mask:{soft}")[:, :, 0]
        out["bottom_right"] = renderer.aov(f"visibility:{soft}")
        shadow = renderer.shadow_passes[soft]
        gradient = shadow.textures.get("gradient")
        coverage = getattr(shadow, "buffers", {}).get("coverage")
        if coverage is not None:  # wedge: its coverage buffer and hard shadow
            c = read_texture(coverage).astype(np.float32)
            out["top_right"] = np.clip(0.5 + 0.5 * c[:, :, 0], 0.0, 1.0)
            out["bottom_left"] = np.repeat((np.round(c[:, :, 1]) != 0).astype(np.float32)[:, :, None], 3, axis=2)
        if gradient is not None:
            g = read_texture(gradient).astype(np.float32)
            radius = np.maximum(g[:, :, 2], 1e-6)
            rgb = np.zeros((height, width, 3), np.float32)
            rgb[:, :, 0] = np.where(g[:, :, 2] > 0, g[:, :, 0] / radius, 0.0)
            rgb[:, :, 1] = np.where(g[:, :, 2] > 0, np.maximum(g[:, :, 1], 0.0) / radius, 0.0)
            rgb[:, :, 2] = (g[:, :, 1] < 0).astype(np.float32)
            out["bottom_left"] = rgb
    return out


def debug4(renderer) -> np.ndarray:
    """(H, W, 3) uint8: the four buffers of :func:`quadrant_buffers` in quadrants."""
    width, height = renderer.size
    top, left = height // 2, width // 2
    shapes = {"top_left": (top, left), "top_right": (top, width - left),
              "bottom_left": (height - top, left), "bottom_right": (height - top, width - left)}
    corners = {"top_left": (0, 0), "top_right": (0, left), "bottom_left": (top, 0), "bottom_right": (top, left)}
    image = np.zeros((height, width, 3), np.uint8)
    for name, buffer in quadrant_buffers(renderer).items():
        h, w = shapes[name]
        if buffer is None or h == 0 or w == 0:
            continue
        i, j = corners[name]
        image[i : i + h, j : j + w] = _quadrant(buffer, (h, w))
    return image
