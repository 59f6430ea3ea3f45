"""Compressed glTF geometry: KHR_draco_mesh_compression (DracoPy) and EXT_meshopt_compression (meshoptimizer).

The tests encode their own meshes with each library's encoder and hold the
importer to the reference decoder called directly: every decoded attribute and
the indices bit for bit (np.array_equal on the raw arrays, dtypes equal). A
compressed file and the plain file of the same decoded mesh bake to the same
pack: every section's bytes, and the metadata but for its input digests and
build key (the source files differ). Broken compressed data gives one error
line naming the file and the glTF path.
"""

from __future__ import annotations

import ctypes
import sys
from pathlib import Path

import numpy as np
import pytest

from bake import gltf
from bake.manifest import load_manifest
from bake.pipeline import Progress, bake
from penumbra_core.errors import PenumbraError
from penumbra_core.pack import open_pack
from tests.support.geometry import box_faces
from tests.test_gltf import _one_line, write_glb

DracoPy = pytest.importorskip("DracoPy")
meshopt = pytest.importorskip("meshoptimizer")

_COMPONENT = {np.dtype(np.float32): 5126, np.dtype(np.uint16): 5123, np.dtype(np.uint32): 5125,
              np.dtype(np.int8): 5120, np.dtype(np.int16): 5122}
_TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}


def mesh():
    """A closed box (24 vertices, 12 triangles) with normals and uvs, float32/uint16, scaled off the unit."""
    corners, normals, uvs, faces = box_faces()
    rng = np.random.default_rng(7)
    positions = (0.37 * corners + rng.uniform(-0.01, 0.01, corners.shape)).astype(np.float32)
    uvs = (uvs * 0.9 + 0.05).astype(np.float32)
    return positions, normals.astype(np.float32), uvs, faces.astype(np.uint16)


def _document(primitive: dict, accessors: list, views: list, blob_len: int, extensions: list[str],
              buffers: list | None = None) -> dict:
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "Box", "mesh": 0}],
        "meshes": [{"primitives": [primitive]}],
        "materials": [{"name": "Grey", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0]}}],
        "accessors": accessors, "bufferViews": views,
        "buffers": buffers if buffers is not None else [{"byteLength": blob_len}],
    }
    if extensions:
        doc["extensionsUsed"] = list(extensions)
        doc["extensionsRequired"] = list(extensions)
    return doc


def plain_glb(path: Path, positions, uvs, faces, normals=None) -> Path:
    """An uncompressed GLB of one primitive (the reference for the bake comparisons)."""
    blob, views, accessors = bytearray(), [], []
    attributes = {}

    def add(array: np.ndarray, kind: str) -> int:
        while len(blob) % 4:
            blob.append(0)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": array.nbytes})
        blob.extend(array.tobytes())
        entry = {"bufferView": len(views) - 1, "componentType": _COMPONENT[array.dtype],
                 "count": len(array) if kind != "SCALAR" else array.size, "type": kind}
        if kind == "VEC3":
            entry["min"], entry["max"] = array.min(0).tolist(), array.max(0).tolist()
        accessors.append(entry)
        return len(accessors) - 1

    attributes["POSITION"] = add(positions, "VEC3")
    if normals is not None:
        attributes["NORMAL"] = add(normals, "VEC3")
    attributes["TEXCOORD_0"] = add(uvs, "VEC2")
    primitive = {"attributes": attributes, "indices": add(faces.reshape(-1), "SCALAR"), "material": 0}
    return write_glb(path, _document(primitive, accessors, views, len(blob), []), bytes(blob))


# --------------------------------------------------------------------------------------------------
# Draco


def draco_glb(path: Path, encoded: bytes, counts: tuple[int, int], ids: dict[str, int]) -> Path:
    """A GLB whose one primitive is ``encoded`` (KHR_draco_mesh_compression); accessors without bufferViews."""
    vertices, indices = counts
    accessors = [{"componentType": 5126, "count": vertices, "type": "VEC3"},
                 {"componentType": 5126, "count": vertices, "type": "VEC3"},
                 {"componentType": 5126, "count": vertices, "type": "VEC2"},
                 {"componentType": 5125, "count": indices, "type": "SCALAR"}]
    views = [{"buffer": 0, "byteOffset": 0, "byteLength": len(encoded)}]
    primitive = {"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3, "material": 0,
                 "extensions": {"KHR_draco_mesh_compression": {"bufferView": 0, "attributes": ids}}}
    doc = _document(primitive, accessors, views, len(encoded), ["KHR_draco_mesh_compression"])
    return write_glb(path, doc, encoded)


def draco_encoded():
    positions, normals, uvs, faces = mesh()
    # default (not order-preserving) encoding: Draco reorders the vertices, so only the decoder's order is right
    # (DracoPy's encoder takes float64 uvs and normals)
    encoded = DracoPy.encode(positions, faces.astype(np.uint32), quantization_bits=11,
                             tex_coord=uvs.astype(np.float64), normals=normals.astype(np.float64),
                             tex_coord_quantization_bits=10, normal_quantization_bits=8)
    reference = DracoPy.decode(encoded)
    ids = {}
    for attribute in reference.attributes:
        semantic = {0: "POSITION", 1: "NORMAL", 3: "TEXCOORD_0"}[attribute["attribute_type"]]
        ids[semantic] = attribute["unique_id"]
    return encoded, reference, ids


def test_draco_decodes_bit_identical_to_dracopy(tmp_path: Path):
    encoded, reference, ids = draco_encoded()
    path = draco_glb(tmp_path / "draco.glb", encoded, (len(reference.points), reference.faces.size), ids)
    doc = gltf.GltfDocument(path)
    for semantic, unique_id in ids.items():
        expected = np.asarray(reference.get_attribute_by_unique_id(unique_id)["data"])
        got = doc.primitive_attribute_raw(0, 0, semantic)
        assert got.dtype == expected.dtype and np.array_equal(got, expected), semantic
    got_indices = doc.primitive_attribute_raw(0, 0, "indices").reshape(-1)
    assert np.array_equal(got_indices, np.asarray(reference.faces).reshape(-1))
    # the import and the bake's loader give the same vertices
    manifest = load_manifest(path, ground=False)  # the file alone, no default ground
    (obj,) = manifest.objects
    loaded = obj.part.load()
    assert np.array_equal(loaded.positions, np.asarray(reference.points, np.float64))
    assert np.array_equal(loaded.faces, np.asarray(reference.faces, np.int64))
    uv = np.asarray(reference.tex_coord, np.float64)
    assert np.array_equal(loaded.uvs, np.stack([uv[:, 0], 1.0 - uv[:, 1]], 1))
    assert not any("extension" in w or "Draco" in w for w in manifest.warnings), manifest.warnings


def _compare_packs(a: Path, b: Path) -> int:
    """Every section of two packs: same names, kinds, dtypes, shapes and bytes; ``metadata`` equal but for
    ``inputs`` and ``build_key`` (the source files' digests). Returns the number of sections compared."""
    with open_pack(a) as pa, open_pack(b) as pb:
        assert list(pa.sections) == list(pb.sections)
        for name, info in pa.sections.items():
            other = pb.sections[name]
            assert (info.kind, info.dtype, info.shape) == (other.kind, other.dtype, other.shape), name
            if name == "metadata":
                ma, mb = pa.json(name), pb.json(name)
                assert ma.pop("inputs") != mb.pop("inputs")  # the two source files differ …
                ma.pop("build_key"), mb.pop("build_key")
                assert ma == mb  # … and nothing else does
            else:
                assert info.checksum == other.checksum, name
                assert pa.array(name).tobytes() == pb.array(name).tobytes(), name
        return len(pa.sections)


def test_draco_bakes_like_the_plain_file_of_its_decoded_mesh(tmp_path: Path):
    encoded, reference, ids = draco_encoded()
    (tmp_path / "draco").mkdir()
    (tmp_path / "plain").mkdir()
    compressed = draco_glb(tmp_path / "draco" / "model.glb", encoded,
                           (len(reference.points), reference.faces.size), ids)
    plain = plain_glb(tmp_path / "plain" / "model.glb", np.asarray(reference.points),
                      np.asarray(reference.tex_coord), np.asarray(reference.faces, np.uint32),
                      np.asarray(reference.normals))
    quiet = Progress(quiet=True)
    packs = [bake(path, tmp_path / f"out-{path.parent.name}", use_cache=False, progress=quiet).pack
             for path in (compressed, plain)]
    assert _compare_packs(*packs) > 5


def test_broken_draco_data_is_one_line(tmp_path: Path):
    encoded, reference, ids = draco_encoded()
    counts = (len(reference.points), reference.faces.size)
    path = draco_glb(tmp_path / "truncated.glb", encoded[: len(encoded) // 2], counts, ids)
    with pytest.raises(PenumbraError) as exc:
        load_manifest(path)
    _one_line(exc, str(path), "meshes[0].primitives[0].extensions.KHR_draco_mesh_compression", "cannot decode")
    path = draco_glb(tmp_path / "count.glb", encoded, (counts[0] + 1, counts[1]), ids)
    with pytest.raises(PenumbraError) as exc:
        load_manifest(path)
    _one_line(exc, str(path), "meshes[0].primitives[0].attributes.POSITION", "the accessor says")
    path = draco_glb(tmp_path / "id.glb", encoded, counts, {**ids, "POSITION": 9})
    with pytest.raises(PenumbraError) as exc:
        load_manifest(path)
    _one_line(exc, str(path), "KHR_draco_mesh_compression.attributes.POSITION", "no attribute id 9")


def test_required_draco_without_dracopy_gives_the_install_hint(tmp_path: Path, monkeypatch):
    encoded, reference, ids = draco_encoded()
    path = draco_glb(tmp_path / "draco.glb", encoded, (len(reference.points), reference.faces.size), ids)
    monkeypatch.setitem(sys.modules, "DracoPy", None)  # import DracoPy now raises ImportError
    with pytest.raises(PenumbraError) as exc:
        load_manifest(path)
    _one_line(exc, "DracoPy", "KHR_draco_mesh_compression", "pip install 'penumbra[gltf]'")


# --------------------------------------------------------------------------------------------------
# meshopt


def _encoder_lib():
    """The package's own shared library, loaded on a handle of our own with the filter encoders' signatures
    (the package wraps the decoders' filters, not the encoders')."""
    from meshoptimizer import _loader

    lib = ctypes.CDLL(_loader.lib_path)
    size = ctypes.c_size_t
    lib.meshopt_encodeFilterOct.argtypes = [ctypes.c_void_p, size, size, ctypes.c_int, ctypes.c_void_p]
    lib.meshopt_encodeFilterExp.argtypes = [ctypes.c_void_p, size, size, ctypes.c_int, ctypes.c_void_p, ctypes.c_int]
    return lib


def encode_oct(normals: np.ndarray) -> np.ndarray:
    """(N, 3) float normals → (N, 4) int8, the octahedral filter's input (8 bits)."""
    lib, data = _encoder_lib(), np.ascontiguousarray(np.hstack([normals, np.ones((len(normals), 1))]), np.float32)
    out = np.zeros((len(normals), 4), np.int8)
    lib.meshopt_encodeFilterOct(out.ctypes.data, len(normals), 4, 8, data.ctypes.data)
    return out


def encode_exp(values: np.ndarray) -> np.ndarray:
    """(N, K) float → (N, K) uint32 of the exponential filter (15-bit mantissas, one exponent per component)."""
    lib, data = _encoder_lib(), np.ascontiguousarray(values, np.float32)
    out = np.zeros(values.shape, np.uint32)
    lib.meshopt_encodeFilterExp(out.ctypes.data, len(values), values.shape[1] * 4, 15, data.ctypes.data, 0)
    return out


def meshopt_glb(path: Path, *, corrupt: dict | None = None) -> tuple[Path, dict]:
    """A GLB with four compressed bufferViews: positions (ATTRIBUTES, NONE), normals (OCTAHEDRAL, int8,
    stride 4), uvs (EXPONENTIAL, stride 8), indices (TRIANGLES, stride 2); buffer 1 is the empty fallback.
    Returns the path and, per attribute, the reference decoder's output (raw bytes) and its layout."""
    positions, normals, uvs, faces = mesh()
    streams = {
        "POSITION": (positions, "ATTRIBUTES", "NONE", 12, np.float32, "VEC3", False),
        "NORMAL": (encode_oct(normals), "ATTRIBUTES", "OCTAHEDRAL", 4, np.int8, "VEC3", True),
        "TEXCOORD_0": (encode_exp(uvs), "ATTRIBUTES", "EXPONENTIAL", 8, np.float32, "VEC2", False),
        "indices": (faces.reshape(-1), "TRIANGLES", "NONE", 2, np.uint16, "SCALAR", False),
    }
    blob, views, accessors, reference = bytearray(), [], [], {}
    fallback_offset = 0
    for semantic, (data, mode, filt, stride, dtype, kind, normalized) in streams.items():
        count = len(data)
        if mode == "ATTRIBUTES":
            encoded = meshopt.encode_vertex_buffer(data, count, stride)
            decoded = np.frombuffer(meshopt.decode_vertex_buffer(count, stride, encoded).tobytes(), np.uint8)
            decoded = {"NONE": lambda d: d, "OCTAHEDRAL": meshopt.decode_filter_oct,
                       "EXPONENTIAL": meshopt.decode_filter_exp}[filt](*((decoded,) if filt == "NONE"
                                                                         else (decoded, count, stride)))
            raw = decoded.tobytes()
        else:
            encoded = meshopt.encode_index_buffer(data.astype(np.uint32), count, len(positions))
            raw = meshopt.decode_index_buffer(count, stride, encoded).tobytes()[:count * stride]
        while len(blob) % 4:
            blob.append(0)
        ext = {"buffer": 0, "byteOffset": len(blob), "byteLength": len(encoded), "byteStride": stride,
               "count": count, "mode": mode}
        if filt != "NONE":
            ext["filter"] = filt
        if corrupt and semantic in corrupt:
            ext.update(corrupt[semantic])
        blob += encoded
        view = {"buffer": 1, "byteOffset": fallback_offset, "byteLength": count * stride,
                "extensions": {"EXT_meshopt_compression": ext}}
        if mode == "ATTRIBUTES":
            view["byteStride"] = stride
        fallback_offset += count * stride
        views.append(view)
        width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[kind]
        accessor = {"bufferView": len(views) - 1, "componentType": _COMPONENT[np.dtype(dtype)], "count": count,
                    "type": kind}
        if normalized:
            accessor["normalized"] = True
        accessors.append(accessor)
        element = np.dtype(dtype).itemsize * width
        reference[semantic] = np.ndarray((count, width), dtype, buffer=raw,
                                         strides=(stride, np.dtype(dtype).itemsize)).copy()
        assert element <= stride
    primitive = {"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3, "material": 0}
    buffers = [{"byteLength": len(blob)},
               {"byteLength": fallback_offset, "extensions": {"EXT_meshopt_compression": {"fallback": True}}}]
    doc = _document(primitive, accessors, views, len(blob), ["EXT_meshopt_compression", "KHR_mesh_quantization"],
                    buffers)
    return write_glb(path, doc, bytes(blob)), reference


def test_meshopt_decodes_bit_identical_to_meshoptimizer(tmp_path: Path):
    path, reference = meshopt_glb(tmp_path / "meshopt.glb")
    doc = gltf.GltfDocument(path)
    for semantic, expected in reference.items():
        got = doc.primitive_attribute_raw(0, 0, semantic)
        assert got.dtype == expected.dtype and np.array_equal(got, expected), semantic
    positions, normals, uvs, faces = mesh()
    # the NONE filter and the index codec are lossless: the decoded values are the encoded mesh's
    assert np.array_equal(reference["POSITION"], positions) and np.array_equal(reference["indices"][:, 0],
                                                                               faces.reshape(-1))
    (obj,) = load_manifest(path, ground=False).objects  # the file alone, no default ground
    loaded = obj.part.load()
    assert np.array_equal(loaded.positions, positions.astype(np.float64))
    uv = reference["TEXCOORD_0"].astype(np.float64)
    assert np.array_equal(loaded.uvs, np.stack([uv[:, 0], 1.0 - uv[:, 1]], 1))
    # the filters decode to the values they encoded, to their precision
    assert np.abs(reference["TEXCOORD_0"] - uvs).max() < 1e-4
    decoded_normals = np.maximum(reference["NORMAL"].astype(np.float64) / 127.0, -1.0)
    assert np.abs(decoded_normals - normals).max() < 2.0 / 127.0


def test_meshopt_bakes_to_the_same_pack_as_the_plain_file(tmp_path: Path):
    (tmp_path / "meshopt").mkdir()
    (tmp_path / "plain").mkdir()
    compressed, reference = meshopt_glb(tmp_path / "meshopt" / "model.glb")
    plain = plain_glb(tmp_path / "plain" / "model.glb", reference["POSITION"], reference["TEXCOORD_0"],
                      reference["indices"][:, 0])
    quiet = Progress(quiet=True)
    packs = [bake(path, tmp_path / f"out-{path.parent.name}", use_cache=False, progress=quiet).pack
             for path in (compressed, plain)]
    assert _compare_packs(*packs) > 5


@pytest.mark.parametrize("semantic, change, needles", [
    ("POSITION", {"count": 25}, ("bufferViews[0].extensions.EXT_meshopt_compression", "count 25")),
    ("indices", {"mode": "ATTRIBUTES"}, ("bufferViews[3].extensions.EXT_meshopt_compression", "byteStride")),
    ("indices", {"mode": "INDICES"}, ("bufferViews[3].extensions.EXT_meshopt_compression", "cannot decode")),
    ("POSITION", {"mode": "TRIANGLES", "byteStride": 4, "count": 72},
     ("bufferViews[0].extensions.EXT_meshopt_compression", "cannot decode")),
    ("TEXCOORD_0", {"byteLength": 5}, ("bufferViews[2].extensions.EXT_meshopt_compression", "cannot decode")),
    ("POSITION", {"filter": "QUATERNION"}, ("bufferViews[0].extensions.EXT_meshopt_compression.byteStride",)),
    ("indices", {"filter": "OCTAHEDRAL"}, ("bufferViews[3].extensions.EXT_meshopt_compression.filter",)),
])
def test_broken_meshopt_data_is_one_line(tmp_path: Path, semantic, change, needles):
    path, _ = meshopt_glb(tmp_path / "broken.glb", corrupt={semantic: change})
    with pytest.raises(PenumbraError) as exc:
        load_manifest(path)
    _one_line(exc, str(path), *needles)
