"""`pip install .` (not editable) gives a complete package: shaders included, tests not."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

from tests.conftest import REPO

pytestmark = pytest.mark.slow

PROBE = """
import pathlib, sys
import runtime, bake, bake.ibl, penumbra_core.records
import runtime.gl.context, runtime.gl.stencil, runtime.passes.gbuffer, runtime.passes.shadows.volume
from runtime.shaderlib import preprocess, shaders_dir
prefix = pathlib.Path(sys.prefix).resolve()
for module in (runtime, bake, bake.ibl, penumbra_core.records):
    assert prefix in pathlib.Path(module.__file__).resolve().parents, module.__file__
folder = shaders_dir()
assert prefix in folder.parents, folder
stages = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.suffix in {".vert", ".geom", ".frag", ".glsl", ".comp"})
source = preprocess("shadows/volume/volume.geom")
assert source.text.startswith("#version 450"), source.text[:40]
print(len(stages))
"""


def _run(*args, **kwargs) -> subprocess.CompletedProcess:
    result = subprocess.run(args, capture_output=True, text=True, timeout=600, **kwargs)
    assert result.returncode == 0, result.stdout + result.stderr
    return result


def test_wheel_install_is_complete(tmp_path):
    # Build from a clean copy: setuptools reuses an in-tree build/ folder, which may hold stale files.
    source = tmp_path / "source"
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "dist", "*.egg-info", "assets_built", "out", ".hypothesis", "__pycache__"))
    environment = {**os.environ, "PIP_CONSTRAINT": str(REPO / "constraints.txt")}
    _run(sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--wheel-dir", str(tmp_path / "dist"),
         str(source), env=environment)
    wheel = next((tmp_path / "dist").glob("penumbra-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    repo_shaders = sorted(p.relative_to(REPO / "shaders").as_posix() for p in (REPO / "shaders").rglob("*")
                          if p.is_file())
    assert sorted(n.removeprefix("runtime/shaders/") for n in names if n.startswith("runtime/shaders/")) == repo_shaders
    assert not any(n.startswith(("tests/", "assets_src/")) for n in names)
    assert "bake/pipeline.py" in names and "runtime/pack.py" in names
    # The shared package, the IBL subpackage and the entry-point module are listed in pyproject too.
    assert {"penumbra_core/pack.py", "penumbra_core/records.py", "bake/ibl/prefilter.py", "penumbra_cli.py",
            "runtime/data/brdf_lut_32.npy"} <= set(names)

    target = tmp_path / "venv"
    venv.create(target, with_pip=True)
    python = target / "bin" / "python"
    _run(str(python), "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", str(wheel))
    # Dependencies come from the project's environment, after the fresh install on sys.path
    # (a .pth in a site directory appends; its own .pth files, e.g. editable finders, are not run).
    fresh_site = Path(_run(str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").stdout.strip())
    (fresh_site / "project_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    probe = _run(str(python), "-c", PROBE, cwd=tmp_path)
    assert int(probe.stdout.strip()) == len(repo_shaders)
    help_text = _run(str(target / "bin" / "penumbra"), "--help", cwd=tmp_path).stdout
    assert "bake" in help_text and "inspect" in help_text
