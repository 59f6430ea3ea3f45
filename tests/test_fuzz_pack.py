"""Semantic fuzzing of packs with valid checksums (scripts/fuzz_pack.py; issue 13).

Mutated ``scene`` records and arrays are written by the project's own
PackBuilder, so only the scene loader's schema stands between them and the
GPU: every case must give a scene or one ``<pack>: scene: <field>: <reason>``
line, never another exception. The script runs longer campaigns.
"""

from __future__ import annotations

from scripts import fuzz_pack

CASES = 3000
RENDERED = 24


def test_the_base_pack_is_valid_and_renders(tmp_path, gl_context):
    base = fuzz_pack.base_sections()
    path = tmp_path / "base.pack"
    path.write_bytes(fuzz_pack.build(base, base["scene"].record))
    assert fuzz_pack.check_pack(path) == "accepted"
    assert fuzz_pack.check_pack(path, gl_context) == "rendered"


def test_thousands_of_mutated_packs_give_a_scene_or_one_pack_error_line(tmp_path):
    outcome = fuzz_pack.run(CASES, seed=13, folder=tmp_path)
    assert not outcome.failures, outcome.failures[:5]
    assert outcome.refused > CASES // 2 and outcome.accepted > CASES // 20, outcome.summary()


def test_a_slice_of_accepted_mutations_renders_at_16x16_without_nan(tmp_path, gl_context):
    outcome = fuzz_pack.run(400, seed=29, folder=tmp_path, render_count=RENDERED, ctx=gl_context)
    assert not outcome.failures, outcome.failures[:5]
    assert outcome.rendered == RENDERED, outcome.summary()
