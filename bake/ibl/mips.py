"""The box mip chain of a radiance cube: the source every filtered lookup of the bake reads."""

from __future__ import annotations

import numpy as np

from bake.ibl.cube import texel_solid_angles


def box_mip_chain(cube: np.ndarray, smallest: int = 1) -> list[np.ndarray]:
    """Mip chain of a (6, n, n, C) cube down to ``smallest``² faces (n a power of two).

    Each level averages 2 × 2 children weighted by their solid angle, so every
    level holds the same radiant power Σ L·ω as the one above (the box filter
    that filtered importance sampling assumes). float32.
    """
    mips = [np.asarray(cube, dtype=np.float32)]
    while mips[-1].shape[1] > smallest:
        prev = mips[-1]
        n = prev.shape[1]
        if n % 2:
            raise ValueError(f"cube face size {cube.shape[1]} is not a power of two")
        w = texel_solid_angles(n)[None, :, :, None]
        weighted = (prev * w).reshape(6, n // 2, 2, n // 2, 2, -1).sum(axis=(2, 4))
        total = w.reshape(1, n // 2, 2, n // 2, 2, 1).sum(axis=(2, 4))
        mips.append((weighted / total).astype(np.float32))
    return mips
