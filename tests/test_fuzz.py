"""The file fuzzer (tests/fuzzing.py), bounded: a fixed set of seeded cases over every file kind
and every command that reads it. ``./dev fuzz [N]`` runs the same fuzzer longer."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import fuzzing  # the engine beside this file

CASES = 1000  # about 40 s here; each case is one mutant and one command (`./dev fuzz N`: more)


def test_mutants_of_every_file_kind_give_an_answer_a_message_and_lose_nothing(
    tmp_path: Path,
) -> None:
    failures = fuzzing.fuzz(CASES, seed=0, base=tmp_path / "fuzz", stop_after=5)
    assert not failures, "\n\n".join(f.report() for f in failures)


def test_every_file_kind_has_seeds_and_mutants_differ_from_them(tmp_path: Path) -> None:
    seeds = fuzzing.seeds(tmp_path)
    assert all(seeds[kind] for kind in fuzzing.KINDS), {k: len(v) for k, v in seeds.items()}
    assert any(s.name == "recorded.json" for s in seeds["show"])  # written by the program
    cases = [fuzzing.make_case(0, i, seeds)[0] for i in range(60)]
    assert {c.kind for c in cases} == set(fuzzing.KINDS)
    assert sum(c.data != fuzzing.make_case(0, i, seeds)[1].data for i, c in enumerate(cases)) > 50
    again = [fuzzing.make_case(0, i, seeds)[0].data for i in range(60)]
    assert again == [c.data for c in cases]  # a case is its seed and index: it reproduces
