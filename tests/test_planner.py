"""The minimum-time planner (crane_mj/sim/ocp.py, crane_mj/sim/planner.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crane_mj.errors import UsageError
from crane_mj.plant import build_model, plant_from_scenario
from crane_mj.plant.analytic import nonlinear_rhs
from crane_mj.plant.model import travel_limits
from crane_mj.scenario import load_scenario
from crane_mj.sim import ocp
from crane_mj.sim.inputs import hoist_plan
from crane_mj.sim.planner import _guesses, axis_problem, closed_form_move, minimum_travel_time, plan_axes, plan_axis

MOVE = ["reference.x=20", "reference.y=0", "drive_x.speed_limit=1.5", "drive_x.accel_limit=0.3", "sim.duration=30"]
G, L = 9.81, 10.0
PERIOD = 2 * math.pi * math.sqrt(L / G)
M, m, V, D = 240e3, 16e3, 1.5, 20.0


@pytest.fixture(scope="module")
def rails():
    return travel_limits(build_model(plant_from_scenario(load_scenario(None, MOVE))))


def _axis(force, accel, **kw):
    return ocp.AxisOCP(distance=D, driven_mass=M, payload_mass=m, gravity=G, rope=((0.0, L, 0.0, 0.0),),
                       force_limit=force, speed_limit=V, accel_limit=accel, **kw)


def _closed_form_end_sway(move) -> float:
    """The exact pendulum under the closed form's prescribed trolley
    acceleration: its sway amplitude at the payload at the end, m."""
    from scipy.integrate import solve_ivp

    def rhs(t, s):
        a = float(move.accel(np.array([t]))[0])
        return [s[1], -(a * math.cos(s[0]) + G * math.sin(s[0])) / L]

    sol = solve_ivp(rhs, (0.0, move.end), [0.0, 0.0], method="DOP853", rtol=1e-10, atol=1e-12,
                    max_step=0.01, t_eval=[move.end])
    th, w = sol.y[:, -1]
    return L * math.hypot(th, w / math.sqrt(G / L))


def test_ocp_matches_the_closed_form_where_the_acceleration_binds():
    # Constant rope, no lag, no friction, the force far from its bound: a
    # constant acceleration a = v / P over one pendulum period P leaves no
    # sway (small angles), and with the drive's limit a = v / P (0.1 % above)
    # it is the drive-limited trapezoid itself, which no move can beat, so it
    # is the optimum. The OCP must find it: with a held force the trolley's
    # acceleration drifts within an interval (bounded at nodes and mid-interval),
    # which costs 25 / 9 / 1.2 ms at 50 / 100 / 200 intervals (the grid's h^2);
    # the exact pendulum differs from the small-angle one by O(theta^2 P),
    # theta ~ a / g ~ 0.024 rad: 4 ms.
    a = V / PERIOD * 1.001
    p = _axis(1e7, a)
    move = closed_form_move(D, V, p.force_limit, M, m, PERIOD, ("bang",), a)
    assert move.end == pytest.approx(D / V + PERIOD, rel=1e-12)  # bang-coast-bang, whole periods
    sol = ocp.solve(p, _guesses(p), intervals=200)
    trapezoid = D / V + V / a
    assert trapezoid - 1e-6 <= sol.optimum <= move.end + 0.004
    # End sway: both rest-to-rest; the closed form's is its O(theta^2) error
    # on the exact pendulum (measured about 1 mm), the OCP's its re-integration's.
    assert _closed_form_end_sway(move) < 3e-3
    assert sol.end_sway < ocp.END_SWAY_TOLERANCE


@pytest.mark.parametrize("periods", [1, 2])
def test_ocp_beats_bang_coast_bang_where_the_force_binds(periods):
    # With the force bound (M + 2 m) v / (k P) that bang-coast-bang over k
    # periods needs (the payload's acceleration a (1 - cos w t) peaks at 2 a),
    # it is feasible, so the optimum is no slower; it is not optimal: the
    # force F can accelerate both masses at F / (M + m) if the payload's
    # acceleration is shaped, so the optimum lies between that trapezoid and
    # the closed form (measured 1.7 % / 2.6 % below it, 0.2 % / 0.3 % above the trapezoid).
    force = (M + 2 * m) * V / (periods * PERIOD) * 1.001
    p = _axis(force, 10.0)
    move = closed_form_move(D, V, force, M, m, PERIOD, ("bang",), 10.0)
    assert move.end == pytest.approx(D / V + periods * PERIOD, rel=1e-12)
    sol = ocp.solve(p, _guesses(p))
    trapezoid = D / V + V * (M + m) / force
    assert trapezoid <= sol.optimum <= move.end
    assert sol.optimum < 0.99 * move.end  # an OCP stuck at its closed-form guess fails here
    assert sol.end_sway < ocp.END_SWAY_TOLERANCE


def test_plan_keeps_every_bound_and_ends_at_rest(rails):
    # realistic.toml: hoist 10 -> 5 m, first-order lag, friction. The plan's
    # force is the held command, bounded by its share of the drive's limit;
    # its speed by the speed share; its acceleration (second differences of
    # the cubic-sampled position) by the drive's limit, which the OCP imposes
    # at its nodes and mid-interval: in between the lagged force's
    # acceleration drifts with the sway (measured 0.98 % over on y).
    sc = load_scenario("realistic", ["sim.duration=30"])
    c = sc.crane
    plans = plan_axes(sc, rails, 0.85, 0.97)
    for axis, plan in plans.items():
        d = sc.drive(axis)
        pos, vel, th, rate, force = plan.columns
        f_max = d.effective_force_limit(c.driven_mass(axis) + c.payload_mass)
        assert np.abs(force).max() <= 0.85 * f_max * (1 + 1e-6)
        if plan.objective == "rest":  # the binding axis uses its bound (the other arrives with it at less)
            assert np.abs(force).max() >= 0.99 * 0.85 * f_max
        # Bounded at the nodes and mid-interval: measured 0.05 % over in between (0.47 % with nodes alone).
        assert np.abs(vel).max() <= 0.97 * d.speed_limit * 1.001
        acc = np.diff(pos, 2) / plan.dt**2
        assert np.abs(acc).max() <= d.accel_limit * 1.015
        goal = getattr(sc.reference, axis)
        assert pos[-1] == pytest.approx(goal, abs=1e-9)
        after = plan.t >= plan.arrival
        assert np.abs(vel[after]).max() == 0.0 and np.abs(th[after]).max() == 0.0
        # Just before the end the plan is at rest within its end-sway tolerance (1 mm on 5 m: 2e-4 rad).
        k = int(plan.arrival / plan.dt) - 1
        assert abs(th[k]) < 2e-4 and abs(pos[k] - goal) < 1e-3
    # The non-binding y axis arrives with x, at lower force than its own fastest plan.
    assert plans["y"].objective == "effort" and plans["y"].arrival == pytest.approx(plans["x"].arrival, abs=1e-9)
    assert plans["y"].optimum < 0.7 * plans["x"].optimum


def test_planned_force_moves_the_analytic_crane_without_residual_sway(rails):
    # The plan's force, open loop, on the exact nonlinear 3-D equations
    # (constant rope, no lag): the trolley arrives and the payload hangs
    # still. The held commands jump at the OCP's nodes, and AxisPlan.at
    # interpolates between 1 ms samples, so each jump is smeared over 1 ms.
    sc = load_scenario(None, MOVE)
    plan = plan_axis(sc, "x", rails, 0.85, 0.97, step=0.001)
    from scipy.integrate import solve_ivp

    params = sc.crane
    end = plan.arrival + 5.0
    sol = solve_ivp(lambda t, s: nonlinear_rhs(t, s, params, force=(plan.at(t)[4], 0.0)), (0.0, end), np.zeros(8),
                    method="DOP853", rtol=1e-9, atol=1e-10, max_step=0.01)
    x, theta, x_dot, rate = sol.y[0, -1], sol.y[2, -1], sol.y[4, -1], sol.y[6, -1]
    l, w = params.rope_length, math.sqrt(params.gravity / params.rope_length)
    assert abs(x - 20.0) < 0.003
    assert abs(x_dot) < 2e-4
    assert l * math.hypot(theta, rate / w) < 2e-3  # sway amplitude at the payload, m


def test_trolley_follows_from_the_payload_by_flatness(rails):
    # The payload p = x + l sin(theta) is the flat output: x = p + h p'' / (g - h''),
    # h = l cos(theta) its depth. Checked on the sampled plan with second
    # differences: the cubic sampling makes them the plan's accelerations
    # (a linear one made them zero between samples and spikes at them).
    sc = load_scenario(None, MOVE)
    plan = plan_axis(sc, "x", rails, 0.85, 0.97)
    x, _, th, _, _ = plan.columns
    l, g, dt = sc.crane.rope_length, sc.crane.gravity, plan.dt
    inside = slice(1, int(plan.arrival / dt) - 1)
    p, h = x + l * np.sin(th), l * np.cos(th)
    pdd = (p[2:] - 2 * p[1:-1] + p[:-2]) / dt**2
    hdd = (h[2:] - 2 * h[1:-1] + h[:-2]) / dt**2
    flat = p[1:-1] + h[1:-1] * pdd / (g - hdd)
    assert np.abs(flat - x[1:-1])[inside].max() < 2e-3  # the held force's kinks: dt^2 p'''' / 12 at them


def test_minimum_travel_time_is_per_axis_without_the_hoist():
    sc = load_scenario("realistic")
    # x: 20 m at 1.5 m/s and 0.3 m/s^2: 20 / 1.5 + 1.5 / 0.3; y: 8 / 1 + 1 / 0.5.
    assert minimum_travel_time(sc) == pytest.approx(20 / 1.5 + 1.5 / 0.3)
    assert minimum_travel_time(sc, "y") == pytest.approx(8 / 1 + 1 / 0.5)
    # The hoist plan: from 4 s, 5 m at 0.5 m/s and 0.2 m/s^2, ends at 4 + 5 / 0.5 + 0.5 / 0.2.
    assert hoist_plan(sc)[-1][0] == pytest.approx(4 + 5 / 0.5 + 0.5 / 0.2)
    # x = 5: the hoist ends last (16.5 s), the minimum is y's 10 s, not the hoist's.
    short_x = load_scenario("realistic", ["reference.x=5"])
    assert minimum_travel_time(short_x) == pytest.approx(10.0)
    assert minimum_travel_time(short_x, "x") == pytest.approx(2 * math.sqrt(5 / 0.3))  # 5 m < v^2 / a: triangular
    short = load_scenario(None, ["reference.x=0.1", "drive_x.speed_limit=1.5", "drive_x.accel_limit=0.3"])
    assert minimum_travel_time(short) == pytest.approx(2 * math.sqrt(0.1 / 0.3))  # triangular


def test_infeasible_requests_are_one_line_usage_errors(rails):
    far = load_scenario(None, MOVE)
    with pytest.raises(UsageError, match=r"x = 20 m: it is beyond the runway, \[-10, 15\] m"):
        plan_axis(far, "x", {"x": (-10.0, 15.0), "y": rails["y"]}, 0.85, 0.97)
    bare = load_scenario(None, ["reference.x=20"])
    with pytest.raises(UsageError, match="speed_limit"):
        plan_axis(bare, "x", rails, 0.85, 0.97)
    with pytest.raises(UsageError, match=r"\(0, 1\]"):
        plan_axis(far, "x", rails, 1.5, 0.97)
    # A drive whose force cannot overcome the slide friction cannot stop (nor start) the crane.
    stuck = load_scenario(None, MOVE + ["friction.coulomb_x=70000"])
    with pytest.raises(UsageError, match="does not overcome the slide friction friction.coulomb_x") as info:
        plan_axis(stuck, "x", rails, 0.85, 0.97)
    assert "\n" not in str(info.value)


def test_cli_refuses_a_goal_beyond_the_rails_with_exit_2(capsys):
    from crane_mj.cli import main

    rc = main(["run", "scripts/scenarios/realistic.toml", "--quiet", "--set", "controller.name=planned",
               "--set", "reference.x=500"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "beyond the runway" in err[0]


def _starved(monkeypatch, failures: int):
    """The first ``failures`` solves run IPOPT with 2 iterations (it stops at
    Maximum_Iterations_Exceeded); returns the list of calls made."""
    calls, real = [], ocp._Problem.solve
    monkeypatch.setenv("CRANE_MJ_CACHE", "off")  # every solve IPOPT's own, none an answer remembered by another test

    def solve(self, p, guess):
        calls.append(guess)
        starve = len(calls) <= failures
        if starve or getattr(self, "_starved", False):  # set back at the next call: the status is read after this one
            self.set_max_iter(2 if starve else ocp.MAX_ITER)
            self._starved = starve
        return real(self, p, guess)

    monkeypatch.setattr(ocp._Problem, "solve", solve)
    return calls


@pytest.fixture
def unstarve():
    """The kept problems' IPOPT options set back after the test."""
    yield
    for problem in ocp._PROBLEMS.values():
        if getattr(problem, "_starved", False):
            problem.set_max_iter(ocp.MAX_ITER)
            problem._starved = False


def test_ipopt_failure_is_retried_from_another_guess(monkeypatch, rails, unstarve):
    # IPOPT stops short on the first guess; the solve goes on to the next
    # guess and finds the same optimum as without the failure.
    p = _axis(1e7, V / PERIOD * 1.001)
    guesses = _guesses(p)
    clean = ocp.solve(p, guesses)
    calls = _starved(monkeypatch, 1)
    retried = ocp.solve(p, guesses)
    assert calls[:2] == guesses[:2]  # the second guess was tried after the first failed
    assert retried.optimum == pytest.approx(clean.optimum, rel=1e-6)
    # Every guess failing (three in the planner): one line naming the limits and how IPOPT ended.
    monkeypatch.undo()
    _starved(monkeypatch, 10)
    sc = load_scenario(None, MOVE)
    with pytest.raises(UsageError, match=r"found no move of 20 m on x within its limits \(force .* N, speed 1.455 "
                                         r"m/s, acceleration 0.3 m/s\^2\): IPOPT: Maximum_Iterations_Exceeded$") as info:
        plan_axis(sc, "x", rails, 0.85, 0.97)
    assert "\n" not in str(info.value)


def test_axis_problem_reads_the_scenario():
    sc = load_scenario("realistic")
    p = axis_problem(sc, "y", 0.85, 0.97)
    c = sc.crane
    assert p.distance == 8.0 and p.lag == "first" and p.time_constant == 0.05
    assert p.force_limit == pytest.approx(0.85 * 0.5 * (c.driven_mass("y") + c.payload_mass))
    assert p.speed_limit == pytest.approx(0.97) and p.coulomb == 800.0 and p.viscous == 500.0
    assert p.rope == tuple(hoist_plan(sc))
