"""``shadow = "none"``: a light that every point sees (mask 0, visibility 1).

Reads nothing (``inputs`` is empty; the size comes from ``resources["position"]``);
writes the outputs of every shadow pass (runtime/passes/shadows/base.py), filled
once at construction: ``mask`` 0 (lit), ``visibility`` 1.
"""

from __future__ import annotations

from collections.abc import Mapping

import moderngl
import numpy as np

from runtime.gpu_scene import GpuScene
from runtime.passes.shadows.base import ShadowPass
from runtime.scene import LIGHT_TYPES, Light


class NoShadowPass(ShadowPass):
    method = "none"
    inputs = ()
    light_types = LIGHT_TYPES

    def __init__(self, ctx: moderngl.Context, gpu_scene: GpuScene | None, resources: Mapping, light: Light, *,
                 instanced: bool = True):
        super().__init__(ctx, gpu_scene, resources, light, instanced=instanced)  # draws nothing either way
        w, h = self.size
        with self.gl.creating():
            self._targets = self.gl.textures(self.local_outputs, self.size)
            self._targets["mask"].write(np.zeros((h, w, 2), np.float16).tobytes())
            self._targets["visibility"].write(np.ones((h, w), np.float32).tobytes())

    def draw(self, camera) -> None:
        """Nothing to do: the textures are constant."""
