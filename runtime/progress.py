"""Progress of the long runtime commands (the demo's orbit, ``bench render``): a ``tqdm`` bar on a
terminal, nothing at all when the output goes to a file, a pipe or a test.

:func:`progress` wraps an iterable. The bar goes to stderr, and only when stderr is a TTY (so
``penumbra demo > log`` and the tests stay quiet); without tqdm installed (it is a main
dependency, pinned in constraints.txt) a terminal gets one plain ``desc: k/n`` line per step.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator


def on_terminal(stream=None) -> bool:
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # a closed or stand-in stream
        return False


def progress(items: Iterable, *, desc: str, unit: str = "it", total: int | None = None,
             stream=None) -> Iterator:
    """``items``, with a progress bar on ``stream`` (default stderr) when it is a terminal."""
    stream = sys.stderr if stream is None else stream
    if not on_terminal(stream):
        yield from items
        return
    if total is None:
        try:
            total = len(items)  # type: ignore[arg-type]
        except TypeError:
            total = None
    try:
        from tqdm import tqdm
    except ImportError:
        tqdm = None
    if tqdm is not None:
        with tqdm(items, desc=desc, unit=unit, total=total, file=stream, dynamic_ncols=True) as bar:
            yield from bar
        return
    for index, item in enumerate(items, 1):
        yield item
        print(f"{desc}: {index}/{total if total is not None else '?'} {unit}", file=stream, flush=True)
