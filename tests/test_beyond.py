"""Beyond the thesis: drives, friction, both axes, hoisting, wind, input shaping."""

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

import controllers as ctl
from crane_mj import scenario as scn
from crane_mj.cli import main
from crane_mj.drive import Drive, DriveSpec, trapezoid
from crane_mj.model import PlantOptions, build_model
from crane_mj.params import CraneParams
from crane_mj.shaping import impulses
from crane_mj.simulate import simulate

REALISTIC = Path(__file__).resolve().parent.parent / "scripts" / "scenarios" / "realistic.toml"


def _sim(layer):
    return simulate(scn.resolve((layer, "test")))


# ---- drives ----------------------------------------------------------------

def test_first_order_lag_reaches_63_percent_at_tau():
    d = Drive(DriveSpec(lag="first", time_constant=0.2), moved_mass=1.0, dt=1e-3)
    out = [d(1000.0, 0.0) for _ in range(400)]
    assert out[199] == pytest.approx(1000 * (1 - np.exp(-1)), rel=1e-3)


def test_second_order_lag_overshoot_matches_damping():
    zeta = 0.5
    d = Drive(DriveSpec(lag="second", natural_frequency=20.0, damping_ratio=zeta), moved_mass=1.0, dt=1e-4)
    out = np.array([d(1.0, 0.0) for _ in range(20_000)])
    expected = np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))  # 16.3 % for zeta = 0.5
    assert out.max() - 1 == pytest.approx(expected, abs=0.005)


def test_transport_delay_is_exact():
    d = Drive(DriveSpec(delay=0.01), moved_mass=1.0, dt=1e-3)
    out = [d(float(k), 0.0) for k in range(30)]
    assert out[:10] == [0.0] * 10 and out[10:] == [float(k) for k in range(20)]


def test_force_and_accel_limits_reach_the_mjcf_and_bound_the_force():
    sc = scn.resolve(({"drive_x": {"accel_limit": 0.3}, "drive_y": {"force_limit": 5e3}, "reference": {"x": 2.0},
                       "sim": {"duration": 5.0}}, "t"))
    from crane_mj.simulate import plant_options

    plant = plant_options(sc)
    limit_x = 0.3 * (240_000 + 16_000)
    assert plant.force_limits == {"x": pytest.approx(limit_x), "y": 5e3}
    m = build_model(CraneParams(), plant=plant)
    np.testing.assert_allclose(m.actuator("drive_x").ctrlrange, [-limit_x, limit_x])
    np.testing.assert_allclose(m.actuator("drive_y").forcerange, [-5e3, 5e3])
    r = simulate(sc)
    assert np.abs(r.trajectory.force_drive[:, 0]).max() == pytest.approx(limit_x)  # a 2 m step asks for 141 kN
    assert np.abs(r.trajectory.force_command[:, 0]).max() > limit_x


def test_speed_limit_holds():
    r = _sim({"reference": {"x": 30.0}, "drive_x": {"speed_limit": 0.5}, "sim": {"duration": 30.0}})
    v = r.trajectory.state[:, 1]
    assert np.abs(v).max() < 0.5 * 1.02  # the governor's 2 % margin
    assert np.abs(v).max() > 0.45  # and it really travels at the limit


# ---- friction: the horizontal momentum balance -------------------------------

def test_viscous_friction_obeys_the_momentum_balance():
    # d/dt (M_x x_dot + m_p x_p_dot) = F - c x_dot exactly, so the momentum gained
    # over the run equals F T - c (x(T) - x(0)).
    c, F, T = 5e3, 2e4, 10.0
    r = _sim({"controller": {"name": "none"}, "friction": {"viscous_x": c}, "disturbance": {"kind": "step", "amplitude": F, "axes": ["x"]},
              "sim": {"duration": T}, "initial": {"sway_x_deg": 5.0}})
    s = r.trajectory.state
    p = CraneParams()
    l = p.rope_length
    xp_dot = s[:, 1] + l * np.cos(s[:, 2]) * s[:, 3]
    momentum = p.driven_mass_x * s[:, 1] + p.payload_mass * xp_dot
    assert momentum[-1] - momentum[0] == pytest.approx(F * T - c * (s[-1, 0] - s[0, 0]), rel=1e-6)


def test_coulomb_friction_holds_a_small_push():
    r = _sim({"controller": {"name": "none"}, "friction": {"coulomb_x": 5e3},
              "disturbance": {"kind": "step", "amplitude": 2e3, "axes": ["x"]}, "sim": {"duration": 5.0}})
    assert np.abs(r.trajectory.state[:, 0]).max() < 1e-3  # MuJoCo's frictionloss is a soft constraint: creep only


# ---- both axes, waypoints ----------------------------------------------------

def test_waypoints_with_smooth_moves_reach_every_point():
    layer = {"reference": {"x": 2.0, "y": 1.0, "waypoints": [[30.0, 5.0, -1.0]], "profile": "smooth", "smooth_time": 8.0},
             "controller": {"name": "smc-boundary", "design_axis": "own"}, "sim": {"duration": 60.0}}
    r = _sim(layer)
    tr = r.trajectory
    ref = tr.reference
    at = lambda t: int(round(t / 1e-3))  # noqa: E731
    np.testing.assert_allclose(ref[at(0)], [0.0, 0.0])  # starts from where the crane is
    np.testing.assert_allclose(ref[at(10)], [2.0, 1.0])
    np.testing.assert_allclose(ref[at(45)], [5.0, -1.0])
    assert np.abs(np.diff(ref, axis=0)).max() < 2e-3  # smooth: no jumps
    np.testing.assert_allclose(tr.state[at(29.9), [0, 4]], [2.0, 1.0], atol=0.05)
    np.testing.assert_allclose(tr.state[-1, [0, 4]], [5.0, -1.0], atol=0.05)
    assert r.metrics["payload"]["time_to_50mm"] is not None


def test_trapezoid_profile():
    t = np.linspace(0, 30, 30_001)
    pos, vel = trapezoid(t, 2.0, 20.0, 1.5, 0.3)
    assert pos[-1] == pytest.approx(20.0) and vel.max() == pytest.approx(1.5)
    assert np.abs(np.diff(vel) / np.diff(t)).max() == pytest.approx(0.3, rel=1e-3)


# ---- hoisting and gain scheduling --------------------------------------------

def test_hoist_follows_the_plan_and_the_payload_stays_on_the_rope():
    r = _sim({"hoist": {"target_length": 5.0, "start": 1.0, "speed_limit": 0.5, "accel_limit": 0.2},
              "reference": {"x": 4.0}, "controller": {"schedule": "rope"}, "sim": {"duration": 25.0}})
    tr = r.trajectory
    assert tr.rope_length[0] == pytest.approx(10.0) and tr.rope_length[-1] == pytest.approx(5.0, abs=0.01)
    # Eq. 3.1 with the recorded length puts the payload where MuJoCo has it.
    sc = r.scenario
    from crane_mj.simulate import plant_options

    m = build_model(scn.crane_params(sc), plant=plant_options(sc))
    d = mujoco.MjData(m)
    k = 12_000
    nq = m.nq
    q = np.zeros(nq)
    q[m.joint("bridge_x").qposadr[0]] = tr.state[k, 0]
    q[m.joint("sway_x").qposadr[0]] = tr.state[k, 2]
    q[m.joint("sway_y").qposadr[0]] = tr.state[k, 6]
    q[m.joint("hoist").qposadr[0]] = tr.rope_length[k] - 10.0
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    offset = tr.payload_offset(10.0)[k]
    np.testing.assert_allclose(d.site("payload").xpos[:2] - d.site("pivot").xpos[:2], offset, atol=1e-9)


def test_gain_schedule_blends_and_matches_designs_on_the_grid():
    lengths = [3.0, 10.0, 20.0]
    p = CraneParams()
    from crane_mj.analytic import axis_matrices

    designs = [ctl.lqr(*axis_matrices(p.replace(rope_length=l), "x")) for l in lengths]
    sched = ctl.GainScheduled(lengths, designs)
    s = (0.3, 0.1, 0.02, -0.01)
    sched.rope_length = 10.0
    assert sched(0.0, s, 1.0) == pytest.approx(designs[1](0.0, s, 1.0))
    sched.rope_length = 6.5
    assert sched(0.0, s, 1.0) == pytest.approx(0.5 * designs[0](0.0, s, 1.0) + 0.5 * designs[1](0.0, s, 1.0))
    sched.rope_length = 40.0
    assert sched(0.0, s, 1.0) == pytest.approx(designs[2](0.0, s, 1.0))
    with pytest.raises(ValueError, match="increase"):
        ctl.GainScheduled([3.0, 3.0], designs[:2])


@pytest.mark.parametrize("name", ["lqr", "smc-boundary"])
def test_scheduled_sway_control_holds_from_20_m_to_3_m(name):
    r = _sim({"crane": {"rope_length": 20.0}, "hoist": {"target_length": 3.0, "start": 2.0, "speed_limit": 0.8, "accel_limit": 0.3},
              "reference": {"x": 10.0, "profile": "smooth", "smooth_time": 15.0}, "controller": {"name": name, "schedule": "rope"},
              "sim": {"duration": 50.0}})
    pm = r.metrics["payload"]
    assert pm["time_to_50mm"] is not None and pm["time_to_50mm"] < 45.0
    assert pm["residual_sway_mm"] < 50.0
    assert r.trajectory.rope_length[-1] == pytest.approx(3.0, abs=0.01)


# ---- wind ----------------------------------------------------------------------

def test_steady_wind_drag_and_the_angle_it_holds():
    v, rho, cd, area = 8.0, 1.225, 1.1, 15.7
    r = _sim({"wind": {"speed": v, "direction_deg": 90.0}, "reference": {"x": 0.0}, "controller": {"design_axis": "own"},
              "sim": {"duration": 60.0}})
    tr = r.trajectory
    drag = 0.5 * rho * cd * area * v * v  # payload at rest at t = 0: relative wind = wind
    assert tr.payload_force[0, 1] == pytest.approx(drag, rel=1e-9)
    # Once it has settled the payload hangs off vertical by atan(F / (m g)).
    late = tr.t > 50
    assert np.mean(tr.state[late, 6]) == pytest.approx(np.arctan(drag / (16_000 * 9.81)), rel=0.01)


# ---- input shaping ---------------------------------------------------------------

@pytest.mark.parametrize("kind", ["zv", "zvd", "ei"])
def test_shaper_impulses_sum_to_one(kind):
    assert impulses(kind)[0].sum() == pytest.approx(1.0)


def test_input_shaping_cuts_open_loop_residual_sway():
    base = {"controller": {"name": "servo"}, "reference": {"x": 20.0, "profile": "trapezoid"},
            "drive_x": {"speed_limit": 1.5, "accel_limit": 0.3}, "sim": {"duration": 40.0}}
    plain = _sim(base).metrics["payload"]["residual_sway_mm"]
    for kind in ("zv", "zvd"):
        shaped = _sim({**base, "shaping": {"shaper": kind}}).metrics["payload"]["residual_sway_mm"]
        assert shaped * 10 < plain, kind  # ZV and ZVD cancel the sway an unshaped move leaves


# ---- the buyer's figures and the compare command -----------------------------------

def test_payload_metrics_on_a_made_trajectory():
    from crane_mj.metrics import payload_metrics
    from crane_mj.runner import Trajectory

    t = np.arange(0, 10.001, 0.01)
    n = len(t)
    state = np.zeros((n, 8))
    state[:, 0] = np.minimum(t, 5.0)  # travels at 1 m/s, stops at 5 s
    state[:, 1] = np.where(t < 5.0, 1.0, 0.0)
    state[:, 2] = np.where(t >= 5.0, 0.01 * np.exp(-(t - 5.0)), 0.0)  # then a decaying sway
    traj = Trajectory(t=t, state=state, reference=np.column_stack([np.full(n, 5.0), np.zeros(n)]),
                      force_command=np.zeros((n, 2)), force_applied=np.zeros((n, 2)), sigma=np.full((n, 2), np.nan),
                      payload_force=np.zeros((n, 3)))
    m = payload_metrics(traj, 10.0)
    assert m["stop_time"] == pytest.approx(5.0)
    assert m["residual_sway_mm"] == pytest.approx(10.0 * np.sin(0.01) * 1e3, rel=1e-6)
    # 10 m * 0.01 rad * exp(-(t - 5)) falls below 50 mm at t = 5 + ln 2
    assert m["time_to_50mm"] == pytest.approx(5.0 + np.log(2.0), abs=0.011)


def test_realistic_scenario_is_as_the_issue_says():
    sc = scn.resolve((scn.load_toml(REALISTIC), "realistic"))
    assert (sc["reference"]["x"], sc["reference"]["y"]) == (20.0, 8.0)
    assert (sc["drive_x"]["accel_limit"], sc["drive_x"]["speed_limit"]) == (0.3, 1.5)
    assert (sc["drive_y"]["accel_limit"], sc["drive_y"]["speed_limit"]) == (0.5, 1.0)
    assert (sc["crane"]["rope_length"], sc["hoist"]["target_length"]) == (10.0, 5.0)
    assert sc["wind"]["gust_speed"] == 10.0


def test_compare_command(tmp_path):
    out = tmp_path / "cmp"
    assert main(["compare", str(REALISTIC), "--out", str(out), "--set", "sim.duration=35", "--jobs", "2"]) == 0
    for name in ("report.md", "metrics.json", "compare.png"):
        assert (out / name).stat().st_size > 0
    runs = json.loads((out / "metrics.json").read_text())["runs"]
    assert len(runs) == 12 and "lqr-smc/none" in runs and "servo/zvd" in runs
    tv = {k: v["x"]["u_total_variation"] for k, v in runs.items()}
    # Classic SMC chatters on the saturated drive; the chattering-free variants do not
    # (their total variation stays within a few times the LQR's).
    assert tv["lqr-smc/none"] > 100 * tv["smc-boundary/none"]
    for variant in ("smc-boundary/none", "smc-twisting/none", "smc-boundary/zvd", "smc-twisting/zvd"):
        assert tv[variant] < 5 * tv["lqr/none"], variant
    # Every feedback controller puts the payload within 50 mm despite the gust and the hoisting.
    for name in ("lqr", "lqr-pid", "lqr-smc", "smc-boundary", "smc-twisting"):
        assert runs[f"{name}/none"]["payload"]["time_to_50mm"] is not None, name
    report = (out / "report.md").read_text()
    assert report.count("| servo |") == 2


def test_coupled_shaping_frequency_depends_on_the_payload():
    from crane_mj.reference import shaping_gravity

    sc = scn.resolve(({"shaping": {"shaper": "zv", "frequency": "coupled"}}, "t"))
    # sqrt(g (1 + m/M) / l) is the thesis's sqrt(-A[3,2]) on each axis.
    from crane_mj.analytic import axis_matrices

    for axis in ("x", "y"):
        A, _ = axis_matrices(CraneParams(), axis)
        assert shaping_gravity(sc, axis) / 10.0 == pytest.approx(-A[3, 2])
    assert shaping_gravity(scn.resolve(({"shaping": {"shaper": "zv"}}, "t")), "x") == 9.81
