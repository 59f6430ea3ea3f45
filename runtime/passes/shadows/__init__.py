"""Shadow methods: one :class:`~runtime.passes.shadows.base.ShadowPass` subclass per module,
shaders in ``shaders/shadows/<method>/`` (shared includes in ``shaders/shadows/common/``).

:data:`SHADOW_PASSES` maps each method of :data:`runtime.scene.SHADOW_METHODS` to its class;
every class is built as ``cls(ctx, gpu_scene, resources, light, **params)``. ``blur.py``
is the blurred-hard-shadow baseline of the measurements, not a method.
"""

from __future__ import annotations

from runtime.passes.shadows.base import ShadowPass
from runtime.passes.shadows.izb import IrregularZBufferPass
from runtime.passes.shadows.map import ShadowMapPass
from runtime.passes.shadows.none import NoShadowPass
from runtime.passes.shadows.pcss import PCSSPass
from runtime.passes.shadows.soft import SoftShadowPass
from runtime.passes.shadows.volume import ShadowVolumePass
from runtime.passes.shadows.wedge import WedgeShadowPass

#: method -> pass class (keys: runtime.scene.SHADOW_METHODS, in that order)
SHADOW_PASSES: dict[str, type[ShadowPass]] = {
    "volume": ShadowVolumePass,
    "soft": SoftShadowPass,
    "wedge": WedgeShadowPass,
    "izb": IrregularZBufferPass,
    "map": ShadowMapPass,
    "pcss": PCSSPass,
    "none": NoShadowPass,
}
