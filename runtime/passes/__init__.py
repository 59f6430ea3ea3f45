"""Runtime passes: one small class per module, shaders in ``shaders/<pass>/``.

Every pass takes the moderngl context explicitly, declares what it reads and
writes (``reads`` / ``writes``), sets all of its own GL state in ``run`` and
frees its GL objects in ``release``.
"""
