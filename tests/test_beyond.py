"""Beyond the thesis: drives, friction, both axes, hoisting, wind, input shaping.

The drive is compiled into MuJoCo (first-order lag = filter, or filterexact off RK4, with
actearly, transport delay = actuator delay, force limit = ctrlrange and
forcerange, hoist = affine servo actuator, wind = the ellipsoid fluid model
on the payload's "sail" geom); the second-order lag and the speed governor
are per-step hooks on the controller command. A matched disturbance is added
to the drive command, so it passes through MuJoCo's delay, lag and limit:
with controller "none" the u_x column (MuJoCo's actuatorfrc sensor) is the
drive's response to it.
"""

import dataclasses
import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from crane_mj import controllers as ctl
from crane_mj import scenario as scn
from crane_mj.analysis.metrics import payload_metrics
from crane_mj.analysis.simulate import simulate
from crane_mj.cli import main
from crane_mj.labels import LABELS
from crane_mj.plant import CraneState, Plant, build_model, plant_from_scenario
from crane_mj.plant.analytic import axis_matrices, payload_offset
from crane_mj.plant.model import SAIL_RADIUS
from crane_mj.scenario import CraneParams
from crane_mj.sim.disturbance import wind_velocity
from crane_mj.sim.hooks import SecondOrderLag, build_hook
from crane_mj.sim.inputs import hoist_control, inputs_from_scenario, rope_length_plan
from crane_mj.sim.loop import run_closed_loop
from crane_mj.sim.profiles import minimum_jerk, trapezoid
from crane_mj.sim.reference import shaping_gravity
from crane_mj.sim.run import controllers_for
from crane_mj.sim.shaping import impulses
from crane_mj.sim.trajectory import Trajectory

REALISTIC = Path(__file__).resolve().parent.parent / "scripts" / "scenarios" / "realistic.toml"


def _sim(layer):
    return simulate(scn.resolve((layer, "test")))


# ---- drives ----------------------------------------------------------------

@pytest.mark.parametrize("integrator", ["Euler", "implicitfast", "RK4"])
def test_first_order_lag_reaches_63_percent_at_tau(integrator):
    tau, F, h = 0.2, 1000.0, 1e-3
    r = _sim({"controller": {"name": "none"}, "drive_x": {"lag": "first", "time_constant": tau},
              "disturbance": {"kind": "step", "amplitude": F, "axes": ["x"]},
              "sim": {"duration": 0.5, "integrator": integrator}})
    u = r.trajectory["u_x"]
    # Row k holds the force MuJoCo applies over [t_k, t_k+1]; with actearly
    # that is the filter's value at t_k+1, so row tau/h - 1 reads it at tau.
    k = np.arange(len(u))
    exact = F * (1 - np.exp(-(k + 1) * h / tau))
    if integrator == "RK4":
        # The plain filter, integrated by RK4 (filterexact's update is applied
        # to RK4's averaged rate in MuJoCo 4.0.1, 0.25 % slow): achieved
        # 1.25e-5 of the step, at the first steps (actearly's Euler prediction).
        np.testing.assert_allclose(u, exact, rtol=0, atol=2e-5 * F)
        assert u[int(round(tau / h)) - 1] == pytest.approx(F * (1 - np.exp(-1)), rel=2e-5)
    else:
        # Exact for a zero-order-held step: achieved 1e-15 (Euler, implicitfast).
        np.testing.assert_allclose(u, exact, rtol=1e-12)
        assert u[int(round(tau / h)) - 1] == pytest.approx(F * (1 - np.exp(-1)), rel=1e-12)


def test_second_order_lag_overshoot_matches_damping():
    zeta, w, dt = 0.5, 20.0, 1e-4
    lag = SecondOrderLag(w, zeta, dt)
    out = np.array([lag(1.0) for _ in range(20_000)])
    expected = np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))  # 16.3 % for zeta = 0.5
    # Achieved 2.0e-4 (semi-implicit Euler's O(w dt) error; 2.0e-3 at dt = 1e-3): was abs=0.005.
    assert out.max() - 1 == pytest.approx(expected, abs=5e-4)
    # The peak comes at pi / (w sqrt(1 - zeta^2)), to the step.
    assert (out.argmax() + 1) * dt == pytest.approx(np.pi / (w * np.sqrt(1 - zeta**2)), abs=dt)
    assert out[-1] == pytest.approx(1.0, abs=1e-8)


def test_second_order_lag_hook_filters_the_controller_command():
    # The hook sits between the controller and MuJoCo: what MuJoCo applied is
    # exactly the lag run on the recorded command.
    r = _sim({"controller": {"name": "servo"}, "drive_x": {"lag": "second", "natural_frequency": 20.0, "damping_ratio": 0.5},
              "sim": {"duration": 2.0}})
    tr = r.trajectory
    lag = SecondOrderLag(20.0, 0.5, tr.plant.timestep)
    expected = np.array([lag(u) for u in tr["u_cmd_x"]])
    np.testing.assert_allclose(tr["u_x"], expected, rtol=1e-12, atol=0)  # achieved: bit-identical
    assert np.abs(tr["u_cmd_x"] - tr["u_x"]).max() > 0.5 * np.abs(tr["u_cmd_x"]).max()  # and it does lag


def test_transport_delay_is_exact():
    r = _sim({"controller": {"name": "none"}, "drive_x": {"delay": 0.01},
              "disturbance": {"kind": "sine", "amplitude": 1e3, "frequency": 7.0, "axes": ["x"]}, "sim": {"duration": 0.1}})
    u, w = r.trajectory["u_x"], r.trajectory["w_x"]
    assert np.all(w[1:10] != 0)  # the input changes every sample
    # 10 samples late, to the bit (MuJoCo's actuator delay, zero-order hold).
    assert u[:10].tolist() == [0.0] * 10 and u[10:].tolist() == w[:-10].tolist()


def test_force_and_accel_limits_reach_the_mjcf_and_bound_the_force():
    sc = scn.resolve(({"drive_x": {"accel_limit": 0.3}, "drive_y": {"force_limit": 5e3}, "reference": {"x": 2.0},
                       "sim": {"duration": 5.0}}, "t"))
    plant = plant_from_scenario(sc)
    limit_x = 0.3 * (240_000 + 16_000)
    assert plant.motor_x.force_limit == pytest.approx(limit_x) and plant.motor_y.force_limit == 5e3
    m = build_model(plant)
    for name, limit in (("drive_x", limit_x), ("drive_y", 5e3)):
        np.testing.assert_allclose(m.actuator(name).ctrlrange, [-limit, limit])
        np.testing.assert_allclose(m.actuator(name).forcerange, [-limit, limit])
    tr = simulate(sc, model=m).trajectory
    u, cmd = tr["u_x"], tr["u_cmd_x"]
    assert np.abs(cmd).max() > limit_x  # a 2 m step asks for 141 kN
    assert np.abs(u).max() == pytest.approx(limit_x, rel=1e-15)
    over = np.abs(cmd) > limit_x
    # While the command exceeds the limit MuJoCo applies the limit, and the command itself otherwise.
    np.testing.assert_array_equal(u[over], np.sign(cmd[over]) * limit_x)
    np.testing.assert_allclose(u[~over], cmd[~over], rtol=1e-15, atol=0)


def test_speed_limit_holds():
    r = _sim({"reference": {"x": 30.0}, "drive_x": {"speed_limit": 0.5}, "sim": {"duration": 30.0}})
    v = r.trajectory["x_dot"]
    assert np.abs(v).max() < 0.5 * 1.02  # the governor's 2 % margin (achieved 0.5015)
    assert np.abs(v).max() > 0.45  # and it really travels at the limit


# ---- friction: the horizontal momentum balance -------------------------------

def test_viscous_friction_obeys_the_momentum_balance():
    # d/dt (M_x x_dot + m_p x_p_dot) = u_x - c x_dot exactly (u_x: the force
    # MuJoCo applied), so the momentum gained over the run equals the
    # impulse of u_x less c (x(T) - x(0)), and step by step likewise.
    c, F, T = 5e3, 2e4, 10.0
    r = _sim({"controller": {"name": "none"}, "friction": {"viscous_x": c}, "disturbance": {"kind": "step", "amplitude": F, "axes": ["x"]},
              "sim": {"duration": T}, "initial": {"sway_x_deg": 5.0}})
    tr = r.trajectory
    p, h = CraneParams(), tr.plant.timestep
    x, x_dot, th, th_dot, u = (tr[n] for n in ("x", "x_dot", "theta_x", "theta_x_dot", "u_x"))
    assert np.all(u == F) and np.all(tr["theta_y"] == 0)
    xp_dot = x_dot + p.rope_length * np.cos(th) * th_dot
    momentum = p.driven_mass_x * x_dot + p.payload_mass * xp_dot
    impulse = h * u[:-1]  # u_x is held over each step
    # Achieved 4e-16 over the run and 3e-12 of F h per step (was rel=1e-6).
    assert momentum[-1] - momentum[0] == pytest.approx(impulse.sum() - c * (x[-1] - x[0]), rel=1e-12)
    assert np.abs(np.diff(momentum) - (impulse - c * np.diff(x))).max() < 1e-11 * F * h


def test_coulomb_friction_holds_a_small_push():
    r = _sim({"controller": {"name": "none"}, "friction": {"coulomb_x": 5e3},
              "disturbance": {"kind": "step", "amplitude": 2e3, "axes": ["x"]}, "sim": {"duration": 5.0}})
    assert np.abs(r.trajectory["x"]).max() < 1e-3  # MuJoCo's frictionloss is a soft constraint: creep only (achieved 4.4e-5 m)


# ---- both axes, waypoints ----------------------------------------------------

def test_waypoints_with_smooth_moves_reach_every_point():
    layer = {"reference": {"x": 2.0, "y": 1.0, "waypoints": [[30.0, 5.0, -1.0]], "profile": "smooth", "smooth_time": 8.0},
             "controller": {"name": "smc-boundary", "design_axis": "own"}, "sim": {"duration": 60.0}}
    r = _sim(layer)
    tr = r.trajectory
    ref = np.column_stack([tr["ref_x"], tr["ref_y"]])
    pos = np.column_stack([tr["x"], tr["y"]])
    at = lambda t: int(round(t / 1e-3))  # noqa: E731
    np.testing.assert_allclose(ref[at(0)], [0.0, 0.0])  # starts from where the crane is
    np.testing.assert_allclose(ref[at(10)], [2.0, 1.0])
    np.testing.assert_allclose(ref[at(45)], [5.0, -1.0])
    assert np.abs(np.diff(ref, axis=0)).max() < 2e-3  # smooth: no jumps
    np.testing.assert_allclose(pos[at(29.9)], [2.0, 1.0], atol=0.05)
    np.testing.assert_allclose(pos[-1], [5.0, -1.0], atol=0.05)
    assert r.metrics["payload"]["time_to_50mm"] is not None


def test_trapezoid_profile():
    t = np.linspace(0, 30, 30_001)
    pos, vel = trapezoid(t, 2.0, 20.0, 1.5, 0.3)
    assert pos[-1] == pytest.approx(20.0) and vel.max() == pytest.approx(1.5)
    assert np.abs(np.diff(vel) / np.diff(t)).max() == pytest.approx(0.3, rel=1e-3)


def test_minimum_jerk_profile():
    start, T, h = 2.0, 8.0, 1e-4
    p = lambda t: float(minimum_jerk(t, start, T))  # noqa: E731
    vel = lambda t: (p(t + h) - p(t - h)) / (2 * h)  # noqa: E731
    acc = lambda t: (p(t + h) - 2 * p(t) + p(t - h)) / h**2  # noqa: E731
    assert (p(start - 1.0), p(start), p(start + T), p(start + T + 1.0)) == (0.0, 0.0, 1.0, 1.0)
    for end in (start, start + T):
        # central differences across the end: v ~ 5 h^2 / T^3, a ~ 10 h / T^3
        assert abs(vel(end)) < 1e-9 and abs(acc(end)) < 1e-5, end
    mid = start + T / 2
    assert p(mid) == pytest.approx(0.5, abs=1e-15)
    assert vel(mid) == pytest.approx(1.875 / T, rel=1e-8)  # 30 s^2 (1 - s)^2 / T at s = 1/2
    t = np.linspace(start, start + T, 80_001)
    v = np.gradient(minimum_jerk(t, start, T), t)
    assert t[v.argmax()] == pytest.approx(mid, abs=1e-4) and v.max() == pytest.approx(1.875 / T, rel=1e-6)


# ---- hoisting and gain scheduling --------------------------------------------

HOIST = {"hoist": {"target_length": 5.0, "start": 1.0, "speed_limit": 0.5, "accel_limit": 0.2},
         "reference": {"x": 4.0}, "controller": {"schedule": "rope"}, "sim": {"duration": 25.0}}


def test_hoist_follows_the_plan_and_the_payload_stays_on_the_rope():
    r = _sim(HOIST)
    tr = r.trajectory
    l = tr["rope_length"]
    assert l[0] == pytest.approx(10.0) and l[-1] == pytest.approx(5.0, abs=1e-8)  # achieved 1.1e-10 m (was abs=0.01)
    # Eq. 3.1 with the recorded length puts the payload where MuJoCo's site has it.
    offset = payload_offset(l, tr["theta_x"], tr["theta_y"])
    site = np.stack([tr["payload_x"] - tr["x"], tr["payload_y"] - tr["y"], tr["payload_z"]]) - np.array(tr.pivot)[:, None]
    np.testing.assert_allclose(site, offset, rtol=0, atol=1e-12)  # achieved 5e-15 m
    np.testing.assert_allclose(np.stack([tr["payload_dx"], tr["payload_dy"]]), offset[:2], rtol=0, atol=1e-12)
    assert np.abs(tr["theta_x"]).max() > np.radians(1)  # it swings while it hoists
    # The servo follows the plan: achieved 0.44 mm over the whole run, 0.25 mm
    # of it the plan held over each step (|v| h / 2), the rest the sway.
    # Without the feed-forward of the planned acceleration the error in the
    # acceleration phase would be a / w^2 = 2 mm, without gravity's g / w^2 = 98 mm.
    length, speed, accel = rope_length_plan(r.scenario, tr.t)
    error = np.abs(l - length)
    accelerating = (tr.t > 1.2) & (tr.t < 3.4)  # 1 s to 3.5 s, away from the jerks at its ends
    assert np.all(np.abs(accel[accelerating]) == pytest.approx(0.2))
    assert error.max() < 0.5e-3 and error[accelerating].max() < 0.5e-3
    assert error[tr.t > 20].max() < 1e-8  # and settles on the target (achieved 2.5e-9 m)


@pytest.mark.parametrize("without", ["acceleration", "gravity"])
def test_hoist_feed_forward_matters(without):
    # The same run with one term of the feed-forward left out of the servo's
    # ctrl: the acceleration phase then lags by a / w^2 (2 mm) or sags by g / w^2.
    sc = scn.resolve(({**HOIST, "sim": {"duration": 3.5}}, "test"))
    plant = plant_from_scenario(sc)
    model = build_model(plant)
    data = mujoco.MjData(model)
    inputs = inputs_from_scenario(sc, plant)
    length, speed, accel = rope_length_plan(sc, inputs.t)
    w, g = plant.hoist.bandwidth, plant.crane.gravity
    ctrl = hoist_control(plant, length, speed, 0 * accel) if without == "acceleration" else inputs.hoist_ctrl + g / w**2
    inputs = dataclasses.replace(inputs, hoist_ctrl=ctrl)
    tr = run_closed_loop(model, plant, controllers_for(sc), inputs, hook=build_hook(sc, plant, inputs, model, data),
                         data=data)
    removed = 0.2 / w**2 if without == "acceleration" else g / w**2  # 2 mm, 98.1 mm
    error = np.abs(tr["rope_length"] - length)
    late = tr.t > 2.5  # in the acceleration phase (1 s to 3.5 s), the servo's transient (1/w = 0.1 s) long gone
    # achieved 2.09-2.43 mm and 98.2-98.5 mm: the error the feed-forward removes, plus the 0.25 mm step lag and the sway
    assert error[late].min() > 0.9 * removed
    assert error[late].max() < removed + 0.6e-3


def test_gain_schedule_blends_and_matches_designs_on_the_grid():
    lengths = [3.0, 10.0, 20.0]
    p = CraneParams()
    designs = [ctl.lqr(*axis_matrices(p.replace(rope_length=l), "x")) for l in lengths]
    sched = ctl.GainScheduled(lengths, designs)
    s = (0.3, 0.1, 0.02, -0.01)
    # The rope length is the 4th argument of every controller call.
    assert sched(0.0, s, 1.0, 10.0) == pytest.approx(designs[1](0.0, s, 1.0))
    assert sched(0.0, s, 1.0, 6.5) == pytest.approx(0.5 * designs[0](0.0, s, 1.0) + 0.5 * designs[1](0.0, s, 1.0))
    assert sched(0.0, s, 1.0, 40.0) == pytest.approx(designs[2](0.0, s, 1.0))
    assert sched(0.0, s, 1.0, 1.0) == pytest.approx(designs[0](0.0, s, 1.0))
    with pytest.raises(ValueError, match="rope length"):
        sched(0.0, s, 1.0)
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
    assert r.trajectory["rope_length"][-1] == pytest.approx(3.0, abs=0.01)


# ---- wind ----------------------------------------------------------------------

def test_steady_wind_drag_and_the_angle_it_holds():
    v, rho, cd, area = 8.0, 1.225, 1.1, 15.7
    r = _sim({"wind": {"speed": v, "direction_deg": 90.0}, "reference": {"x": 0.0}, "controller": {"design_axis": "own"},
              "sim": {"duration": 60.0}})
    tr = r.trajectory
    drag = 0.5 * rho * cd * area * v * v  # payload at rest at t = 0: relative wind = wind
    assert tr.plant.wind.drag_gain * v * v == pytest.approx(drag, rel=1e-15)
    # MuJoCo's fluid force on the payload at rest, as its generalised force on the trolley slide.
    m = build_model(tr.plant)
    d = mujoco.MjData(m)
    m.opt.wind[:] = [0.0, v, 0.0]
    mujoco.mj_forward(m, d)
    crane = CraneState(m, d)
    assert d.qfrc_fluid[crane.dof_index["trolley_y"]] == pytest.approx(drag, rel=1e-12)  # achieved 1e-16
    assert d.qfrc_fluid[crane.dof_index["bridge_x"]] == 0.0
    # Once it has settled the payload hangs off vertical by atan(F / (m g)).
    late = tr.t > 50
    # Achieved 1.2e-8 (the controller's transient still decaying; 1.1e-6 after 30 s): was rel=0.01.
    assert np.mean(tr["theta_y"][late]) == pytest.approx(np.arctan(drag / (16_000 * 9.81)), rel=1e-7)
    assert np.abs(tr["theta_x"][late]).max() < 1e-12


def test_wind_drag_uses_the_payload_velocity():
    # MuJoCo's fluid force on the sail is 1/2 rho C_d A |w - v_p| (w - v_p)
    # with v_p the payload's own velocity, not the trolley's.
    sc = scn.resolve(({"wind": {"speed": 8.0}}, "t"))
    plant = plant_from_scenario(sc)
    m = build_model(plant)
    d = mujoco.MjData(m)
    crane = CraneState(m, d)
    k, l = plant.wind.drag_gain, plant.crane.rope_length
    wind = np.array([3.0, 5.0, 0.0])
    m.opt.wind[:] = wind

    def forces(s):
        crane.set_generalized(s)
        mujoco.mj_forward(m, d)
        return np.array([d.qfrc_fluid[crane.dof_index["bridge_x"]], d.qfrc_fluid[crane.dof_index["trolley_y"]]])

    def drag(s, velocity):
        rel = wind - velocity
        return k * np.linalg.norm(rel) * rel

    def payload_velocity(s):
        # d/dt of eq. 3.1 plus the slides: x + l sin a, y + l cos a sin b, -l cos a cos b
        x, y, a, b, x_dot, y_dot, a_dot, b_dot = s
        return np.array([x_dot + l * np.cos(a) * a_dot,
                         y_dot - l * np.sin(a) * np.sin(b) * a_dot + l * np.cos(a) * np.cos(b) * b_dot,
                         l * np.sin(a) * np.cos(b) * a_dot + l * np.cos(a) * np.sin(b) * b_dot])

    # Swinging: the payload's velocity differs from the trolley's by ~3 m/s.
    s = np.array([1.0, -2.0, 0.2, -0.15, 0.7, -0.4, 0.3, -0.25])
    expected = drag(s, payload_velocity(s))
    got = forces(s)
    trolley = drag(s, np.array([s[4], s[5], 0.0]))
    assert np.linalg.norm(trolley[:2] - expected[:2]) > 300.0  # the two readings are far apart
    # Achieved 0.088 N (1.3e-4 of |f| = 643 N): the sail sphere's added mass
    # (1/2 rho V = 0.32 kg) in MuJoCo's ellipsoid model, a term in omega x v.
    assert np.linalg.norm(got - expected[:2]) < 0.12
    # With the sway rates zero (no rotation, so no added-mass term) it is exact;
    # v_p still has no vertical part then, but |w - v_p| is the 3-D norm.
    s0 = s.copy()
    s0[6:] = 0.0
    np.testing.assert_allclose(forces(s0), drag(s0, payload_velocity(s0))[:2], rtol=1e-12)  # achieved 1e-16
    # The sphere's radius only sets MuJoCo's projected area; the drag gain is the scenario's.
    assert m.geom("sail").size[0] == SAIL_RADIUS
    assert k == pytest.approx(0.5 * 1.225 * 1.1 * 15.7, rel=1e-15)


def test_wind_velocity_gust_shape():
    w = scn.Wind(speed=3.0, direction=math.radians(30.0), gust_speed=10.0, gust_start=5.0, gust_duration=4.0)
    t = np.array([0.0, 4.999, 5.0, 7.0, 9.0, 9.001, 20.0])
    v = wind_velocity(w, t)
    unit = np.array([math.cos(math.radians(30.0)), math.sin(math.radians(30.0))])
    speed = np.array([3.0, 3.0, 3.0, 13.0, 3.0, 3.0, 3.0])  # steady, steady + gust_speed at the middle, steady
    np.testing.assert_allclose(v, speed[:, None] * unit, rtol=1e-12, atol=1e-12)
    # (1 - cos) in between, along the wind's direction
    tt = np.linspace(5.0, 9.0, 41)
    expected = 3.0 + 0.5 * 10.0 * (1 - np.cos(2 * np.pi * (tt - 5.0) / 4.0))
    np.testing.assert_allclose(wind_velocity(w, tt), expected[:, None] * unit, rtol=1e-12)
    # a calm wind and a wind along +y
    assert np.all(wind_velocity(scn.Wind(), t) == 0.0)
    np.testing.assert_allclose(wind_velocity(scn.Wind(speed=8.0, direction=math.radians(90.0)), t),
                               np.tile([0.0, 8.0], (len(t), 1)), atol=1e-14)


# ---- input shaping ---------------------------------------------------------------

def _vibration(kind, ratio=1.0, vtol=0.05):
    """Residual vibration |sum A_i exp(i pi r t_i)| of an undamped shaper at
    ``ratio`` r (scalar or array) times its design frequency: times are in
    half periods, and a half period is pi rad of phase."""
    amps, halves = impulses(kind, vtol)
    return np.abs(np.exp(1j * np.pi * np.multiply.outer(ratio, halves)) @ amps)


@pytest.mark.parametrize("kind", ["zv", "zvd", "ei"])
def test_shaper_impulses_sum_to_one(kind):
    amps, halves = impulses(kind)
    assert amps.sum() == pytest.approx(1.0, abs=1e-15)
    assert halves[0] == 0.0 and np.all(np.diff(halves) > 0) and np.all(amps > 0)


def test_shaper_residual_vibration_constraints():
    for kind in ("zv", "zvd"):
        assert _vibration(kind) < 1e-15, kind  # zero vibration at the design frequency
    # ZVD: the derivative with respect to frequency is zero too (robust to a wrong rope length).
    amps, halves = impulses("zvd")
    assert abs(np.sum(amps * 1j * np.pi * halves * np.exp(1j * np.pi * halves))) < 1e-15
    zv_amps, zv_halves = impulses("zv")
    assert abs(np.sum(zv_amps * 1j * np.pi * zv_halves * np.exp(1j * np.pi * zv_halves))) > 1.0  # ZV's is not (pi / 2)
    for vtol in (0.05, 0.1):
        # EI: exactly vtol at the design frequency, zero at two frequencies either side of it.
        assert _vibration("ei", 1.0, vtol) == pytest.approx(vtol, rel=1e-12)
        below, above = np.linspace(0.5, 1.0, 50_001), np.linspace(1.0, 1.5, 50_001)
        lo = below[_vibration("ei", below, vtol).argmin()]
        hi = above[_vibration("ei", above, vtol).argmin()]
        assert _vibration("ei", lo, vtol) < 1e-4 and _vibration("ei", hi, vtol) < 1e-4
        assert lo < 0.95 and hi > 1.05  # they straddle the design frequency
        # closed form: A1 + 2 A0 cos(pi r) = 0
        r0 = math.acos(-(1 - vtol) / (1 + vtol)) / math.pi
        assert (lo, hi) == (pytest.approx(r0, abs=1e-5), pytest.approx(2 - r0, abs=1e-5))


def test_a_step_at_t0_is_shaped():
    """Regression: the default set-point step at t = 0 was not shaped at all
    (the delayed impulses read the post-step value at sample 0), so
    shaping.shaper = zvd gave the same run as none."""
    from crane_mj.sim.inputs import inputs_from_scenario
    from crane_mj.plant import plant_from_scenario

    sc = scn.resolve(({"shaping": {"shaper": "zv"}, "reference": {"x": 2.0}, "initial": {"x": 0.5}}, "t"))
    inputs = inputs_from_scenario(sc, plant_from_scenario(sc))
    t, r = inputs.t, inputs.reference["x"]
    half = math.pi * math.sqrt(10.0 / 9.81)  # the 10 m pendulum's half period, s
    # ZV: half the step (from the start at 0.5 m) until half a period has passed, then all of it.
    assert np.all(r[t < half - 1e-3] == 0.5 + 0.5 * 1.5)
    assert np.all(r[t > half + 1e-3] == 2.0)
    plain = _sim({"sim": {"duration": 3.0}}).trajectory["x"]
    shaped = _sim({"sim": {"duration": 3.0}, "shaping": {"shaper": "zvd"}}).trajectory["x"]
    assert np.abs(plain - shaped).max() > 0.1  # ZVD's first impulse is a quarter of the 1 m step


def test_input_shaping_cuts_open_loop_residual_sway():
    base = {"controller": {"name": "servo"}, "reference": {"x": 20.0, "profile": "trapezoid"},
            "drive_x": {"speed_limit": 1.5, "accel_limit": 0.3}, "sim": {"duration": 40.0}}
    plain = _sim(base).metrics["payload"]["residual_sway_mm"]
    for kind in ("zv", "zvd"):
        shaped = _sim({**base, "shaping": {"shaper": kind}}).metrics["payload"]["residual_sway_mm"]
        assert shaped * 10 < plain, kind  # ZV and ZVD cancel the sway an unshaped move leaves (achieved 241 mm -> 7.8, 7.4 mm)


# ---- the buyer's figures and the compare command -----------------------------------

def test_payload_metrics_on_a_made_trajectory():
    t = np.linspace(0.0, 10.0, 1001)
    n = len(t)
    x = np.minimum(t, 5.0)  # travels at 1 m/s, stops at 5 s
    x_dot = np.where(t < 5.0, 1.0, 0.0)
    theta = np.where(t >= 5.0, 0.01 * np.exp(-(t - 5.0)), 0.0)  # then a decaying sway
    dx = 10.0 * np.sin(theta)
    dx[t < 5.0] = -0.2  # a larger sway during travel (200 mm) that must not count as residual
    zeros = np.zeros(n)
    columns = {"x": x, "x_dot": x_dot, "y": zeros, "y_dot": zeros, "payload_dx": dx, "payload_dy": zeros,
               "payload_x": x + dx, "payload_y": zeros, "ref_x": np.full(n, 5.0), "ref_y": zeros}
    traj = Trajectory(t=t, columns=columns, plant=Plant(), pivot=(0.0, 0.0, 0.0))
    m = payload_metrics(traj)
    assert m["stop_time"] == pytest.approx(5.0)
    assert m["residual_sway_mm"] == pytest.approx(10.0 * np.sin(0.01) * 1e3, rel=1e-12)
    assert m["max_sway_mm"] == pytest.approx(200.0, rel=1e-12)
    # 10 m * 0.01 rad * exp(-(t - 5)) falls below 50 mm at t = 5 + ln 2
    assert m["time_to_50mm"] == pytest.approx(5.0 + np.log(2.0), abs=0.011)
    # With a pivot off the origin the same figures come out.
    shifted = Trajectory(t=t, columns={**columns, "payload_x": x + dx + 3.0, "payload_y": zeros - 1.0}, plant=Plant(),
                         pivot=(3.0, -1.0, 24.5))
    assert payload_metrics(shifted) == pytest.approx(m)


def test_realistic_scenario_is_as_the_issue_says():
    sc = scn.load_scenario(REALISTIC)
    assert (sc.reference.x, sc.reference.y) == (20.0, 8.0)
    assert (sc.drive_x.accel_limit, sc.drive_x.speed_limit) == (0.3, 1.5)
    assert (sc.drive_y.accel_limit, sc.drive_y.speed_limit) == (0.5, 1.0)
    assert (sc.crane.rope_length, sc.hoist.target_length) == (10.0, 5.0)
    assert sc.wind.gust_speed == 10.0
    assert sc == scn.resolve((scn.load_toml(REALISTIC), "realistic"))


# 14 runs of 32 s on the realistic crane (about 30 CPU s): the developer's loop
# (-m "not slow") has compare's structure in test_workers and test_sensing and
# the chattering of each SMC variant in test_controllers; this is the whole claim.
@pytest.mark.slow
def test_compare_command(tmp_path):
    out = tmp_path / "cmp"
    # 32 s: every feedback controller is within 50 mm by 30.04 s (LQR, the last).
    assert main(["compare", str(REALISTIC), "--out", str(out), "--set", "sim.duration=32", "--jobs", "2"]) == 0
    for name in ("report.md", "metrics.json", "compare.png"):
        assert (out / name).stat().st_size > 0
    assert (out / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["scenario"]["sim"]["duration"] == 32.0
    runs = saved["runs"]
    # six controllers with and without shaping, the planner and the MPC (they plan their own path) unshaped
    assert len(runs) == 14 and "lqr-smc/none" in runs and "servo/zvd" in runs and "mpc/none" in runs
    tv = {k: v["x"]["u_total_variation"] for k, v in runs.items()}
    # Classic SMC chatters on the saturated drive; the chattering-free variants do not
    # (their total variation stays within a few times the LQR's).
    assert tv["lqr-smc/none"] > 100 * tv["smc-boundary/none"]
    for variant in ("smc-boundary/none", "smc-twisting/none", "smc-boundary/zvd", "smc-twisting/zvd"):
        assert tv[variant] < 5 * tv["lqr/none"], variant
    # Every feedback controller puts the payload within 50 mm despite the gust and the hoisting,
    for name in ("lqr", "lqr-smc", "smc-boundary", "smc-twisting"):
        assert runs[f"{name}/none"]["payload"]["time_to_50mm"] is not None, name
    # but LQR-PID only later (39.4 s): its EnI band is the 20 m move's own (controllers/pid.py), so its
    # integrators run through the ramp: it overshoots by less than 0.2 m and settles into the 2 % band (0.4 m).
    pid = runs["lqr-pid/none"]["x"]
    assert pid["overshoot"] < 0.2 and pid["settling_time"] is not None
    report = (out / "report.md").read_text()
    # The results table has the servo's two rows (unshaped, shaped); the margins table after it has its own.
    results = report.split("Margins of each design")[0]
    assert results.count(f"| {LABELS['servo']} |") == 2
    assert "Margins of each design" in report


def test_coupled_shaping_frequency_depends_on_the_payload():
    sc = scn.resolve(({"shaping": {"shaper": "zv", "frequency": "coupled"}}, "t"))
    # sqrt(g (1 + m/M) / l) is the thesis's sqrt(-A[3,2]) on each axis.
    for axis in ("x", "y"):
        A, _ = axis_matrices(CraneParams(), axis)
        assert shaping_gravity(sc, axis) / 10.0 == pytest.approx(-A[3, 2])
    assert shaping_gravity(scn.resolve(({"shaping": {"shaper": "zv"}}, "t")), "x") == 9.81
