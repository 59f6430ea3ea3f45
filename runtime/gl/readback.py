"""Reading textures back into numpy (tests, AOV export). moderngl only; no raw GL."""

from __future__ import annotations

import moderngl
import numpy as np

_DTYPES = {"f1": np.uint8, "f2": np.float16, "f4": np.float32, "u1": np.uint8, "u2": np.uint16,
           "u4": np.uint32, "i1": np.int8, "i2": np.int16, "i4": np.int32}


def read_texture(tex: moderngl.Texture) -> np.ndarray:
    """(H, W, C) array of a 2D texture's level 0, top row first (dtype from the texture: f4 -> float32, f2 -> float16, f1 -> uint8)."""
    w, h = tex.size
    c = tex.components
    dtype = np.float32 if tex.depth else _DTYPES[tex.dtype]
    data = np.frombuffer(tex.read(alignment=1), dtype=dtype).reshape(h, w, c)
    return data[::-1].copy()
