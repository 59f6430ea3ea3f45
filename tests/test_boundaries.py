"""Architecture boundaries: the runtime stays lean, and the installed package is complete."""

from __future__ import annotations

import subprocess
import sys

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
