"""``penumbra view FILE``: from a glTF, GLB, OBJ, manifest, source folder or pack to a picture, one command.

A pack is shown as it is. Anything else is baked first (bake/pipeline.py, with the defaults an imported
scene gets: docs/scene-format.md, "What is added when absent") into a content-addressed cache: the pack
is ``<cache>/<scene>-<build key>.pack``, the build key the digest of every input file, step key and tool
version, so a second run finds its pack and starts at once, and the bake's step cache
(``<cache>/.cache``) is shared by every file viewed. The cache is ``$XDG_CACHE_HOME/penumbra/view``
(``~/.cache/penumbra/view`` when XDG_CACHE_HOME is unset), or ``--cache DIR``; deleting it is safe.
Then the window opens (``penumbra demo``'s), or with ``--headless --out DIR`` (or no display) the
frames are written: ``view_<name>.png`` (the ``ldr`` of every view) and the demo's orbit.

This module joins the bake and the runtime, as :mod:`penumbra_cli` does; it imports each only when the
command runs.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from penumbra_core.errors import PenumbraError

#: What ``penumbra view`` takes besides folders: the bake's imported formats, manifests, packs.
VIEW_SUFFIXES = (".gltf", ".glb", ".obj", ".toml", ".pack")


def cache_folder(environ=None) -> Path:
    """``$XDG_CACHE_HOME/penumbra/view``, or ``~/.cache/penumbra/view`` when XDG_CACHE_HOME is unset or empty."""
    environ = os.environ if environ is None else environ
    base = environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "penumbra" / "view"


def baked_pack(source: Path, cache: Path, *, ground: bool = True, quiet: bool = False, stream=None):
    """The pack of ``source`` in the view cache, baked if it is not there yet: the :class:`BakeReport`."""
    from bake.pipeline import Progress, bake

    stream = sys.stderr if stream is None else stream
    report = bake(source, cache, progress=Progress(quiet=quiet, stream=stream), ground=ground, addressed=True)
    if not quiet:
        if report.up_to_date:
            print(f"view: {report.pack} (cached, {report.seconds:.2f} s)", file=stream)
        else:
            print(f"view: baked {report.pack}: {len(report.ran)} steps ran, {len(report.cached)} from the cache "
                  f"({report.seconds:.2f} s)", file=stream)
    return report


def _view(args: argparse.Namespace) -> int:
    from runtime.cli import show_pack

    source = args.file
    if not source.exists():
        raise PenumbraError(f"{source}: no such file or folder")
    if source.is_file() and source.suffix.lower() not in VIEW_SUFFIXES:
        raise PenumbraError(f"{source}: cannot view a {source.suffix or 'suffix-less'} file; expected a folder or "
                            f"one of {', '.join(VIEW_SUFFIXES)}")
    if source.is_file() and source.suffix.lower() == ".pack":
        if args.no_ground:
            raise PenumbraError(f"{source}: --no-ground: a pack is shown as it was baked; view its source instead")
        pack = source
    else:
        cache = args.cache if args.cache is not None else cache_folder()
        pack = baked_pack(source, cache, ground=not args.no_ground, quiet=args.quiet).pack
    return show_pack(pack, args)


def add_view_command(commands: argparse._SubParsersAction) -> None:
    """Register ``view`` (it needs both the bake and the runtime: :mod:`penumbra_cli` registers it)."""
    from runtime.cli import add_show_options

    view = commands.add_parser("view", help="bake a glTF/GLB/OBJ/manifest into the view cache (once) and show it; "
                               "a pack is shown directly")
    view.add_argument("file", type=Path, help="a .gltf/.glb/.obj, a scene.toml or its folder, or a .pack")
    view.add_argument("--no-ground", action="store_true", help="no default ground plane under a single object")
    view.add_argument("--cache", type=Path, default=None,
                      help="the bake cache (default $XDG_CACHE_HOME/penumbra/view or ~/.cache/penumbra/view)")
    view.add_argument("--quiet", action="store_true", help="no bake progress lines")
    add_show_options(view, default_out=Path("out/view"))
    view.set_defaults(handler=_view)
