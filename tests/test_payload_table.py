"""docs/payload.md's headline, computed: on the hook-heavy crane the two-mode ZV*ZV shaper leaves the
payload's residual sway at least 10x below the single-mode ZV's (issue #27's goal); while hoisting the
two-mode shaper (its impulses in each mode's phase) still beats ZV; the committed table is the script's."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _table():
    spec = importlib.util.spec_from_file_location("payload_table", ROOT / "scripts" / "payload_table.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_two_mode_shaper_cuts_the_payloads_residual_sway_tenfold_below_zv():
    """Two MuJoCo runs of scripts/scenarios/hook_heavy.toml (26 s: the move ends near 21 s, the project's
    window opens when the bridge stops). Measured 46.4 mm (ZV) against 3.4 mm (ZV*ZV): 13.6x."""
    zv, two, ratio = _table().headline(duration=26.0)
    assert ratio >= 10.0
    assert two < 5.0  # what is left is the servo's last creep into place, not a swing (docs/payload.md)


def test_two_mode_shaper_while_hoisting_beats_zv():
    """The hook-heavy move while the hoist shortens the rope 10 -> 6 m from t = 2 s: each factor's
    impulses spaced in its own mode's phase over the planned rope (measured 74.6 mm ZV, 11.4 mm ZV*ZV)."""
    t = _table()
    sets = ["hoist.target_length=6", "hoist.start=2"]
    zv = t.measure(t.scenario(sets, "servo", "zv", 34.0))["payload_mm"]
    two = t.measure(t.scenario(sets, "servo", "zv-zv", 34.0))["payload_mm"]
    assert two * 4 < zv


#: The planner and MPC rows are left out of the table's check: their designs are minutes of IPOPT (the
#: double planner on the 16 t crane 88 CPU s an axis), and tests/test_planner_double.py runs the same
#: closed loops against their own bounds (double beats single by >= 10x).
PLANNERS = ("planned", "MPC")


@pytest.mark.slow
def test_the_committed_table_is_the_scripts():
    """The shapers' and LQRs' 16 runs: their numbers in docs/payload.md are what the script measures now."""
    t = _table()
    page = (ROOT / "docs" / "payload.md").read_text()
    committed = page.split(t.START, 1)[1].split(t.END, 1)[0].strip().splitlines()
    kept = [line for line in committed if not line.startswith(tuple(f"| {p}" for p in PLANNERS))]
    assert len(kept) < len(committed)  # the planner rows are there, only not remeasured
    assert "\n".join(kept) == t.table(skip=PLANNERS).strip(), \
        "docs/payload.md's table is stale: python scripts/payload_table.py"
