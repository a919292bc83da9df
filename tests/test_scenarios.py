"""Scenarios, disturbances and metrics; the `crane-mj run` command."""

import csv
import json

import numpy as np
import pytest

from crane_mj import scenario as scn
from crane_mj.analysis import metrics as mt
from crane_mj.analysis.simulate import simulate
from crane_mj.cli import main
from crane_mj.errors import UsageError
from crane_mj.sim.disturbance import white_noise


# ---- metrics on hand-made signals ------------------------------------------------

def test_metrics_of_a_known_signal():
    t = np.arange(0, 10.001, 0.001)
    # A ramp to 1.1 m at t = 5.5 s, then a jump back to 1.0 at t = 7 s.
    x = np.minimum(t / 5.0, 1.1)
    x[t >= 7.0] = 1.0
    r = np.ones_like(t)
    assert mt.rise_time(t, x, r) == pytest.approx(5.0)
    assert mt.settling_time(t, x, r) == pytest.approx(7.0)  # leaves the 2 % band for good at 7 s
    assert mt.overshoot(x, r) == pytest.approx(0.1)
    assert mt.undershoot(x, r) == 0.0
    assert mt.peak(x) == pytest.approx(1.1)
    # Reaches 1 at t = 5 s, swings back to 0.93 at t = 8 s, ends at 1.
    y = np.interp(t, [0, 5, 6, 8, 10], [0, 1, 1.05, 0.93, 1])
    assert mt.overshoot(y, r) == pytest.approx(0.05)
    assert mt.undershoot(y, r) == pytest.approx(0.07)
    assert mt.mse(np.zeros(4), np.array([1.0, 1.0, 3.0, 1.0])) == pytest.approx(3.0)


def test_rise_and_settling_none_when_never_reached():
    t = np.linspace(0, 1, 101)
    x = 0.5 * t
    assert mt.rise_time(t, x, np.ones_like(t)) is None
    assert mt.settling_time(t, x, np.ones_like(t)) is None
    assert mt.overshoot(x, np.ones_like(t)) == 0.0
    assert mt.undershoot(x, np.ones_like(t)) == 0.0  # never reached: a long rise, not an undershoot


def test_negative_step_metrics():
    t = np.linspace(0, 2, 2001)
    x = -1.2 * np.minimum(t, 1.0)
    r = -np.ones_like(t)
    assert mt.rise_time(t, x, r) == pytest.approx(1 / 1.2, abs=1e-3)
    assert mt.overshoot(x, r) == pytest.approx(0.2)
    assert mt.undershoot(x, r) == 0.0


def test_effort_metrics():
    t = np.linspace(0, 2, 3)
    u = np.array([0.0, 10.0, -10.0])
    v = np.array([1.0, 1.0, 1.0])
    assert mt.total_variation_rate(t, u) == pytest.approx(30.0 / 2.0)
    assert mt.drive_energy(t, u, v) == pytest.approx(0.5 * (0 + 10) + 0.5 * (10 + 10))
    m = mt.axis_metrics(t, np.zeros(3), 0.0, np.radians([0, -3, 1]), u, v)
    assert m["u_peak"] == 10.0 and m["max_sway_deg"] == pytest.approx(3.0)
    assert m["u_rms"] == pytest.approx(np.sqrt(200 / 3))


# ---- disturbances --------------------------------------------------------------

def test_white_noise_is_seeded_and_has_its_std():
    a = white_noise(200_000, 1e-3, std=5e3, bandwidth=5.0, seed=7)
    b = white_noise(200_000, 1e-3, std=5e3, bandwidth=5.0, seed=7)
    c = white_noise(200_000, 1e-3, std=5e3, bandwidth=5.0, seed=8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    # 200 s at 5 Hz bandwidth is ~2000 independent samples: std within 5 %.
    assert np.std(a) == pytest.approx(5e3, rel=0.05)
    spectrum = np.abs(np.fft.rfft(a)) ** 2
    f = np.fft.rfftfreq(len(a), 1e-3)
    assert spectrum[f > 50].mean() < 1e-4 * spectrum[f < 2].mean()  # band-limited


@pytest.mark.parametrize("model", ["filtered", "bandlimited"])
def test_seeded_white_noise_runs_are_bit_identical(model):
    # 6 s: the band-limited noise (Ts = 5 s) steps once within it.
    sc = scn.resolve((scn.thesis_preset("lqr", "x", "white", white_model=model), "preset"), ({"sim": {"duration": 6.0}}, "test"))
    a, b = simulate(sc).trajectory, simulate(sc).trajectory
    assert a.names == b.names and all(np.array_equal(a[n], b[n], equal_nan=True) for n in a.names)
    assert np.std(a["u_x"] - a["u_cmd_x"]) > 1e3


def test_payload_mass_mismatch_and_payload_force_change_the_run():
    base = scn.resolve(({"sim": {"duration": 10.0}}, "t"))
    heavy = scn.resolve(({"sim": {"duration": 10.0}, "crane": {"payload_mass": 30_000.0}, "controller": {"design_payload_mass": 16_000.0}}, "t"))
    r0, r1 = simulate(base), simulate(heavy)
    assert r0.metrics["x"]["mse"] != r1.metrics["x"]["mse"]
    wind = scn.resolve(({"sim": {"duration": 10.0}, "disturbance": {"payload_force_y": 5000.0}}, "t"))
    rw = simulate(wind)
    # A steady side force on the payload makes it hang off vertical on y.
    assert rw.metrics["y"]["max_sway_deg"] > 0.5


# ---- scenario parsing -------------------------------------------------------------

def test_defaults_are_the_thesis_x_lqr_run():
    sc = scn.resolve()
    assert sc == scn.Scenario()
    assert sc.controller.name == "lqr" and (sc.reference.x, sc.reference.y) == (1.0, 0.0)
    assert sc.reference.profile == "step" and sc.reference.waypoints == ()
    # Everything beyond the thesis is off.
    assert all(v is None for v in (sc.drive_x.force_limit, sc.drive_y.speed_limit, sc.hoist.target_length))
    assert sc.wind.speed == 0 and sc.shaping.shaper == "none" and sc.controller.schedule == "off"
    assert sc.sim.duration == 30.0 and sc.sim.timestep == 0.001
    assert sc.disturbance.kind == "none"
    # The thesis's crane (Table 3.1).
    assert (sc.crane.bridge_mass, sc.crane.trolley_mass, sc.crane.payload_mass, sc.crane.rope_length) == (2e5, 4e4, 1.6e4, 10.0)


def test_file_then_overrides(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[controller]\nname = "lqr-smc"\neta0 = 2\n[reference]\ny = 3\n')
    sc = scn.resolve((scn.load_toml(f), str(f)), ({"controller": {"eta0": 0.5}}, "--set"))
    assert sc.controller.name == "lqr-smc" and sc.controller.eta0 == 0.5 and sc.reference.y == 3.0


def test_angles_are_radians_inside_and_degrees_at_the_edge():
    sc = scn.resolve(({"initial": {"sway_x_deg": 30.0}, "wind": {"direction_deg": 90.0, "speed": 1.0},
                       "disturbance": {"phase_deg": 180.0}}, "t"))
    assert sc.initial.sway_x == pytest.approx(np.pi / 6, rel=1e-15)
    assert sc.wind.direction == pytest.approx(np.pi / 2, rel=1e-15)
    assert sc.disturbance.phase == pytest.approx(np.pi, rel=1e-15)
    edge = sc.to_mapping()
    assert edge["initial"]["sway_x_deg"] == pytest.approx(30.0, rel=1e-15) and "sway_x" not in edge["initial"]
    # The round trip through the edge gives the same scenario.
    assert scn.Scenario.from_mapping(edge) == sc
    # JSON carries the inside (radian) values under the field names.
    assert sc.to_json()["initial"]["sway_x"] == sc.initial.sway_x
    with pytest.raises(UsageError, match="angles are given in degrees: sway_x_deg"):
        scn.resolve(({"initial": {"sway_x": 0.1}}, "t"))


def test_sections_validate_when_built_in_python():
    with pytest.raises(UsageError, match="crane.payload_mass must be positive"):
        scn.CraneParams(payload_mass=-1.0)
    with pytest.raises(UsageError, match="controller.phi is not an option"):
        scn.Controller(name="lqr", phi=0.1)
    assert scn.Sim(duration=5).steps == 5000


def test_controller_options_agree_with_the_designs():
    # The schema lists each controller's options; the design functions are the truth.
    from crane_mj import controllers as ctl

    for name, options in scn.CONTROLLER_OPTIONS.items():
        if name != "none":
            assert set(options) == set(ctl.design_options(name)) - {"loops"}, name
    assert set(scn.CONTROLLERS) == {"none", *ctl.DESIGNS}


def test_the_documented_key_table_is_the_schema():
    from pathlib import Path

    from crane_mj.scenario.docs import key_table

    page = (Path(__file__).resolve().parent.parent / "docs" / "scenarios.md").read_text()
    assert key_table() in page, "docs/scenarios.md's key table is out of date: python scripts/scenario_docs.py"


SCENARIOS = sorted((__import__("pathlib").Path(__file__).resolve().parent.parent / "scripts" / "scenarios").glob("*.toml"))


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.name for p in SCENARIOS])
def test_every_shipped_scenario_runs_bit_identically_twice(path):
    # A few seconds of each is enough to meet every part it switches on.
    sc = scn.load_scenario(path, ["sim.duration=3"])
    a, b = simulate(sc), simulate(sc)
    assert a.trajectory.names == b.trajectory.names
    for name in a.trajectory.names:
        assert np.array_equal(a.trajectory[name], b.trajectory[name], equal_nan=True), name
    assert a.metrics == b.metrics


@pytest.mark.parametrize(
    "layer, needle",
    [
        ({"plant": {"x": 1}}, "unknown section 'plant'"),
        ({"crane": {"mass": 1}}, "crane.mass"),
        ({"crane": {"payload_mass": -1}}, "crane.payload_mass must be positive"),
        ({"crane": {"rope_length": "long"}}, "crane.rope_length must be a number"),
        ({"crane": {"rope_length": True}}, "crane.rope_length must be a number"),
        ({"sim": {"duration": 0}}, "sim.duration must be positive"),
        ({"sim": {"timestep": 0.001, "control_period": 0.0015}}, "whole number of sim.timestep"),
        ({"sim": {"control_period": 1e308}}, "at most sim.duration"),
        ({"crane": {"payload_mass": 10**400}}, "too large"),
        ({"crane": {"payload_mass": 1e-9}}, "at least 1e-3 kg"),
        ({"disturbance": {"phase": 10}}, "phase_deg"),
        ({"initial": {"sway_x_deg": 95}}, "between -90 and 90"),
        ({"controller": {"name": "pid"}}, "controller.name must be one of"),
        ({"controller": {"design_axis": "y"}}, "controller.design_axis"),
        ({"controller": {"name": "lqr", "phi": 0.1}}, "not an option of controller 'lqr'"),
        ({"controller": {"name": "lqr", "Q": [1, 2, 3]}}, "list of 4 numbers"),
        ({"disturbance": {"kind": "gust"}}, "disturbance.kind"),
        ({"disturbance": {"axes": ["z"]}}, "disturbance.axes"),
        ({"disturbance": {"seed": 1.5}}, "whole number"),
        ({"disturbance": {"kind": "white", "bandwidth": 600}}, "Nyquist"),
        ({"reference": 3}, "must be a table"),
    ],
)
def test_rejections_name_the_key(layer, needle):
    with pytest.raises(UsageError, match=needle.replace("(", r"\(")):
        scn.resolve((layer, "test"))


# ---- the command ---------------------------------------------------------------

@pytest.mark.parametrize(
    "argv, needle",
    [
        (["run", "--set", "crane.payload_mass=0"], "crane.payload_mass"),
        (["run", "--set", "nodot=3"], "SECTION.KEY=VALUE"),
        (["run", "--preset", "lqr/z/none"], "preset axis"),
        (["run", "missing.toml"], "does not exist"),
        (["run", "--set", "controller.name=lqr", "--set", "controller.eta1=3"], "controller.eta1"),
    ],
)
def test_run_rejects_bad_input_with_one_line_and_writes_nothing(argv, needle, tmp_path, capsys):
    out_json, out_csv = tmp_path / "m.json", tmp_path / "t.csv"
    assert main(argv + ["--json", str(out_json), "--csv", str(out_csv)]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_bad_toml_file(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("[sim\nduration = 3")
    assert main(["run", str(f), "--quiet"]) == 2
    assert "not valid TOML" in capsys.readouterr().err


@pytest.mark.parametrize("controller", ["none", "lqr", "lqr-pid", "lqr-smc", "smc-boundary", "smc-twisting"])
def test_run_end_to_end_per_controller(controller, tmp_path, capsys):
    out_json, out_csv = tmp_path / "m.json", tmp_path / "t.csv"
    argv = ["run", "--set", f"controller.name={controller}", "--set", "sim.duration=3", "--set", "initial.sway_x_deg=2",
            "--json", str(out_json), "--csv", str(out_csv)]
    assert main(argv) == 0
    assert "rise_time" in capsys.readouterr().out
    doc = json.loads(out_json.read_text())
    assert doc["scenario"]["controller"]["name"] == controller
    assert set(doc["metrics"]) == {"x", "y", "payload"} and set(doc["metrics"]["x"]) == set(mt.METRIC_NAMES)
    with out_csv.open() as f:
        rows = list(csv.reader(f))
    header = rows[0]
    for name in ("t [s]", "x [m]", "theta_x [rad]", "ref_x [m]", "u_cmd_x [N]", "u_x [N]", "rope_length [m]", "payload_x [m]"):
        assert name in header
    col = {h.split(" ")[0]: i for i, h in enumerate(header)}
    assert len(rows) == 1 + 3001
    assert float(rows[1][col["theta_x"]]) == pytest.approx(np.radians(2.0), rel=1e-9)
    if controller == "none":
        assert all(float(r[col["u_x"]]) == 0.0 for r in rows[1:])
    else:
        assert float(rows[1][col["u_x"]]) != 0.0


def test_diverging_run_exits_3(tmp_path, capsys):
    # A near-cheap LQR (R = 1e-30) has gains of ~1e15: run at a 50 ms step,
    # its zero-order hold makes the loop unstable and the state explodes.
    argv = ["run", "--set", "controller.name=lqr", "--set", "controller.R=1e-30", "--set", "sim.timestep=0.05",
            "--set", "sim.duration=30", "--json", str(tmp_path / "m.json")]
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 3 and len(err.strip().splitlines()) == 1
    # It blows up at the first step (the gain saturates MuJoCo's control check
    # at once), not at the end of a block of steps.
    assert "at t = 0.000 s" in err and "mjWARN_BADCTRL" in err
    assert not (tmp_path / "m.json").exists()


# ---- shipped scenarios, by name ----------------------------------------------------------------

def test_a_shipped_scenario_loads_by_name_and_a_path_still_works(tmp_path, monkeypatch, capsys):
    from crane_mj.cli import main
    from crane_mj.scenario import load_scenario
    from crane_mj.scenario.shipped import describe, shipped_scenarios

    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "scripts" / "scenarios"
    found = shipped_scenarios()
    assert list(found) == sorted(p.stem for p in root.glob("*.toml"))
    for name in found:
        by_path = load_scenario(root / f"{name}.toml")
        assert load_scenario(name) == by_path == load_scenario(f"{name}.toml")
        assert describe(found[name]) and "\n" not in describe(found[name])
    assert load_scenario("realistic").reference.x == 20.0
    # A file of that name in the working folder is that file, not the shipped one.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "realistic").write_text("[reference]\nx = 3.0\n")
    assert load_scenario("realistic").reference.x == 3.0
    with pytest.raises(UsageError) as info:
        load_scenario("realistc")
    message = str(info.value)
    assert "realistc does not exist" in message and ", ".join(found) in message and "\n" not in message
    # A path with a folder is never a shipped name.
    with pytest.raises(UsageError, match="does not exist"):
        load_scenario("somewhere/realistic")
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in out] == list(found)
    assert main(["run", "thesis_lqr_x", "--quiet", "--set", "sim.duration=0.5"]) == 0
