"""The one exception family users see: :class:`PenumbraError`.

It lives in :mod:`penumbra_core.errors`, shared with the bake; this module
keeps the runtime's own spelling, ``runtime.errors.PenumbraError``.
"""

from penumbra_core.errors import PenumbraError

__all__ = ["PenumbraError"]
