"""scripts/llvmpipe_masking.py's probe (docs/llvmpipe.md) runs the block it times as often as each construct
says, per pixel (once, or twice, where the condition holds; never elsewhere), so that what it measures is
the construct's cost and not a different amount of work. Timing itself is left to the script (no timed
tests)."""

from __future__ import annotations

import moderngl
import numpy as np
import pytest

from runtime.gl import stencil
from runtime.gl.uniforms import set_uniforms
from runtime.shaderlib import load_program
from scripts import llvmpipe_masking as probe

SIZE = (16, 8)


def render(ctx, construct: int, condition: int) -> np.ndarray:
    """(H, W, 4) float32 output of the probe program (GL rows)."""
    program = load_program(ctx, "common/fullscreen.vert", probe.SHADER,
                           defines={"CONSTRUCT": construct, "CONDITION": condition, "SMALL_BLOCK": 1})
    target = ctx.texture(SIZE, 4, dtype="f4")
    fbo = ctx.framebuffer(color_attachments=[target])
    vao = ctx.vertex_array(program, [])
    try:
        set_uniforms(program, {"u_seed": 0.0, "u_threshold": 10.0}, optional=("u_seed", "u_threshold"))
        fbo.use()
        ctx.enable_only(moderngl.NOTHING)
        vao.render(moderngl.TRIANGLES, vertices=3)
        return np.frombuffer(target.read(), np.float32).reshape(SIZE[1], SIZE[0], 4).copy()
    finally:
        vao.release()
        stencil.release_framebuffer(ctx, fbo)  # bound: moderngl would re-bind the deleted name
        target.release()
        program.release()


@pytest.mark.parametrize("construct, runs", [(0, 1), (6, 0), (1, 1), (2, 1), (3, 2), (4, 2), (7, 2), (5, 1)])
@pytest.mark.parametrize("condition", [0, 1, 2, 3])
def test_each_construct_runs_the_block_as_often_as_it_says(ctx, construct, runs, condition):
    out = render(ctx, construct, condition)
    taken = out[..., 2] > 0.5  # the condition, per pixel
    columns = np.arange(SIZE[0])[None, :].repeat(SIZE[1], 0)
    expected_taken = {0: np.ones(taken.shape, bool), 1: np.zeros(taken.shape, bool),
                      2: np.zeros(taken.shape, bool), 3: columns % 2 == 0}[condition]
    np.testing.assert_array_equal(taken, expected_taken)
    unconditional = construct in (0, 6)
    np.testing.assert_array_equal(out[..., 3], np.where(taken | unconditional, runs, 0).astype(np.float32))
