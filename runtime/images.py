"""Writing AOVs: OpenEXR for linear data, PNG for display images.

Both writers are small and dependency-free so that the runtime stays lean
(numpy + moderngl + PyOpenGL): EXR as single-part scanline images with 32-bit
float channels and no compression, PNG as 8-bit RGB(A) with zlib. Arrays are
(H, W, C) with the top row first, as everywhere in Penumbra.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from runtime.errors import PenumbraError

EXR_MAGIC = 20000630
_CHANNEL_NAMES = {1: ("Y",), 2: ("R", "G"), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}


def _as_hwc(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3 or image.shape[2] not in _CHANNEL_NAMES or 0 in image.shape:
        raise ValueError(f"expected an (H, W) or (H, W, 1..4) image, got shape {image.shape}")
    return image


def _attribute(name: str, kind: str, value: bytes) -> bytes:
    return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(value)) + value


def exr_bytes(image: np.ndarray, channel_names: tuple[str, ...] | None = None) -> bytes:
    """An uncompressed scanline OpenEXR file of float32 channels.

    ``image`` (H, W) or (H, W, C), C in 1..4; names default to Y / RG / RGB / RGBA.
    Channels are stored alphabetically, as the format requires.
    """
    image = _as_hwc(np.asarray(image, dtype=np.float32))
    height, width, count = image.shape
    names = channel_names or _CHANNEL_NAMES[count]
    if len(names) != count:
        raise ValueError(f"{count} channels but {len(names)} names")
    order = sorted(range(count), key=lambda i: names[i])
    channels = b"".join(names[i].encode() + b"\0" + struct.pack("<iBBBBii", 2, 0, 0, 0, 0, 1, 1) for i in order)
    box = struct.pack("<iiii", 0, 0, width - 1, height - 1)
    header = b"".join([
        struct.pack("<ii", EXR_MAGIC, 2),
        _attribute("channels", "chlist", channels + b"\0"),
        _attribute("compression", "compression", b"\0"),
        _attribute("dataWindow", "box2i", box),
        _attribute("displayWindow", "box2i", box),
        _attribute("lineOrder", "lineOrder", b"\0"),
        _attribute("pixelAspectRatio", "float", struct.pack("<f", 1.0)),
        _attribute("screenWindowCenter", "v2f", struct.pack("<ff", 0.0, 0.0)),
        _attribute("screenWindowWidth", "float", struct.pack("<f", 1.0)),
        b"\0",
    ])
    # Each scanline: y, byte count, then each channel's row in channel-list order.
    rows = np.ascontiguousarray(image[:, :, order].transpose(0, 2, 1)).astype("<f4")
    line_bytes = width * count * 4
    first = len(header) + 8 * height
    offsets = np.arange(height, dtype=np.uint64) * np.uint64(8 + line_bytes) + np.uint64(first)
    lines = bytearray()
    for y in range(height):
        lines += struct.pack("<ii", y, line_bytes)
        lines += rows[y].tobytes()
    return header + offsets.astype("<u8").tobytes() + bytes(lines)


def png_bytes(image: np.ndarray) -> bytes:
    """An 8-bit PNG of (H, W), (H, W, 3) or (H, W, 4) uint8 pixels (already display-encoded)."""
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise ValueError(f"PNG pixels must be uint8, got {image.dtype}")
    image = _as_hwc(image)
    height, width, count = image.shape
    if count == 2:
        image = np.concatenate([image[:, :, :1]] * 3 + [image[:, :, 1:]], axis=2)
        count = 4
    color_type = {1: 0, 3: 2, 4: 6}[count]
    raw = np.concatenate([np.zeros((height, 1), np.uint8), image.reshape(height, width * count)], axis=1)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", width, height, 8, color_type, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw.tobytes(), 6))
            + chunk(b"IEND", b""))


def write_image(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` (via a temporary file, so a reader never sees half an image)."""
    temporary = path.with_name(path.name + ".tmp")
    try:
        temporary.write_bytes(data)
        temporary.replace(path)
    except OSError as exc:
        temporary.unlink(missing_ok=True)
        raise PenumbraError(f"{path}: cannot write image: {exc.strerror}") from exc


def srgb8_to_linear(encoded: np.ndarray) -> np.ndarray:
    """sRGB-encoded uint8 → linear float64 in [0, 1] (IEC 61966-2-1 piecewise curve)."""
    c = np.asarray(encoded, dtype=np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, np.power((c + 0.055) / 1.055, 2.4))


def linear_to_srgb8(linear: np.ndarray) -> np.ndarray:
    """Linear [0, 1] values → sRGB-encoded uint8 (IEC 61966-2-1 piecewise curve)."""
    x = np.clip(np.nan_to_num(linear, nan=0.0), 0.0, 1.0)
    encoded = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    return np.round(encoded * 255.0).astype(np.uint8)
