"""Reading texture and environment images through OpenImageIO (the I/O edge of the texture and IBL bakes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bake.deps import require
from bake.ibl import environment_layout
from penumbra_core.errors import PenumbraError


def read_texture(path: Path, what: str) -> np.ndarray:
    """Read an 8-bit texture as (H, W, 4) uint8 RGBA, top row first.

    Grey is broadcast to RGB; a missing alpha becomes 255. Values are stored as
    in the file: base colour maps stay sRGB-encoded, data maps stay linear.
    """
    oiio = require("OpenImageIO", "reading textures")
    # Keep the stored (unassociated) colour: by default OIIO premultiplies PNG colour by alpha,
    # which would darken every texel that is not opaque.
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    image = oiio.ImageInput.open(str(path), config)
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


#: Largest negative value, relative to the image's mean, that is taken for compression noise
#: and clamped to 0; anything more negative is refused (docs/ibl.md, "Input").
NEGATIVE_TOLERANCE = 1e-3

def read_environment(path: Path, what: str) -> np.ndarray:
    """Read an HDR environment as (H, W, 3) float32 linear radiance, top row first.

    The layout follows from the shape (:func:`environment_layout`): an
    equirect 2:1 or a horizontal / vertical cross (docs/ibl.md). Refused with a
    one-line :class:`PenumbraError` naming ``what``: another aspect, integer
    (LDR) pixels, NaN or infinite values, negative values beyond compression
    noise (:data:`NEGATIVE_TOLERANCE` × the mean; those are clamped to 0).
    Grey is broadcast to RGB, alpha is dropped.
    """
    oiio = require("OpenImageIO", "reading environment maps")
    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise PenumbraError(f"{what}: cannot read image: {oiio.geterror().strip()}")
    try:
        spec = image.spec()
        formats = list(spec.channelformats) or [spec.format]
        integer = [f for f in formats if f.basetype not in (oiio.HALF, oiio.FLOAT, oiio.DOUBLE)]
        if integer:
            raise PenumbraError(f"{what}: looks like an LDR image ({integer[0]} pixels); "
                                f"an HDR .exr/.hdr is needed (linear float radiance)")
        width, height = spec.width, spec.height
        if environment_layout(width, height) is None:
            raise PenumbraError(f"{what}: {width}×{height} is neither an equirect 2:1, a horizontal cross 4:3 "
                                f"nor a vertical cross 3:4")
        pixels = image.read_image(format="float")
    finally:
        image.close()
    if pixels is None or pixels.ndim != 3 or pixels.shape[:2] != (height, width):
        raise PenumbraError(f"{what}: cannot decode image pixels")
    channels = pixels.shape[2]
    if channels < 3:
        pixels = np.repeat(pixels[..., :1], 3, axis=2)
    pixels = np.ascontiguousarray(pixels[..., :3], dtype=np.float32)
    bad = ~np.isfinite(pixels)
    if bad.any():
        row, column = np.argwhere(bad.any(axis=2))[0]
        raise PenumbraError(f"{what}: {int(bad.sum())} NaN or infinite values (first at row {row}, column {column}); "
                            f"the environment must be finite")
    negative = pixels < 0
    if negative.any():
        tolerance = NEGATIVE_TOLERANCE * float(np.abs(pixels).mean(dtype=np.float64))
        large = pixels < -tolerance
        if large.any():
            row, column = np.argwhere(large.any(axis=2))[0]
            raise PenumbraError(f"{what}: {int(large.sum())} negative values (first at row {row}, column {column}, "
                                f"{float(pixels[row, column].min()):g}); radiance must be ≥ 0")
        pixels = np.maximum(pixels, 0.0)
    return pixels
