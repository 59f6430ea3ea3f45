"""Fuzzing of scene.toml (scripts/fuzz_manifest.py; issue 13): keys dropped, retyped, out of range,
NaN and infinities give one ManifestError line naming the file, and a refused manifest bakes nothing."""

from __future__ import annotations

from scripts import fuzz_manifest

CASES = 3000


def test_thousands_of_mutated_manifests_load_or_give_one_line(tmp_path):
    outcome = fuzz_manifest.run(CASES, seed=17, folder=tmp_path, bake_every=150)
    assert not outcome.failures, outcome.failures[:5]
    assert outcome.refused > CASES // 2 and outcome.accepted > CASES // 50, outcome.summary()
    assert outcome.baked_refusals >= 10, outcome.summary()


def test_the_toml_writer_round_trips_the_base_manifest(tmp_path):
    import tomllib

    _, document = fuzz_manifest.prepare(tmp_path / "src")
    assert tomllib.loads(fuzz_manifest.to_toml(document)) == document
