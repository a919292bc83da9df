"""scripts/mutants.py's list stays applicable: a refactor that moves a
mutant's old text makes it stale, and a stale mutant tests nothing (the MPC's
force-bound mutant was stale for a whole stop after the MPCs' soft-bound rows
were shared)."""

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _mutants():
    spec = importlib.util.spec_from_file_location("mutants_script", ROOT / "scripts" / "mutants.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module.MUTANTS


def test_every_mutant_applies_to_the_tree_and_changes_it():
    mutants = _mutants()
    assert len(mutants) >= 50  # the list the README's kill ratio is over
    for m in mutants:
        text = (ROOT / m.file).read_text()
        mutated = m.apply(text)
        assert mutated is not None, f"{m.name}: an old text is not exactly once in {m.file}"
        assert mutated != text, m.name
        for test in m.tests:
            assert (ROOT / test.split("::")[0]).exists(), f"{m.name}: no test file {test}"


def test_names_are_unique():
    names = [m.name for m in _mutants()]
    assert len(names) == len(set(names))
