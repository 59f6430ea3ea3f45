"""How llvmpipe runs a fragment shader's branches and loops (docs/llvmpipe.md).

    .venv/bin/python -m scripts.llvmpipe_masking                  # 640×360, 7 rounds
    .venv/bin/python -m scripts.llvmpipe_masking --size 256x144 --rounds 9

Draws a full-screen triangle with each program of ``shaders/probe/masked_execution.frag``: a fixed block of
straight-line work behind one construct (an ``if``, a ``for`` loop of 1 or 2 iterations, the same count as a
do-while behind an ``if`` or leaving through a ``break``, an early ``return``) whose condition holds everywhere, nowhere (per pixel, or from a uniform) or on
every other column. All programs are drawn once per round, interleaved, each bracketed by ``ctx.finish()``
(wall clock: llvmpipe's timer queries do not measure rasterization); printed per program is the median over
the rounds in milliseconds and in units of the block run once, less the empty program's floor. A GPU skips a
branch no lane of a SIMD group takes; the units show whether this renderer does.
"""

from __future__ import annotations

import argparse
import statistics
import time

import moderngl

from runtime.cli import parse_count, parse_size
from runtime.gl import stencil
from runtime.gl.context import create_context
from runtime.gl.uniforms import set_uniforms
from runtime.shaderlib import load_program

SHADER = "probe/masked_execution.frag"
CONSTRUCTS = {0: "the block, unconditionally", 1: "if (c) block", 2: "for (i < (c ? 1 : 0)) block",
              3: "for (i < (c ? 2 : 0)) block", 4: "if (n > 0) do block while (++i < n), n = c ? 2 : 0",
              5: "if (!c) return; block", 6: "nothing (the floor)",
              7: "do { if (i >= n) break; block } while (++i < n), n = c ? 2 : 0"}
CONDITIONS = {0: "true everywhere", 1: "false everywhere (per pixel)", 2: "false everywhere (a uniform)",
              3: "true on every other column"}
#: what is measured: (construct, condition)
PROGRAMS = [(0, 0), (6, 0)] + [(construct, condition) for construct in (1, 2, 3, 4, 7, 5) for condition in (0, 1, 2, 3)]


def measure(ctx: moderngl.Context, size: tuple[int, int], rounds: int) -> dict[tuple[int, int], float]:
    """Median milliseconds per (construct, condition) of :data:`PROGRAMS`, drawn interleaved over ``rounds``."""
    target = ctx.texture(size, 4, dtype="f4")
    fbo = ctx.framebuffer(color_attachments=[target])
    programs = {key: load_program(ctx, "common/fullscreen.vert", SHADER,
                                  defines={"CONSTRUCT": key[0], "CONDITION": key[1]}) for key in PROGRAMS}
    vaos = {key: ctx.vertex_array(program, []) for key, program in programs.items()}
    times: dict[tuple[int, int], list[float]] = {key: [] for key in PROGRAMS}
    try:
        fbo.use()
        ctx.enable_only(moderngl.NOTHING)
        for key, program in programs.items():
            set_uniforms(program, {"u_seed": 0.0, "u_threshold": 10.0}, optional=("u_seed", "u_threshold"))
        for round_ in range(rounds + 1):  # round 0 warms up (the JIT compiles on first use)
            for key, vao in vaos.items():
                ctx.finish()
                start = time.perf_counter()
                vao.render(moderngl.TRIANGLES, vertices=3)
                ctx.finish()
                if round_:
                    times[key].append(1000.0 * (time.perf_counter() - start))
    finally:
        for vao in vaos.values():
            vao.release()
        for program in programs.values():
            program.release()
        stencil.release_framebuffer(ctx, fbo)  # bound: moderngl would re-bind the deleted name
        target.release()
    return {key: statistics.median(v) for key, v in times.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=parse_size, default=(640, 360), help="frame WxH (default 640x360)")
    parser.add_argument("--rounds", type=parse_count, default=7, help="timed rounds (default 7)")
    args = parser.parse_args(argv)
    ctx = create_context()
    try:
        print(f"renderer: {ctx.info['GL_RENDERER']}, {ctx.info['GL_VERSION']}; {args.size[0]}x{args.size[1]}, "
              f"median of {args.rounds} interleaved rounds, wall clock around ctx.finish()")
        ms = measure(ctx, args.size, args.rounds)
    finally:
        ctx.release()
    floor = ms[(6, 0)]
    unit = ms[(0, 0)] - floor
    labels = {key: CONSTRUCTS[key[0]] if key[0] in (0, 6) else f"{CONSTRUCTS[key[0]]}, c {CONDITIONS[key[1]]}"
              for key in ms}
    width = max(len(label) for label in labels.values())
    print(f"{'program':{width}s} {'ms':>7s} {'blocks':>7s}")
    for key, value in ms.items():
        print(f"{labels[key]:{width}s} {value:7.1f} {(value - floor) / unit:7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
