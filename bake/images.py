"""Reading texture images through OpenImageIO (the I/O edge of the texture bake)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bake.deps import require
from runtime.errors import PenumbraError


def read_texture(path: Path, what: str) -> np.ndarray:
    """Read an 8-bit texture as (H, W, 4) uint8 RGBA, top row first.

    Grey is broadcast to RGB; a missing alpha becomes 255. Values are stored as
    in the file: base colour maps stay sRGB-encoded, data maps stay linear.
    """
    oiio = require("OpenImageIO", "reading textures")
    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise PenumbraError(f"{what}: cannot read image: {oiio.geterror()}")
    try:
        pixels = image.read_image(format="uint8")
    finally:
        image.close()
    if pixels is None or pixels.ndim != 3 or pixels.shape[0] == 0 or pixels.shape[1] == 0:
        raise PenumbraError(f"{what}: cannot decode image pixels")
    channels = pixels.shape[2]
    if channels in (1, 2):
        grey, alpha = pixels[..., :1], pixels[..., 1:2] if channels == 2 else None
        pixels = np.concatenate([grey, grey, grey] + ([alpha] if alpha is not None else []), axis=2)
        channels = pixels.shape[2]
    if channels == 3:
        pixels = np.concatenate([pixels, np.full(pixels.shape[:2] + (1,), 255, np.uint8)], axis=2)
    return np.ascontiguousarray(pixels[..., :4], dtype=np.uint8)
