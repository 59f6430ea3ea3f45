"""Content-addressed cache of bake step results.

A step's key is the hash of its name, its code version, its settings and the
content hashes of its input files. The result (named arrays plus a JSON
record) is stored as a small pack under ``<out>/.cache/<step>/<key>.pack``,
so cached data goes through the same validated reader as the final pack and
nothing is ever unpickled.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bake.pack_writer import PackBuilder, write_pack_atomic
from penumbra_core.pack import PackError, open_pack

_RECORD = "record"


def file_digest(path: Path) -> str:
    """SHA-256 hex digest of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def step_key(step: str, version: int, **inputs) -> str:
    """Stable key for a step from JSON-serialisable inputs (settings, file digests)."""
    text = json.dumps({"step": step, "version": version, "inputs": inputs}, sort_keys=True,
                      separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:32]


@dataclass
class StepResult:
    """What a step produces: arrays by name and a JSON-able record."""

    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    record: dict = field(default_factory=dict)


class StepCache:
    """Stores and retrieves :class:`StepResult` objects by step key."""

    def __init__(self, folder: Path | None):
        self.folder = folder  # None disables caching (used by verify and bench)

    def _path(self, step: str, key: str) -> Path:
        return self.folder / step / f"{key}.pack"

    def load(self, step: str, key: str) -> StepResult | None:
        if self.folder is None:
            return None
        path = self._path(step, key)
        if not path.is_file():
            return None
        try:
            with open_pack(path) as pack:
                arrays = {name: np.array(pack.array(name)) for name in pack.names() if name != _RECORD}
                record = pack.json(_RECORD)
        except PackError:
            # A damaged cache entry is not an error: the step simply runs again.
            return None
        return StepResult(arrays=arrays, record=record)

    def store(self, step: str, key: str, result: StepResult) -> None:
        if self.folder is None:
            return
        builder = PackBuilder()
        for name, array in result.arrays.items():
            builder.add_array(name, array)
        builder.add_json(_RECORD, result.record)
        path = self._path(step, key)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_pack_atomic(path, builder.to_bytes())
