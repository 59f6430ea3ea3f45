"""A still image whose glossy reflections converge: several frames of the SSR steps and the composite, each with
its lobe samples moved, averaged (docs/ssr.md, "A still image that converges").

One frame integrates a pixel's lobe from a fixed set of 16 points (its 4 × 4 block's rays). Frame k moves every
point of the set by the k-th point of the R2 sequence (Roberts 2018: the plastic number's powers, a low-discrepancy
sequence in [0, 1)², mod 1), so that each stratum of the lobe is sampled at another place each frame while the
block keeps holding one point a stratum. Frame 0 is unmoved: one frame is the frame as rendered without this.
"""

from __future__ import annotations

import moderngl

from runtime.gl.uniforms import set_uniforms
from runtime.shaderlib import load_compute

#: 1 / φ₂ and 1 / φ₂², φ₂ the plastic number (x³ = x + 1): the R2 sequence's steps
R2_STEPS = (0.7548776662466927, 0.5698402909980532)
#: what the composite writes that depends on the lobe samples (the frame's later passes read them)
AVERAGED_OUTPUTS = ("beauty", "reflection")


def sample_shifts(frames: int) -> list[tuple[float, float]]:
    """The lobe samples' shift (2,) of frames 0 … ``frames`` − 1, each in [0, 1)²; frame 0's is (0, 0)."""
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    return [((k * R2_STEPS[0]) % 1.0, (k * R2_STEPS[1]) % 1.0) for k in range(frames)]


class StillAccumulator:
    """The running mean of the composite's :data:`AVERAGED_OUTPUTS` over the frames of a still image, on the GPU
    (``shaders/ssr/accumulate.comp``): :meth:`add` after each frame's composite leaves the mean of the frames so
    far in the composite's outputs, and :meth:`restore` writes it back there on a frame that adds none.

    ``composite``: the :class:`~runtime.passes.ssr.ReflectionCompositePass` whose outputs (RGBA32F) it averages;
    :attr:`frames`: how many frames the mean holds (0 after :meth:`reset`)."""

    def __init__(self, ctx: moderngl.Context, composite):
        self.ctx = ctx
        self.outputs = [composite.resources[name] for name in AVERAGED_OUTPUTS]
        self.means = [ctx.texture(texture.size, 4, dtype="f4") for texture in self.outputs]
        self.program = load_compute(ctx, "ssr/accumulate.comp")
        self.frames = 0

    def reset(self) -> None:
        """The next :meth:`add` starts a new mean."""
        self.frames = 0

    def add(self) -> None:
        """This frame's outputs into the mean; the outputs then hold the mean."""
        self._run(self.frames)
        self.frames += 1

    def restore(self) -> None:
        """The mean back into the outputs (after :meth:`add` at least once)."""
        if self.frames == 0:
            raise RuntimeError("StillAccumulator.restore before any frame was added")
        self._run(-1)

    def _run(self, frames: int) -> None:
        for output, mean in zip(self.outputs, self.means):
            width, height = output.size
            output.bind_to_image(0, read=True, write=True)
            mean.bind_to_image(1, read=True, write=True)
            set_uniforms(self.program, {"u_frames": frames, "u_size": (width, height)})
            self.program.run((width + 7) // 8, (height + 7) // 8)
        self.ctx.memory_barrier()

    def release(self) -> None:
        for obj in (*self.means, self.program):
            obj.release()


def run_averaged(ssr, accumulator: StillAccumulator, run_steps, frames: int) -> None:
    """Run ``run_steps()`` (the SSR steps through the composite's) ``frames`` times, each with the next of
    :func:`sample_shifts` on ``ssr`` (an :class:`runtime.passes.ssr.SSRPass`, its history reset so that every
    pixel traces), each frame's outputs added to ``accumulator``'s mean, which the composite's outputs then hold
    for the passes after it; the pass's shift is (0, 0) and its history reset again afterwards."""
    accumulator.reset()
    try:
        for shift in sample_shifts(frames):
            ssr.sample_shift = shift
            ssr.reset_history()
            run_steps()
            accumulator.add()
    finally:
        ssr.sample_shift = (0.0, 0.0)
        ssr.reset_history()  # the history holds moved samples: the next frame traces anew
