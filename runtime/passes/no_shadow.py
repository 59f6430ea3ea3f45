"""``shadow = "none"``: a light that every point sees (mask 0, visibility 1)."""

from __future__ import annotations

import moderngl
import numpy as np

from runtime.passes.targets import ShadowOutputs


class NoShadowPass(ShadowOutputs):
    reads = ()
    writes = ("mask", "visibility")

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int]):
        w, h = int(size[0]), int(size[1])
        self._targets = {
            "mask": ctx.texture((w, h), 2, np.zeros((h, w, 2), np.float16).tobytes(), dtype="f2"),
            "visibility": ctx.texture((w, h), 1, np.ones((h, w), np.float32).tobytes(), dtype="f4"),
        }
        for texture in self._targets.values():
            texture.filter = (moderngl.NEAREST, moderngl.NEAREST)

    def run(self, camera) -> None:
        """Nothing to do: the textures are constant."""

    def release(self) -> None:
        for texture in self._targets.values():
            texture.release()
        self._targets = {}
