"""A still image whose glossy reflections converge: several frames of the SSR steps and the composite, each with
its lobe samples moved, averaged (docs/ssr.md, "A still image that converges").

One frame integrates a pixel's lobe from a fixed set of 16 points (its 4 × 4 block's rays). Frame k moves every
point of the set by the k-th point of the R2 sequence (Roberts 2018: the plastic number's powers, a low-discrepancy
sequence in [0, 1)², mod 1), so that each stratum of the lobe is sampled at another place each frame while the
block keeps holding one point a stratum. Frame 0 is unmoved: one frame is the frame as rendered without this.
"""

from __future__ import annotations

import numpy as np

#: 1 / φ₂ and 1 / φ₂², φ₂ the plastic number (x³ = x + 1): the R2 sequence's steps
R2_STEPS = (0.7548776662466927, 0.5698402909980532)
#: what the composite writes that depends on the lobe samples (the frame's later passes read them)
AVERAGED_OUTPUTS = ("beauty", "reflection")


def sample_shifts(frames: int) -> list[tuple[float, float]]:
    """The lobe samples' shift (2,) of frames 0 … ``frames`` − 1, each in [0, 1)²; frame 0's is (0, 0)."""
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    return [((k * R2_STEPS[0]) % 1.0, (k * R2_STEPS[1]) % 1.0) for k in range(frames)]


def run_averaged(ssr, composite, run_steps, frames: int) -> None:
    """Run ``run_steps()`` (the SSR steps through the composite's) ``frames`` times, each with the next of
    :func:`sample_shifts` on ``ssr`` (an :class:`runtime.passes.ssr.SSRPass`, its history reset so that every
    pixel traces), then leave the mean of each of :data:`AVERAGED_OUTPUTS` (RGBA32F) in ``composite``'s outputs
    for the passes after it; the pass's shift is (0, 0) and its history reset again afterwards."""
    textures = [composite.resources[name] for name in AVERAGED_OUTPUTS]
    sums = None
    try:
        for shift in sample_shifts(frames):
            ssr.sample_shift = shift
            ssr.reset_history()
            run_steps()
            images = [np.frombuffer(texture.read(), np.float32).astype(np.float64) for texture in textures]
            sums = images if sums is None else [total + image for total, image in zip(sums, images)]
    finally:
        ssr.sample_shift = (0.0, 0.0)
        ssr.reset_history()  # the history holds moved samples: the next frame traces anew
    for texture, total in zip(textures, sums):
        texture.write((total / frames).astype(np.float32).tobytes())
