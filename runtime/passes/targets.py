"""Screen-sized render targets, made the same way by every pass that writes them."""

from __future__ import annotations

from collections.abc import Iterable

import moderngl

#: The outputs of every shadow pass: RG16F mask (R class, G strength) and R32F visibility.
SHADOW_TARGETS = (("mask", 2, "f2"), ("visibility", 1, "f4"))


class ShadowOutputs:
    """What every shadow pass shares: its screen targets as ``textures`` (``mask`` RG16F,
    ``visibility`` R32F, plus any pass-specific ones) and the frame-size check of ``run``."""

    _targets: dict[str, moderngl.Texture]
    size: tuple[int, int]

    @property
    def textures(self) -> dict[str, moderngl.Texture]:
        """name -> texture: ``mask`` (RG16F) and ``visibility`` (R32F) and the pass's own targets."""
        return dict(self._targets)

    def check_size(self, camera) -> None:
        """Refuse a camera whose image size is not the one the pass's targets were made for."""
        if tuple(camera.size) != tuple(self.size):
            raise ValueError(f"camera size {camera.size} != pass size {self.size}")


def screen_targets(ctx: moderngl.Context, size: tuple[int, int],
                   layout: Iterable[tuple[str, int, str]]) -> dict[str, moderngl.Texture]:
    """One (W, H) texture per (name, components, dtype), nearest-filtered and clamped
    (they are read texel by texel). The caller owns and releases them."""
    targets: dict[str, moderngl.Texture] = {}
    try:
        for name, components, dtype in layout:
            texture = ctx.texture(size, components, dtype=dtype)
            texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            texture.repeat_x = texture.repeat_y = False
            targets[name] = texture
    except BaseException:
        for texture in targets.values():
            texture.release()
        raise
    return targets
