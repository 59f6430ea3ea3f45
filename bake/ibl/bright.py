"""The firefly split: the brightest texels of a radiance cube, taken out to be integrated exactly.

Sampling a cube that holds a small, very bright source (a sun) gives
fireflies; :func:`split_bright` clamps it and keeps the excess as a sparse
list that the irradiance and the specular prefilter sum exactly (docs/ibl.md).
The split lives in :mod:`penumbra_core.ibl` (the runtime's importance-sampled
specular splits its skybox the same way); this module re-exports it for the bake.
"""

from __future__ import annotations

from penumbra_core.ibl import BrightTexels, mean_brightness, split_bright

__all__ = ["BrightTexels", "mean_brightness", "split_bright"]
