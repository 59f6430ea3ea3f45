"""Reader of the Penumbra pack, binary format v1 (specification: docs/pack-format.md).

A pack is one little-endian file per scene, designed to be memory-mapped::

    offset 0          header            64 bytes  (HEADER)
    table_offset      section table     section_count × 320 bytes  (ENTRY)
    entry.offset      section bytes     each at a multiple of ALIGNMENT = 64
                      zero padding      between regions and up to file_size

:func:`open_pack` validates *everything* (header, table checksum, every
entry, the layout, every section checksum, every padding byte, index ranges,
JSON) before it returns, so a truncated, corrupted or hostile file raises one
:class:`PackError` with a one-line reason and never reaches the GPU.
:meth:`Pack.array` then hands out zero-copy, read-only numpy views into the
mapping.

This module needs numpy and the standard library only. It is shared: the
bake's writer (``bake.pack_writer``) and step cache import its constants,
structs and reader from here, and :mod:`runtime.pack` re-exports it.
"""

from __future__ import annotations

import hashlib
import json
import math
import mmap
import os
import re
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from penumbra_core.errors import PenumbraError

MAGIC = b"PNMBRPK\x00"
FORMAT_VERSION = 1
ALIGNMENT = 64

#: Storage dtypes, little-endian numpy codes. The dtype code stored in an
#: entry is the position in this tuple, so the order is part of format v1.
DTYPES: tuple[str, ...] = (
    "|u1", "<u2", "<u4", "<u8",
    "|i1", "<i2", "<i4", "<i8",
    "<f2", "<f4", "<f8",
)
#: Section kinds; the kind code stored in an entry is the position in this tuple.
KINDS = ("array", "index", "json")
#: Dtypes an ``index`` section may use (unsigned integers only).
INDEX_DTYPES = ("|u1", "<u2", "<u4", "<u8")

MAX_NDIM = 4
MAX_NAME_BYTES = 120
#: Upper bound of itemsize × (product of the non-zero dimensions). For a
#: non-empty section this is its length, bounded by the file anyway; for an
#: empty one it stops shapes like (0, 2**62, 2**62) that numpy cannot build.
MAX_EXTENT = 2**48
DIGEST_SIZE = 16

#: Header, 64 bytes: magic 8s, version u32, flags u32, section_count u32,
#: entry_size u32, table_offset u64, table_length u64, file_size u64,
#: table_checksum 16s.
HEADER = struct.Struct("<8sIIIIQQQ16s")
#: Section table entry, 320 bytes: kind u8, dtype u8, ndim u8, name_length u8,
#: ref_length u8, reserved 3s, shape 4×u64, offset u64, length u64,
#: checksum 16s, name 120s, ref 120s, reserved 8s.
ENTRY = struct.Struct("<BBBBB3s4QQQ16s120s120s8s")
HEADER_SIZE = HEADER.size
ENTRY_SIZE = ENTRY.size

_NAME_RE = re.compile(r"[A-Za-z0-9_./:-]+")
_NONZERO_BYTE = re.compile(rb"[^\x00]")


class PackError(PenumbraError):
    """A pack file that cannot be used; ``str(err)`` names the file, the section and the reason."""


@dataclass(frozen=True)
class SectionInfo:
    """One validated section table entry.

    ``offset`` and ``length`` are in bytes from the start of the file;
    ``checksum`` is :func:`section_digest` of those bytes; ``ref`` is the
    array section an ``index`` section points into (``None`` otherwise).
    A ``json`` section is a 1-d ``|u1`` array of UTF-8 bytes.
    """

    name: str
    kind: str
    dtype: np.dtype
    shape: tuple[int, ...]
    offset: int
    length: int
    checksum: bytes
    ref: str | None


def section_digest(data: bytes | memoryview) -> bytes:
    """The pack checksum: BLAKE2b with a 16-byte digest, no key, no salt."""
    return hashlib.blake2b(data, digest_size=DIGEST_SIZE).digest()


def align(offset: int) -> int:
    """``offset`` rounded up to the next multiple of :data:`ALIGNMENT`."""
    return -(-offset // ALIGNMENT) * ALIGNMENT


def name_problem(name: object) -> str | None:
    """Why ``name`` is not a valid section name, or ``None`` when it is.

    Valid: 1..120 characters from ``[A-Za-z0-9_./:-]`` (ASCII, so the UTF-8
    encoding has as many bytes as the name has characters).
    """
    if not isinstance(name, str):
        return f"must be a str, not {type(name).__name__}"
    if not name:
        return "is empty"
    if not _NAME_RE.fullmatch(name):
        return "has characters outside [A-Za-z0-9_./:-]"
    if len(name) > MAX_NAME_BYTES:
        return f"is {len(name)} bytes long (at most {MAX_NAME_BYTES})"
    return None


def extent_problem(shape: tuple[int, ...], itemsize: int) -> str | None:
    """Why ``shape`` cannot be stored (ndim, dimension range), or ``None``."""
    if not 1 <= len(shape) <= MAX_NDIM:
        return f"has {len(shape)} dimensions (1 to {MAX_NDIM} are allowed)"
    if any(dim < 0 for dim in shape):
        return f"has a negative dimension in shape {shape}"
    extent = itemsize * math.prod(dim for dim in shape if dim)
    if extent > MAX_EXTENT:
        return f"shape {shape} is too large (more than {MAX_EXTENT} bytes)"
    return None


class Pack:
    """A validated pack, memory-mapped read-only. Use as a context manager.

    ``sections`` maps names to :class:`SectionInfo` in file order;
    ``metadata`` is the parsed ``metadata`` JSON section (``{}`` if absent).
    Arrays from :meth:`array` are views into the mapping: do not use them
    after :meth:`close` (numpy keeps the mapping alive while views exist, so
    closing with live views only defers the unmapping).
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._mmap: mmap.mmap | None = _map_file(self.path)
        try:
            self.sections, self.metadata = _validate(str(self.path), self._mmap)
        except BaseException:
            self.close()  # do not leak the mapping, then report the original error
            raise

    def array(self, name: str) -> np.ndarray:
        """Zero-copy read-only view of section ``name`` with its dtype and shape.

        For a ``json`` section this is its UTF-8 bytes, ``(length,)`` ``|u1``.
        """
        info = self._section(name)
        count = info.length // info.dtype.itemsize
        view = np.frombuffer(self._require_open(), dtype=info.dtype, count=count, offset=info.offset)
        return view.reshape(info.shape)

    def json(self, name: str) -> object:
        """The parsed value of ``json`` section ``name`` (a fresh object per call)."""
        info = self._section(name)
        if info.kind != "json":
            raise PackError(f"{self.path}: section {name!r} is an {info.kind} section, not json")
        return _parse_json(str(self.path), self._require_open(), info)

    def names(self, prefix: str = "") -> list[str]:
        """Section names starting with ``prefix``, in file order."""
        return [name for name in self.sections if name.startswith(prefix)]

    def close(self) -> None:
        """Release the mapping (idempotent)."""
        mapping, self._mmap = self._mmap, None
        if mapping is None:
            return
        try:
            mapping.close()
        except BufferError:
            # numpy views from array() still export the buffer; the mapping
            # is unmapped when the last of them is garbage collected.
            pass

    def __enter__(self) -> Pack:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._mmap is None else f"{len(self.sections)} sections"
        return f"<Pack {str(self.path)!r}: {state}>"

    def _section(self, name: str) -> SectionInfo:
        try:
            return self.sections[name]
        except KeyError:
            raise PackError(f"{self.path}: no section {name!r}") from None

    def _require_open(self) -> mmap.mmap:
        if self._mmap is None:
            raise ValueError(f"{self.path}: pack is closed")
        return self._mmap


def open_pack(path: str | os.PathLike) -> Pack:
    """Open and fully validate the pack at ``path``; raise :class:`PackError` if unusable."""
    return Pack(path)


# --------------------------------------------------------------------------
# Validation. Every function below raises PackError("<path>: <reason>") and
# nothing else; all arithmetic is on Python ints, so hostile u64 fields
# cannot overflow.


@dataclass(frozen=True)
class _Header:
    section_count: int
    table_offset: int
    table_length: int
    file_size: int


def _map_file(path: Path) -> mmap.mmap:
    """Map ``path`` read-only; the file must hold at least a header."""
    try:
        with open(path, "rb") as file:
            size = os.fstat(file.fileno()).st_size
            if size < HEADER_SIZE:  # also keeps mmap away from empty files, which it refuses
                raise _too_short(str(path), size)
            # The mapping keeps its own handle, so the file can be closed now.
            return mmap.mmap(file.fileno(), 0, access=mmap.ACCESS_READ)
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path, or the file emptied meanwhile
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise PackError(f"{path}: cannot read: {reason}") from exc


def _too_short(where: str, size: int) -> PackError:
    return PackError(f"{where}: file is {size} bytes, shorter than the {HEADER_SIZE}-byte header (truncated?)")


def _validate(where: str, data: mmap.mmap) -> tuple[dict[str, SectionInfo], dict]:
    """Check the whole file; return the sections (file order) and the metadata."""
    header = _read_header(where, data)
    sections = _read_table(where, data, header)
    _check_layout(where, data, header, sections)
    _check_checksums(where, data, sections)
    _check_indices(where, data, sections)
    parsed = {info.name: _parse_json(where, data, info) for info in sections.values() if info.kind == "json"}
    return sections, _metadata(where, sections, parsed)


def _read_header(where: str, data: mmap.mmap) -> _Header:
    """Unpack and check the 64-byte header, including the table checksum."""
    if len(data) < HEADER_SIZE:  # the file shrank between fstat and mmap
        raise _too_short(where, len(data))
    (magic, version, flags, count, entry_size, table_offset, table_length, file_size, checksum) = (
        HEADER.unpack_from(data, 0)
    )
    if magic != MAGIC:
        raise PackError(f"{where}: not a Penumbra pack (wrong magic {magic!r}, expected {MAGIC!r})")
    if version != FORMAT_VERSION:
        raise PackError(
            f"{where}: unsupported pack format version {version} "
            f"(this reader supports version {FORMAT_VERSION}); rebake the scene"
        )
    if flags != 0:
        raise PackError(f"{where}: unsupported header flags 0x{flags:08x} (version 1 defines none)")
    if entry_size != ENTRY_SIZE:
        raise PackError(f"{where}: table entry size is {entry_size}, expected {ENTRY_SIZE}")
    if file_size != len(data):
        raise PackError(
            f"{where}: header says the file is {file_size} bytes but it is {len(data)} (truncated or damaged)"
        )
    if file_size % ALIGNMENT:
        raise PackError(f"{where}: file size {file_size} is not a multiple of {ALIGNMENT}")
    if table_length != count * ENTRY_SIZE:
        raise PackError(
            f"{where}: section table is {table_length} bytes, expected {count} × {ENTRY_SIZE}"
        )
    table_end = table_offset + table_length
    if table_offset < HEADER_SIZE or table_offset % ALIGNMENT or table_end > file_size:
        raise PackError(
            f"{where}: section table (offset {table_offset}, {table_length} bytes) is out of bounds "
            f"or not {ALIGNMENT}-byte aligned in the {file_size}-byte file"
        )
    with memoryview(data) as view:
        actual = section_digest(view[table_offset:table_end])
    if actual != checksum:
        raise PackError(f"{where}: section table is corrupted (checksum mismatch)")
    return _Header(count, table_offset, table_length, file_size)


def _read_table(where: str, data: mmap.mmap, header: _Header) -> dict[str, SectionInfo]:
    """Decode every entry; names must be unique."""
    sections: dict[str, SectionInfo] = {}
    for number in range(header.section_count):
        fields = ENTRY.unpack_from(data, header.table_offset + number * ENTRY_SIZE)
        info = _parse_entry(where, number, fields, header.file_size)
        if info.name in sections:
            raise PackError(f"{where}: duplicate section name {info.name!r} (entry {number})")
        sections[info.name] = info
    return sections


def _parse_entry(where: str, number: int, fields: tuple, file_size: int) -> SectionInfo:
    """Turn one unpacked ENTRY into a SectionInfo, checking every field."""
    kind_code, dtype_code, ndim, name_length, ref_length, reserved_a = fields[:6]
    shape4 = fields[6:10]
    offset, length, checksum, name_field, ref_field, reserved_b = fields[10:]
    name = _entry_name(where, f"section table entry {number}", "name", name_field, name_length, required=True)
    label = f"{where}: section {name!r}"
    if reserved_a != bytes(3) or reserved_b != bytes(8):
        raise PackError(f"{label}: reserved entry bytes are not zero")
    if kind_code >= len(KINDS):
        raise PackError(f"{label}: unknown kind code {kind_code}")
    if dtype_code >= len(DTYPES):
        raise PackError(f"{label}: dtype code {dtype_code} is not in the whitelist")
    kind, dtype = KINDS[kind_code], np.dtype(DTYPES[dtype_code])
    shape = _entry_shape(label, dtype, ndim, shape4, length)
    ref = _entry_name(where, f"section {name!r}", "ref", ref_field, ref_length, required=kind == "index")
    _check_kind(label, kind, dtype, shape, ref)
    if offset % ALIGNMENT:
        raise PackError(f"{label}: offset {offset} is not a multiple of {ALIGNMENT}")
    if offset + length > file_size:
        raise PackError(
            f"{label}: bytes {offset}..{offset + length} are out of bounds of the {file_size}-byte file"
        )
    return SectionInfo(name, kind, dtype, shape, offset, length, checksum, ref)


def _entry_name(where: str, owner: str, field: str, raw: bytes, length: int, *, required: bool) -> str | None:
    """Decode a name/ref field: ``length`` UTF-8 bytes, then zero padding.

    Returns ``None`` for an absent (length 0) optional ref.
    """
    if length > MAX_NAME_BYTES:
        raise PackError(f"{where}: {owner}: {field} length {length} exceeds {MAX_NAME_BYTES} bytes")
    if raw[length:] != bytes(MAX_NAME_BYTES - length):
        raise PackError(f"{where}: {owner}: {field} padding is not zero")
    if length == 0:
        if required:
            raise PackError(f"{where}: {owner}: {field} is missing")
        return None
    try:
        text = raw[:length].decode("utf-8")
    except UnicodeDecodeError:
        raise PackError(f"{where}: {owner}: {field} is not valid UTF-8") from None
    problem = name_problem(text)
    if problem:
        raise PackError(f"{where}: {owner}: {field} {text!r} {problem}")
    return text


def _entry_shape(label: str, dtype: np.dtype, ndim: int, shape4: tuple[int, ...], length: int) -> tuple[int, ...]:
    """The shape of an entry: ``ndim`` dimensions, unused slots zero, consistent with ``length``."""
    if not 1 <= ndim <= MAX_NDIM:
        raise PackError(f"{label}: ndim {ndim} is out of range (1 to {MAX_NDIM})")
    if any(shape4[ndim:]):
        raise PackError(f"{label}: shape slots beyond ndim {ndim} are not zero")
    shape = tuple(shape4[:ndim])
    problem = extent_problem(shape, dtype.itemsize)
    if problem:
        raise PackError(f"{label}: {problem}")
    expected = dtype.itemsize * math.prod(shape)
    if length != expected:
        raise PackError(
            f"{label}: length {length} does not match shape {shape} of {dtype.str} ({expected} bytes)"
        )
    return shape


def _check_kind(label: str, kind: str, dtype: np.dtype, shape: tuple[int, ...], ref: str | None) -> None:
    """Per-kind rules: json is 1-d |u1; index is unsigned with a ref; only index has a ref."""
    if kind == "json" and (dtype.str != "|u1" or len(shape) != 1):
        raise PackError(f"{label}: a json section must be 1-d |u1, not {dtype.str} {shape}")
    if kind == "index" and dtype.str not in INDEX_DTYPES:
        raise PackError(f"{label}: an index section must be unsigned, not {dtype.str}")
    if kind != "index" and ref is not None:
        raise PackError(f"{label}: an {kind} section cannot have a ref ({ref!r})")


def _check_layout(where: str, data: mmap.mmap, header: _Header, sections: dict[str, SectionInfo]) -> None:
    """Header, table and sections follow each other in that order without
    overlapping, and every byte between or after them is zero (so a flipped
    padding byte is detected like any other)."""
    regions = [("the header", 0, HEADER_SIZE)]
    regions.append(("the section table", header.table_offset, header.table_offset + header.table_length))
    regions += [(f"section {info.name!r}", info.offset, info.offset + info.length) for info in sections.values()]
    # Order first, so a misplaced section is reported as such rather than as
    # "nonzero padding" where its bytes now sit between two other regions.
    for (previous, _, previous_end), (place, start, _) in zip(regions, regions[1:]):
        if start < previous_end:
            raise PackError(
                f"{where}: {place} starts at {start}, inside {previous} (which ends at {previous_end}): "
                "sections must follow the table in file order and must not overlap"
            )
    for (_, _, previous_end), (place, start, _) in zip(regions, regions[1:]):
        _check_zero(where, data, previous_end, start, f"before {place}")
    _check_zero(where, data, regions[-1][2], header.file_size, "at the end of the file")


def _check_zero(where: str, data: mmap.mmap, start: int, end: int, place: str) -> None:
    """Padding bytes ``[start, end)`` must all be zero."""
    found = _NONZERO_BYTE.search(data, start, end) if end > start else None
    if found:
        raise PackError(f"{where}: nonzero padding byte at offset {found.start()} {place}")


def _check_checksums(where: str, data: mmap.mmap, sections: dict[str, SectionInfo]) -> None:
    """Every section's bytes hash to the checksum in its entry."""
    with memoryview(data) as view:
        for info in sections.values():
            if section_digest(view[info.offset:info.offset + info.length]) != info.checksum:
                raise PackError(f"{where}: section {info.name!r} is corrupted (checksum mismatch)")


def _check_indices(where: str, data: mmap.mmap, sections: dict[str, SectionInfo]) -> None:
    """Every index section refers to an array section and stays below its row count."""
    for info in sections.values():
        if info.kind != "index":
            continue
        target = sections.get(info.ref)
        if target is None:
            raise PackError(f"{where}: index section {info.name!r} refers to missing section {info.ref!r}")
        if target.kind != "array":
            raise PackError(
                f"{where}: index section {info.name!r} refers to {info.ref!r}, "
                f"which is a {target.kind} section, not an array"
            )
        largest = _max_value(data, info)
        if largest is not None and largest >= target.shape[0]:
            raise PackError(
                f"{where}: index section {info.name!r} holds {largest}, "
                f"but {info.ref!r} has only {target.shape[0]} rows"
            )


def _max_value(data: mmap.mmap, info: SectionInfo) -> int | None:
    """Largest value of an unsigned section, ``None`` when empty.

    Kept in its own function so the temporary view is gone before any
    PackError is raised (a traceback holding it would block unmapping).
    """
    count = info.length // info.dtype.itemsize
    if count == 0:
        return None
    return int(np.frombuffer(data, dtype=info.dtype, count=count, offset=info.offset).max())


class _StrictJsonError(ValueError):
    """Raised from json hooks for input that strict JSON forbids."""


def _reject_constant(constant: str) -> object:
    raise _StrictJsonError(f"non-finite number {constant} is not allowed")


def _unique_keys(pairs: list[tuple[str, object]]) -> dict:
    result = dict(pairs)
    if len(result) != len(pairs):
        raise _StrictJsonError("duplicate object key")
    return result


def _parse_json(where: str, data: mmap.mmap, info: SectionInfo) -> object:
    """Parse a json section as strict UTF-8 JSON (no NaN/Infinity, no
    duplicate keys, no lone surrogates)."""
    label = f"{where}: section {info.name!r}"
    raw = data[info.offset:info.offset + info.length]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise PackError(f"{label} is not valid UTF-8 (byte {exc.start})") from None
    try:
        value = json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_unique_keys)
        # Escapes like "\ud800" parse but are not Unicode; re-encoding finds them.
        json.dumps(value, ensure_ascii=False).encode("utf-8")
    except UnicodeEncodeError:
        raise PackError(f"{label} is not valid JSON: it holds an unpaired surrogate escape") from None
    except RecursionError:
        raise PackError(f"{label} is not valid JSON: nested too deeply") from None
    except ValueError as exc:  # JSONDecodeError, _StrictJsonError, int digit limits
        raise PackError(f"{label} is not valid JSON: {exc}") from None
    return value


def _metadata(where: str, sections: dict[str, SectionInfo], parsed: dict[str, object]) -> dict:
    """The ``metadata`` section's object, ``{}`` if the pack has none."""
    info = sections.get("metadata")
    if info is None:
        return {}
    value = parsed.get("metadata")
    if info.kind != "json" or not isinstance(value, dict):
        raise PackError(f"{where}: section 'metadata' must be a json object")
    return value
