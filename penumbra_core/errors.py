"""The one exception family users see.

Every error a user can cause (bad manifest, bad pack, bad command line, a
driver that lacks a feature) is a :class:`PenumbraError` whose message is a
single line naming the file, the field and the reason. The command line
prints that line and exits non-zero; ``--debug`` adds the traceback.
"""


class PenumbraError(Exception):
    """A user-facing error: ``str(err)`` is one complete line."""
