"""Malformed command-line values (issue 13): ``--shadow``, ``--aov``, ``--size``, ``--eye``, ``--view``,
``--fov`` and friends give one line on stderr and a non-zero exit, never a traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest

from runtime import cli
from scripts import fuzz_pack

from .conftest import REPO


@pytest.fixture(scope="module")
def tiny_pack(tmp_path_factory):
    base = fuzz_pack.base_sections()
    path = tmp_path_factory.mktemp("cli") / "tiny.pack"
    path.write_bytes(fuzz_pack.build(base, base["scene"].record))
    return path


def run_cli(capsys, argv) -> tuple[int, str]:
    try:
        code = cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    return code, err


PARSE_CASES = [
    ["--size", "0x5"], ["--size", "abc"], ["--size", "640"], ["--size", "x"], ["--size", "99999x10"],
    ["--size", "²x3"], ["--size", "-1x5"], ["--size", "640x360x2"], ["--size", ""], ["--size", "١٢x3"],
    ["--eye", "1,2"], ["--eye", "nan,0,0"], ["--eye", "inf,0,0"], ["--eye", "1e300,0,0"], ["--eye", "a,b,c"],
    ["--eye", "1,,2"], ["--eye", ""], ["--target", "1,2,3,4"], ["--eye", "-1e309,0,0"],
    ["--shadow", "key"], ["--shadow", "=soft"], ["--shadow", "key="], ["--shadow", "key=volumex"],
    ["--shadow", "key=caster/none"], ["--shadow", "key=Volume"],
    ["--aov", "Beauty!"], ["--aov", ""], ["--aov", "mask:"], ["--aov", "mask:a b"], ["--aov"],
    ["--view", ""], ["--view", "a b"], ["--view", "x\ny"],
    ["--fov", "0"], ["--fov", "nan"], ["--fov", "180"], ["--fov", "wide"],
    ["--exposure", "-1"], ["--exposure", "inf"], ["--casters", "some"], ["--ssr", "maybe"],
]


@pytest.mark.parametrize("option", PARSE_CASES, ids=[" ".join(c) for c in PARSE_CASES])
def test_malformed_values_are_one_line_and_exit_2(capsys, tmp_path, tiny_pack, option):
    code, err = run_cli(capsys, ["render", str(tiny_pack), "--out", str(tmp_path / "out"), *option])
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m runtime: error: -"), err
    assert "Traceback" not in err and not (tmp_path / "out").exists()


@pytest.mark.parametrize("option, expected", [
    (["--view", "nope"], "--view nope: no such view (views: main)"),
    (["--view", "nope", "--fov", "40"], "--view nope: no such view"),
    (["--aov", "nope"], "--aov nope: unknown AOV"),
    (["--aov", "mask:ghost"], "--aov mask:ghost: unknown AOV"),
    (["--shadow", "ghost=soft"], "--shadow ghost=soft: no light named 'ghost'"),
    (["--eye", "1,2,3"], "--eye and --target go together"),
    (["--eye", "1,2,3", "--target", "1,2,3"], "--eye and --target must differ"),
    (["--view", "main", "--eye", "1,2,3", "--target", "0,0,0"], "give either --view or --eye/--target"),
])
def test_values_checked_against_the_scene_are_one_line(capsys, tmp_path, tiny_pack, option, expected):
    code, err = run_cli(capsys, ["render", str(tiny_pack), "--size", "16x16", "--out", str(tmp_path / "out"),
                                 *option])
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], err


def test_good_values_still_render(capsys, tmp_path, tiny_pack):
    code, err = run_cli(capsys, ["render", str(tiny_pack), "--size", "16x16", "--eye", "-4,2,3", "--target",
                                 "0,0.5,0", "--fov", "40", "--shadow", "key=map", "--aov", "ldr", "mask:key",
                                 "--out", str(tmp_path / "out")])
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["ldr.png", "mask_key.exr"]


def test_the_process_exits_with_one_line(tmp_path, tiny_pack):
    result = subprocess.run([sys.executable, "-m", "runtime", "render", str(tiny_pack), "--shadow", "key=volumex",
                             "--out", str(tmp_path / "out")], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"python -m runtime: error: --shadow key=volumex: unknown method 'volumex' "
        f"(methods: {', '.join(cli.SHADOW_METHODS)})"]
