"""The box mip chain of a radiance cube: the source every filtered lookup of the bake reads.

:func:`box_mip_chain` lives in :mod:`penumbra_core.ibl` (the runtime builds the same chain for the
importance-sampled environment specular); it is re-exported here for the bake.
"""

from __future__ import annotations

from penumbra_core.ibl import box_mip_chain

__all__ = ["box_mip_chain"]
