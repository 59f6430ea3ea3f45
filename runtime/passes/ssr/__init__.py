"""Glossy screen-space reflections (docs/ssr.md).

- :class:`SSRPass` (``"ssr"``): Hi-Z pyramid, trace, reflection mip chain;
  writes ``ssr`` and ``ssr_hit``;
- :class:`ReflectionCompositePass` (``"composite"``, always in the frame):
  blends the SSR mips with the prefiltered environment under the split-sum
  weight and writes ``beauty`` and ``reflection``.
"""

from runtime.passes.ssr.composite import ReflectionCompositePass
from runtime.passes.ssr.hiz import HiZPyramid
from runtime.passes.ssr.mips import ReflectionMips
from runtime.passes.ssr.trace import SSRPass

__all__ = ["SSRPass", "ReflectionCompositePass", "HiZPyramid", "ReflectionMips"]
