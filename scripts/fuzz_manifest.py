"""Fuzzing of ``scene.toml``: ``python -m scripts.fuzz_manifest [--cases N] [--seed S]``.

Each case takes the small test scene's manifest (tests/conftest.py, with an
``[environment]`` and a ``[render]`` table added), drops a key, retypes a
value, makes it negative, zero, huge, NaN or infinite, shortens or lengthens a
list, renames or adds a key (the mutations of :mod:`scripts.fuzz_pack`),
writes it back as TOML and loads it with :func:`bake.manifest.load_manifest`.
Every case must give a manifest or one single-line :class:`ManifestError`
naming the file; every ``--bake-every``-th refused case also runs
:func:`bake.pipeline.bake`, which must refuse it the same way and write
nothing. Exit status 1 when any case failed.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import re
import sys
import tempfile
import time
import tomllib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from scripts.fuzz_pack import ODD_VALUES, mutate_record, record_failure

#: TOML can say what JSON cannot: NaN and infinities, and it has no null.
MANIFEST_ODD_VALUES = tuple(v for v in ODD_VALUES if v is not None and v != 10**400) + (
    math.nan, math.inf, -math.inf, [math.nan, 0.0, 0.0], 2**63 - 1, -(2**63), "meshes/ball.ply", "../x.obj",
    "/etc/passwd", "textures/checker.png", "sky.hdr", "auto")

EXTRA = """
[environment]
map = "sky.hdr"
cube_size = 32
intensity = 0.5

[render]
ssr = true
ssr_steps = 32
"""


def _key(key: object) -> str:
    text = str(key)
    return text if re.fullmatch(r"[A-Za-z0-9_-]+", text) else json.dumps(text)


def toml_value(value: object) -> str:
    """``value`` as a TOML value (inline tables and arrays; TOML has no null, so ``None`` never comes here)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else "inf" if value == math.inf else "-inf" if value == -math.inf else repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(type(value))


def to_toml(document: dict) -> str | None:
    """The document as TOML (one ``key = value`` line per top-level key), ``None`` when TOML cannot say it."""
    try:
        return "".join(f"{_key(k)} = {toml_value(v)}\n" for k, v in document.items())
    except (TypeError, OverflowError):
        return None


def _strip_none(value):
    if isinstance(value, dict):
        return {k: _strip_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_strip_none(v) for v in value if v is not None]
    return value


@dataclass
class Outcome:
    accepted: int = 0
    refused: int = 0
    unwritable: int = 0
    baked_refusals: int = 0
    failures: list = field(default_factory=list)
    kinds: Counter = field(default_factory=Counter)

    def summary(self) -> str:
        return (f"{self.accepted} accepted, {self.refused} refused with one ManifestError line "
                f"({self.baked_refusals} of them also through bake(), nothing written), "
                f"{self.unwritable} not expressible in TOML, {len(self.failures)} failures")


def prepare(folder: Path) -> tuple[Path, dict]:
    """The small scene in ``folder`` (plus a placeholder sky.hdr) and its manifest as parsed TOML."""
    from tests.conftest import make_small_scene

    source = make_small_scene(folder)
    (source / "sky.hdr").write_bytes(b"#?RADIANCE\n")  # load_manifest checks that it exists; the bake never reads it
    text = (source / "scene.toml").read_text() + EXTRA
    (source / "scene.toml").write_text(text)
    return source, tomllib.loads(text)


def check_manifest(source: Path, *, bake_too: bool = False) -> str:
    from bake.manifest import ManifestError, load_manifest

    path = source / "scene.toml"
    try:
        load_manifest(source)
        return "accepted"
    except ManifestError as exc:
        message = str(exc)
        assert "\n" not in message, f"a multi-line error: {message!r}"
        assert message.startswith(f"{path}: "), f"does not name the manifest: {message}"
    if bake_too:
        from bake.pipeline import Progress, bake

        out = source.parent / "never_written"
        try:
            bake(source, out, progress=Progress(quiet=True))
        except ManifestError as exc:
            assert "\n" not in str(exc)
        else:
            raise AssertionError("bake() accepted a manifest load_manifest refused")
        assert not out.exists(), "a refused manifest wrote something"
        return "baked"
    return "refused"


def run(cases: int, seed: int, folder: Path, *, bake_every: int = 0, log=None) -> Outcome:
    rng = random.Random(seed)
    source, document = prepare(folder / "src")
    outcome = Outcome()
    path = source / "scene.toml"
    for number in range(cases):
        mutated, notes = document, []
        for _ in range(rng.choice((1, 1, 2, 3))):
            mutated, note = mutate_record(rng, mutated, MANIFEST_ODD_VALUES)
            notes.append(note)
        text = to_toml(_strip_none(mutated))
        if text is None:
            outcome.unwritable += 1
            continue
        path.write_text(text, encoding="utf-8")
        try:
            tomllib.loads(text)
        except tomllib.TOMLDecodeError:
            outcome.unwritable += 1  # e.g. the same table defined twice by a rename
            continue
        bake_too = bool(bake_every) and outcome.refused % bake_every == 0
        try:
            result = check_manifest(source, bake_too=bake_too)
        except Exception as exc:  # noqa: BLE001 - collecting every foreign exception is the point
            record_failure(outcome, number, notes, exc, log)
            continue
        if result == "accepted":
            outcome.accepted += 1
        else:
            outcome.refused += 1
            outcome.baked_refusals += result == "baked"
    return outcome


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m scripts.fuzz_manifest", description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--bake-every", type=int, default=100, help="run bake() on every N-th refused case")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        outcome = run(args.cases, args.seed, Path(folder), bake_every=args.bake_every,
                      log=lambda line: print(line, file=sys.stderr))
    print(f"{args.cases} cases in {time.perf_counter() - started:.1f} s: {outcome.summary()}")
    for kind, count in outcome.kinds.most_common():
        print(f"  {count:5d}  {kind}")
    return 1 if outcome.failures else 0


if __name__ == "__main__":
    sys.exit(main())
