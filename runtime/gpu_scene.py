"""A :class:`~runtime.scene.Scene` uploaded to GL buffers and textures.

Render meshes: one interleaved VBO per mesh, 12 float32 per vertex
(position xyz metres, normal xyz, tangent xyzw, uv), attribute names
``in_position in_normal in_tangent in_uv``, and a uint32 IBO (T*3 indices).
Casters: a positions VBO (``in_position``, 3 float32) and a uint32 IBO of the
(T, 6) adjacency, drawn as ``GL_TRIANGLES_ADJACENCY`` (6 indices per triangle).
Textures: ``Scene.textures`` (H, W, 4) uint8 RGBA, top row first, uploaded
with row 0 at v = 1 (so glTF/OBJ uvs, v up, address them unflipped), mipmapped,
repeating on both axes unless a material's ``wrap`` says otherwise (mirrored
repeat is set through runtime/gl/stencil.py, which moderngl cannot);
base-colour and emissive maps are decoded from sRGB to linear float16 first, so filtering
and mip averaging happen on linear values.

Alpha-tested casters (:meth:`GpuScene.alpha_tested_casters`): a caster whose
object's material is ``MASK`` or ``BLEND`` is cut out by the shadow methods that
can take it (map, pcss, izb) by drawing its object's *render mesh* (positions
and uvs, GL_TRIANGLES) with an alpha test instead of its caster triangles; those
passes leave it out of their caster arrays (``caster_vaos(..., alpha_tested=False)``).

Instances (``Scene.mesh_instances`` / ``Scene.caster_instances``): besides the
expanded world-space copies above (which the ``instanced=False`` passes draw, and
SSR's back layer), each shared geometry is uploaded once more, in object space, as a
:class:`GpuInstances`: its VBO and IBO (same layouts), the instances' matrices on the
CPU (model and normal matrix, float32, rounded from float64), one row buffer of
``INSTANCE_STRIDE`` bytes per instance that a pass fills each frame with the rows of the
instances it draws (two column-major mat4, model then normal), read by the vertex stage as
per-instance attributes (``INSTANCE_ATTRIBUTES``, divisor 1: shaders/common/instances.glsl),
and a buffer of indirect draw commands (one per run, whose ``baseInstance`` is the run's
first row: moderngl's ``render`` has no base instance, ``render_indirect`` has).
:func:`draw_instance_groups` is the one instanced draw loop (per-instance choice, runs
of equal uniforms, rows written once). Attributes rather than a storage buffer: llvmpipe
reads a vertex stage's storage buffer per vertex and lane, which made a 64-instance frame
1.5-1.8x slower than the expanded one (docs/frame.md). The expanded copies' buffers are uploaded only
when a pass first asks for a vertex array of them (:meth:`GpuScene.mesh_vaos`,
:meth:`GpuScene.caster_vaos`, ...): a frame whose passes all draw instanced (the
G-buffer and every shadow method, alpha-tested stand-ins included) never holds them.
:meth:`GpuScene.buffer_bytes` counts what is on the GPU.

Vertex arrays bind a program, so :meth:`GpuScene.mesh_vaos` /
:meth:`GpuScene.caster_vaos` build them for a pass's program; the pass owns
(and releases) what they return. :meth:`release` frees the buffers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import moderngl
import numpy as np

from penumbra_core.records import SRGB_TEXTURE_SLOTS, TEXTURE_SLOTS
from runtime.culling import box_of
from runtime.errors import PenumbraError
from runtime.gl.uniforms import set_uniforms
from runtime.gl.stencil import set_texture_wrap
from runtime.images import srgb8_to_linear
from runtime.scene import Caster, InstanceGroup, Material, RenderMesh, Scene

MESH_FORMAT = "3f 3f 4f 2f"
MESH_ATTRIBUTES = ("in_position", "in_normal", "in_tangent", "in_uv")
INSTANCE_STRIDE = 128  # bytes per instance row: two column-major float32 mat4 (model, normal)
#: The per-instance attributes of the instance rows (shaders/common/instances.glsl) and their layout in a row.
INSTANCE_ATTRIBUTES = ("in_instance_model", "in_instance_normal")
INSTANCE_FORMAT = "16f 16f"
COMMAND_BYTES = 20  # one DrawElementsIndirectCommand: count, instanceCount, firstIndex, baseVertex, baseInstance


@dataclass
class GpuMesh:
    """``vbo``/``ibo`` are None until :meth:`GpuScene.upload` for an instance's expanded copy (uploaded when a
    pass first builds a vertex array of it)."""

    mesh: RenderMesh
    material: Material
    vbo: moderngl.Buffer | None
    ibo: moderngl.Buffer | None
    index_count: int

    @cached_property
    def bounds(self) -> np.ndarray | None:
        """(2, 3) float64 world box (lo, hi) of the mesh's positions, metres; None when empty."""
        return box_of(self.mesh.positions)


@dataclass
class GpuCaster:
    """``vbo``/``ibo``: None until uploaded, as :class:`GpuMesh`."""

    caster: Caster
    vbo: moderngl.Buffer | None
    ibo: moderngl.Buffer | None
    index_count: int  # 6 per triangle

    @cached_property
    def bounds(self) -> np.ndarray | None:
        """(2, 3) float64 world box (lo, hi) of the caster's positions, metres; None when empty."""
        return box_of(self.caster.positions)

    @property
    def closed(self) -> bool:
        return self.caster.closed


@dataclass
class GpuInstances:
    """One shared geometry uploaded once, with its instances (see the module docstring).

    group: the scene's :class:`InstanceGroup`; vbo/ibo: the object-space geometry (a mesh's
    interleaved layout, or a caster's positions + adjacency); index_count: indices per instance;
    rows (N, 32) float32: per instance the model matrix then the normal matrix (inverse transpose of
    the linear part, computed in float64), each column-major; expanded: the world-space GpuMesh or
    GpuCaster of each instance (the same objects as ``GpuScene.meshes`` / ``casters``), whose boxes the
    passes cull by and whose material (meshes) each instance is drawn with; row_buffer: N rows of
    INSTANCE_STRIDE bytes, rewritten by the passes when the instances they draw change; commands: N indirect
    draw commands of COMMAND_BYTES (at most one run per instance).
    """

    group: InstanceGroup
    vbo: moderngl.Buffer
    ibo: moderngl.Buffer
    index_count: int
    rows: np.ndarray
    expanded: tuple
    row_buffer: moderngl.Buffer
    commands: moderngl.Buffer

    #: What :attr:`row_buffer` and :attr:`commands` hold now: (instances in row order, run lengths), None at first.
    written: tuple | None = None

    @property
    def nbytes(self) -> int:
        """Bytes of GPU buffers this group holds (geometry, instance rows, draw commands)."""
        return self.vbo.size + self.ibo.size + self.row_buffer.size + self.commands.size

    def upload(self, runs) -> None:
        """Write the rows of ``runs`` (lists of instance indices into the group, draw order) to :attr:`row_buffer`
        (rows 0, 1, ...) and one draw command per run (its instances from its first row) to :attr:`commands`,
        unless they hold them already."""
        chosen = tuple(int(k) for run in runs for k in run)
        lengths = tuple(len(run) for run in runs)
        if not chosen or (chosen, lengths) == self.written:
            return
        self.row_buffer.write(np.ascontiguousarray(self.rows[np.asarray(chosen, np.int64)]).tobytes())
        first = np.cumsum((0,) + lengths[:-1])
        commands = np.zeros((len(lengths), 5), np.uint32)
        commands[:, 0], commands[:, 1], commands[:, 4] = self.index_count, lengths, first
        self.commands.write(commands.tobytes())
        self.written = (chosen, lengths)


def draw_instance_groups(pairs, mode: int, chosen: Callable[[object], bool],
                         key: Callable[[object], object] | None = None, setup: Callable[[object], dict] | None = None,
                         optional: tuple[str, ...] = ()) -> int:
    """Draw each instance group of ``pairs`` ((GpuInstances, VertexArray) of an ``INSTANCED`` program) instanced:
    the instances whose expanded copy ``e`` (GpuMesh / GpuCaster) passes ``chosen(e)`` (a pass's culling; called
    once per instance, in order), in runs of equal ``key(e)`` (first-seen order; one run when None). Per run the
    uniforms ``setup(e)`` of its first instance (may bind textures; ``optional`` names those the compiler may
    drop) are set on the array's program, then one indirect draw of the run's instances. The chosen rows go to
    the group's row buffer in run order, with a draw command per run (:meth:`GpuInstances.upload`). Returns the
    draws."""
    draws = 0
    for group, vao in pairs:
        if group.index_count == 0:
            continue
        runs: dict = {}
        for k, e in enumerate(group.expanded):
            if chosen(e):
                runs.setdefault(None if key is None else key(e), []).append(k)
        if not runs:
            continue
        group.upload(list(runs.values()))
        for index, run in enumerate(runs.values()):
            if setup is not None:
                set_uniforms(vao.program, setup(group.expanded[run[0]]), optional)
            vao.render_indirect(group.commands, mode, count=1, first=index)
            draws += 1
    return draws


def instance_rows(matrices: np.ndarray) -> np.ndarray:
    """(N, 32) float32 instance rows of ``matrices`` (N, 4, 4) float64: model then normal matrix
    (inverse transpose of the linear part, in float64, translation 0), each column-major."""
    m = np.asarray(matrices, np.float64)
    normal = np.zeros_like(m)
    normal[:, :3, :3] = np.linalg.inv(m[:, :3, :3]).transpose(0, 2, 1)
    normal[:, 3, 3] = 1.0
    cols = lambda a: a.transpose(0, 2, 1).reshape(len(a), 16)  # noqa: E731 (column-major flattening)
    return np.ascontiguousarray(np.concatenate([cols(m), cols(normal)], axis=1).astype(np.float32))


def _f32(a, shape_tail, what) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float32)
    if a.ndim != 2 or a.shape[1] != shape_tail:
        raise PenumbraError(f"{what} must be (N, {shape_tail}), got {a.shape}")
    return a


def caster_diagonal(casters) -> float | None:
    """Diagonal (metres) of the bounding box of all vertices of ``casters`` (GpuCaster), None if there are none."""
    points = [np.asarray(c.caster.positions, np.float64) for c in casters if len(c.caster.positions)]
    if not points:
        return None
    every = np.concatenate(points)
    return float(np.linalg.norm(every.max(0) - every.min(0)))


def texture_wraps(materials) -> dict[str, tuple[str, str]]:
    """Texture key → ``(wrap_s, wrap_t)`` from the materials' ``wrap`` records (keys without one repeat).

    A texture two materials use with different wraps is an error (each texture object has one wrap).
    """
    wraps: dict[str, tuple[str, str]] = {}
    for material in materials:
        for slot in TEXTURE_SLOTS:
            key = getattr(material, slot, None)
            if key is None:
                continue
            modes = material.wrap_of(slot)
            if wraps.setdefault(key, modes) != modes:
                raise PenumbraError(f"texture {key!r} is used with wraps {wraps[key]} and {modes} "
                                    f"(material {material.name!r}); a texture has one wrap")
    return wraps


class GpuScene:
    """GL copies of a scene's render meshes, casters and textures (context passed in)."""

    def __init__(self, ctx: moderngl.Context, scene: Scene):
        self.ctx = ctx
        self.scene = scene
        self.meshes: list[GpuMesh] = []
        self.casters: list[GpuCaster] = []
        self.textures: dict[str, moderngl.Texture] = {}
        self.mesh_instances: list[GpuInstances] = []
        self.caster_instances: list[GpuInstances] = []
        try:
            srgb = {getattr(m, slot) for m in scene.materials.values() for slot in SRGB_TEXTURE_SLOTS
                    if getattr(m, slot)}
            wraps = texture_wraps(scene.materials.values())
            for key, image in scene.textures.items():
                self.textures[key] = self._texture(image, key, srgb=key in srgb)
                if wraps.get(key, ("repeat", "repeat")) != ("repeat", "repeat"):
                    set_texture_wrap(self.textures[key], *wraps[key])
            lazy_meshes = {i for g in scene.mesh_instances for i in g.members}
            lazy_casters = {i for g in scene.caster_instances for i in g.members}
            for i, mesh in enumerate(scene.meshes):
                self.meshes.append(self._mesh(mesh, upload=i not in lazy_meshes))
            for i, caster in enumerate(scene.casters):
                self.casters.append(self._caster(caster, upload=i not in lazy_casters))
            for group in scene.mesh_instances:
                self.mesh_instances.append(self._instances(group, self._mesh(group.geometry),
                                                           [self.meshes[i] for i in group.members]))
            for group in scene.caster_instances:
                self.caster_instances.append(self._instances(group, self._caster(group.geometry),
                                                             [self.casters[i] for i in group.members]))
        except BaseException:
            self.release()
            raise

    def _texture(self, image: np.ndarray, key: str, *, srgb: bool) -> moderngl.Texture:
        """``srgb``: decoded to linear float16 here (exactly; llvmpipe's SRGB8_ALPHA8 decode is
        off by up to 0.4 %), so that filtering and mipmaps average linear values."""
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 4 or image.dtype != np.uint8:
            raise PenumbraError(f"texture {key!r} must be (H, W, 4) uint8, got {image.shape} {image.dtype}")
        h, w = image.shape[:2]
        rows = np.ascontiguousarray(image[::-1])
        if srgb:
            linear = np.concatenate([srgb8_to_linear(rows[..., :3]), rows[..., 3:] / 255.0], axis=2)
            tex = self.ctx.texture((w, h), 4, linear.astype(np.float16).tobytes(), dtype="f2")
        else:
            tex = self.ctx.texture((w, h), 4, rows.tobytes())
        tex.build_mipmaps()
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = True
        return tex

    def _mesh(self, mesh: RenderMesh, *, upload: bool = True) -> GpuMesh:
        pos = _f32(mesh.positions, 3, f"mesh {mesh.name!r} positions")
        n = len(pos)
        nor = _f32(mesh.normals, 3, f"mesh {mesh.name!r} normals")
        tan = _f32(mesh.tangents, 4, f"mesh {mesh.name!r} tangents") if len(mesh.tangents) else np.zeros((n, 4), np.float32)
        uv = _f32(mesh.uvs, 2, f"mesh {mesh.name!r} uvs") if len(mesh.uvs) else np.zeros((n, 2), np.float32)
        if not (len(nor) == len(tan) == len(uv) == n):
            raise PenumbraError(f"mesh {mesh.name!r}: attribute lengths differ")
        idx = np.ascontiguousarray(mesh.indices, dtype=np.uint32).reshape(-1)
        if idx.size and int(idx.max()) >= n:
            raise PenumbraError(f"mesh {mesh.name!r}: index out of range")
        material = self.scene.materials.get(mesh.material) or Material(name=mesh.material)
        if not upload:
            return GpuMesh(mesh, material, None, None, int(idx.size))
        vbo = self.ctx.buffer(np.ascontiguousarray(np.hstack([pos, nor, tan, uv])).tobytes())
        ibo = self.ctx.buffer(idx.tobytes() if idx.size else b"\0" * 4)
        return GpuMesh(mesh, material, vbo, ibo, int(idx.size))

    def _caster(self, caster: Caster, *, upload: bool = True) -> GpuCaster:
        pos = _f32(caster.positions, 3, f"caster {caster.name!r} positions")
        adj = np.ascontiguousarray(caster.adjacency, dtype=np.uint32)
        if adj.ndim != 2 or adj.shape[1] != 6:
            raise PenumbraError(f"caster {caster.name!r}: adjacency must be (T, 6), got {adj.shape}")
        if adj.size and int(adj.max()) >= len(pos):
            raise PenumbraError(f"caster {caster.name!r}: adjacency index out of range")
        if not upload:
            return GpuCaster(caster, None, None, int(adj.size))
        vbo = self.ctx.buffer(pos.tobytes() if pos.size else b"\0" * 12)
        ibo = self.ctx.buffer(adj.tobytes() if adj.size else b"\0" * 4)
        return GpuCaster(caster, vbo, ibo, int(adj.size))

    def upload(self, item):
        """``item`` (a GpuMesh or GpuCaster of this scene) with its buffers on the GPU (uploaded now if needed)."""
        if item.vbo is None:
            made = self._mesh(item.mesh) if isinstance(item, GpuMesh) else self._caster(item.caster)
            item.vbo, item.ibo = made.vbo, made.ibo
        return item

    def buffer_bytes(self) -> int:
        """Bytes of the vertex, index and instance buffers on the GPU now (textures left out)."""
        items = [m for m in self.meshes + self.casters if m.vbo is not None]
        return sum(m.vbo.size + m.ibo.size for m in items) + sum(
            g.nbytes for g in self.mesh_instances + self.caster_instances)

    def _instances(self, group: InstanceGroup, shared, expanded) -> GpuInstances:
        rows = instance_rows(group.matrices)
        count = max(len(rows), 1)
        row_buffer = self.ctx.buffer(reserve=count * INSTANCE_STRIDE)
        commands = self.ctx.buffer(reserve=count * COMMAND_BYTES)
        return GpuInstances(group, shared.vbo, shared.ibo, shared.index_count, rows, tuple(expanded), row_buffer,
                            commands)

    def instance_members(self, groups) -> frozenset[int]:
        """ids of the expanded GpuMesh / GpuCaster objects ``groups`` (GpuInstances) draw instead."""
        return frozenset(id(e) for g in groups for e in g.expanded)

    def _array(self, program: moderngl.Program, vbo, layout: str, attributes, ibo,
               row_buffer=None) -> moderngl.VertexArray:
        """A vertex array for ``program`` of ``vbo`` (``layout`` of float attributes named ``attributes``) and
        ``ibo`` (uint32), with ``row_buffer``'s instance rows as per-instance attributes when given: the
        attributes the program lacks are padding in the formats. (Not moderngl's ``skip_errors``, which binds
        a built-in input such as ``gl_VertexID`` or ``gl_InstanceID``, listed at location -1: GL_INVALID_VALUE.)"""
        def entry(buffer, parts, names, suffix=""):
            kept, fmt = [], []
            for part, name in zip(parts.split(), names):
                if isinstance(program.get(name, None), moderngl.Attribute):
                    fmt.append(part)
                    kept.append(name)
                else:
                    fmt.append(f"{4 * int(part[:-1])}x")
            return (buffer, " ".join(fmt) + suffix, *kept) if kept else None

        content = [entry(vbo, layout, attributes)]
        if row_buffer is not None:
            content.append(entry(row_buffer, INSTANCE_FORMAT, INSTANCE_ATTRIBUTES, "/i"))
        return self.ctx.vertex_array(program, [c for c in content if c is not None], index_buffer=ibo,
                                     index_element_size=4)

    def _mesh_array(self, program: moderngl.Program, vbo, ibo, row_buffer=None) -> moderngl.VertexArray:
        """A vertex array of a mesh layout (:data:`MESH_FORMAT`) for ``program`` (:meth:`_array`)."""
        return self._array(program, vbo, MESH_FORMAT, MESH_ATTRIBUTES, ibo, row_buffer)

    def _caster_array(self, program: moderngl.Program, vbo, ibo, row_buffer=None) -> moderngl.VertexArray:
        """A vertex array of a caster layout (``in_position`` + adjacency IBO) for ``program`` (:meth:`_array`)."""
        return self._array(program, vbo, "3f", ("in_position",), ibo, row_buffer)

    def instanced_mesh_vaos(self, program: moderngl.Program,
                            groups=None) -> list[tuple[GpuInstances, moderngl.VertexArray]]:
        """One vertex array per shared render mesh (object space, :data:`MESH_ATTRIBUTES`) for ``program``
        (``groups``: only those of :attr:`mesh_instances`)."""
        groups = self.mesh_instances if groups is None else groups
        return [(g, self._mesh_array(program, g.vbo, g.ibo, g.row_buffer)) for g in groups]

    def instanced_caster_vaos(self, program: moderngl.Program) -> list[tuple[GpuInstances, moderngl.VertexArray]]:
        """One vertex array per shared caster (object-space ``in_position`` + adjacency IBO) for ``program``."""
        return [(g, self._caster_array(program, g.vbo, g.ibo, g.row_buffer)) for g in self.caster_instances]

    def mesh_vaos(self, program: moderngl.Program, *,
                  exclude: frozenset[int] = frozenset()) -> list[tuple[GpuMesh, moderngl.VertexArray]]:
        """One vertex array per render mesh for ``program`` (attributes it lacks are skipped), leaving out
        the meshes whose ids are in ``exclude`` (e.g. :meth:`instance_members`: not uploaded for this)."""
        return [(m, self._mesh_array(program, m.vbo, m.ibo))
                for m in [self.upload(m) for m in self.meshes if id(m) not in exclude]]

    def mesh_arrays(self, program: moderngl.Program, instanced_program: moderngl.Program | None = None) -> tuple:
        """The vertex arrays a pass draws every render mesh from: ``(expanded, instanced)``. With an
        ``instanced_program`` (the same stages compiled with ``INSTANCED``), ``instanced`` has one array per
        shared render mesh (:meth:`instanced_mesh_vaos`) and ``expanded`` the other meshes' arrays for
        ``program`` (the instances' copies are not uploaded for it); without, every mesh expanded and no
        instanced array."""
        if instanced_program is None or not self.mesh_instances:
            return self.mesh_vaos(program), []
        instanced = self.instanced_mesh_vaos(instanced_program)
        return self.mesh_vaos(program, exclude=self.instance_members(self.mesh_instances)), instanced

    @cached_property
    def _meshes_by_name(self) -> dict[str, GpuMesh]:
        return {gmesh.mesh.name: gmesh for gmesh in reversed(self.meshes)}  # the first of a name wins

    def caster_mesh(self, gcaster: GpuCaster) -> GpuMesh | None:
        """The render mesh of ``gcaster``'s object when its material is alpha-tested, else None."""
        gmesh = self._meshes_by_name.get(gcaster.caster.object or gcaster.caster.name)
        return gmesh if gmesh is not None and gmesh.material.alpha_tested else None

    def alpha_tested_casters(self) -> list[GpuMesh]:
        """The render meshes that stand in for the alpha-tested casters (:meth:`caster_mesh`), caster order."""
        return [m for m in (self.caster_mesh(c) for c in self.casters) if m is not None]

    def mesh_alpha(self, gmesh: GpuMesh) -> tuple[dict, moderngl.Texture | None]:
        """The alpha-test uniforms of shaders/common/alpha_test.glsl for ``gmesh`` (cut-off
        ``Material.shadow_cutoff``) and the texture whose alpha it reads (base colour map, or None)."""
        m = gmesh.material
        tex = self.textures.get(m.base_color_map) if m.base_color_map else None
        return ({"u_has_alpha_map": int(tex is not None), "u_base_alpha": float(m.base_alpha),
                 "u_alpha_cutoff": float(m.shadow_cutoff)}, tex)

    def alpha_mesh_vaos(self, program: moderngl.Program, *,
                        exclude: frozenset[int] = frozenset()) -> list[tuple[GpuMesh, moderngl.VertexArray]]:
        """One vertex array per :meth:`alpha_tested_casters` mesh (``in_position``, ``in_uv``) for ``program``,
        leaving out those whose ids are in ``exclude`` (drawn instanced: not uploaded for this)."""
        return [(m, self._mesh_array(program, m.vbo, m.ibo))
                for m in [self.upload(m) for m in self.alpha_tested_casters() if id(m) not in exclude]]

    def caster_vaos(self, program: moderngl.Program, *, alpha_tested: bool = True,
                    exclude: frozenset[int] = frozenset()) -> list[tuple[GpuCaster, moderngl.VertexArray]]:
        """One vertex array per caster (``in_position`` + adjacency IBO) for ``program``;
        ``alpha_tested=False`` leaves out the casters :meth:`caster_mesh` stands in for, ``exclude``
        those whose ids it holds."""
        return [(c, self._caster_array(program, c.vbo, c.ibo))
                for c in [self.upload(c) for c in self.casters
                          if (alpha_tested or self.caster_mesh(c) is None) and id(c) not in exclude]]

    def release(self) -> None:
        for m in self.meshes + self.casters:
            if m.vbo is not None:
                m.vbo.release()
                m.ibo.release()
        for g in self.mesh_instances + self.caster_instances:
            g.vbo.release()
            g.ibo.release()
            g.row_buffer.release()
            g.commands.release()
        for t in self.textures.values():
            t.release()
        self.meshes, self.casters, self.textures = [], [], {}
        self.mesh_instances, self.caster_instances = [], []
