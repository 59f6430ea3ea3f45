"""Architecture boundaries: the runtime stays lean, the bake and the runtime share only penumbra_core."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from tests.conftest import REPO

BAKE_LIBRARIES = ("trimesh", "pymeshlab", "fast_simplification", "OpenImageIO", "OpenEXR", "embreex")


def test_import_runtime_loads_no_bake_library():
    probe = (
        "import sys, runtime, runtime.pack, runtime.scene, runtime.cli, runtime.pack_summary\n"
        "import pkgutil, importlib\n"
        "for m in pkgutil.walk_packages(runtime.__path__, 'runtime.'):\n"
        "    if not m.name.endswith('__main__'):\n"
        "        importlib.import_module(m.name)\n"
        f"print(','.join(sorted(n for n in {BAKE_LIBRARIES!r} if n in sys.modules)))\n"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "", f"runtime imported bake libraries: {result.stdout.strip()}"


def test_runtime_never_imports_bake():
    offenders = []
    for path in (REPO / "runtime").rglob("*.py"):
        for number, line in enumerate(path.read_text().splitlines(), 1):
            stripped = line.strip()
            if stripped.startswith(("import bake", "from bake")):
                offenders.append(f"{path.relative_to(REPO)}:{number}: {stripped}")
    assert not offenders, offenders


def _imported_modules(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every import statement in ``path``, at any depth (lazy imports too)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
    return found


def _offenders(package: str, forbidden: tuple[str, ...]) -> list[str]:
    offenders = []
    for path in sorted((REPO / package).rglob("*.py")):
        for number, module in _imported_modules(path):
            if module.split(".")[0] in forbidden:
                offenders.append(f"{path.relative_to(REPO)}:{number}: imports {module}")
    return offenders


def test_bake_imports_no_runtime_module():
    """bake/ reaches the runtime's records, pack reader and errors through penumbra_core only."""
    offenders = _offenders("bake", ("runtime",))
    assert not offenders, offenders


def test_penumbra_core_imports_neither_side():
    offenders = _offenders("penumbra_core", ("bake", "runtime"))
    assert not offenders, offenders


def test_import_bake_loads_no_runtime_module():
    """What the AST scan proves per file, for the imported closure: every bake module, and no runtime."""
    probe = (
        "import sys, importlib, pkgutil, bake\n"
        "for m in pkgutil.walk_packages(bake.__path__, 'bake.'):\n"
        "    if not m.name.endswith('__main__'):\n"
        "        importlib.import_module(m.name)\n"
        "print(','.join(sorted(n for n in sys.modules if n == 'runtime' or n.startswith('runtime.'))))\n"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "", f"bake imported runtime modules: {result.stdout.strip()}"
