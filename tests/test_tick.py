"""The loop's parts (crane_mj.sim.tick): a run stepped one control period at
a time through the tick, as the Gymnasium env steps it, is the closed loop's
run; the warning capture puts back what it found; no function in the
packages is longer than a reader can hold."""

import ast
from pathlib import Path

import mujoco
import numpy as np
import pytest

from crane_mj import scenario as scn
from crane_mj.controllers.base import PerAxis
from crane_mj.plant import CraneState, build_model, plant_from_scenario
from crane_mj.sim.hooks import build_hook
from crane_mj.sim.inputs import inputs_from_scenario
from crane_mj.sim.loop import run_closed_loop
from crane_mj.sim.run import controllers_for
from crane_mj.sim.sensing import build_observer
from crane_mj.sim.tick import capture_warnings, make_tick, prepare, start

ROOT = Path(__file__).resolve().parents[1]
#: The longest function the project's standard allows, lines (issue #24).
MAX_LINES = 80

# The envelope of what the tick chooses between: per-axis laws on the exact
# state or an observer, a step hook or none, a control period of one step or
# several, a whole-crane controller.
CASES = {
    "thesis": {},
    "hook and period": {"drive_x": {"force_limit": 5e4, "lag": "first"}, "hoist": {"target_length": 8.0},
                        "sim": {"control_period": 0.005}},
    "kalman": {"sensing": {"estimator": "kalman"}, "drive_x": {"speed_limit": 1.0}},
    "odd period, measured": {"sensing": {"estimator": "measured"}, "sim": {"control_period": 0.003}},
}


def _parts(sc):
    plant = plant_from_scenario(sc)
    model = build_model(plant)
    data = mujoco.MjData(model)
    inputs = inputs_from_scenario(sc, plant)
    hook = build_hook(sc, plant, inputs, model, data)
    observer = build_observer(sc, model, data, CraneState(model, data), has_hoist=plant.hoist is not None)
    return plant, model, data, inputs, hook, observer


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("whole", [False, True])
def test_a_run_stepped_tick_by_tick_with_given_commands_is_the_closed_loops(case, whole):
    sc = scn.resolve(({**CASES[case], "reference": {"x": 2.0, "y": 1.0}, "sim": {"duration": 1.5,
                      **CASES[case].get("sim", {})}}, "t"))
    plant, model, data, inputs, hook, observer = _parts(sc)
    laws = controllers_for(sc)
    ref = run_closed_loop(model, plant, PerAxis(laws) if whole else laws, inputs, hook=hook, data=data,
                          observer=observer)
    # The same run stepped as an env steps it: its own parts, the commands
    # computed outside from what tick.sense gives, held over each tick.
    plant, model, data, inputs, hook, observer = _parts(sc)
    policy = PerAxis(controllers_for(sc))
    prep = prepare(model, plant, None, inputs, hook=hook, data=data, observer=observer)
    states = []
    with prep.model_settings(), capture_warnings(data) as caught:
        start(prep)
        policy.reset()
        tick = make_tick(prep)
        k, dt, rx, ry = 0, model.opt.timestep, inputs.reference.get("x"), inputs.reference.get("y")
        while k < inputs.steps:
            sx, sy, l = tick.sense(k)
            ux, uy = policy(k * dt, sx, sy, l, float(rx[k]), float(ry[k]))
            k = tick(k, ux, uy)
            assert tick.diverged() == ""
            states.append((k, data.qpos.copy()))
    assert not caught
    step = np.array([k for k, _ in states])
    assert step[-1] == inputs.steps and np.all(np.diff(step) <= inputs.control_ratio)
    recorded = np.column_stack([ref[c] for c in ("x", "theta_x", "y", "theta_y")])
    crane = CraneState(model, data)
    cols = [crane.axis_indices(a)[i] for a in ("x", "y") for i in (0, 2)]
    stepped = np.array([q[cols] for _, q in states])
    # The same arithmetic in the same order: equal, not close.
    np.testing.assert_array_equal(stepped, recorded[step])


def test_a_tick_says_why_a_run_cannot_go_on():
    sc = scn.resolve(({"controller": {"name": "none"}, "sim": {"duration": 5.0, "max_sway_deg": 89.0}}, "t"))
    plant, model, data, inputs, hook, observer = _parts(sc)
    prep = prepare(model, plant, None, inputs, data=data)
    with prep.model_settings(), capture_warnings(data):
        start(prep)
        tick = make_tick(prep)
        k = 0
        while k < inputs.steps and not tick.diverged():
            k = tick(k, 2e6, 0.0)  # 2 MN: the bridge is thrown off its runway
    assert "the bridge left its rails" in tick.diverged() and k < inputs.steps


def test_warning_capture_nests_and_puts_back_what_it_found():
    model = build_model()
    data = mujoco.MjData(model)
    outer = []
    mujoco.set_mju_user_warning(outer.append)
    try:
        with capture_warnings(data) as caught:
            data.qacc_warmstart[:] = np.nan  # MuJoCo warns of a bad qacc and resets
            data.qpos[0] = np.nan
            mujoco.mj_step(model, data)
        assert caught and all(isinstance(m, str) and t == 0.0 for m, t in caught)  # the step's time
        assert mujoco.get_mju_user_warning().__self__ is outer and outer == []
    finally:
        mujoco.set_mju_user_warning(None)
    assert mujoco.get_mju_user_warning() is None


def _long_functions(package: str):
    out = []
    for path in sorted((ROOT / package).rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                first = node.body[0]
                if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                    # The docstring is not code to hold: a numpydoc page with units (the
                    # other standard of #24) must not force a function apart.
                    lines -= first.end_lineno - first.lineno + 1
                if lines > MAX_LINES:
                    out.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({lines} lines)")
    return out


#: Functions over the limit in other engineers' areas when the check came
#: (issue #24): each must still be long (split it, then strike it here).
ELSEWHERE = ("crane_mj/analysis/reproduce_report.py render_report",)


def test_no_function_is_longer_than_80_lines():
    # The standard of the project (issue #24): a function a reader can hold.
    found = _long_functions("crane_mj") + _long_functions("controllers")
    named = {f"{f.split(':')[0]} {f.split()[1]}" for f in found}
    long = [f for f in found if f"{f.split(':')[0]} {f.split()[1]}" not in ELSEWHERE]
    assert long == [], "functions over 80 lines:\n" + "\n".join(long)
    assert named == set(ELSEWHERE), "split since: strike from ELSEWHERE"


def test_the_length_check_sees_a_long_function(tmp_path, monkeypatch):
    # The check itself: it would catch a function of 81 lines.
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    body = "\n".join(f"    x{i} = {i}" for i in range(80))
    (pkg / "m.py").write_text(f"def short():\n    pass\n\n\ndef long():\n{body}\n", encoding="utf-8")
    doc = "\n".join(["    \"\"\"A long page.", *(f"    line {i}" for i in range(100)), "    \"\"\""])
    (pkg / "d.py").write_text(f"def documented():\n{doc}\n{body}\n\n\ndef paged():\n{doc}\n    pass\n", encoding="utf-8")
    monkeypatch.setattr(__import__(__name__), "ROOT", tmp_path)
    # A long docstring does not count; the code under it does.
    assert _long_functions("pkg") == ["pkg/d.py:1 documented (81 lines)", "pkg/m.py:5 long (81 lines)"]


def _model_values(model) -> dict:
    """Every array and number of ``model`` and ``model.opt``, copied."""
    out = {}
    for obj, prefix in ((model, ""), (model.opt, "opt.")):
        for name in dir(obj):
            if name.startswith("_"):
                continue
            try:
                value = getattr(obj, name)
            except Exception:  # noqa: BLE001 - a property MuJoCo does not give for this model
                continue
            if isinstance(value, np.ndarray):
                out[prefix + name] = value.copy()
            elif isinstance(value, (int, float)):
                out[prefix + name] = value
    return out


def test_the_callers_model_is_left_as_given_after_the_closed_loop():
    # Issue #24: run_closed_loop switched opt.wind and opt.enableflags in the
    # caller's model. The run here uses what a run may switch on (the gust
    # through MuJoCo's fluid model, the speed governor's step hook, the
    # hoist, the Kalman filter) on a model whose caller set wind and flags of
    # its own; every array and number of the model and its options after it
    # is as the caller gave it.
    path = ROOT / "scripts" / "scenarios" / "realistic.toml"
    sc = scn.load_scenario(path, ["sim.duration=1.5", "wind.gust_start=0.5", "sensing.estimator=kalman"])
    plant, model, data, inputs, hook, observer = _parts(sc)
    model.opt.wind[:] = [1.0, -2.0, 0.5]
    model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)
    given = _model_values(model)
    assert inputs.wind is not None and hook is not None and observer is not None  # the features are on
    tr = run_closed_loop(model, plant, controllers_for(sc), inputs, hook=hook, data=data, observer=observer)
    assert np.ptp(tr["theta_y"]) > 0  # it ran
    after = _model_values(model)
    changed = [k for k in given if not np.array_equal(given[k], after[k], equal_nan=True)]
    assert changed == [] and after.keys() == given.keys(), changed
    assert model.opt.wind.tolist() == [1.0, -2.0, 0.5]
