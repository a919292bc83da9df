"""The plan-tracking MPC (controllers/mpc.py) on the analytic linear model."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import scipy.linalg

from crane_mj.controllers import AxisPlan, MPC
from crane_mj.plant.analytic import axis_matrices
from crane_mj.scenario import load_scenario

PARAMS = load_scenario(None).crane
FORCE = 0.3 * (PARAMS.driven_mass("x") + PARAMS.payload_mass)  # N: the realistic x drive's limit
mpc_module = sys.modules["crane_mj.controllers.mpc"]


def _model(length):
    return axis_matrices(PARAMS.replace(rope_length=length), "x")


def _still_plan(goal, n=4000, dt=0.01):
    """A plan that says: be at ``goal``, at rest, with no force."""
    z = np.zeros(n)
    return AxisPlan(dt, z + goal, z, z, z, z, 0.0)


def _mpc(plan, **kw):
    opts = dict(force_limit=FORCE, speed_limit=1.5, max_sway=np.radians(5.0), Q=(2e9, 1e2, 5e11, 1e2), R=0.1,
                rate=20.0, horizon=3.0)
    opts.update(kw)
    return MPC(plan, _model, **opts)


def _run(c, x0, seconds, disturbance=0.0, length=10.0):
    """Closed loop on the exact discretisation of the linear model at the
    MPC's own period (the input held between solves, as the loop holds it)."""
    A, B = _model(length)
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4:] = A, B
    E = scipy.linalg.expm(M * c.period)
    Ad, Bd = E[:4, :4], E[:4, 4]
    x, us = np.array(x0, dtype=float), []
    for k in range(int(round(seconds / c.period))):
        u = c(k * c.period, tuple(x), 0.0, length)
        us.append(u)
        x = Ad @ x + Bd * (u + disturbance)
    return x, np.array(us)


def test_force_never_exceeds_its_hard_limit_from_far_off():
    # 15 m from the plan's point with a 2 deg sway: the QP must saturate.
    c = _mpc(_still_plan(15.0))
    x, us = _run(c, (0.0, 0.0, np.radians(2.0), 0.0), 40.0)
    assert np.abs(us).max() <= FORCE * (1 + 1e-12)
    assert np.isclose(np.abs(us).max(), FORCE)  # it did use the whole drive
    # and it got there: within 1 cm, the sway below 0.01 deg (the MPC's stage costs on the error).
    assert abs(x[0] - 15.0) < 0.01 and abs(x[2]) < np.radians(0.01)
    assert c.last_error is None


def test_a_steady_unknown_force_leaves_no_position_offset():
    # 3 kN of friction-like force the model does not know: the disturbance
    # estimate (offset-free MPC) removes the offset it would leave, 3 kN over
    # the position gain (~1e5 N/m) = 30 mm.
    c = _mpc(_still_plan(0.0))
    x, us = _run(c, (0.0, 0.0, 0.0, 0.0), 60.0, disturbance=-3000.0)
    assert abs(x[0]) < 1e-4
    assert np.mean(us[-20:]) == pytest.approx(3000.0, rel=1e-3)


def test_speed_constraint_holds_on_a_long_move():
    c = _mpc(_still_plan(40.0), speed_limit=1.0)
    A, B = _model(10.0)
    x = np.zeros(4)
    top = 0.0
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4:] = A, B
    E = scipy.linalg.expm(M * c.period)
    # 10 s of the 40 m move: the speed reaches its bound within 5 s (measured 1.00001 m/s) and
    # cruises there; the 30 s run this was measured over peaked at 1.00002, so the bound's test is
    # in the speeding up and the first seconds at the bound, not in the length of the cruise.
    for k in range(200):
        x = E[:4, :4] @ x + E[:4, 4] * c(k * c.period, tuple(x), 0.0, 10.0)
        top = max(top, abs(x[1]))
    # Soft, so a little over is allowed where the sway's dynamics need it:
    # within 2 % of the limit (the slack's penalty is 1e4 on the scaled slack).
    assert 0.9 < top <= 1.02


def test_a_slow_solve_is_dropped_and_the_last_plan_held(monkeypatch):
    c = _mpc(_still_plan(1.0), realtime=True)
    u0 = c(0.0, (0.0, 0.0, 0.0, 0.0), 0.0, 10.0)
    held = list(c._u)
    assert u0 == held[0] and c.misses == 0
    clock = iter(np.arange(0.0, 100.0, 0.5))  # every solve "takes" 0.5 s, ten periods
    monkeypatch.setattr(mpc_module.time, "perf_counter", lambda: next(clock))
    for k in (1, 2, 3):
        u = c(k * c.period, (0.0, 0.0, 0.0, 0.0), 0.0, 10.0)
        assert u == held[k]  # the held plan, one period on each time
    assert c.misses == 3
    assert [a for _, _, a in c.solve_times] == [True, False, False, False]


def test_without_realtime_a_slow_solve_is_counted_but_used(monkeypatch):
    c = _mpc(_still_plan(1.0))
    c(0.0, (0.0, 0.0, 0.0, 0.0), 0.0, 10.0)
    clock = iter(np.arange(0.0, 100.0, 0.5))
    monkeypatch.setattr(mpc_module.time, "perf_counter", lambda: next(clock))
    c(c.period, (0.001, 0.001, 0.0, 0.0), 0.0, 10.0)  # another state: another plan
    assert c.misses == 0 and c._t_plan == c.period and c.solve_times[-1][1] == 0.5


def test_a_failing_solver_is_survived(monkeypatch):
    c = _mpc(_still_plan(1.0))
    c(0.0, (0.0, 0.0, 0.0, 0.0), 0.0, 10.0)
    held = list(c._u)

    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(c._solver, "solve", broken)
    assert c(c.period, (0.0, 0.0, 0.0, 0.0), 0.0, 10.0) == held[1]
    assert c.misses == 1 and "solver exploded" in c.last_error


def test_rope_length_is_relinearised_on_its_grid():
    c = _mpc(_still_plan(0.0))
    c(0.0, (0.0, 0.0, 0.0, 0.0), 0.0, 10.0)
    c(c.period, (0.0, 0.0, 0.0, 0.0), 0.0, 10.005)  # 0.05 %: the same 1 % grid point
    assert len(c._models) == 1
    c(2 * c.period, (0.0, 0.0, 0.0, 0.0), 0.0, 5.0)
    assert len(c._models) == 2
    # The model used is the ZOH discretisation of the model at the grid length.
    (length, rate), m = list(c._models.items())[-1]
    assert rate == 0.0 and length == pytest.approx(5.0, rel=0.005)
    A, B = _model(length)
    assert np.allclose(m.Ad, scipy.linalg.expm(A * c.period), rtol=1e-12, atol=1e-14)


def test_the_run_says_when_solves_were_missed(monkeypatch, capsys):
    from crane_mj.sim.run import run_scenario

    # The realistic crane's drives for 1 s: its hoisting would start at 4 s, so the rope is 10 m
    # throughout either way; without the hoist (the target at the rope's 10 m) the MPC's design
    # condenses one model, not one per rope length of the 10 -> 5 m plan, and a 2 m x 1 m move is
    # planned on fewer intervals than 20 m x 8 m (measured in a fresh process: the design 24 CPU s
    # as it was, 3.2 s so). What is tested, the solves missed and the plan held, is each tick's.
    # The relinearisation over the rope is test_rope_length_is_relinearised_on_its_grid's.
    sc = load_scenario("scripts/scenarios/realistic.toml", ["controller.name=mpc", "sim.duration=1",
                                                            "hoist.target_length=10", "reference.x=2",
                                                            "reference.y=1"])
    real = mpc_module.MPC._solve
    calls = []

    def flaky(self, t, s, l):
        calls.append(t)
        if len(calls) % 3 == 0:
            raise RuntimeError("no answer")
        return real(self, t, s, l)

    monkeypatch.setattr(mpc_module.MPC, "_solve", flaky)
    from crane_mj.errors import CraneMJWarning

    with pytest.warns(CraneMJWarning, match="mpc x: .*the last plan held"):  # the command line prints it as a line
        tr = run_scenario(sc)
    assert tr["solve_held_x"].sum() + tr["solve_held_y"].sum() == len(calls) // 3
    assert np.isfinite(tr["x"]).all()


def test_a_qp_that_does_not_converge_acts_on_the_unconstrained_optimum():
    # From a 20 deg sway (four times the 5 deg soft bound) OSQP's ADMM does not
    # converge within its iterations: the MPC used to drop every such solve and
    # push the plan's force (zero here) for ever, the sway never damped. The
    # tracking optimum without the soft bounds, clipped to the force limit,
    # acts instead. OSQP's cap is cut to 100 iterations so that every bounded
    # solve fails fast (at the default 4000, 403 of 480 fail, at 75 ms each).
    c = _mpc(_still_plan(0.0))
    c(0.0, (0.0, 0.0, np.radians(20.0), 0.0), 0.0, 10.0)
    c._solver.update_settings(max_iter=100)
    x, us = _run(c, (0.0, 0.0, np.radians(20.0), 0.0), 24.0)
    assert c.unbounded_solves > 0 and c.misses == 0
    assert np.abs(us).max() <= FORCE * (1 + 1e-12)  # the hard bound still holds
    # Damped: the pendulum's amplitude (angle, and rate over its frequency) from 20 deg to 4.0 deg in
    # 24 s as measured (the force limit, 0.3 g of the moving mass, paces it); 20 deg, undamped, when
    # the solves were dropped. The bound at 1.5x what was measured.
    omega = np.sqrt(9.81 / 10.0)
    assert np.hypot(x[2], x[3] / omega) < np.radians(6.0)
