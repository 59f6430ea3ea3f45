"""IBL conventions as the runtime spells them (``runtime.ibl.FACE_AXES``, ``face_directions``, ...).

The cube-face table and the roughness ↔ mip mapping are shared with the
bake, so they live in :mod:`penumbra_core.ibl` (docs/ibl.md); this module
re-exports them.
"""

from penumbra_core.ibl import (FACE_AXES, FACE_NAMES, face_directions, mip_for_roughness, roughness_for_mip,
                               specular_lookup_lod)

__all__ = ["FACE_AXES", "FACE_NAMES", "face_directions", "mip_for_roughness", "roughness_for_mip",
           "specular_lookup_lod"]
