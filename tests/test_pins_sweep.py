"""Pins on the sweep's store: a case's key and its resume depend on the
code's version (other code may compute other figures). Each test fails for
a deliberate change the older tests let through (scripts/mutants.py): a
case key, or a resume, that ignores the version."""

from __future__ import annotations

import json

from crane_mj.analysis import sweep


def _plan(monkeypatch, version):
    monkeypatch.setattr(sweep, "project_version", lambda: version)
    return sweep.plan_sweep(None, ["sim.duration=0.2"], ["crane.payload_mass=8000,16000"], controllers=["lqr"])


def test_another_version_runs_every_case_again_and_both_stay_stored(tmp_path, monkeypatch):
    a = _plan(monkeypatch, "1.0+aaaa")
    b = _plan(monkeypatch, "1.0+bbbb")
    # The same scenarios, other keys: the two versions' cases live side by side.
    assert [c.scenario for c in a.cases] == [c.scenario for c in b.cases]
    assert not {c.key for c in a.cases} & {c.key for c in b.cases}
    out = tmp_path / "s"
    assert sweep.run_sweep(a, out, jobs=1, quiet=True)["ran"] == 2
    assert sweep.run_sweep(b, out, jobs=1, quiet=True)["ran"] == 2  # new code: run afresh
    assert len(list((out / sweep.CASES_DIR).glob("*.json"))) == 4
    assert sweep.run_sweep(a, out, jobs=1, quiet=True)["ran"] == 0  # back to the first: all kept
    assert sweep.run_sweep(_plan(monkeypatch, "1.0+aaaa"), out, jobs=1, quiet=True)["reused"] == 2


def test_a_stored_case_of_another_version_is_not_read_back(tmp_path, monkeypatch):
    """A stored file under the case's own name but written by other code
    (its version field says so) is run again, not trusted."""
    plan = _plan(monkeypatch, "1.0+aaaa")
    out = tmp_path / "s"
    assert sweep.run_sweep(plan, out, jobs=1, quiet=True)["ran"] == 2
    path = out / sweep.CASES_DIR / f"{plan.cases[0].key}.json"
    stored = json.loads(path.read_text())
    assert stored["version"] == "1.0+aaaa"
    assert sweep.load_stored(out / sweep.CASES_DIR, plan.cases[0], plan.version) == stored["outcome"]
    path.write_text(json.dumps({**stored, "version": "0.9+old"}))
    assert sweep.load_stored(out / sweep.CASES_DIR, plan.cases[0], plan.version) is None
    assert sweep.run_sweep(plan, out, jobs=1, quiet=True)["ran"] == 1  # that one only
