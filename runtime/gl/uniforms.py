"""Strict uniform setting: a misspelt uniform name is an error, not a silent no-op.

GLSL linkers drop uniforms a program never uses (a sampler read only in one
branch that the compiler proved dead, a debug term), so a pass may declare
some names *optional*; every other name must exist in the program.
"""

from __future__ import annotations

from collections.abc import Iterable

import moderngl
import numpy as np

from runtime.errors import PenumbraError


class UniformError(PenumbraError):
    """A pass set a uniform its program does not have (a bug, reported in one line)."""


def program_label(program: moderngl.Program) -> str:
    """The shader files a program was built from (set by runtime.shaderlib.load_program)."""
    extra = getattr(program, "extra", None)
    return extra.get("label", "program") if isinstance(extra, dict) else "program"


def set_uniforms(program: moderngl.Program, values: dict, optional: Iterable[str] = ()) -> None:
    """Set every ``name: value`` of ``values`` on ``program``.

    Values: int / float / tuple for ``.value``; numpy arrays and bytes are
    written raw (matrices: float32 in GL's column-major order). A name the
    program lacks raises :class:`UniformError` unless it is in ``optional``.
    """
    optional = frozenset(optional)
    for name, value in values.items():
        if name not in program:
            if name in optional:
                continue
            raise UniformError(f"{program_label(program)}: no active uniform {name!r} "
                               f"(declare it optional if the compiler may drop it)")
        if isinstance(value, np.ndarray):
            program[name].write(np.ascontiguousarray(value, dtype=np.float32).tobytes())
        elif isinstance(value, (bytes, bytearray, memoryview)):
            program[name].write(value)
        else:
            program[name].value = value


def set_uniform(program: moderngl.Program, name: str, value, *, optional: bool = False) -> None:
    """One uniform; see :func:`set_uniforms`."""
    set_uniforms(program, {name: value}, (name,) if optional else ())
