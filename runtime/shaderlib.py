"""Loading GLSL programs from files, with includes and errors mapped back to file and line.

Shaders live in one folder per pass. Installed, that folder is the package
``runtime.shaders`` (pyproject maps the repository's top-level ``shaders/``
there); in a source checkout it is ``<repo>/shaders/``. :func:`shaders_dir`
finds whichever exists.

Source rules: the first non-blank line of a stage file is ``#version``;
``#include "name.glsl"`` (resolved relative to the including file, then the
shaders folder) pastes that file once per stage (a second include of the
same file is skipped). Each file gets its own GLSL source-string number
(0 = the stage file, 1, 2, ... = includes in order of first appearance) and
``#line`` markers, so the compiler's ``S:L`` positions map back to
``file:line``; :class:`ShaderError` (a PenumbraError) carries that mapping.

Line numbers are made unique as well: line L of source string S is
numbered ``S * LINE_STRIDE + L`` (the stage file keeps its own numbers).
Mesa's GLSL parser reports source string 0 for errors inside compound
expressions (its YYLLOC_DEFAULT resets ``source``), so the file is taken from
the line number, which every driver reports faithfully.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import moderngl

from runtime.errors import PenumbraError

_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$')
_VERSION = re.compile(r"^\s*#\s*version\b")
# Compiler log positions: Mesa "0:12(5): error", NVIDIA "0(12) : error", AMD/Intel "ERROR: 0:12:".
_POSITIONS = (
    re.compile(r"(?P<s>\d+):(?P<l>\d+)\(\d+\)"),
    re.compile(r"(?P<s>\d+)\((?P<l>\d+)\)"),
    re.compile(r"(?P<s>\d+):(?P<l>\d+)"),
)
LINE_STRIDE = 100000  # line numbers of include k start at k * LINE_STRIDE + 1
_STAGES = ("vertex_shader", "geometry_shader", "fragment_shader", "compute_shader")


class ShaderError(PenumbraError):
    """A compile or link error; ``str()`` is one line starting ``file:line:`` when known."""

    def __init__(self, message: str, file: str | None = None, line: int | None = None, log: str = ""):
        super().__init__(message)
        self.file = file
        self.line = line
        self.log = log


def shaders_dir() -> Path:
    """The folder holding one sub-folder of GLSL files per pass."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "shaders", here.parent / "shaders"):
        if candidate.is_dir():
            return candidate
    raise PenumbraError(f"shader folder not found (looked in {here / 'shaders'} and {here.parent / 'shaders'})")


@dataclass(frozen=True)
class Source:
    """One preprocessed stage: ``text`` to compile, ``files[i]`` = path of source string i."""

    text: str
    files: tuple[Path, ...]

    def locate(self, string: int, line: int) -> tuple[str, int]:
        """(display path, 1-based line) of a compiler position (source string, line)."""
        string = line // LINE_STRIDE  # unique numbering; see the module docstring
        line = line % LINE_STRIDE
        path = self.files[string] if 0 <= string < len(self.files) else Path(f"<source {string}>")
        return _display(path), line


def _display(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(shaders_dir().parent))
    except (ValueError, PenumbraError):
        return str(path)


def _resolve(name: str, including: Path, root: Path) -> Path:
    for base in (including.parent, root):
        candidate = (base / name).resolve()
        if candidate.is_file():
            return candidate
    raise ShaderError(f"{_display(including)}: #include \"{name}\" not found", str(including))


def preprocess(path: str | Path, root: str | Path | None = None, defines: dict | None = None) -> Source:
    """Read a stage file, resolve its includes and add ``#define NAME value`` after ``#version``."""
    root = Path(root) if root is not None else shaders_dir()
    main = Path(path)
    if not main.is_absolute():
        main = root / main
    main = main.resolve()
    if not main.is_file():
        raise ShaderError(f"shader file not found: {main}", str(main))
    files: list[Path] = [main]
    included: set[Path] = set()
    out: list[str] = []

    def emit(file: Path, number: int, is_main: bool) -> None:
        lines = file.read_text(encoding="utf-8").splitlines()
        seen_version = False
        for index, text in enumerate(lines, start=1):
            if _VERSION.match(text):
                if not is_main:
                    raise ShaderError(f"{_display(file)}:{index}: #version in an included file", str(file), index)
                if seen_version or any(line.strip() for line in lines[: index - 1]):
                    raise ShaderError(f"{_display(file)}:{index}: #version must come first", str(file), index)
                seen_version = True
                out.append(text)
                for name, value in (defines or {}).items():
                    out.append(f"#define {name} {value}")
                out.append(f"#line {number * LINE_STRIDE + index + 1} {number}")
                continue
            match = _INCLUDE.match(text)
            if match:
                target = _resolve(match.group(1), file, root)
                if target not in included:
                    included.add(target)
                    files.append(target)
                    child = len(files) - 1
                    out.append(f"#line {child * LINE_STRIDE + 1} {child}")
                    emit(target, child, False)
                out.append(f"#line {number * LINE_STRIDE + index + 1} {number}")
                continue
            out.append(text)
        if is_main and not seen_version:
            raise ShaderError(f"{_display(file)}:1: the first line must be #version", str(file), 1)

    emit(main, 0, True)
    return Source("\n".join(out) + "\n", tuple(files))


def _first_error(log: str, source: Source | None) -> tuple[str, str | None, int | None]:
    """The first meaningful line of a compiler log with its position mapped to file:line."""
    lines = [line.strip() for line in log.splitlines() if line.strip().strip("=")]
    candidates = [line for line in lines if "error" in line.lower()] or [line for line in lines if line]
    if not candidates:
        return "unknown error", None, None
    first = candidates[0]
    extra = len([line for line in candidates if "error" in line.lower()]) - 1
    if source is not None:
        for pattern in _POSITIONS:
            match = pattern.search(first)
            if match:
                file, line = source.locate(int(match.group("s")), int(match.group("l")))
                rest = (first[: match.start()] + first[match.end() :]).strip(" :")
                text = f"{file}:{line}: {rest}"
                if extra > 0:
                    text += f" (and {extra} more)"
                return text, file, line
    if extra > 0:
        first += f" (and {extra} more)"
    return first, None, None


def _stage_of(message: str) -> str | None:
    for line in message.splitlines():
        name = line.strip()
        if name in _STAGES:
            return name
    return None


def load_program(
    ctx: moderngl.Context,
    vertex: str | Path,
    fragment: str | Path | None = None,
    geometry: str | Path | None = None,
    *,
    root: str | Path | None = None,
    defines: dict | None = None,
    varyings: tuple[str, ...] = (),
) -> moderngl.Program:
    """Compile and link a program from stage files (paths relative to ``root`` = shaders_dir()).

    Raises :class:`ShaderError` naming the stage file and line of the first error.
    The caller releases the program.
    """
    stages = {"vertex_shader": vertex, "fragment_shader": fragment, "geometry_shader": geometry}
    sources = {k: preprocess(v, root, defines) for k, v in stages.items() if v is not None}
    try:
        program = ctx.program(**{k: s.text for k, s in sources.items()}, varyings=varyings)
    except moderngl.Error as exc:
        raise _shader_error(str(exc), sources) from None
    program.extra = {"label": " + ".join(str(v) for v in stages.values() if v is not None)}
    return program


def load_compute(ctx: moderngl.Context, path: str | Path, *, root=None, defines=None) -> moderngl.ComputeShader:
    """Compile a compute shader from a file; errors as in :func:`load_program`."""
    source = preprocess(path, root, defines)
    try:
        return ctx.compute_shader(source.text)
    except moderngl.Error as exc:
        raise _shader_error(str(exc), {"compute_shader": source}) from None


def _shader_error(message: str, sources: dict[str, Source]) -> ShaderError:
    """moderngl's error text -> one-line ShaderError (compile: file:line of the first error)."""
    stage = _stage_of(message)
    if "Compiler failed" in message and stage is None and len(sources) == 1:
        stage = next(iter(sources))
    if stage is not None and stage in sources:
        log = message.split(stage, 1)[1] if stage in message else message
        text, file, line = _first_error(log, sources[stage])
        return ShaderError(f"shader compile error: {text}", file, line, message)
    names = " + ".join(_display(s.files[0]) for s in sources.values())
    text, _, _ = _first_error(message.replace("GLSL Linker failed", ""), None)
    return ShaderError(f"shader link error ({names}): {text}", None, None, message)
