"""Writer of the Penumbra pack, binary format v1 (specification: docs/pack-format.md).

:class:`PackBuilder` collects sections in order and lays them out exactly as
the reader (:mod:`penumbra_core.pack`, which owns the format constants) expects::

    [header 64 B][table: count × 320 B][pad][section 0][pad][section 1]...[pad to 64]

The output depends only on the calls made (no timestamps, no paths), so the
same calls always give the same bytes. :func:`write_pack_atomic` replaces a
pack on disk without ever leaving a half-written file in its place.

Misuse of the builder (bad names, unsupported dtypes, index values out of
range) is a programming error and raises ``ValueError``.
"""

from __future__ import annotations

import json
import os
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from penumbra_core.pack import (
    DTYPES,
    ENTRY,
    ENTRY_SIZE,
    FORMAT_VERSION,
    HEADER,
    HEADER_SIZE,
    INDEX_DTYPES,
    KINDS,
    MAGIC,
    align,
    extent_problem,
    name_problem,
    section_digest,
)

#: Mode of a newly created pack (an existing pack keeps its own mode).
NEW_FILE_MODE = 0o644


@dataclass(frozen=True)
class _Section:
    """A section waiting to be laid out: its final bytes and table fields."""

    name: str
    kind: str
    dtype: str  # one of DTYPES
    shape: tuple[int, ...]
    data: bytes  # C-order, little-endian
    ref: str | None = None
    max_value: int | None = None  # largest value of an index section, None if empty


class PackBuilder:
    """Collects sections in file order and encodes them with :meth:`to_bytes`."""

    def __init__(self) -> None:
        self._sections: dict[str, _Section] = {}  # insertion order is file order

    def add_array(self, name: str, array: np.ndarray, *, kind: str = "array", ref: str | None = None) -> None:
        """Add an ``array`` or ``index`` section holding a copy of ``array``.

        The array is stored C-contiguous in the little-endian form of its
        dtype, which must be one of ``DTYPES`` (byte order aside); 1 to 4
        dimensions. ``kind="index"`` needs an unsigned dtype and ``ref``, the
        name of an ``array`` section whose ``shape[0]`` exceeds every value.
        """
        self._check_new_name(name)
        if kind not in ("array", "index"):
            raise ValueError(f"section {name!r}: kind must be 'array' or 'index' (use add_json for json)")
        array = np.asarray(array)
        dtype = _storage_dtype(name, array.dtype)
        problem = extent_problem(array.shape, array.dtype.itemsize)
        if problem:
            raise ValueError(f"section {name!r} {problem}")
        max_value = None
        if kind == "index":
            _check_index_args(name, dtype, ref)
            max_value = int(array.max()) if array.size else None
        elif ref is not None:
            raise ValueError(f"section {name!r}: only an index section takes a ref")
        data = array.astype(dtype, copy=False).tobytes(order="C")
        section = _Section(name, kind, dtype, tuple(array.shape), data, ref, max_value)
        if kind == "index" and ref in self._sections:
            self._check_ref(section)  # report misuse at the call when possible
        self._sections[name] = section

    def add_json(self, name: str, obj: object) -> None:
        """Add a ``json`` section: ``obj`` in canonical JSON (sorted keys, no
        spaces, UTF-8, no NaN/Infinity), stored as ``(n,) |u1``."""
        self._check_new_name(name)
        if name == "metadata" and not isinstance(obj, dict):
            raise ValueError("section 'metadata' must be a JSON object (dict)")
        data = canonical_json(obj)
        self._sections[name] = _Section(name, "json", "|u1", (len(data),), data)

    def to_bytes(self) -> bytes:
        """The whole pack file. Deterministic: the same calls give the same bytes."""
        for section in self._sections.values():
            if section.kind == "index":
                self._check_ref(section)
        sections = list(self._sections.values())
        table_offset = HEADER_SIZE  # a multiple of ALIGNMENT already
        table_length = len(sections) * ENTRY_SIZE
        offsets, file_size = _layout(sections, table_offset + table_length)
        out = bytearray(file_size)  # zero-filled, so every padding byte is zero
        table = b"".join(_encode_entry(section, offset) for section, offset in zip(sections, offsets))
        out[table_offset:table_offset + table_length] = table
        for section, offset in zip(sections, offsets):
            out[offset:offset + len(section.data)] = section.data
        out[:HEADER_SIZE] = HEADER.pack(
            MAGIC, FORMAT_VERSION, 0, len(sections), ENTRY_SIZE,
            table_offset, table_length, file_size, section_digest(table),
        )
        return bytes(out)

    def _check_new_name(self, name: str) -> None:
        problem = name_problem(name)
        if problem:
            raise ValueError(f"section name {name!r} {problem}")
        if name in self._sections:
            raise ValueError(f"section {name!r} was already added")

    def _check_ref(self, section: _Section) -> None:
        """The index rule: ``ref`` is an array section and every value < its shape[0]."""
        target = self._sections.get(section.ref)
        if target is None:
            raise ValueError(f"index section {section.name!r} refers to {section.ref!r}, which was not added")
        if target.kind != "array":
            raise ValueError(
                f"index section {section.name!r} refers to {section.ref!r}, a {target.kind} section, not an array"
            )
        if section.max_value is not None and section.max_value >= target.shape[0]:
            raise ValueError(
                f"index section {section.name!r} holds {section.max_value}, "
                f"but {section.ref!r} has only {target.shape[0]} rows"
            )


def canonical_json(obj: object) -> bytes:
    """The pack's JSON encoding: sorted keys, ``,``/``:`` separators, UTF-8, finite numbers only."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    return text.encode("utf-8")


def _storage_dtype(name: str, dtype: np.dtype) -> str:
    """The little-endian whitelisted code for ``dtype`` (e.g. ``>f4`` → ``<f4``)."""
    code = dtype.newbyteorder("<").str if dtype.fields is None else None
    if code not in DTYPES:
        raise ValueError(f"section {name!r}: dtype {dtype} is not supported (allowed: {', '.join(DTYPES)})")
    return code


def _check_index_args(name: str, dtype: str, ref: str | None) -> None:
    if dtype not in INDEX_DTYPES:
        raise ValueError(f"index section {name!r} must have an unsigned dtype, not {dtype}")
    if ref is None:
        raise ValueError(f"index section {name!r} needs ref= (the array section it indexes)")
    problem = name_problem(ref)
    if problem:
        raise ValueError(f"index section {name!r}: ref {ref!r} {problem}")


def _layout(sections: list[_Section], start: int) -> tuple[list[int], int]:
    """Offsets of the sections placed one after another from ``start``, each
    aligned up to ALIGNMENT, and the file size (the end, also aligned)."""
    offsets, cursor = [], align(start)
    for section in sections:
        offsets.append(cursor)
        cursor = align(cursor + len(section.data))
    return offsets, cursor


def _encode_entry(section: _Section, offset: int) -> bytes:
    """One 320-byte table entry (struct ``penumbra_core.pack.ENTRY``); unused bytes zero."""
    name = section.name.encode("utf-8")
    ref = (section.ref or "").encode("utf-8")
    shape4 = section.shape + (0,) * (4 - len(section.shape))
    return ENTRY.pack(
        KINDS.index(section.kind), DTYPES.index(section.dtype), len(section.shape),
        len(name), len(ref), bytes(3), *shape4,
        offset, len(section.data), section_digest(section.data), name, ref, bytes(8),
    )


def write_pack_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically.

    The bytes go to a temporary file in the same directory, are fsynced, and
    the file is renamed over ``path`` with ``os.replace``; the directory is
    then fsynced so the rename survives a crash. On any failure the previous
    file at ``path`` is untouched and the temporary file is removed.
    """
    path = Path(path)
    mode = _final_mode(path)
    fd, temp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as file:
            file.write(data)
            file.flush()
            os.fsync(file.fileno())
        os.chmod(temp_name, mode)  # mkstemp creates 0600
        os.replace(temp_name, path)
    except BaseException:
        _remove_if_present(temp_name)
        raise
    _fsync_directory(path.parent)


def _final_mode(path: Path) -> int:
    """Keep an existing pack's permission bits; new packs get NEW_FILE_MODE."""
    try:
        return stat.S_IMODE(path.stat().st_mode)
    except FileNotFoundError:
        return NEW_FILE_MODE


def _remove_if_present(name: str) -> None:
    try:
        os.unlink(name)
    except FileNotFoundError:
        pass  # already renamed or never fully created: nothing to clean up


def _fsync_directory(directory: Path) -> None:
    """Persist the rename; only POSIX can open and fsync a directory."""
    if os.name != "posix":
        return
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
