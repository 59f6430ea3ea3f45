"""What a test counts to prove a pass or a frame gives back what it took: live GL objects, resident memory."""

from __future__ import annotations

import gc
import os

import moderngl

#: The moderngl objects that own a GL name and expose it (``glo``; moderngl's Sampler does not).
GL_OBJECT_TYPES = (moderngl.Buffer, moderngl.Texture, moderngl.TextureArray, moderngl.TextureCube,
                   moderngl.Framebuffer, moderngl.VertexArray, moderngl.Program, moderngl.ComputeShader)


def live_gl_objects() -> int:
    """Live moderngl objects (a GL name, not released), after a garbage collection."""
    gc.collect()
    return sum(1 for o in gc.get_objects()
               if isinstance(o, GL_OBJECT_TYPES) and not isinstance(o.mglo, moderngl.InvalidObject) and o.glo != 0)


def rss_mb() -> float:
    """This process's resident set size, MiB (Linux /proc)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
