"""Penumbra runtime: reads a baked pack and renders it with OpenGL 4.5.

Depends on numpy, moderngl and PyOpenGL only; it never imports the bake
libraries (trimesh, pymeshlab, fast_simplification, OpenImageIO, OpenEXR).
"""

__version__ = "0.1.0"
