"""Runtime passes: one small class per module, shaders in ``shaders/<pass>/``.

Every pass is a :class:`runtime.frame.RenderPass`: it takes the moderngl
context explicitly, declares the resources it reads (``inputs``), writes
(``outputs``) and adds to (``modifies``), takes its inputs by name from the
resource table it is built with, sets all of its own GL state in ``run`` and
frees its GL objects in ``release``. The shadow methods are in
:mod:`runtime.passes.shadows`, SSR in :mod:`runtime.passes.ssr`
(docs/frame.md).
"""
