"""The irradiance cube, E/π, by direct cosine convolution of a radiance mip."""

from __future__ import annotations

import numpy as np

from bake.ibl.bright import BrightTexels
from penumbra_core.ibl import face_directions, texel_solid_angles


def irradiance_cube(mips: list[np.ndarray], size: int = 32, source_size: int = 32,
                    bright: "BrightTexels | None" = None, chunk: int = 512) -> np.ndarray:
    """(6, size, size, C) float32 E/π by direct cosine convolution.

    Uses the level of ``mips`` (a :func:`box_mip_chain`) whose face is
    ``source_size`` (or the base when smaller): E(n)/π = Σ L max(0, n·d) ω / Σ max(0, n·d) ω
    over all its texels (the normalisation puts the discrete value of π in the
    denominator, so a constant environment L gives exactly L), plus, when the
    mips were made from a :func:`split_bright` clamped cube, the exact
    Σ R max(0, n·d) ω / π of its bright excess. No SH truncation: no ringing
    and no negative lobes opposite a bright sun.
    """
    source = next((m for m in mips if m.shape[1] <= source_size), mips[-1])
    m = source.shape[1]
    src_d = face_directions(m).reshape(-1, 3).astype(np.float32)
    src_w = np.tile(texel_solid_angles(m).reshape(-1), 6).astype(np.float32)
    radiance = source.reshape(-1, source.shape[-1]).astype(np.float32)
    normals = face_directions(size).reshape(-1, 3)
    out_d = normals.astype(np.float32)
    out = np.empty((len(out_d), radiance.shape[1]), dtype=np.float32)
    for start in range(0, len(out_d), chunk):
        o = out_d[start:start + chunk]
        cos = (o[:, 0:1] * src_d[None, :, 0] + o[:, 1:2] * src_d[None, :, 1] + o[:, 2:3] * src_d[None, :, 2])
        weight = np.maximum(cos, 0.0) * src_w[None, :]
        out[start:start + chunk] = (np.einsum("os,sc->oc", weight, radiance)
                                    / weight.sum(axis=1, dtype=np.float64)[:, None])
    if bright is not None and bright.count:
        cos = np.maximum(np.einsum("ok,bk->ob", normals, bright.directions), 0.0) * bright.solid_angle[None, :]
        out += (np.einsum("ob,bc->oc", cos, bright.radiance) / np.pi).astype(np.float32)
    return out.reshape(6, size, size, -1)
