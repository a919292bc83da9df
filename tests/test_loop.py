"""The one closed loop: what it records, when it stops, and the bugs of the
two-loop design it replaced (each a regression test)."""

import os

import mujoco
import numpy as np
import pytest

from crane_mj import scenario as scn
from crane_mj.analysis.simulate import simulate
from crane_mj.cli import main
from crane_mj.errors import DivergenceError
from crane_mj.plant import Plant, build_model, plant_from_scenario
from crane_mj.sim import run_scenario
from crane_mj.sim.inputs import inputs_from_scenario
from crane_mj.sim.loop import CHECK_EVERY, run_closed_loop


def _run(layer):
    return run_scenario(scn.resolve((layer, "test")))


def test_recorded_force_is_the_force_mujoco_applied():
    # Bug: the drive clamped in Python, MuJoCo clamped command + disturbance
    # again, and the record said 50 kN where 30 kN acted.
    tr = _run({"drive_x": {"force_limit": 30000.0}, "disturbance": {"kind": "step", "amplitude": 20000.0, "axes": ["x"]},
               "reference": {"x": 2.0}, "sim": {"duration": 5.0}})
    assert (tr["u_cmd_x"] + tr["w_x"]).max() > 50000.0  # what was asked for
    assert tr["u_x"].max() == 30000.0  # what the limited motor gave
    # The horizontal momentum balance says which force acted: d/dt (M_x x_dot
    # + m_p x_p_dot) = F exactly, and RK4 keeps linear invariants, so the
    # momentum gained is the sum of the recorded forces times dt to rounding.
    p = tr.plant.crane
    xp_dot = tr["x_dot"] + p.rope_length * np.cos(tr["theta_x"]) * tr["theta_x_dot"]
    momentum = p.driven_mass_x * tr["x_dot"] + p.payload_mass * xp_dot
    impulse = np.sum(tr["u_x"][:-1]) * tr.plant.timestep
    assert momentum[-1] - momentum[0] == pytest.approx(impulse, rel=1e-9)


def test_gain_schedule_without_hoisting_uses_the_rope_length():
    # Bug: schedule = "rope" without hoist, drive or wind went to a fast loop
    # that never told the controller the rope length (it used the 3 m design).
    # 10 m is a grid point, so the schedule is exactly the 10 m design.
    plain = simulate(scn.resolve())
    scheduled = simulate(scn.resolve(({"controller": {"schedule": "rope"}}, "t")))
    assert scheduled.metrics["x"]["rise_time"] == plain.metrics["x"]["rise_time"] == pytest.approx(7.511, abs=1e-9)
    assert scheduled.metrics["x"]["mse"] == plain.metrics["x"]["mse"]


def test_divergence_is_dated_at_its_step_and_mujoco_stays_quiet(tmp_path, capfd, monkeypatch):
    # Bug: the time was the end of a 250-step check block (12.5 s), MuJoCo's
    # own warning went to stderr as a second line, and MUJOCO_LOG.TXT appeared.
    monkeypatch.chdir(tmp_path)
    rc = main(["run", "--set", "controller.R=1e-30", "--set", "sim.timestep=0.05"])
    err = capfd.readouterr().err  # capfd: MuJoCo writes from C
    assert rc == 3
    assert err.strip().splitlines() == [err.strip()] and "at t = 0.000 s" in err
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_divergence_time_is_the_first_bad_sample():
    # A control period of 2 s cannot hold the pendulum: the sway grows past
    # the 60 deg bound. The run stops at the first sample beyond it: one
    # sample shorter does not diverge, and the bound is where it says.
    layer = {"sim": {"control_period": 2.0}}
    with pytest.raises(DivergenceError, match="theta_x reached") as exc:
        _run(layer)
    t = exc.value.time
    assert 2.0 < t < 30.0
    before = _run({"sim": {"control_period": 2.0, "duration": t - 0.001}})
    assert np.degrees(np.abs(before["theta_x"])).max() <= 60.0
    assert np.degrees(abs(before["theta_x"][-1])) > 59.0  # it was about to cross
    looser = _run({"sim": {"control_period": 2.0, "duration": t, "max_sway_deg": 89.0}})
    assert np.degrees(abs(looser["theta_x"][-1])) > 60.0


def test_divergence_error_survives_a_process_boundary():
    import pickle

    err = pickle.loads(pickle.dumps(DivergenceError("at t = 1.000 s: x", 1.0)))
    assert str(err) == "at t = 1.000 s: x" and err.time == 1.0


def test_output_parent_that_is_a_file_is_one_line_and_exit_2(tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    for flag in ("--json", "--csv", "--rrd"):
        suffix = ".rrd" if flag == "--rrd" else ".out"
        assert main(["run", "--quiet", flag, str(blocker / f"sub/x{suffix}")]) == 2
        err = capsys.readouterr().err
        assert "is a file, not a directory" in err and len(err.strip().splitlines()) == 1
    assert main(["run", "--quiet", "--json", str(tmp_path / "same"), "--csv", str(tmp_path / "same")]) == 2
    assert "given twice" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_importing_crane_mj_leaves_mujoco_gl_alone():
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    code = "import os, crane_mj, crane_mj.cli, crane_mj.analysis.simulate; print(os.environ.get('MUJOCO_GL'))"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    assert out.strip() == "None"


PLANT_VARIANTS = {
    "ideal": {},
    "limit": {"drive_x": {"force_limit": 5e4}, "drive_y": {"accel_limit": 0.5}},
    "lag": {"drive_x": {"lag": "first", "time_constant": 0.05}},
    "delay": {"drive_y": {"delay": 0.02}},
    "friction": {"friction": {"viscous_x": 2e3, "coulomb_y": 800.0}},
    "hoist": {"hoist": {"target_length": 6.0, "force_limit": 3e5}},
    "wind": {"wind": {"speed": 8.0, "direction_deg": 30.0}},
    "everything": {"drive_x": {"force_limit": 8e4, "lag": "first", "delay": 0.01},
                   "drive_y": {"accel_limit": 0.5, "lag": "first"}, "friction": {"coulomb_x": 3e3, "viscous_y": 500.0},
                   "hoist": {"target_length": 5.0}, "wind": {"gust_speed": 10.0}},
}


@pytest.mark.parametrize("variant", PLANT_VARIANTS)
def test_every_plant_variant_compiles_and_steps_without_a_warning(variant):
    sc = scn.resolve((PLANT_VARIANTS[variant], "t"))
    plant = plant_from_scenario(sc)
    model = build_model(plant)
    data = mujoco.MjData(model)
    data.qpos[model.joint("sway_x").qposadr[0]] = 0.05
    data.ctrl[[model.actuator("drive_x").id, model.actuator("drive_y").id]] = 1e4  # the hoist servo holds 0
    mujoco.mj_step(model, data, nstep=2000)
    assert data.warning.number.sum() == 0 and np.isfinite(data.qpos).all()
    # What the scenario switched on reached the compiled model.
    assert (variant == "ideal") == plant.is_ideal == (plant.variant() == "ideal")
    names = [model.sensor(i).name for i in range(model.nsensor)]
    assert ("hoist" in names) == (plant.hoist is not None) == ("hoist" in plant.variant())
    assert (model.opt.density > 0) == (plant.wind is not None)
    for axis in ("x", "y"):
        act = model.actuator(f"drive_{axis}")
        assert bool(act.ctrllimited[0]) == (plant.motor(axis).force_limit is not None)
        assert (act.dyntype[0] != 0) == (plant.motor(axis).lag_time_constant is not None)


def test_delay_is_whole_steps_of_the_command():
    tr = _run({"controller": {"name": "none"}, "drive_x": {"delay": 0.02},
               "disturbance": {"kind": "sine", "amplitude": 1e4, "frequency": 0.5, "axes": ["x"]}, "sim": {"duration": 1.0}})
    asked = tr["u_cmd_x"] + tr["w_x"]
    np.testing.assert_array_equal(tr["u_x"][20:], asked[:-20])
    assert not tr["u_x"][:20].any()


def test_controllers_are_told_the_rope_length_while_hoisting():
    seen = []

    class Probe:
        has_sliding_variable = False
        sigma = None

        def reset(self):
            pass

        def __call__(self, t, s, r, l):
            seen.append(l)
            return 0.0

    from crane_mj.sim.hooks import build_hook
    from crane_mj.sim.inputs import inputs_from_scenario
    from crane_mj.sim.loop import run_closed_loop

    sc = scn.resolve(({"hoist": {"target_length": 8.0}, "sim": {"duration": 8.0}}, "t"))
    plant = plant_from_scenario(sc)
    model = build_model(plant)
    data = mujoco.MjData(model)
    inputs = inputs_from_scenario(sc, plant)
    tr = run_closed_loop(model, plant, {"x": Probe()}, inputs, hook=build_hook(sc, plant, inputs, model, data), data=data)
    np.testing.assert_array_equal(np.array(seen), tr["rope_length"])
    assert tr["rope_length"][0] == 10.0 and tr["rope_length"][-1] == pytest.approx(8.0, abs=2e-3)


def test_progress_is_reported_per_block_and_ends_at_the_last_sample():
    import io

    from crane_mj.progress import Progress

    calls = []
    tr = run_scenario(scn.resolve(({"sim": {"duration": 1.0}}, "t")), progress=lambda done, total: calls.append((done, total)))
    assert calls[-1] == (len(tr), len(tr)) and [d for d, _ in calls] == sorted(d for d, _ in calls)
    assert len(calls) == -(-len(tr) // CHECK_EVERY)  # one per block of steps
    out = io.StringIO()
    p = Progress("run", interval=0.0, quiet_below=0.0, stream=out)
    p(500, 1001)
    p(1001, 1001)
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("run: 500/1001 steps (50 %)") and "ETA" in lines[0]
    assert lines[1].startswith("run: 1001/1001 steps (100 %)") and "done in" in lines[1]
    quiet = io.StringIO()
    Progress("run", stream=quiet)(1001, 1001)  # short work prints nothing
    assert quiet.getvalue() == ""


def test_record_every_keeps_every_nth_sample_of_the_same_run_and_the_last():
    layer = {"sim": {"duration": 2.0005}, "reference": {"y": 1.0}, "controller": {"name": "lqr-smc"},
             "disturbance": {"kind": "sine", "amplitude": 1e4, "frequency": 0.5}}
    full = _run(layer)
    thin = _run({**layer, "sim": {"duration": 2.0005, "record_every": 7}})
    kept = np.append(np.arange(0, len(full), 7), len(full) - 1)
    assert np.array_equal(thin.t, full.t[kept]) and thin.t[-1] == full.t[-1]
    for name in full.names:
        assert np.array_equal(thin[name], full[name][kept], equal_nan=True), name


def test_a_divergence_mujoco_alone_sees_is_dated_at_its_step():
    # A 1e16 N step from 3.1237 s: MuJoCo's control check trips at the first
    # step that holds it, mid-block, with no bad value in the record before.
    layer = {"disturbance": {"kind": "step", "amplitude": 1e16, "start": 3.1237, "axes": ["x"]}, "sim": {"duration": 6.0}}
    with pytest.raises(DivergenceError, match=r"at t = 3\.124 s: MuJoCo warned \(mjWARN_BADCTRL\)") as exc:
        _run(layer)
    assert exc.value.time == pytest.approx(3.124, abs=1e-12)


def test_the_speed_governor_bounds_a_lagging_drive():
    # The governor bounds the drive's output: with the lag in MuJoCo it holds
    # the filter's input and state (before, a 0.2 s lag let 1.28 m/s through).
    tr = _run({"reference": {"x": 20.0}, "drive_x": {"speed_limit": 1.0, "lag": "first", "time_constant": 0.2},
               "sim": {"duration": 30.0}})
    assert np.abs(tr["x_dot"]).max() < 1.0 * 1.02  # the governor's 2 % margin
    assert np.abs(tr["x_dot"]).max() > 0.95


def test_the_speed_governor_refuses_a_transport_delay():
    from crane_mj.errors import UsageError

    with pytest.raises(UsageError, match="speed_limit cannot be combined"):
        scn.resolve(({"drive_x": {"speed_limit": 1.0, "delay": 0.1}}, "t"))


def test_the_second_order_lag_filters_the_disturbance_as_the_first_order_does():
    # A matched disturbance is in the drive's input: both lags filter it.
    for drive in ({"lag": "first", "time_constant": 0.1}, {"lag": "second", "natural_frequency": 10.0, "damping_ratio": 1.0}):
        tr = _run({"controller": {"name": "none"}, "drive_x": drive, "sim": {"duration": 2.0},
                   "disturbance": {"kind": "step", "amplitude": 1e4, "axes": ["x"]}})
        assert 0 < tr["u_x"][0] < 0.02 * 1e4 and tr["u_x"][-1] == pytest.approx(1e4, rel=1e-3), drive


def test_a_reused_model_keeps_no_wind_from_the_last_run():
    import dataclasses

    from crane_mj.sim.inputs import inputs_from_scenario
    from crane_mj.sim.loop import run_closed_loop
    from crane_mj.sim.run import controllers_for

    windy = scn.resolve(({"wind": {"speed": 10.0}, "sim": {"duration": 2.0}}, "t"))
    plant = plant_from_scenario(windy)
    model = build_model(plant)
    blown = run_scenario(windy, model=model)
    assert model.opt.wind[0] == 0.0  # the caller's model as it was given (issue #24)
    assert np.array_equal(blown["theta_x"], run_scenario(windy)["theta_x"])  # and the wind did blow
    model.opt.wind[:] = [7.0, -3.0, 0.0]  # a caller's own setting: not this run's wind, and put back after it
    still = dataclasses.replace(inputs_from_scenario(windy, plant), wind=None)  # the same plant, no wind input
    reused = run_closed_loop(model, plant, controllers_for(windy), still)
    fresh = run_closed_loop(build_model(plant), plant, controllers_for(windy), still)
    assert model.opt.wind.tolist() == [7.0, -3.0, 0.0]
    assert np.array_equal(reused["theta_y"], fresh["theta_y"]) and np.array_equal(reused["x"], fresh["x"])
    assert not np.array_equal(reused["theta_x"], blown["theta_x"])


def test_the_callers_model_and_warning_callback_are_left_as_given():
    # Bug (#24): a run with no input switched MuJoCo's energy on in the
    # caller's model, and the warning callback was MuJoCo's default after any
    # run whatever was installed before it. Both are put back, also after a
    # run that diverged.
    free = scn.resolve(({"controller": {"name": "none"}, "initial": {"sway_x_deg": 5.0}, "sim": {"duration": 0.5}}, "t"))
    model = build_model(plant_from_scenario(free))
    flags = int(model.opt.enableflags)
    seen = []
    mine = seen.append
    mujoco.set_mju_user_warning(mine)
    try:
        run_scenario(free, model=model)
        assert int(model.opt.enableflags) == flags and mujoco.get_mju_user_warning() is mine
        with pytest.raises(DivergenceError):
            run_scenario(scn.resolve(({"controller": {"R": 1e-30}, "sim": {"timestep": 0.05}}, "t")))
        assert mujoco.get_mju_user_warning() is mine and seen == []  # the run's warning was the run's
    finally:
        mujoco.set_mju_user_warning(None)


def test_a_model_compiled_for_another_plant_is_refused():
    windy = scn.resolve(({"wind": {"speed": 10.0}, "sim": {"duration": 1.0}}, "t"))
    with pytest.raises(ValueError, match="compiled for another plant"):
        run_scenario(scn.resolve(({"sim": {"duration": 1.0}}, "t")), model=build_model(plant_from_scenario(windy)))


def test_a_runs_outputs_are_a_set(tmp_path, capsys, monkeypatch):
    # Bug: a failing --json left the CSV written. Now none of the set appears.
    import crane_mj.io

    def broken(path, obj):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(crane_mj.io, "write_json", broken)
    argv = ["run", "--quiet", "--set", "sim.duration=1", "--csv", str(tmp_path / "t.csv"), "--json", str(tmp_path / "m.json")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "No space left on device" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    assert main(argv[:1] + argv[2:]) == 0  # without --quiet: it says what it wrote
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json", "t.csv"]
    assert "wrote " in capsys.readouterr().err


def test_leaving_the_rails_stops_the_run_at_the_first_sample_beyond():
    # The runway's ends come from the MJCF's rails: a set point past them is
    # refused before the run; a crane pushed past them stops the run.
    from crane_mj.errors import UsageError
    from crane_mj.plant.model import travel_limits

    low, high = travel_limits(build_model())["x"]
    assert (low, high) == (-10.0, 50.0)  # assets/crane.xml: rails centred at x = 20, 30 m half-length
    with pytest.raises(UsageError, match=r"the set point x = 60 m .* beyond the runway, \[-10, 50\] m"):
        _run({"reference": {"x": 60.0}})
    with pytest.raises(UsageError, match=r"initial.y = 20 m is beyond the bridge's girders"):
        _run({"initial": {"y": 20.0}, "reference": {"y": 0.0}})
    push = {"controller": {"name": "none"}, "disturbance": {"kind": "step", "amplitude": 1e5, "axes": ["x"]}}
    with pytest.raises(DivergenceError, match=r"the bridge left its runway: x = 50\.0\d* m, beyond \[-10, 50\] m") as exc:
        _run(push)
    before = _run({**push, "sim": {"duration": exc.value.time - 0.001}})
    assert before["x"].max() <= high < before["x"][-1] + before["x_dot"][-1] * 0.0011


def test_thinned_recording_still_dates_a_divergence_at_its_step():
    # Every step is checked, whatever is kept: the same time as a full record.
    with pytest.raises(DivergenceError) as full:
        _run({"sim": {"control_period": 2.0}})
    with pytest.raises(DivergenceError) as thin:
        _run({"sim": {"control_period": 2.0, "record_every": 1000}})
    assert thin.value.time == full.value.time and str(thin.value) == str(full.value)


def test_energy_growing_with_no_input_stops_the_run(monkeypatch):
    free = {"controller": {"name": "none"}, "initial": {"sway_x_deg": 10.0}, "sim": {"duration": 20.0}}
    tr = _run(free)  # RK4 conserves it (3e-14 over 60 s): no false alarm
    assert np.degrees(np.abs(tr["theta_x"]).max()) == pytest.approx(10.0, rel=1e-6)
    # An integrator that pumps energy in (each step's velocities 0.1 % too large) is caught.
    real = mujoco.mj_step

    def pumping(m, d, *args):
        real(m, d, *args)
        d.qvel[:] *= 1.001

    monkeypatch.setattr(mujoco, "mj_step", pumping)
    with pytest.raises(DivergenceError, match="the energy grew by .* J with no input") as grew:
        _run(free)
    # Dated at the end of its block, whose length stays FREE_CHECK_EVERY on such a run, whatever
    # CHECK_EVERY is: with blocks as long as the run the date would be the run's end instead.
    from crane_mj.sim import loop
    from crane_mj.sim.loop import FREE_CHECK_EVERY

    assert (round(grew.value.time / 0.001) + 1) % FREE_CHECK_EVERY == 0
    monkeypatch.setattr(loop, "CHECK_EVERY", 10**6)
    with pytest.raises(DivergenceError, match="the energy grew") as again:
        _run(free)
    assert again.value.time == grew.value.time < 19.0
    with_input = {**free, "controller": {"name": "lqr"}}  # with a controller, energy may rise: no energy check
    _run({**with_input, "sim": {"duration": 1.0}})


def test_a_read_only_place_is_refused_before_the_run(capsys, monkeypatch):
    # os.access says yes to root there; trying to make a file says no.
    import sys

    import crane_mj.analysis.simulate  # noqa: F401 - the module, whose name the package's function shadows

    def no_run(*args, **kwargs):
        raise AssertionError("the run started")

    monkeypatch.setattr(sys.modules["crane_mj.analysis.simulate"], "simulate", no_run)
    assert main(["run", "--quiet", "--json", "/proc/crane-mj-x.json"]) == 2
    err = capsys.readouterr().err
    assert "is not writable" in err and len(err.strip().splitlines()) == 1


def test_a_slow_control_tick_meets_the_per_step_hook():
    # The command is held over a 5 ms tick; the second-order lag (a hook) still
    # filters command + disturbance every physics step.
    from crane_mj.sim.hooks import SecondOrderLag

    tr = _run({"sim": {"control_period": 0.005, "duration": 2.0},
               "drive_x": {"lag": "second", "natural_frequency": 20.0, "damping_ratio": 0.7},
               "disturbance": {"kind": "sine", "amplitude": 5e3, "frequency": 1.0, "axes": ["x"]}})
    held = tr["u_cmd_x"]
    assert np.array_equal(held[:5], np.repeat(held[0], 5)) and held[5] != held[4]  # held between ticks
    lag = SecondOrderLag(20.0, 0.7, tr.plant.timestep)
    offline = np.array([lag(u + w) for u, w in zip(held, tr["w_x"])])
    np.testing.assert_array_equal(tr["u_x"], offline)


def test_shaping_while_hoisting_spaces_the_impulses_half_a_swing_apart_in_phase():
    # A ZV-shaped step during hoisting: the second half comes when the
    # pendulum's phase, int sqrt(g / l(t)) dt over the planned rope, has
    # advanced by pi since the step (computed here independently, with
    # scipy's trapezoid rule on the plan).
    from scipy.integrate import cumulative_trapezoid

    from crane_mj.sim.inputs import rope_length_plan

    layer = {"reference": {"x": 0.0, "waypoints": [[5.0, 2.0, 0.0]]}, "shaping": {"shaper": "zv"},
             "hoist": {"target_length": 5.0, "start": 1.0}, "sim": {"duration": 12.0}}
    sc = scn.resolve((layer, "t"))
    tr = run_scenario(sc)
    t = tr.t
    l, _, _ = rope_length_plan(sc, t)
    phase = cumulative_trapezoid(np.sqrt(9.81 / l), t, initial=0.0)
    crossing = t[np.searchsorted(phase, phase[int(5.0 / 1e-3)] + np.pi)]
    r = tr["ref_x"]
    assert np.all(r[t < 5.0] == 0.0) and np.all(r[(t >= 5.0) & (t < crossing - 2e-3)] == 1.0)
    assert np.all(r[t > crossing + 2e-3] == 2.0)  # within two samples: the sum's rule and the shaper's differ there
    # A half swing of the shortening rope is shorter than the 10 m rope's, longer than the 5 m rope's.
    assert np.pi * np.sqrt(5.0 / 9.81) < crossing - 5.0 < np.pi * np.sqrt(10.0 / 9.81)


def test_the_blocks_quick_look_passes_exactly_the_blocks_the_search_passes():
    """_Limits.fine (a block's column extremes) must send every block with a
    fault to the full search: a NaN, an infinity, a sway beyond the bound,
    a slide beyond its rail, each in any row; and pass the clean one."""
    import math as m

    from crane_mj.plant import Plant, build_model
    from crane_mj.plant.model import travel_limits
    from crane_mj.sim.loop import LOOP_COLUMNS, _Limits, sensor_columns

    model = build_model(Plant())
    names = [*LOOP_COLUMNS, *sensor_columns(model)]
    limits = _Limits(names, m.radians(60.0), travel_limits(model))
    rng = np.random.default_rng(0)
    clean = rng.uniform(-0.5, 0.5, (CHECK_EVERY, len(names)))
    clean[:, 2:4] = np.nan  # no sliding variable: not checked
    assert limits.fine(clean) and not len(limits.bad_rows(clean))
    ix, itx = names.index("x"), names.index("theta_y")
    low, high = travel_limits(model)["x"]
    for col, value in ((0, np.nan), (5, np.inf), (6, -np.inf), (itx, m.radians(61.0)), (itx, -m.radians(61.0)),
                       (ix, high + 1e-9), (ix, low - 1e-9)):
        for row in (0, 517, CHECK_EVERY - 1):
            bad = clean.copy()
            bad[row, col] = value
            assert not limits.fine(bad), (names[col], value, row)


def test_a_per_axis_controller_that_returns_no_number_is_named_in_one_line():
    """The controls are written through a memoryview (numbers only): an
    array from a per-axis law, e.g. -K @ x with K of shape (1, 4), is a
    one-line UsageError naming the controller, the axis and the time."""
    from crane_mj.controllers.base import Controller
    from crane_mj.errors import UsageError
    from crane_mj.plant import build_model, plant_from_scenario

    class ArrayLaw(Controller):
        name = "array-law"

        def __call__(self, t, s, r, l=None):
            return np.array([0.0])

    sc = scn.resolve(({"sim": {"duration": 0.1}}, "t"))
    plant = plant_from_scenario(sc)
    with pytest.raises(UsageError, match=r"controller 'array-law' on axis y returned .* at t = 0\.000 s; a per-axis "
                                         r"controller returns the force, one number"):
        run_closed_loop(build_model(plant), plant, {"y": ArrayLaw()}, inputs_from_scenario(sc, plant))


def test_a_type_error_of_a_step_hook_is_not_blamed_on_the_controllers():
    """Only the writes of the commands are guarded: a hook's own TypeError
    (or numbers from both laws that still fail to write) is raised as it is."""
    from crane_mj.plant import build_model, plant_from_scenario

    sc = scn.resolve(({"sim": {"duration": 0.1}, "controller": {"name": "lqr"}}, "t"))
    plant = plant_from_scenario(sc)

    def broken_hook(k, ux, uy, wx, wy):
        return None  # cannot be unpacked: TypeError inside the hook's caller

    from crane_mj.sim import controllers_for

    with pytest.raises(TypeError, match="cannot unpack"):
        run_closed_loop(build_model(plant), plant, controllers_for(sc), inputs_from_scenario(sc, plant), hook=broken_hook)
