"""Glossy screen-space reflections (docs/ssr.md).

- :class:`SSRPass` (``"ssr"``): pixel classes and Hi-Z pyramid, trace (the
  mirror ray, or one GGX lobe ray on glossy pixels; on rough, nearly flat ones
  one per 2 × 2 pixels at half resolution; 4 or 16 on those whose surface turns fast,
  :mod:`runtime.passes.ssr.multi`), reflection mip chain; writes ``ssr``
  and ``ssr_hit``;
- :class:`ReflectionCompositePass` (``"composite"``, always in the frame):
  the prefiltered environment corrected by what the rays hit (mip-blended on
  mirror-ray pixels, resolved over the 4 × 4 block of pixels or of
  half-resolution texels on glossy ones) under the split-sum weight, one
  program per pixel class; writes ``beauty`` and ``reflection``.
"""

from runtime.passes.ssr.composite import ReflectionCompositePass
from runtime.passes.ssr.hiz import HiZPyramid
from runtime.passes.ssr.mips import ReflectionMips
from runtime.passes.ssr.trace import SSRPass

__all__ = ["SSRPass", "ReflectionCompositePass", "HiZPyramid", "ReflectionMips"]
