"""Optional dependencies of the bake, imported only when a step needs them.

``import bake`` stays cheap; a missing library fails at the step that uses it
with an install hint, never at import time.
"""

import importlib
from types import ModuleType

from penumbra_core.errors import PenumbraError

_INSTALL_HINT = "pip install 'penumbra[{extra}]'"


def require(module_name: str, purpose: str, extra: str = "bake") -> ModuleType:
    """Import ``module_name`` or raise a :class:`PenumbraError` with an install hint for ``penumbra[extra]``."""
    try:
        return importlib.import_module(module_name)
    except ImportError as exc:
        raise PenumbraError(
            f"{module_name} is needed for {purpose} but cannot be imported ({exc}); "
            f"install it with: {_INSTALL_HINT.format(extra=extra)}"
        ) from exc
