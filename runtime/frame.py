"""The frame as data: passes declare the resources they read and write, and the
renderer wires them by name (a render graph in miniature).

A pass (:class:`RenderPass`) declares

- ``inputs``: names of resources it reads, written by earlier passes;
- ``outputs``: :class:`Output` records, the textures it creates and writes
  (name, components, dtype, size); each one becomes an AOV of that name;
- ``modifies``: names of earlier resources it adds to in place (an explicit
  read-modify-write, e.g. the particles adding light to ``beauty``).

:class:`ResourceTable` collects the outputs pass by pass and refuses, in one
line, a pass that reads what no earlier pass writes, a resource with two
writers, and a texture that does not match its declaration. Every resource
belongs to exactly one writer; the table hands later passes their inputs by
name.

Resource names are global. Per-light resources carry the light's name after a
colon (``visibility:key``); :meth:`RenderPass.outputs` of a shadow pass use
that scope. The G-buffer's ``depth_stencil`` is a
:class:`runtime.gl.stencil.DepthStencil`, every other resource a 2D
``moderngl.Texture``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass

import moderngl
import numpy as np

from runtime.errors import PenumbraError
from runtime.gl.readback import read_texture

Step = tuple[str, Callable[[], None]]


class FrameError(PenumbraError):
    """A frame whose passes do not fit together (one line)."""


@dataclass(frozen=True)
class Output:
    """A texture a pass writes, declared by name.

    ``components`` 1–4 and ``dtype`` a moderngl dtype (``"f4"`` float32,
    ``"f2"`` float16, ``"f1"`` unorm8) give the GL format; the texture is
    screen-sized (W, H), nearest-filtered and clamped unless the pass says
    otherwise in its own docs. ``channels``: how many leading channels the AOV
    exposes (None = all). ``aov``: False for resources that are not images
    (the depth-stencil buffer). ``aliases``: other AOV names of the same data.
    ``doc``: one line for the AOV table (docs/aovs.md).
    """

    name: str
    components: int
    dtype: str
    doc: str = ""
    channels: int | None = None
    aov: bool = True
    aliases: tuple[str, ...] = ()

    def scoped(self, scope: str | None) -> "Output":
        """This output under the per-light name ``name:scope`` (unchanged when scope is None)."""
        if scope is None:
            return self
        return Output(f"{self.name}:{scope}", self.components, self.dtype, self.doc, self.channels, self.aov,
                      tuple(f"{alias}:{scope}" for alias in self.aliases))

    @property
    def pattern(self) -> str:
        """The AOV name as documented: ``visibility:<light>`` for a per-light output."""
        base, colon, _ = self.name.partition(":")
        return f"{base}:<light>" if colon else self.name


def create_texture(ctx: moderngl.Context, output: Output, size: tuple[int, int]) -> moderngl.Texture:
    """A (W, H) texture in the declared format, nearest-filtered and clamped (read texel by texel)."""
    texture = ctx.texture(tuple(int(s) for s in size), output.components, dtype=output.dtype)
    texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
    texture.repeat_x = texture.repeat_y = False
    return texture


def create_textures(ctx: moderngl.Context, outputs: Iterable[Output],
                    size: tuple[int, int]) -> dict[str, moderngl.Texture]:
    """One texture per declared output, keyed by output name; all released again if one fails."""
    textures: dict[str, moderngl.Texture] = {}
    try:
        for output in outputs:
            textures[output.name] = create_texture(ctx, output, size)
    except BaseException:
        for texture in textures.values():
            texture.release()
        raise
    return textures


def read_output(texture: moderngl.Texture, output: Output) -> np.ndarray:
    """An output as numpy, top row first: (H, W, C) float32 (unorm8 scaled to [0, 1]), or (H, W) for
    one channel; C = ``output.channels`` or all components."""
    image = read_texture(texture)
    image = image.astype(np.float32) / 255.0 if image.dtype == np.uint8 else image.astype(np.float32)
    channels = output.channels or output.components
    return image[:, :, 0] if channels == 1 else image[:, :, :channels]


class RenderPass:
    """Base of every pass in a frame: declarations plus the default step and readback.

    Subclasses set ``name`` (unique in the frame, e.g. ``"lighting"``,
    ``"shadow:key:volume"``), ``inputs``, ``outputs`` (already scoped),
    ``modifies``, keep their output textures in ``_textures`` (by output name),
    implement :meth:`run` and :meth:`release`, and set all of their own GL state.
    """

    name: str = "pass"
    inputs: tuple[str, ...] = ()
    outputs: tuple[Output, ...] = ()
    modifies: tuple[str, ...] = ()
    _textures: dict[str, object]

    @property
    def resources(self) -> dict[str, object]:
        """Declared output name -> the GL object holding it."""
        return dict(self._textures)

    def steps(self, camera) -> list[Step]:
        """The timed steps of one frame: (label, run) pairs. Default: the pass as one step."""
        return [(self.name, lambda: self.run(camera))]

    def run(self, camera) -> None:
        raise NotImplementedError

    def read_aov(self, output: Output, camera) -> np.ndarray:
        """The output as numpy (see :func:`read_output`); passes override it for derived layouts."""
        return read_output(self._textures[output.name], output)

    def release(self) -> None:
        raise NotImplementedError


def _format_of(texture) -> tuple | None:
    if isinstance(texture, moderngl.Texture):
        return texture.components, texture.dtype, tuple(texture.size)
    return None


class ResourceTable(Mapping):
    """Resource name -> GL object, built pass by pass from the passes' declarations.

    ``writer[name]``: the pass that created it; ``modifiers[name]``: passes that
    add to it afterwards; ``output[name]``: its declaration.
    """

    def __init__(self, size: tuple[int, int]):
        self.size = (int(size[0]), int(size[1]))
        self._objects: dict[str, object] = {}
        self.writer: dict[str, str] = {}
        self.modifiers: dict[str, list[str]] = {}
        self.output: dict[str, Output] = {}

    def __getitem__(self, name: str):
        return self._objects[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._objects)

    def __len__(self) -> int:
        return len(self._objects)

    def check_inputs(self, name: str, inputs: Iterable[str], modifies: Iterable[str] = ()) -> None:
        """Refuse a pass whose inputs or modified resources no earlier pass writes (one line)."""
        for resource in (*inputs, *modifies):
            if resource not in self._objects:
                known = ", ".join(self._objects) or "nothing yet"
                raise FrameError(f"frame: pass {name!r} reads {resource!r}, which no earlier pass writes "
                                 f"(written so far: {known})")

    def add(self, frame_pass: RenderPass) -> None:
        """Register a constructed pass: check its declarations, then publish its outputs."""
        self.check_inputs(frame_pass.name, frame_pass.inputs, frame_pass.modifies)
        objects = frame_pass.resources
        declared = {output.name for output in frame_pass.outputs}
        if set(objects) != declared:
            raise FrameError(f"frame: pass {frame_pass.name!r} declares {sorted(declared)} "
                             f"but holds {sorted(objects)}")
        for output in frame_pass.outputs:
            if output.name in self._objects:
                raise FrameError(f"frame: {output.name!r} is written by both {self.writer[output.name]!r} and "
                                 f"{frame_pass.name!r}; a second pass must declare it in 'modifies'")
            actual = _format_of(objects[output.name])
            expected = (output.components, output.dtype, self.size)
            if actual is not None and actual != expected:
                raise FrameError(f"frame: pass {frame_pass.name!r} output {output.name!r} is "
                                 f"{actual}, declared {expected} (components, dtype, size)")
            self._objects[output.name] = objects[output.name]
            self.writer[output.name] = frame_pass.name
            self.output[output.name] = output
        for resource in frame_pass.modifies:
            self.modifiers.setdefault(resource, []).append(frame_pass.name)

    def replace(self, old_pass: RenderPass, new_pass: RenderPass) -> None:
        """Put ``new_pass`` in the place of ``old_pass`` (a shadow method switched live): the old pass's
        outputs and modifications leave the table, the new pass's take their place (same position in
        the table's order), checked as :meth:`add` checks them. On refusal the table is unchanged."""
        old_names = [name for name, writer in self.writer.items() if writer == old_pass.name]
        if not old_names and old_pass.name not in {m for ms in self.modifiers.values() for m in ms}:
            raise FrameError(f"frame: pass {old_pass.name!r} is not in the table")
        saved = (dict(self._objects), dict(self.writer), {k: list(v) for k, v in self.modifiers.items()},
                 dict(self.output))
        first = next((list(self._objects).index(name) for name in old_names), len(self._objects))
        keep = [name for name in self._objects if name not in old_names]
        before, after = keep[:first], keep[first:]
        for name in old_names:
            del self._objects[name], self.writer[name], self.output[name]
        for resource, passes in self.modifiers.items():
            self.modifiers[resource] = [p for p in passes if p != old_pass.name]
        try:
            self.add(new_pass)
        except BaseException:
            self._objects, self.writer, self.modifiers, self.output = saved
            raise
        added = [output.name for output in new_pass.outputs]
        order = before + added + [name for name in after if name not in added]
        self._objects = {name: self._objects[name] for name in order}
        self.writer = {name: self.writer[name] for name in order}
        self.output = {name: self.output[name] for name in order}
