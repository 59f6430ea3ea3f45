"""glTF 2.0 scenes (``.gltf`` with its buffers and images, or ``.glb``) → Penumbra materials, objects, lights, views.

The container and its JSON are read with ``pygltflib``; accessors, node
transforms and texture references are decoded here with numpy, so that every
problem names the file and the glTF path (``meshes[3].primitives[0].indices``)
in one line. What the import keeps, what it changes and what it drops is listed
in docs/scene-format.md, "glTF scenes"; every feature it drops is named in one
warning line (:attr:`ImportedScene.warnings`), never dropped without a word.

The import runs when the manifest is read (it needs the node tree, the
materials and, for the default caster rule, each primitive's geometry). The
bake steps later read each primitive again through :meth:`GltfPart.load` and
each texture through :func:`bake_texture_ref`, in whatever process runs them.
"""

from __future__ import annotations

import base64
import dataclasses
import importlib.util
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bake import images
from bake.deps import require
from bake.scene_records import (CasterSpec, ImportedScene, MaterialSpec, ObjectSpec, default_caster, is_closed,
                                object_shape, safe_name, unique_name)
from penumbra_core.errors import PenumbraError
from penumbra_core import schema
from penumbra_core.records import ALPHA_MODES, BLEND_SHADOW_CUTOFF, Light, Material, View

GLTF_SUFFIXES = (".gltf", ".glb")
#: Extensions the import understands; any other one in ``extensionsUsed`` gets a warning line,
#: any other one in ``extensionsRequired`` is an error.
SUPPORTED_EXTENSIONS = ("KHR_texture_transform", "KHR_lights_punctual", "KHR_mesh_quantization")
#: Compressed geometry: extension → (the decoder's module, its distribution). A file whose
#: ``extensionsUsed`` names one of them is decoded with it when it is installed; a file that
#: *requires* one needs it (an install hint otherwise); a file that only uses one reads its
#: uncompressed fallback when the decoder is missing (with a warning line).
COMPRESSION_DECODERS = {"KHR_draco_mesh_compression": ("DracoPy", "DracoPy"),
                        "EXT_meshopt_compression": ("meshoptimizer", "meshoptimizer")}
DRACO, MESHOPT = "KHR_draco_mesh_compression", "EXT_meshopt_compression"
_MESHOPT_MODES = ("ATTRIBUTES", "TRIANGLES", "INDICES")
_MESHOPT_FILTERS = ("NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL")
#: Material extensions the import understands (:func:`emission_and_occlusion`).
MATERIAL_EXTENSIONS = ("KHR_materials_emissive_strength",)
SUPPORTED_EXTENSIONS = SUPPORTED_EXTENSIONS + MATERIAL_EXTENSIONS

_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_MIME_SUFFIX = {"image/png": ".png", "image/jpeg": ".jpg"}
_TRIANGLES, _STRIP, _FAN = 4, 5, 6


class GltfError(PenumbraError):
    """A glTF file that cannot be imported; the message is one line naming the file and the glTF path."""


# --------------------------------------------------------------------------------------------------
# Reading the file


class GltfDocument:
    """One parsed glTF file: the pygltflib model plus its buffers, with checked access by glTF path."""

    def __init__(self, path: Path, root: Path | None = None):
        self.path = Path(path)
        self.root = Path(root) if root is not None else self.path.parent
        pygltflib = require("pygltflib", "reading glTF scenes")
        try:
            if self.path.suffix.lower() == ".glb":
                model = pygltflib.GLTF2.load_binary(str(self.path))
            else:
                model = pygltflib.GLTF2.load_json(str(self.path))
        except Exception as exc:  # noqa: BLE001 - pygltflib raises many types for a bad file
            raise GltfError(f"{self.path}: not a readable glTF file ({type(exc).__name__}: {exc})") from exc
        if model is None:
            raise GltfError(f"{self.path}: not a readable glTF file")
        self.model = model
        self._buffers: dict[int, bytes] = {}
        self._decoded_views: dict[int, bytes] = {}
        self._draco: dict[tuple[int, int], object] = {}
        self.decoders = self._compression_decoders()
        self.inputs: set[Path] = set()  # external files read (buffers, images), for the bake's input digests

    def _compression_decoders(self) -> dict[str, object]:
        """The decoder module of each compression extension the file uses and that is available.

        A required extension whose decoder is missing raises the install hint (bake/deps.py).
        """
        used = set(self.model.extensionsUsed or []) | set(self.model.extensionsRequired or [])
        required = set(self.model.extensionsRequired or [])
        decoders = {}
        for extension, (module, _) in COMPRESSION_DECODERS.items():
            if extension not in used:
                continue
            if extension in required or importlib.util.find_spec(module) is not None:
                decoders[extension] = require(module, f"{self.path}: {extension} (compressed meshes)", extra="gltf")
        return decoders

    def supported_extensions(self) -> tuple[str, ...]:
        """:data:`SUPPORTED_EXTENSIONS` and the compression extensions whose decoder is installed."""
        return SUPPORTED_EXTENSIONS + tuple(sorted(self.decoders))

    def error(self, where: str, reason: str) -> GltfError:
        return GltfError(f"{self.path}: {where}: {reason}")

    def item(self, collection: str, index, where: str):
        """``model.<collection>[index]``; ``where`` names the field that holds ``index``."""
        items = getattr(self.model, collection) or []
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(items):
            raise self.error(where, f"{collection} index {index!r} out of range (the file has {len(items)})")
        return items[index]

    def resolve_uri(self, uri: str, where: str) -> Path:
        """An external file named by a URI, inside the source folder (the manifest's path rules)."""
        from urllib.parse import unquote

        relative = Path(unquote(uri))
        if relative.is_absolute() or "://" in uri:
            raise self.error(where, f"{uri!r}: must be a relative path")
        resolved = (self.path.parent / relative).resolve()
        if not resolved.is_relative_to(self.root):
            raise self.error(where, f"{uri!r} leaves the source folder {self.root}")
        if not resolved.is_file():
            raise self.error(where, f"{uri!r}: no such file")
        return resolved

    def _uri_bytes(self, uri: str, where: str) -> bytes:
        if uri.startswith("data:"):
            try:
                header, data = uri.split(",", 1)
                return base64.b64decode(data, validate=True) if header.endswith(";base64") else data.encode()
            except Exception as exc:  # noqa: BLE001
                raise self.error(where, f"undecodable data URI ({exc})") from exc
        path = self.resolve_uri(uri, where)
        self.inputs.add(path)
        return path.read_bytes()

    def buffer(self, index: int, where: str) -> bytes:
        if index in self._buffers:
            return self._buffers[index]
        buffer = self.item("buffers", index, where)
        where = f"buffers[{index}]"
        if buffer.uri is None:
            blob = self.model.binary_blob() if index == 0 and self.path.suffix.lower() == ".glb" else None
            if blob is None:
                raise self.error(where, "has no uri and there is no GLB binary chunk")
            data = bytes(blob)
        else:
            data = self._uri_bytes(buffer.uri, f"{where}.uri")
        if buffer.byteLength is not None and len(data) < buffer.byteLength:
            raise self.error(where, f"holds {len(data)} bytes, byteLength says {buffer.byteLength}")
        self._buffers[index] = data
        return data

    def buffer_view(self, index: int, where: str) -> bytes:
        view = self.item("bufferViews", index, where)
        here = f"bufferViews[{index}]"
        if MESHOPT in (view.extensions or {}) and MESHOPT in self.decoders:
            if index not in self._decoded_views:
                self._decoded_views[index] = self._meshopt_view(index, view)
            return self._decoded_views[index]
        data = self.buffer(view.buffer, f"{here}.buffer")
        start = view.byteOffset or 0
        end = start + (view.byteLength or 0)
        if end > len(data):
            raise self.error(here, f"bytes {start}..{end} lie outside buffers[{view.buffer}] ({len(data)} bytes)")
        return data[start:end]

    def _meshopt_view(self, index: int, view) -> bytes:
        """The bytes of a bufferView compressed with EXT_meshopt_compression, decoded by the
        meshoptimizer package (``count`` × ``byteStride`` bytes; its filter applied)."""
        meshopt = self.decoders[MESHOPT]
        here = f"bufferViews[{index}].extensions.{MESHOPT}"
        ext = view.extensions[MESHOPT]
        if not isinstance(ext, dict):
            raise self.error(here, f"must be an object, got {ext!r}")
        mode, filt = ext.get("mode"), ext.get("filter", "NONE")
        stride, count = ext.get("byteStride"), ext.get("count")
        if mode not in _MESHOPT_MODES:
            raise self.error(f"{here}.mode", f"must be one of {', '.join(_MESHOPT_MODES)}, got {mode!r}")
        if filt not in _MESHOPT_FILTERS:
            raise self.error(f"{here}.filter", f"must be one of {', '.join(_MESHOPT_FILTERS)}, got {filt!r}")
        for key, value in (("byteStride", stride), ("count", count)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise self.error(f"{here}.{key}", f"must be a non-negative integer, got {value!r}")
        if mode == "ATTRIBUTES" and not (0 < stride <= 256 and stride % 4 == 0):
            raise self.error(f"{here}.byteStride", f"must be a multiple of 4 up to 256 in mode ATTRIBUTES, got {stride}")
        if mode != "ATTRIBUTES" and stride not in (2, 4):
            raise self.error(f"{here}.byteStride", f"must be 2 or 4 in mode {mode}, got {stride}")
        if mode == "TRIANGLES" and count % 3:
            raise self.error(f"{here}.count", f"{count} is not a whole number of triangles (mode TRIANGLES)")
        if mode != "ATTRIBUTES" and filt != "NONE":
            raise self.error(f"{here}.filter", f"must be NONE in mode {mode}, got {filt}")
        needs = {"OCTAHEDRAL": (4, 8), "QUATERNION": (8,)}.get(filt)
        if needs is not None and stride not in needs:
            raise self.error(f"{here}.byteStride", f"filter {filt} needs a byteStride of "
                                                   f"{' or '.join(map(str, needs))}, got {stride}")
        if view.byteLength != count * stride:
            raise self.error(here, f"count {count} × byteStride {stride} = {count * stride} bytes, but the "
                                   f"bufferView's byteLength is {view.byteLength}")
        data = self.buffer(ext.get("buffer"), f"{here}.buffer")
        start = ext.get("byteOffset", 0) or 0
        end = start + (ext.get("byteLength") or 0)
        if end > len(data):
            raise self.error(here, f"bytes {start}..{end} lie outside buffers[{ext.get('buffer')}] ({len(data)} bytes)")
        encoded = data[start:end]
        try:
            if mode == "ATTRIBUTES":
                decoded = np.frombuffer(meshopt.decode_vertex_buffer(count, stride, encoded).tobytes(), np.uint8)
                if filt == "OCTAHEDRAL":
                    decoded = meshopt.decode_filter_oct(decoded, count, stride)
                elif filt == "QUATERNION":
                    decoded = meshopt.decode_filter_quat(decoded, count, stride)
                elif filt == "EXPONENTIAL":
                    decoded = meshopt.decode_filter_exp(decoded, count, stride)
                out = decoded.tobytes()
            else:
                decode = meshopt.decode_index_buffer if mode == "TRIANGLES" else meshopt.decode_index_sequence
                # the package returns a uint32 array of ``count`` items whose first count × stride bytes hold
                # the indices at the width asked for
                out = decode(count, stride, encoded).tobytes()[:count * stride]
        except (RuntimeError, ValueError) as exc:
            raise self.error(here, f"cannot decode mode {mode} ({exc})") from exc
        return out

    def _accessor_dtype(self, accessor, here: str) -> tuple[np.dtype, int]:
        if accessor.componentType not in _COMPONENTS:
            raise self.error(f"{here}.componentType", f"unknown component type {accessor.componentType!r}")
        if accessor.type not in _WIDTH:
            raise self.error(f"{here}.type", f"unknown type {accessor.type!r}")
        return np.dtype(_COMPONENTS[accessor.componentType]).newbyteorder("<"), _WIDTH[accessor.type]

    @staticmethod
    def _finish(accessor, values: np.ndarray) -> np.ndarray:
        """Stored values → float64 (``normalized`` or float components) or int64."""
        dtype = values.dtype
        if accessor.normalized and dtype.kind in "iu":
            scale = float(np.iinfo(dtype).max)
            return np.maximum(values.astype(np.float64) / scale, -1.0)
        return values.astype(np.float64 if dtype.kind == "f" else np.int64)

    def accessor(self, index, where: str) -> np.ndarray:
        """Accessor ``index`` as a (count, width) array (float64 when ``normalized`` or float, else int64)."""
        accessor = self.item("accessors", index, where)
        return self._finish(accessor, self.accessor_raw(index, where))

    def accessor_raw(self, index, where: str) -> np.ndarray:
        """Accessor ``index`` as stored: a (count, width) array of its component type (sparse values applied)."""
        accessor = self.item("accessors", index, where)
        here = f"accessors[{index}]"
        dtype, width = self._accessor_dtype(accessor, here)
        count = accessor.count or 0
        element = dtype.itemsize * width
        if accessor.bufferView is None:
            values = np.zeros((count, width), dtype)
        else:
            view = self.item("bufferViews", accessor.bufferView, f"{here}.bufferView")
            data = self.buffer_view(accessor.bufferView, f"{here}.bufferView")
            stride = view.byteStride or element
            start = accessor.byteOffset or 0
            needed = start + stride * (count - 1) + element if count else 0
            if needed > len(data):
                raise self.error(here, f"needs {needed} bytes of bufferViews[{accessor.bufferView}], "
                                       f"which holds {len(data)}")
            values = np.ndarray((count, width), dtype, buffer=data, offset=start, strides=(stride, dtype.itemsize))
            values = values.copy()
        if accessor.sparse is not None and accessor.sparse.count:
            values = self._sparse(accessor, values, here)
        return values

    def draco_mesh(self, mesh_index: int, primitive_index: int, where: str):
        """The DracoPy mesh of a primitive's KHR_draco_mesh_compression (decoded once per document)."""
        key = (mesh_index, primitive_index)
        if key not in self._draco:
            primitive = self.model.meshes[mesh_index].primitives[primitive_index]
            here = f"{where}.extensions.{DRACO}"
            ext = primitive.extensions[DRACO]
            if not isinstance(ext, dict) or not isinstance(ext.get("attributes"), dict):
                raise self.error(here, "needs a bufferView and an attributes object")
            data = self.buffer_view(ext.get("bufferView"), f"{here}.bufferView")
            draco = self.decoders[DRACO]
            try:
                decoded = draco.decode(data)
            except Exception as exc:  # noqa: BLE001 - DracoPy raises FileTypeException, ValueError, RuntimeError
                raise self.error(here, f"cannot decode the Draco data of bufferViews[{ext.get('bufferView')}] "
                                       f"({type(exc).__name__}: {exc})") from exc
            if not hasattr(decoded, "faces"):
                raise self.error(here, "the Draco data is a point cloud, not a mesh")
            self._draco[key] = decoded
        return self._draco[key]

    def primitive_attribute_raw(self, mesh_index: int, primitive_index: int, semantic: str) -> np.ndarray:
        """A primitive's attribute (``"POSITION"``, ``"NORMAL"``, ``"TEXCOORD_0"``…) or its ``"indices"`` as
        stored: (count, width) of the accessor's component type (indices (count, 1)). Draco-compressed
        primitives give what DracoPy decodes for the attribute id the extension names (and its faces for
        the indices), held to the accessor's count, width and component type."""
        primitive = self.model.meshes[mesh_index].primitives[primitive_index]
        where = f"meshes[{mesh_index}].primitives[{primitive_index}]"
        field_where = f"{where}.indices" if semantic == "indices" else f"{where}.attributes.{semantic}"
        index = primitive.indices if semantic == "indices" else getattr(primitive.attributes, semantic, None)
        draco = (primitive.extensions or {}).get(DRACO)
        if draco is None or DRACO not in self.decoders or index is None:
            return self.accessor_raw(index, field_where)
        here = f"{where}.extensions.{DRACO}"
        accessor = self.item("accessors", index, field_where)
        dtype, width = self._accessor_dtype(accessor, f"accessors[{index}]")
        decoded = self.draco_mesh(mesh_index, primitive_index, where)
        if semantic == "indices":
            values = np.asarray(decoded.faces).reshape(-1, 1)
            width = 1
        else:
            ids = draco.get("attributes", {}) if isinstance(draco, dict) else {}
            if semantic not in ids:
                return self.accessor_raw(index, field_where)
            attribute = decoded.get_attribute_by_unique_id(ids[semantic])
            if attribute is None:
                raise self.error(f"{here}.attributes.{semantic}", f"the Draco data has no attribute id {ids[semantic]!r}")
            values = np.asarray(attribute["data"])
            values = values.reshape(len(values), -1)
        if values.shape != ((accessor.count or 0), width):
            raise self.error(field_where, f"the Draco data decodes to {values.shape[0]} × {values.shape[1]} values, "
                                          f"the accessor says {accessor.count} × {width}")
        cast = values.astype(dtype)
        if not np.array_equal(cast, values):
            raise self.error(field_where, f"the Draco data ({values.dtype}) does not fit the accessor's "
                                          f"component type ({dtype})")
        return cast

    def primitive_attribute(self, mesh_index: int, primitive_index: int, semantic: str) -> np.ndarray:
        """:meth:`primitive_attribute_raw` as float64 (normalized or float) or int64 (see :meth:`accessor`)."""
        primitive = self.model.meshes[mesh_index].primitives[primitive_index]
        index = primitive.indices if semantic == "indices" else getattr(primitive.attributes, semantic, None)
        accessor = self.item("accessors", index, f"meshes[{mesh_index}].primitives[{primitive_index}].{semantic}")
        return self._finish(accessor, self.primitive_attribute_raw(mesh_index, primitive_index, semantic))

    def _sparse(self, accessor, values: np.ndarray, here: str) -> np.ndarray:
        sparse = accessor.sparse
        values = values.copy()
        idx_dtype = np.dtype(_COMPONENTS.get(sparse.indices.componentType, np.uint32)).newbyteorder("<")
        idx_data = self.buffer_view(sparse.indices.bufferView, f"{here}.sparse.indices.bufferView")
        off = sparse.indices.byteOffset or 0
        indices = np.frombuffer(idx_data, idx_dtype, sparse.count, off).astype(np.int64)
        val_data = self.buffer_view(sparse.values.bufferView, f"{here}.sparse.values.bufferView")
        width = values.shape[1]
        new = np.frombuffer(val_data, values.dtype, sparse.count * width, sparse.values.byteOffset or 0)
        if indices.size and (indices.min() < 0 or indices.max() >= len(values)):
            raise self.error(f"{here}.sparse.indices", f"index {int(indices.max())} out of range "
                                                       f"({len(values)} elements)")
        values[indices] = new.reshape(-1, width)
        return values

    def image_bytes(self, index: int, where: str) -> tuple[bytes, str]:
        """The encoded bytes of ``images[index]`` and a file suffix for them."""
        image = self.item("images", index, where)
        here = f"images[{index}]"
        if image.uri is not None:
            if image.uri.startswith("data:"):
                mime = image.uri[5:].split(";", 1)[0].split(",", 1)[0]
                return self._uri_bytes(image.uri, f"{here}.uri"), _MIME_SUFFIX.get(mime, ".png")
            path = self.resolve_uri(image.uri, f"{here}.uri")
            self.inputs.add(path)
            return path.read_bytes(), path.suffix.lower()
        if image.bufferView is None:
            raise self.error(here, "has neither uri nor bufferView")
        return self.buffer_view(image.bufferView, f"{here}.bufferView"), _MIME_SUFFIX.get(image.mimeType, ".png")

    def image_path(self, index: int) -> Path | None:
        """The external file of ``images[index]``, when it is one (for input digests)."""
        image = self.item("images", index, f"images[{index}]")
        if image.uri is not None and not image.uri.startswith("data:"):
            return self.resolve_uri(image.uri, f"images[{index}].uri")
        return None

    def buffer_paths(self) -> tuple[Path, ...]:
        paths = []
        for index, buffer in enumerate(self.model.buffers or []):
            if buffer.uri is not None and not buffer.uri.startswith("data:"):
                paths.append(self.resolve_uri(buffer.uri, f"buffers[{index}].uri"))
        return tuple(sorted(set(paths)))


# --------------------------------------------------------------------------------------------------
# Geometry


def _triangles(mode: int, indices: np.ndarray, where: str, doc: GltfDocument) -> np.ndarray:
    if mode == _TRIANGLES:
        if len(indices) % 3:
            raise doc.error(where, f"{len(indices)} indices is not a whole number of triangles")
        return indices.reshape(-1, 3)
    if len(indices) < 3:
        return np.zeros((0, 3), np.int64)
    k = np.arange(len(indices) - 2)
    if mode == _STRIP:
        faces = np.stack([indices[k], indices[k + 1 + (k % 2)], indices[k + 2 - (k % 2)]], axis=1)
    else:  # fan
        faces = np.stack([np.full(len(k), indices[0]), indices[k + 1], indices[k + 2]], axis=1)
    return faces


def uv_matrix(transform: dict | None) -> np.ndarray:
    """The 3×3 ``KHR_texture_transform`` matrix T · R · S (glTF's own sign convention for the rotation)."""
    matrix = np.eye(3)
    if not transform:
        return matrix
    ox, oy = transform.get("offset", [0.0, 0.0])
    angle = float(transform.get("rotation", 0.0))
    sx, sy = transform.get("scale", [1.0, 1.0])
    c, s = math.cos(angle), math.sin(angle)
    translation = np.array([[1.0, 0.0, ox], [0.0, 1.0, oy], [0.0, 0.0, 1.0]])
    rotation = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    scale = np.diag([sx, sy, 1.0])
    return translation @ rotation @ scale


@dataclass(frozen=True)
class GltfPart:
    """One mesh primitive of a glTF file, as an object's source (``ObjectSpec.part``).

    ``texcoord`` is the TEXCOORD_n set the material's textures use; ``uv_transform``
    the 2×3 KHR_texture_transform matrix (row-major), or None.
    """

    file: Path
    root: Path
    mesh: int
    primitive: int
    texcoord: int = 0
    uv_transform: tuple[float, ...] | None = None
    inputs: tuple[Path, ...] = ()  # external buffers

    @property
    def where(self) -> str:
        return f"meshes[{self.mesh}].primitives[{self.primitive}]"

    def key(self) -> dict:
        """What a cache key needs besides the file digests."""
        return {"primitive": self.where, "texcoord": self.texcoord, "uv_transform": self.uv_transform}

    def load(self, label: str | None = None):
        """The primitive as a :class:`bake.meshio.SourceMesh` (object space, uvs with v up)."""
        return load_primitive(GltfDocument(self.file, self.root), self.mesh, self.primitive, self.texcoord,
                              self.uv_transform)


def load_primitive(doc: GltfDocument, mesh_index: int, primitive_index: int, texcoord: int = 0,
                   uv_transform=None):
    from bake.meshio import SourceMesh

    mesh = doc.item("meshes", mesh_index, f"meshes[{mesh_index}]")
    where = f"meshes[{mesh_index}].primitives[{primitive_index}]"
    if not 0 <= primitive_index < len(mesh.primitives or []):
        raise doc.error(where, "no such primitive")
    primitive = mesh.primitives[primitive_index]
    attributes = primitive.attributes
    if attributes.POSITION is None:
        raise doc.error(f"{where}.attributes", "has no POSITION")
    positions = doc.primitive_attribute(mesh_index, primitive_index, "POSITION")
    if positions.shape[1] != 3:
        raise doc.error(f"{where}.attributes.POSITION", "must be a VEC3 accessor")
    if primitive.indices is None:
        indices = np.arange(len(positions), dtype=np.int64)
    else:
        indices = doc.primitive_attribute(mesh_index, primitive_index, "indices").reshape(-1).astype(np.int64)
        if indices.size and (indices.min() < 0 or indices.max() >= len(positions)):
            bad = int(indices.max()) if indices.max() >= len(positions) else int(indices.min())
            raise doc.error(f"{where}.indices", f"vertex index {bad} out of range ({len(positions)} vertices)")
    mode = _TRIANGLES if primitive.mode is None else primitive.mode
    faces = _triangles(mode, indices, f"{where}.indices", doc)
    uvs = None
    uv_accessor = getattr(attributes, f"TEXCOORD_{texcoord}", None)
    if uv_accessor is not None:
        uv = doc.primitive_attribute(mesh_index, primitive_index, f"TEXCOORD_{texcoord}")
        if uv.shape != (len(positions), 2):
            raise doc.error(f"{where}.attributes.TEXCOORD_{texcoord}", "must be a VEC2 accessor with one uv per vertex")
        uv = uv.astype(np.float64)
        if uv_transform is not None:
            matrix = np.asarray(uv_transform, dtype=np.float64).reshape(2, 3)
            uv = uv @ matrix[:, :2].T + matrix[:, 2]
        uvs = np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1)  # glTF's v points down the image; Penumbra's up
    return SourceMesh(positions=positions.astype(np.float64), faces=faces, uvs=uvs)


# --------------------------------------------------------------------------------------------------
# Textures


@dataclass(frozen=True)
class TextureRef:
    """A texture that lives in a glTF file (embedded or by URI): ``MaterialSpec.maps`` values of imported materials.

    ``where`` is the glTF path of the texture reference (e.g.
    ``materials[0].normalTexture → images[2]``); ``normal_scale`` (normal maps
    only) is applied to the pixels: n = normalize((2c − 1) · (s, s, 1)).
    """

    file: Path
    root: Path
    image: int
    where: str
    normal_scale: float | None = None
    inputs: tuple[Path, ...] = ()  # external image or buffer files

    def key(self) -> dict:
        return {"image": self.image, "normal_scale": self.normal_scale}


def bake_texture_ref(ref: TextureRef, label: str, timings: dict | None = None):
    """The texture step for a :class:`TextureRef`: (H, W, 4) uint8, decoded by the same reader as file textures."""
    import time

    from bake.cache import StepResult

    start = time.perf_counter()
    doc = GltfDocument(ref.file, ref.root)
    data, suffix = doc.image_bytes(ref.image, ref.where)
    what = f"{ref.file}: {ref.where}"
    handle, temp = tempfile.mkstemp(suffix=suffix, prefix="penumbra-gltf-")
    try:
        with os.fdopen(handle, "wb") as out:
            out.write(data)
        pixels = images.read_texture(Path(temp), what)  # colour as stored, like file textures
    except PenumbraError as exc:
        raise GltfError(f"{what}: cannot decode the image") from exc
    finally:
        os.unlink(temp)
    if ref.normal_scale is not None and ref.normal_scale != 1.0:
        pixels = scale_normal_map(pixels, ref.normal_scale)
    if timings is not None:
        timings["textures"] = timings.get("textures", 0.0) + time.perf_counter() - start
    return StepResult(arrays={"pixels": pixels}, record={"width": pixels.shape[1], "height": pixels.shape[0]})


def scale_normal_map(pixels: np.ndarray, scale: float) -> np.ndarray:
    """glTF's ``normalTexture.scale`` baked into the pixels: normalize((2c/255 − 1) · (s, s, 1)), re-encoded."""
    n = pixels[..., :3].astype(np.float64) / 255.0 * 2.0 - 1.0
    n[..., :2] *= scale
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    out = pixels.copy()
    out[..., :3] = np.clip(np.rint((n + 1.0) * 0.5 * 255.0), 0, 255).astype(np.uint8)
    return out


# --------------------------------------------------------------------------------------------------
# Scene import


def node_matrix(node) -> np.ndarray:
    """A node's local 4×4 matrix (float64, row-major): ``matrix`` or T · R · S."""
    if node.matrix is not None and len(node.matrix) == 16 and list(node.matrix) != _IDENTITY16:
        return np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T  # glTF stores column-major
    matrix = np.eye(4)
    if node.rotation is not None:
        x, y, z, w = (float(v) for v in node.rotation)
        matrix[:3, :3] = [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    if node.scale is not None:
        matrix[:3, :3] = matrix[:3, :3] @ np.diag([float(v) for v in node.scale])
    if node.translation is not None:
        matrix[:3, 3] = [float(v) for v in node.translation]
    return matrix


_IDENTITY16 = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]


#: glTF sampler wrap modes (the GL enums) → :data:`penumbra_core.records.WRAP_MODES`.
WRAP_ENUMS = {10497: "repeat", 33648: "mirrored_repeat", 33071: "clamp_to_edge"}


def sampler_wrap(doc: GltfDocument, info, where: str) -> tuple[str, str]:
    """``(wrap_s, wrap_t)`` of the sampler of the texture ``info`` references (REPEAT without a sampler).

    The filters (magFilter, minFilter) are not read: the runtime filters every map trilinearly.
    """
    texture = doc.item("textures", info.index, f"{where}.index")
    if texture.sampler is None:
        return "repeat", "repeat"
    sampler = doc.item("samplers", texture.sampler, f"textures[{info.index}].sampler")
    modes = []
    for key in ("wrapS", "wrapT"):
        value = getattr(sampler, key)
        value = 10497 if value is None else value
        if value not in WRAP_ENUMS:
            raise doc.error(f"samplers[{texture.sampler}].{key}", f"unknown wrap mode {value!r} (REPEAT 10497, "
                                                                  f"MIRRORED_REPEAT 33648, CLAMP_TO_EDGE 33071)")
        modes.append(WRAP_ENUMS[value])
    return modes[0], modes[1]


def _texture_info(doc: GltfDocument, info, where: str, normal_scale=None) -> tuple["TextureRef", int, dict | None]:
    texture = doc.item("textures", info.index, f"{where}.index")
    source = texture.source
    extensions = texture.extensions or {}
    if source is None:
        raise doc.error(f"textures[{info.index}]", "has no source image"
                        + (f" (only {', '.join(sorted(extensions))})" if extensions else ""))
    doc.item("images", source, f"textures[{info.index}].source")
    inputs = []
    external = doc.image_path(source)
    if external is not None:
        inputs.append(external)
    image = doc.model.images[source]
    if image.bufferView is not None:
        view = doc.item("bufferViews", image.bufferView, f"images[{source}].bufferView")
        buffer = doc.item("buffers", view.buffer, f"bufferViews[{image.bufferView}].buffer")
        if buffer.uri is not None and not buffer.uri.startswith("data:"):
            inputs.append(doc.resolve_uri(buffer.uri, f"buffers[{view.buffer}].uri"))
    transform = (info.extensions or {}).get("KHR_texture_transform")
    texcoord = info.texCoord or 0
    if transform and "texCoord" in transform:
        texcoord = int(transform["texCoord"])
    ref = TextureRef(file=doc.path, root=doc.root, image=source, where=f"images[{source}] ({where})",
                     normal_scale=normal_scale, inputs=tuple(sorted(set(inputs))))
    return ref, texcoord, transform


def _finite(value, doc: GltfDocument, where: str, low: float, high: float | None = None) -> float:
    """``value`` as a float in [low, high]; otherwise one error line naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < low or (high is not None and value > high):
        bounds = f"[{low:g}, {high:g}]" if high is not None else f"≥ {low:g}"
        raise doc.error(where, f"must be a finite number {bounds}, got {value!r}")
    return float(value)


def emission_and_occlusion(doc: GltfDocument, material, where: str) -> tuple[dict, list]:
    """A glTF material's emission and occlusion: (:class:`Material` fields, texture slots).

    ``emissiveFactor`` (linear RGB ≥ 0) × ``KHR_materials_emissive_strength.emissiveStrength``
    (≥ 0, default 1) gives ``emissive`` and ``emissive_strength``; a factor above 1 (the
    specification's range is [0, 1]; some exporters write more) moves its largest component
    into the strength, which leaves the product, the radiance, unchanged. ``emissiveTexture``
    → ``emissive_map`` (sRGB), ``occlusionTexture`` → ``occlusion_map`` (R channel, linear) with
    its ``strength`` (in [0, 1]) as ``occlusion_strength``. Each slot is (slot, textureInfo,
    glTF path, normal scale None), as the other maps of :func:`import_gltf`.
    """
    fields, slots = {}, []
    factor = material.emissiveFactor if material.emissiveFactor is not None else [0.0, 0.0, 0.0]
    factor_where = f"{where}.emissiveFactor"
    if not isinstance(factor, (list, tuple)) or len(factor) != 3:
        raise doc.error(factor_where, f"must be an array of 3 numbers, got {factor!r}")
    factor = [_finite(c, doc, factor_where, 0.0, schema.MAX_SCALAR) for c in factor]
    strength = 1.0
    extension = (material.extensions or {}).get("KHR_materials_emissive_strength")
    if extension is not None:
        ext_where = f"{where}.extensions.KHR_materials_emissive_strength"
        if not isinstance(extension, dict):
            raise doc.error(ext_where, f"must be an object, got {extension!r}")
        strength = _finite(extension.get("emissiveStrength", 1.0), doc, f"{ext_where}.emissiveStrength", 0.0,
                           schema.MAX_SCALAR)
    largest = max(factor)
    if largest > 1.0:
        factor, strength = [c / largest for c in factor], min(strength * largest, schema.MAX_SCALAR)
    if any(c != 0.0 for c in factor):
        fields["emissive"] = tuple(factor)
    if strength != 1.0:
        fields["emissive_strength"] = strength
    if material.emissiveTexture is not None:
        slots.append(("emissive_map", material.emissiveTexture, f"{where}.emissiveTexture", None))
    occlusion = material.occlusionTexture
    if occlusion is not None:
        occlusion_strength = 1.0 if occlusion.strength is None else occlusion.strength
        fields["occlusion_strength"] = _finite(occlusion_strength, doc, f"{where}.occlusionTexture.strength",
                                               0.0, 1.0)
        slots.append(("occlusion_map", occlusion, f"{where}.occlusionTexture", None))
    return fields, slots


def import_gltf(path: Path, root: Path | None = None) -> ImportedScene:
    """Import a glTF/GLB file (see the module docstring); raises :class:`GltfError`."""
    path = Path(path).resolve()
    root = Path(root).resolve() if root is not None else path.parent
    doc = GltfDocument(path, root)
    model = doc.model
    scene = ImportedScene(source=path, name=safe_name(path.stem, "scene"))
    warn = scene.warnings.append

    supported = doc.supported_extensions()
    required = [e for e in (model.extensionsRequired or []) if e not in supported]
    if required:
        raise doc.error("extensionsRequired", f"needs {', '.join(required)}, which Penumbra does not support")
    for extension in model.extensionsUsed or []:
        if extension in COMPRESSION_DECODERS and extension not in supported:
            warn(f"{path}: extension {extension} needs {COMPRESSION_DECODERS[extension][1]}, which is not "
                 f"installed: read the uncompressed fallback (pip install 'penumbra[gltf]')")
        elif extension not in supported:
            warn(f"{path}: extension {extension} is not supported: ignored")

    # Materials: one Penumbra material per glTF material (plus the glTF default where a primitive has none).
    materials: dict[int | None, tuple[str, int, tuple | None]] = {}
    material_names: set[str] = set()
    texcoord_notes: list[str] = []
    for index, material in enumerate(model.materials or []):
        where = f"materials[{index}]"
        name = unique_name(safe_name(material.name, f"material{index}"), material_names)
        pbr = material.pbrMetallicRoughness
        factor = list(pbr.baseColorFactor) if pbr is not None and pbr.baseColorFactor is not None else [1.0] * 4
        metallic = 1.0 if pbr is None or pbr.metallicFactor is None else float(pbr.metallicFactor)
        roughness = 1.0 if pbr is None or pbr.roughnessFactor is None else float(pbr.roughnessFactor)
        maps, sets = {}, []
        slots = []
        if pbr is not None and pbr.baseColorTexture is not None:
            slots.append(("base_color_map", pbr.baseColorTexture, f"{where}.pbrMetallicRoughness.baseColorTexture",
                          None))
        if pbr is not None and pbr.metallicRoughnessTexture is not None:
            slots.append(("metallic_roughness_map", pbr.metallicRoughnessTexture,
                          f"{where}.pbrMetallicRoughness.metallicRoughnessTexture", None))
        if material.normalTexture is not None:
            scale = material.normalTexture.scale
            slots.append(("normal_map", material.normalTexture, f"{where}.normalTexture",
                          1.0 if scale is None else float(scale)))
        wrap = []
        emission_fields, emission_slots = emission_and_occlusion(doc, material, where)
        slots.extend(emission_slots)
        for slot, info, slot_where, normal_scale in slots:
            ref, texcoord, transform = _texture_info(doc, info, slot_where, normal_scale)
            maps[slot] = ref
            sets.append((slot_where, texcoord, transform))
            modes = sampler_wrap(doc, info, slot_where)
            if modes != ("repeat", "repeat"):
                wrap.append((slot, *modes))
        texcoord, transform = (sets[0][1], sets[0][2]) if sets else (0, None)
        for slot_where, other_set, other_transform in sets[1:]:
            if other_set != texcoord or (other_transform or None) != (transform or None):
                warn(f"{path}: {where} ({name}): {slot_where} uses another texture coordinate set or "
                     f"KHR_texture_transform than {sets[0][0]}; all its maps use {sets[0][0]}'s")
                break
        if texcoord != 0:
            texcoord_notes.append(f"{where} ({name}) uses TEXCOORD_{texcoord}")
        uv_transform = None
        if transform:
            uv_transform = tuple(float(v) for v in uv_matrix(transform)[:2].reshape(-1))
        alpha_fields = _alpha_fields(doc, material, factor, where)
        for extension in sorted(material.extensions or {}):
            if extension not in supported and extension not in (model.extensionsUsed or []):
                warn(f"{path}: extension {extension} ({where}) is not supported: ignored")
        base = tuple(float(c) for c in factor[:3])
        if any(not 0.0 <= c <= 1.0 for c in base):
            raise doc.error(f"{where}.pbrMetallicRoughness.baseColorFactor", f"must be in [0, 1], got {factor}")
        scene.materials[name] = MaterialSpec(
            material=Material(name=name, base_color=base, metallic=min(max(metallic, 0.0), 1.0),
                              roughness=min(max(roughness, 0.0), 1.0), wrap=tuple(sorted(wrap)),
                              **alpha_fields, **emission_fields),
            maps=maps)
        materials[index] = (name, texcoord, uv_transform)
    blended = [f"materials[{i}] ({scene.materials[materials[i][0]].name})"
               for i in sorted(k for k in materials if k is not None)
               if scene.materials[materials[i][0]].material.alpha_mode == "BLEND"]
    if blended:
        warn(f"{path}: alphaMode BLEND is approximated (dithered coverage in the G-buffer, shadows cut out at "
             f"alpha {BLEND_SHADOW_CUTOFF:g}; docs/scene-format.md, \"Alpha\"): {', '.join(blended)}")
    if texcoord_notes:
        warn(f"{path}: texture coordinate sets other than 0: {', '.join(texcoord_notes)}; imported from that set")

    # Nodes: walk the scene's trees with world matrices.
    scene_index = model.scene if model.scene is not None else 0
    if model.scenes:
        roots = list(doc.item("scenes", scene_index, "scene").nodes or [])
    else:
        children = {c for node in model.nodes or [] for c in (node.children or [])}
        roots = [i for i in range(len(model.nodes or [])) if i not in children]
    lights_ext = (model.extensions or {}).get("KHR_lights_punctual", {}).get("lights", [])
    object_names: set[str] = set()
    light_names: set[str] = set()
    view_names: set[str] = set()
    skipped: dict[str, list[str]] = {}
    buffer_paths = doc.buffer_paths()

    def visit(index: int, parent: np.ndarray, where: str, path_seen: tuple[int, ...]) -> None:
        node = doc.item("nodes", index, where)
        if index in path_seen:
            raise doc.error(f"nodes[{index}]", "is its own ancestor (a cycle in children)")
        world = parent @ node_matrix(node)
        here = f"nodes[{index}]"
        node_name = safe_name(node.name, f"node{index}")
        if node.mesh is not None:
            mesh = doc.item("meshes", node.mesh, f"{here}.mesh")
            primitives = mesh.primitives or []
            for p, primitive in enumerate(primitives):
                pwhere = f"meshes[{node.mesh}].primitives[{p}]"
                mode = _TRIANGLES if primitive.mode is None else primitive.mode
                if mode not in (_TRIANGLES, _STRIP, _FAN):
                    skipped.setdefault("points/lines", []).append(pwhere)
                    continue
                if primitive.targets:
                    skipped.setdefault("morph targets", []).append(pwhere)
                if primitive.material is None:
                    if None not in materials:
                        default = unique_name("gltf_default", material_names)
                        scene.materials[default] = MaterialSpec(
                            material=Material(name=default, base_color=(1.0, 1.0, 1.0), metallic=1.0, roughness=1.0),
                            maps={})
                        materials[None] = (default, 0, None)
                    material_name, texcoord, uv_transform = materials[None]
                else:
                    doc.item("materials", primitive.material, f"{pwhere}.material")
                    material_name, texcoord, uv_transform = materials[primitive.material]
                geometry = load_primitive(doc, node.mesh, p, texcoord, uv_transform)
                if geometry.uvs is None and scene.materials[material_name].maps:
                    raise doc.error(f"{pwhere}.attributes", f"has no TEXCOORD_{texcoord}, which its material's "
                                                            f"textures need")
                name = unique_name(node_name if len(primitives) == 1 else f"{node_name}.{p}", object_names)
                obj = ObjectSpec(
                    name=name, mesh=path, material=material_name,
                    position=tuple(float(v) for v in world[:3, 3]), rotation=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0),
                    caster=None, matrix=tuple(float(v) for v in world.reshape(-1)),
                    part=GltfPart(file=path, root=root, mesh=node.mesh, primitive=p, texcoord=texcoord,
                                  uv_transform=uv_transform, inputs=buffer_paths))
                scene.objects.append(obj)
                world_positions = geometry.positions @ world[:3, :3].T + world[:3, 3]
                cut_out = scene.materials[material_name].material.alpha_mode == "MASK"
                scene.default_casters[name] = default_caster(world_positions, geometry.faces, cut_out=cut_out)
                scene.shapes[name] = object_shape(world_positions[np.unique(geometry.faces)])
        if node.camera is not None:
            camera = doc.item("cameras", node.camera, f"{here}.camera")
            scene.views.append(_view(camera, node.camera, world, node_name, view_names, warn, path))
        light_ref = (node.extensions or {}).get("KHR_lights_punctual")
        if light_ref is not None:
            light_index = light_ref.get("light")
            if not isinstance(light_index, int) or not 0 <= light_index < len(lights_ext):
                raise doc.error(f"{here}.extensions.KHR_lights_punctual.light",
                                f"index {light_index!r} out of range (the file has {len(lights_ext)} lights)")
            light = _light(lights_ext[light_index], light_index, world, node_name, light_names, warn, path)
            if light is not None:
                scene.lights.append(light)
        if node.skin is not None:
            skipped.setdefault("skins", []).append(here)
        for k, child in enumerate(node.children or []):
            visit(child, world, f"{here}.children[{k}]", path_seen + (index,))

    for k, index in enumerate(roots):
        visit(index, np.eye(4), f"scenes[{scene_index}].nodes[{k}]", ())
    for what, where_list in sorted(skipped.items()):
        warn(f"{path}: {what} are not supported: ignored ({', '.join(where_list)})")
    if model.animations:
        warn(f"{path}: {len(model.animations)} animation(s) are not supported: the scene is imported at rest")
    if not scene.objects:
        raise doc.error("scenes" if model.scenes else "nodes", "the scene has no triangle meshes")
    return scene


def _alpha_fields(doc: GltfDocument, material, factor: list, where: str) -> dict:
    """The alpha fields of :class:`Material` for a glTF material: ``alphaMode`` (default OPAQUE),
    ``alphaCutoff`` (default 0.5, only read for MASK, ≥ 0) and the base colour factor's alpha."""
    mode = material.alphaMode or "OPAQUE"
    if mode not in ALPHA_MODES:
        raise doc.error(f"{where}.alphaMode", f"must be one of {', '.join(ALPHA_MODES)}, got {mode!r}")
    fields = {"alpha_mode": mode}
    if mode == "OPAQUE":
        return fields  # glTF: the alpha is ignored
    alpha = float(factor[3]) if len(factor) > 3 else 1.0
    if not 0.0 <= alpha <= 1.0:
        raise doc.error(f"{where}.pbrMetallicRoughness.baseColorFactor", f"must be in [0, 1], got {factor}")
    fields["base_alpha"] = alpha
    cutoff = material.alphaCutoff
    if mode == "MASK":
        cutoff = 0.5 if cutoff is None else float(cutoff)
        if not (math.isfinite(cutoff) and cutoff >= 0.0):
            raise doc.error(f"{where}.alphaCutoff", f"must be a number ≥ 0, got {material.alphaCutoff!r}")
        fields["alpha_cutoff"] = cutoff
    return fields


def _view(camera, index: int, world: np.ndarray, node_name: str, names: set[str], warn, path: Path) -> View:
    name = unique_name(safe_name(camera.name, node_name), names)
    eye = world[:3, 3]
    forward = -world[:3, 2] / max(np.linalg.norm(world[:3, 2]), 1e-300)
    up = world[:3, 1] / max(np.linalg.norm(world[:3, 1]), 1e-300)
    fov, near = View.fov, View.near
    if camera.type == "orthographic":
        warn(f"{path}: cameras[{index}] ({name}) is orthographic, which Penumbra's views are not: "
             f"imported as a perspective view from the same place, fov {View.fov:g}°")
        if camera.orthographic is not None and camera.orthographic.znear:
            near = float(camera.orthographic.znear)
    elif camera.perspective is not None:
        fov = math.degrees(float(camera.perspective.yfov))
        if camera.perspective.znear:
            near = float(camera.perspective.znear)
    view = View(name=name, eye=tuple(float(v) for v in eye), target=tuple(float(v) for v in eye + forward),
                up=tuple(float(v) for v in up), fov=min(max(fov, 1.0), 179.0), near=near)
    return _held_to_schema(view, schema.VIEW, f"{path}: cameras[{index}] ({name})")


def _light(spec: dict, index: int, world: np.ndarray, node_name: str, names: set[str], warn, path: Path):
    """The Light of a KHR_lights_punctual light on a node of world matrix ``world``, or None (warned).

    The light points along the node's −Z. glTF's units carry over: a point or
    spot light's intensity (candela) is Penumbra's ``intensity`` (irradiance
    ``color · intensity / d²``), a directional light's (lux) its irradiance
    ``color · intensity``; spot cone angles are radians in glTF, degrees here;
    a point or spot light's ``range`` is the Light's (a directional light's is ignored, warned).
    """
    kind = spec.get("type")
    name = unique_name(safe_name(spec.get("name"), node_name), names)
    where = f"extensions.KHR_lights_punctual.lights[{index}] ({name})"
    if kind not in ("point", "spot", "directional"):
        warn(f"{path}: {where} has unknown type {kind!r}: not imported")
        return None
    light_range = spec.get("range")
    if light_range is not None and (not isinstance(light_range, (int, float)) or isinstance(light_range, bool)
                                    or not light_range > 0.0):
        raise GltfError(f"{path}: {where}.range must be a number > 0, got {light_range!r}")
    axis = -world[:3, 2]
    direction = tuple(float(v) for v in axis / max(float(np.linalg.norm(axis)), 1e-300))
    fields = dict(name=name, type=kind, color=tuple(float(c) for c in spec.get("color", [1.0, 1.0, 1.0])),
                  intensity=float(spec.get("intensity", 1.0)), shadow=Light.shadow, direction=direction)
    if kind != "directional":
        fields["position"] = tuple(float(v) for v in world[:3, 3])
        if light_range is not None:
            fields["range"] = float(light_range)
    elif light_range is not None:
        warn(f"{path}: {where} has a range, which only point and spot lights use: ignored")
    if kind == "spot":
        cone = spec.get("spot") or {}
        fields["inner_cone"] = math.degrees(float(cone.get("innerConeAngle", 0.0)))
        fields["outer_cone"] = math.degrees(float(cone.get("outerConeAngle", math.pi / 4.0)))
    return _held_to_schema(Light(**fields), schema.LIGHT, f"{path}: {where}")


def _held_to_schema(record, rule, where: str):
    """``record`` (a Light or View) if the pack loader's rules accept it, else one GltfError line:
    a glTF that bakes must give a pack that loads."""
    try:
        schema.check(dataclasses.asdict(record), rule, "")
    except schema.SchemaError as exc:
        raise GltfError(f"{where}: {exc}") from None
    return record
