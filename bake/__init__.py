"""Penumbra bake: turns source meshes and an HDR environment into a pack.

The algorithms are pure functions on numpy arrays (``bake.adjacency``,
``bake.mesh``, ``bake.lod``, ...); ``bake.pipeline`` owns files, caching and
formats. Heavy libraries are imported lazily through :mod:`bake.deps`.
"""
