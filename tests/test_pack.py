"""Pack format v1: the writer (bake.pack_writer) and the validating reader (runtime.pack).

The hostile-file tests patch valid packs at the byte level with the structs
from runtime.pack, recomputing the table (and section) checksums where a test
wants to get past them, so each rule of docs/pack-format.md is hit on its own.
"""

from __future__ import annotations

import itertools
import mmap
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from bake.pack_writer import PackBuilder, canonical_json, write_pack_atomic
from runtime.errors import PenumbraError
from runtime.pack import (
    ALIGNMENT,
    DTYPES,
    ENTRY,
    ENTRY_SIZE,
    FORMAT_VERSION,
    HEADER,
    HEADER_SIZE,
    INDEX_DTYPES,
    KINDS,
    MAGIC,
    Pack,
    PackError,
    SectionInfo,
    open_pack,
    section_digest,
)

FUZZ = settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# Field positions in ENTRY.unpack(...) (see runtime.pack.ENTRY).
FIELDS = {
    "kind": 0, "dtype": 1, "ndim": 2, "name_length": 3, "ref_length": 4, "reserved_a": 5,
    "shape": slice(6, 10), "offset": 10, "length": 11, "checksum": 12,
    "name": 13, "ref": 14, "reserved_b": 15,
}
# Field positions in HEADER.unpack(...).
HEADER_FIELDS = {
    "magic": 0, "version": 1, "flags": 2, "section_count": 3, "entry_size": 4,
    "table_offset": 5, "table_length": 6, "file_size": 7, "table_checksum": 8,
}
_file_numbers = itertools.count()


# ---------------------------------------------------------------- helpers


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> Path:
    """A directory for pack files; module-scoped so hypothesis tests can use it."""
    return tmp_path_factory.mktemp("packs")


def small_pack() -> bytes:
    """A compact pack with every kind, padding between sections and an empty section."""
    builder = PackBuilder()
    builder.add_json("metadata", {"tool": "test", "inputs": {"a.ply": "00ff"}})
    builder.add_array("caster/box/positions", np.arange(12, dtype=np.float32).reshape(4, 3))
    builder.add_array(
        "caster/box/adjacency",
        np.array([[0, 3, 1, 3, 2, 3], [3, 0, 2, 1, 1, 2]], dtype=np.uint32),
        kind="index",
        ref="caster/box/positions",
    )
    builder.add_array("empty", np.zeros((0, 3), dtype=np.float32))
    builder.add_array("bytes", np.arange(5, dtype=np.uint8))
    builder.add_json("scene", {"casters": ["box"], "name": "t"})
    return builder.to_bytes()


def write_file(directory: Path, data: bytes) -> Path:
    """Write ``data`` to a fresh file (never overwrite one that may still be mapped)."""
    path = directory / f"case{next(_file_numbers)}.pack"
    path.write_bytes(data)
    return path


def rejected(directory: Path, data: bytes, *fragments: str) -> str:
    """Assert the reader refuses ``data`` with a one-line message holding ``fragments``."""
    path = write_file(directory, data)
    with pytest.raises(PackError) as caught:
        open_pack(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    for fragment in fragments:
        assert fragment in message, message
    path.unlink()
    return message


def read_or_reject(directory: Path, data: bytes) -> None:
    """The fuzzing contract: a PackError, or a pack whose every section can be read."""
    path = write_file(directory, data)
    try:
        with open_pack(path) as pack:
            for name, info in pack.sections.items():
                view = pack.array(name)
                assert view.nbytes == info.length
                if info.kind == "json":
                    pack.json(name)
    except PackError:
        pass
    path.unlink()


def header_of(data: bytes) -> list:
    return list(HEADER.unpack_from(data, 0))


def entries_of(data: bytes) -> list[list]:
    header = header_of(data)
    table_offset, count = header[HEADER_FIELDS["table_offset"]], header[HEADER_FIELDS["section_count"]]
    return [list(ENTRY.unpack_from(data, table_offset + i * ENTRY_SIZE)) for i in range(count)]


def entry_index(data: bytes, name: str) -> int:
    names = [entry[FIELDS["name"]].rstrip(b"\0").decode() for entry in entries_of(data)]
    return names.index(name)


def rebuild(data: bytes, entries: list[list], **header_fields) -> bytes:
    """Re-encode ``entries`` into the table and recompute the table checksum,
    then apply ``header_fields`` (which may override the checksum too)."""
    out = bytearray(data)
    header = header_of(data)
    table = b"".join(ENTRY.pack(*entry) for entry in entries)
    offset = header[HEADER_FIELDS["table_offset"]]
    out[offset:offset + len(table)] = table
    header[HEADER_FIELDS["table_checksum"]] = section_digest(table)
    for field, value in header_fields.items():
        header[HEADER_FIELDS[field]] = value
    out[:HEADER_SIZE] = HEADER.pack(*header)
    return bytes(out)


def patch_entry(data: bytes, section: str, **fields) -> bytes:
    """Rewrite fields of the entry of ``section``; the table checksum stays valid."""
    entries = entries_of(data)
    entry = entries[entry_index(data, section)]
    for field, value in fields.items():
        entry[FIELDS[field]] = list(value) if field == "shape" else value
    return rebuild(data, entries)


def patch_section(data: bytes, name: str, payload: bytes) -> bytes:
    """Replace a section's bytes (same length) and fix its checksum and the table's."""
    entries = entries_of(data)
    entry = entries[entry_index(data, name)]
    offset, length = entry[FIELDS["offset"]], entry[FIELDS["length"]]
    assert len(payload) == length
    out = bytearray(data)
    out[offset:offset + length] = payload
    entry[FIELDS["checksum"]] = section_digest(payload)
    return rebuild(bytes(out), entries)


def json_pack(value: object) -> bytes:
    builder = PackBuilder()
    builder.add_json("doc", value)
    return builder.to_bytes()


def mapping_behind(array: np.ndarray) -> object:
    """The object at the end of an array's ``.base`` chain."""
    base = array
    while isinstance(base, np.ndarray):
        assert not base.flags.owndata
        base = base.base
    return base.obj if isinstance(base, memoryview) else base


# ------------------------------------------------------------- round trip


def test_round_trip_every_dtype_and_shape(scratch):
    shapes = [(7,), (0,), (3, 5), (0, 4), (2, 3, 4), (2, 0, 3), (1, 2, 3, 2), (3, 1, 1, 0)]
    rng = np.random.default_rng(7)
    expected = {}
    builder = PackBuilder()
    for code, shape in itertools.product(DTYPES, shapes):
        raw = rng.integers(0, 256, size=int(np.prod(shape)) * np.dtype(code).itemsize, dtype=np.uint8)
        array = raw.view(code).reshape(shape)  # arbitrary bit patterns, NaNs included
        name = f"a/{code[1:]}/{'x'.join(map(str, shape))}"
        builder.add_array(name, array)
        expected[name] = array
    positions = rng.standard_normal((10, 3)).astype(np.float32)
    builder.add_array("mesh/m/positions", positions)
    for code in INDEX_DTYPES:
        builder.add_array(f"mesh/m/indices{code[1:]}", np.array([[0, 9, 5]], dtype=code),
                          kind="index", ref="mesh/m/positions")
    builder.add_json("scene", {"name": "demo", "ü": [1, 2.5, None, True, "ß"]})

    with open_pack(write_file(scratch, builder.to_bytes())) as pack:
        assert list(pack.sections)[:len(expected)] == list(expected)
        for name, array in expected.items():
            got = pack.array(name)
            assert got.dtype.str == array.dtype.str and got.shape == array.shape
            assert got.tobytes() == array.tobytes()
            assert not got.flags.writeable
            assert pack.sections[name].offset % ALIGNMENT == 0
            if got.size:
                assert isinstance(mapping_behind(got), mmap.mmap)
                assert np.shares_memory(got, pack.array(name))  # two views, one mapping
        with pytest.raises(ValueError):
            pack.array("mesh/m/positions")[0, 0] = 1.0
        np.testing.assert_array_equal(pack.array("mesh/m/positions"), positions)
        assert pack.sections["mesh/m/indicesu4"].ref == "mesh/m/positions"
        assert pack.sections["mesh/m/indicesu4"].kind == "index"
        assert pack.json("scene") == {"name": "demo", "ü": [1, 2.5, None, True, "ß"]}
        assert pack.metadata == {}


@FUZZ
@given(
    arrays=st.lists(
        hnp.arrays(
            dtype=st.sampled_from(DTYPES + (">f4", ">u2", ">i8", "=f8")).map(np.dtype),
            shape=hnp.array_shapes(min_dims=1, max_dims=4, min_side=0, max_side=4),
        ),
        min_size=1,
        max_size=4,
    )
)
def test_round_trip_property(scratch, arrays):
    builder = PackBuilder()
    for number, array in enumerate(arrays):
        builder.add_array(f"s{number}", array)
    data = builder.to_bytes()
    assert len(data) % ALIGNMENT == 0
    with open_pack(write_file(scratch, data)) as pack:
        for number, array in enumerate(arrays):
            little = array.astype(array.dtype.newbyteorder("<"))
            got = pack.array(f"s{number}")
            assert got.dtype.str == little.dtype.str and got.shape == array.shape
            assert got.tobytes() == little.tobytes()  # bit-exact, NaN payloads and -0.0 too


def test_non_contiguous_and_big_endian_are_stored_c_order_little_endian(scratch):
    base = np.arange(24, dtype=">i4").reshape(4, 6)
    builder = PackBuilder()
    builder.add_array("t", base.T)  # Fortran-ordered view
    builder.add_array("s", base[::2, ::3])
    with open_pack(write_file(scratch, builder.to_bytes())) as pack:
        assert pack.sections["t"].dtype.str == "<i4"
        np.testing.assert_array_equal(pack.array("t"), base.T)
        np.testing.assert_array_equal(pack.array("s"), base[::2, ::3])


def test_section_info_and_pack_api(scratch):
    path = write_file(scratch, small_pack())
    with open_pack(path) as pack:
        assert isinstance(pack, Pack) and pack.path == path
        info = pack.sections["caster/box/adjacency"]
        assert isinstance(info, SectionInfo)
        assert (info.kind, info.dtype, info.shape) == ("index", np.dtype("<u4"), (2, 6))
        assert info.ref == "caster/box/positions"
        assert info.length == 48 and info.offset % ALIGNMENT == 0
        assert info.checksum == section_digest(pack.array("caster/box/adjacency").tobytes())
        assert pack.names("caster/") == ["caster/box/positions", "caster/box/adjacency"]
        assert pack.names() == list(pack.sections)
        assert pack.metadata == {"inputs": {"a.ply": "00ff"}, "tool": "test"}
        assert pack.json("scene") == {"casters": ["box"], "name": "t"}
        assert pack.json("scene") is not pack.json("scene")  # fresh objects
        assert pack.sections["scene"].dtype == np.dtype("|u1")
        with pytest.raises(PackError, match="no section 'nope'"):
            pack.array("nope")
        with pytest.raises(PackError, match="not json"):
            pack.json("caster/box/positions")
        view = pack.array("caster/box/positions")
    # Closing with a live view defers the unmapping instead of failing.
    assert view[3, 2] == 11.0
    pack.close()  # idempotent
    with pytest.raises(ValueError, match="closed"):
        pack.array("empty")


def test_section_digest_is_blake2b_16():
    import hashlib

    assert section_digest(b"abc") == hashlib.blake2b(b"abc", digest_size=16).digest()
    assert section_digest(memoryview(b"abc")) == section_digest(b"abc")


def test_layout_matches_the_spec():
    data = small_pack()
    magic, version, flags, count, entry_size, table_offset, table_length, file_size, checksum = HEADER.unpack_from(data)
    assert (HEADER.format, ENTRY.format) == ("<8sIIIIQQQ16s", "<BBBBB3s4QQQ16s120s120s8s")  # as documented
    assert (HEADER_SIZE, ENTRY_SIZE) == (64, 320)
    assert DTYPES == ("|u1", "<u2", "<u4", "<u8", "|i1", "<i2", "<i4", "<i8", "<f2", "<f4", "<f8")
    assert KINDS == ("array", "index", "json") and MAGIC == b"PNMBRPK\x00"
    assert (magic, version, flags, count, entry_size) == (MAGIC, FORMAT_VERSION, 0, 6, ENTRY_SIZE)
    assert (table_offset, table_length, file_size) == (64, 6 * 320, len(data))
    assert checksum == section_digest(data[64:64 + 6 * 320])
    entries = entries_of(data)
    expected_offset = 64 + 6 * 320  # 1984, a multiple of 64
    for entry in entries:
        assert entry[FIELDS["offset"]] == expected_offset
        expected_offset = -(-(expected_offset + entry[FIELDS["length"]]) // ALIGNMENT) * ALIGNMENT
    assert expected_offset == len(data)
    metadata = entries[0]
    assert metadata[FIELDS["kind"]] == KINDS.index("json")
    assert data[metadata[FIELDS["offset"]]:][:metadata[FIELDS["length"]]] == canonical_json(
        {"tool": "test", "inputs": {"a.ply": "00ff"}}
    )


def test_empty_pack(scratch):
    data = PackBuilder().to_bytes()
    assert len(data) == HEADER_SIZE
    with open_pack(write_file(scratch, data)) as pack:
        assert pack.sections == {} and pack.metadata == {}


def test_deterministic_bytes():
    assert small_pack() == small_pack()
    builder = PackBuilder()
    builder.add_json("b", {"y": 1, "x": [1.5, "é"]})
    builder.add_json("a", {"x": [1.5, "é"], "y": 1})
    data = builder.to_bytes()
    assert data == builder.to_bytes()
    a, b = entries_of(data)[1], entries_of(data)[0]
    assert a[FIELDS["checksum"]] == b[FIELDS["checksum"]]  # key order does not matter
    assert canonical_json({"y": 1, "x": [1.5, "é"]}) == '{"x":[1.5,"é"],"y":1}'.encode()


def test_later_changes_to_an_added_array_do_not_leak_into_the_pack():
    array = np.zeros(4, dtype=np.float32)
    builder = PackBuilder()
    builder.add_array("a", array)
    before = builder.to_bytes()
    array[:] = 1.0
    assert builder.to_bytes() == before


# ---------------------------------------------------------- builder misuse


def _builder_with_positions() -> PackBuilder:
    builder = PackBuilder()
    builder.add_array("pos", np.zeros((3, 3), np.float32))
    builder.add_json("doc", {"a": 1})
    return builder


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda b: b.add_array("", np.zeros(1)), "empty"),
        (lambda b: b.add_array("a b", np.zeros(1)), "characters"),
        (lambda b: b.add_array("é", np.zeros(1)), "characters"),
        (lambda b: b.add_array("x" * 121, np.zeros(1)), "121 bytes"),
        (lambda b: b.add_array("pos", np.zeros(1)), "already added"),
        (lambda b: b.add_json("doc", {}), "already added"),
        (lambda b: b.add_array("o", np.array([None], dtype=object)), "not supported"),
        (lambda b: b.add_array("c", np.zeros(2, np.complex64)), "not supported"),
        (lambda b: b.add_array("v", np.zeros(2, "V4")), "not supported"),
        (lambda b: b.add_array("r", np.zeros(2, [("x", "<f4")])), "not supported"),
        (lambda b: b.add_array("b", np.zeros(2, bool)), "not supported"),
        (lambda b: b.add_array("u", np.array(["a"])), "not supported"),
        (lambda b: b.add_array("z", np.float32(1.0)), "0 dimensions"),
        (lambda b: b.add_array("f", np.zeros((1,) * 5, np.float32)), "5 dimensions"),
        (lambda b: b.add_array("j", np.zeros(3, np.uint8), kind="json"), "add_json"),
        (lambda b: b.add_array("k", np.zeros(3, np.uint8), kind="mesh"), "kind"),
        (lambda b: b.add_array("i", np.zeros(3, np.int32), kind="index", ref="pos"), "unsigned"),
        (lambda b: b.add_array("i", np.zeros(3, np.float32), kind="index", ref="pos"), "unsigned"),
        (lambda b: b.add_array("i", np.zeros(3, np.uint32), kind="index"), "needs ref"),
        (lambda b: b.add_array("i", np.zeros(3, np.uint32), kind="index", ref="a b"), "ref"),
        (lambda b: b.add_array("i", np.array([3], np.uint32), kind="index", ref="pos"), "holds 3"),
        (lambda b: b.add_array("i", np.array([0], np.uint32), kind="index", ref="doc"), "not an array"),
        (lambda b: b.add_array("a", np.zeros(3, np.float32), ref="pos"), "only an index"),
        (lambda b: b.add_json("n", [float("nan")]), "Out of range"),
        (lambda b: b.add_json("metadata", [1]), "JSON object"),
    ],
)
def test_builder_rejects_misuse(call, match):
    with pytest.raises(ValueError, match=match):
        call(_builder_with_positions())


def test_builder_checks_forward_refs_at_to_bytes():
    builder = PackBuilder()
    builder.add_array("idx", np.array([[0, 1, 4]], np.uint32), kind="index", ref="pos")
    with pytest.raises(ValueError, match="was not added"):
        builder.to_bytes()
    builder.add_array("pos", np.zeros((4, 3), np.float32))
    with pytest.raises(ValueError, match="holds 4"):
        builder.to_bytes()
    builder = PackBuilder()
    builder.add_array("idx", np.zeros((0, 3), np.uint32), kind="index", ref="pos")
    builder.add_array("pos", np.zeros((0, 3), np.float32))
    assert builder.to_bytes()  # an empty index into an empty array is fine


# ------------------------------------------------------- unreadable files


def test_missing_file_and_directory(scratch):
    with pytest.raises(PackError, match="cannot read"):
        open_pack(scratch / "absent.pack")
    with pytest.raises(PackError, match="cannot read"):
        open_pack(scratch)
    with pytest.raises(PackError, match="cannot read"):
        open_pack("bad\0name.pack")
    assert issubclass(PackError, PenumbraError)


def test_truncation_is_rejected_at_every_sampled_length(scratch):
    data = small_pack()
    lengths = set(range(HEADER_SIZE + 1)) | set(range(HEADER_SIZE, len(data), 7)) | {len(data) - 1}
    for length in sorted(lengths):
        message = rejected(scratch, data[:length])
        assert "truncated" in message, message


def test_wrong_magic(scratch):
    rejected(scratch, b"PK\x03\x04" + small_pack()[4:], "wrong magic", "not a Penumbra pack")
    rejected(scratch, bytes(HEADER_SIZE), "wrong magic")


def test_wrong_version(scratch):
    data = small_pack()
    header = header_of(data)
    header[HEADER_FIELDS["version"]] = 7
    patched = HEADER.pack(*header) + data[HEADER_SIZE:]
    rejected(scratch, patched, "unsupported pack format version 7", "supports version 1")


@pytest.mark.parametrize(
    "fields, match",
    [
        ({"flags": 1}, "flags"),
        ({"entry_size": 256}, "entry size"),
        ({"file_size": 10**9}, "truncated"),
        ({"section_count": 5}, "expected 5 × 320"),
        ({"table_length": 320}, "expected 6 × 320"),
        ({"section_count": 2**32 - 1, "table_length": (2**32 - 1) * 320}, "out of bounds"),
        ({"table_offset": 0}, "out of bounds"),
        ({"table_offset": 65}, "aligned"),
        ({"table_offset": 2**64 - 64}, "out of bounds"),
        ({"table_offset": 128}, "section table is corrupted"),
        ({"table_checksum": bytes(16)}, "section table is corrupted (checksum mismatch)"),
    ],
)
def test_hostile_header(scratch, fields, match):
    data = small_pack()
    header = header_of(data)
    for field, value in fields.items():
        header[HEADER_FIELDS[field]] = value
    rejected(scratch, HEADER.pack(*header) + data[HEADER_SIZE:], match)


def test_file_size_must_match_and_be_aligned(scratch):
    data = small_pack()
    rejected(scratch, data + bytes(ALIGNMENT), "header says the file is")
    odd = bytearray(data + bytes(8))
    odd[:HEADER_SIZE] = HEADER.pack(*[len(odd) if i == 7 else v for i, v in enumerate(header_of(data))])
    rejected(scratch, bytes(odd), "not a multiple of 64")


# ----------------------------------------------------------- hostile tables


POS, ADJ = "caster/box/positions", "caster/box/adjacency"


@pytest.mark.parametrize(
    "name, fields, match",
    [
        (POS, {"offset": 2**20}, "out of bounds"),
        (POS, {"offset": 2**64 - 64}, "out of bounds"),
        (POS, {"shape": (10**6, 3, 0, 0), "length": 12 * 10**6}, "out of bounds"),
        (POS, {"shape": (2**62, 3, 0, 0)}, "too large"),
        (POS, {"shape": (0, 2**62, 2**62, 0), "length": 0, "ndim": 3}, "too large"),
        (POS, {"shape": (2**64 - 1, 2**64 - 1, 2**64 - 1, 2**64 - 1), "ndim": 4}, "too large"),
        (POS, {"length": 52}, "does not match shape"),
        (POS, {"length": 0}, "does not match shape"),
        (POS, {"shape": (4, 3, 1, 0)}, "beyond ndim"),
        (POS, {"ndim": 0}, "ndim 0"),
        (POS, {"ndim": 5}, "ndim 5"),
        (POS, {"dtype": len(DTYPES)}, "not in the whitelist"),
        (POS, {"dtype": 255}, "not in the whitelist"),
        (POS, {"dtype": DTYPES.index("<f8")}, "does not match shape"),
        (POS, {"kind": 3}, "unknown kind"),
        (POS, {"offset": 2048 - 64 + 4}, "not a multiple of 64"),
        (POS, {"reserved_a": b"\x00\x01\x00"}, "reserved"),
        (POS, {"reserved_b": b"\x01" + bytes(7)}, "reserved"),
        (POS, {"name": b"\xff\xfe", "name_length": 2}, "not valid UTF-8"),
        (POS, {"name": b"a b", "name_length": 3}, "characters outside"),
        (POS, {"name": b"", "name_length": 0}, "is missing"),
        (POS, {"name_length": 121}, "exceeds 120"),
        (POS, {"name_length": 5}, "padding is not zero"),
        (POS, {"name": b"metadata", "name_length": 8}, "duplicate section name 'metadata'"),
        (POS, {"ref": b"empty", "ref_length": 5}, "cannot have a ref"),
        (ADJ, {"ref": b"nothere", "ref_length": 7}, "refers to missing section 'nothere'"),
        (ADJ, {"ref": b"scene", "ref_length": 5}, "not an array"),
        (ADJ, {"ref": b"", "ref_length": 0}, "ref is missing"),
        (ADJ, {"ref": b"\xc3\x28", "ref_length": 2}, "ref is not valid UTF-8"),
        (ADJ, {"dtype": DTYPES.index("<i4")}, "must be unsigned"),
        (ADJ, {"dtype": DTYPES.index("<f4")}, "must be unsigned"),
        (ADJ, {"kind": KINDS.index("json")}, "must be 1-d |u1"),
        ("scene", {"kind": KINDS.index("index")}, "ref is missing"),
    ],
)
def test_hostile_entry(scratch, name, fields, match):
    rejected(scratch, patch_entry(small_pack(), name, **fields), "section", match)


def test_name_errors_name_the_section(scratch):
    message = rejected(scratch, patch_entry(small_pack(), POS, length=52))
    assert "section 'caster/box/positions'" in message


def test_overlapping_and_out_of_order_sections(scratch):
    data = small_pack()
    entries = entries_of(data)
    pos_offset = entries[1][FIELDS["offset"]]
    rejected(scratch, patch_entry(data, ADJ, offset=pos_offset), "inside section 'caster/box/positions'", "overlap")
    # Swapping two entries keeps every section in bounds but breaks file order.
    entries[1], entries[2] = entries[2], entries[1]
    rejected(scratch, rebuild(data, entries), "file order")
    # A section may not sit in the header or the table.
    rejected(scratch, patch_entry(data, "metadata", offset=64), "inside the section table")
    rejected(scratch, patch_entry(data, "metadata", offset=0), "inside the section table")


def test_moved_section_leaves_nonzero_bytes_detected(scratch):
    data = small_pack()
    offset = entries_of(data)[0][FIELDS["offset"]]
    # Point the metadata entry one alignment step further: its old bytes become "padding".
    rejected(scratch, patch_entry(data, "metadata", offset=offset + 64), "metadata")


def test_nonzero_padding_is_rejected(scratch):
    data = small_pack()
    bytes_entry = entries_of(data)[entry_index(data, "bytes")]
    end = bytes_entry[FIELDS["offset"]] + bytes_entry[FIELDS["length"]]
    for position, place in [(end, "before section 'scene'"), (len(data) - 1, "at the end of the file")]:
        corrupt = bytearray(data)
        corrupt[position] = 1
        rejected(scratch, bytes(corrupt), f"nonzero padding byte at offset {position}", place)


def test_section_checksum_mismatch_message(scratch):
    data = bytearray(small_pack())
    offset = entries_of(bytes(data))[entry_index(bytes(data), ADJ)][FIELDS["offset"]]
    data[offset] ^= 0x01
    message = rejected(scratch, bytes(data))
    assert message.endswith("section 'caster/box/adjacency' is corrupted (checksum mismatch)")


@pytest.mark.parametrize("value", [4, 5, 2**32 - 1])
def test_index_values_out_of_range(scratch, value):
    adjacency = np.array([[0, 3, 1, 3, 2, 3], [3, 0, 2, 1, 1, value]], dtype="<u4")
    patched = patch_section(small_pack(), ADJ, adjacency.tobytes())
    rejected(scratch, patched, f"index section '{ADJ}' holds {value}", "only 4 rows")


def test_index_into_empty_array(scratch):
    builder = PackBuilder()
    builder.add_array("pos", np.zeros((1, 3), np.float32))
    builder.add_array("idx", np.zeros(2, np.uint8), kind="index", ref="pos")
    data = builder.to_bytes()
    read_or_reject(scratch, data)
    empty = patch_entry(data, "pos", shape=(0, 3, 0, 0), length=0, checksum=section_digest(b""))
    rejected(scratch, empty, "only 0 rows")


@pytest.mark.parametrize(
    "original, payload, match",
    [
        ([1.0, 2.0], b"[NaN,2.0]", "NaN is not allowed"),
        ("abcdefgh", b"[Infinity]", "Infinity is not allowed"),
        ("abcdefghi", b"[-Infinity]", "-Infinity is not allowed"),
        ("ab", b'"\xff\xfe"', "not valid UTF-8"),
        ("abc", b'"\xed\xa0\x80"', "not valid UTF-8"),  # UTF-8-encoded surrogate
        ({"a": 1, "b": 2}, b'{"a":1,"a":2}', "duplicate object key"),
        ("abcdefgh", b'"\\ud800xy"', "unpaired surrogate"),
        ([1, 2], b"[1,2,", "not valid JSON"),
        ([1, 2], b"\xef\xbb\xbf[]", "not valid JSON"),  # BOM
        ("ab", b"    ", "not valid JSON"),
    ],
)
def test_invalid_json_sections(scratch, original, payload, match):
    data = json_pack(original)
    assert len(canonical_json(original)) == len(payload)
    rejected(scratch, patch_section(data, "doc", payload), "section 'doc'", match)


def test_deeply_nested_and_huge_number_json(scratch):
    depth = 100_000
    data = json_pack("x" * (2 * depth - 2))
    rejected(scratch, patch_section(data, "doc", b"[" * depth + b"]" * depth), "nested too deeply")
    data = json_pack("x" * 4998)
    rejected(scratch, patch_section(data, "doc", b"9" * 5000), "not valid JSON")


def test_metadata_must_be_a_json_object(scratch):
    builder = PackBuilder()
    builder.add_json("metadata", {"a": 1})
    rejected(scratch, patch_section(builder.to_bytes(), "metadata", b"[1,2,3]"), "'metadata' must be a json object")
    builder = PackBuilder()
    builder.add_array("metadata", np.zeros(3, np.uint8))
    rejected(scratch, builder.to_bytes(), "'metadata' must be a json object")


def test_every_single_byte_flip_is_detected(scratch):
    data = small_pack()
    for position in range(len(data)):
        corrupt = bytearray(data)
        corrupt[position] ^= 0xFF
        rejected(scratch, bytes(corrupt))


@FUZZ
@given(flips=st.dictionaries(st.integers(0, 2**31), st.integers(1, 255), min_size=1, max_size=4))
def test_random_byte_flips_are_detected(scratch, flips):
    data = bytearray(small_pack())
    for position, xor in flips.items():
        data[position % len(data)] ^= xor
    if bytes(data) != small_pack():  # two flips on one byte may cancel out
        rejected(scratch, bytes(data))


# ---------------------------------------------------------------- fuzzing


@FUZZ
@given(blob=st.binary(max_size=600))
def test_fuzz_arbitrary_bytes(scratch, blob):
    read_or_reject(scratch, blob)
    read_or_reject(scratch, MAGIC + blob)


@FUZZ
@given(
    fields=st.fixed_dictionaries({
        "section_count": st.integers(0, 2**32 - 1),
        "entry_size": st.sampled_from([ENTRY_SIZE, 0, 2**32 - 1]),
        "table_offset": st.integers(0, 2**64 - 1) | st.sampled_from([0, 64, 128]),
        "table_length": st.integers(0, 2**64 - 1) | st.sampled_from([0, 320, 640]),
    }),
    body=st.binary(max_size=1000),
)
def test_fuzz_headers_with_valid_table_checksum(scratch, fields, body):
    body = body + bytes(-(len(body) + HEADER_SIZE) % ALIGNMENT)
    size = HEADER_SIZE + len(body)
    start, end = fields["table_offset"], fields["table_offset"] + fields["table_length"]
    table = body[start - HEADER_SIZE:end - HEADER_SIZE] if HEADER_SIZE <= start <= end <= size else b""
    header = HEADER.pack(MAGIC, FORMAT_VERSION, 0, fields["section_count"], fields["entry_size"],
                         fields["table_offset"], fields["table_length"], size, section_digest(table))
    read_or_reject(scratch, header + body)


_ENTRY_VALUES = {
    "kind": st.integers(0, 255),
    "dtype": st.integers(0, 255),
    "ndim": st.integers(0, 255),
    "name_length": st.integers(0, 255),
    "ref_length": st.integers(0, 255),
    "offset": st.integers(0, 2**64 - 1) | st.integers(0, 4096).map(lambda v: v * 64),
    "length": st.integers(0, 2**64 - 1) | st.integers(0, 256),
    "name": st.binary(max_size=120) | st.sampled_from([b"metadata", b"scene", b"bytes", POS.encode()]),
    "ref": st.binary(max_size=120) | st.sampled_from([b"empty", b"scene", b"bytes", POS.encode()]),
    "shape": st.lists(st.integers(0, 2**64 - 1) | st.integers(0, 8), min_size=4, max_size=4),
}


@FUZZ
@given(
    edits=st.lists(
        st.tuples(st.integers(0, 5), st.sampled_from(sorted(_ENTRY_VALUES)), st.data()),
        min_size=1,
        max_size=4,
    )
)
def test_fuzz_hostile_tables(scratch, edits):
    data = small_pack()
    entries = entries_of(data)
    for number, field, draw in edits:
        value = draw.draw(_ENTRY_VALUES[field])
        entries[number][FIELDS[field]] = value
    read_or_reject(scratch, rebuild(data, entries))


@FUZZ
@given(
    position=st.integers(0, 4000),
    cut=st.integers(0, 300),
    insert=st.binary(max_size=300),
)
def test_fuzz_spliced_packs(scratch, position, cut, insert):
    data = small_pack()
    position %= len(data)
    read_or_reject(scratch, data[:position] + insert + data[position + cut:])


# ------------------------------------------------------ atomic writing


def test_write_pack_atomic_creates_and_replaces(tmp_path):
    target = tmp_path / "scene.pack"
    write_pack_atomic(target, b"first")
    assert target.read_bytes() == b"first"
    assert (target.stat().st_mode & 0o777) == 0o644
    target.chmod(0o600)
    write_pack_atomic(str(target), small_pack())
    assert target.read_bytes() == small_pack()
    assert (target.stat().st_mode & 0o777) == 0o600  # an existing pack keeps its mode
    assert sorted(os.listdir(tmp_path)) == ["scene.pack"]


@pytest.mark.parametrize("failing", ["replace", "fsync", "interrupt"])
def test_write_pack_atomic_failure_leaves_old_file(tmp_path, monkeypatch, failing):
    target = tmp_path / "scene.pack"
    target.write_bytes(b"old pack")

    def fail(*args, **kwargs):
        raise KeyboardInterrupt if failing == "interrupt" else OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace" if failing == "replace" else "fsync", fail)
    with pytest.raises(KeyboardInterrupt if failing == "interrupt" else OSError):
        write_pack_atomic(target, b"new pack")
    monkeypatch.undo()
    assert target.read_bytes() == b"old pack"
    assert sorted(os.listdir(tmp_path)) == ["scene.pack"]


def test_write_pack_atomic_into_missing_directory(tmp_path):
    with pytest.raises(FileNotFoundError):
        write_pack_atomic(tmp_path / "nope" / "scene.pack", b"x")


# ------------------------------------------------------------- boundaries


def test_reader_imports_nothing_from_the_bake():
    code = (
        "import sys, runtime.pack\n"
        "bad = [m for m in ('bake', 'trimesh', 'pymeshlab', 'fast_simplification', 'OpenImageIO', 'OpenEXR')"
        " if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    root = Path(__file__).resolve().parents[1]
    subprocess.run([sys.executable, "-c", code], cwd=root, check=True)
