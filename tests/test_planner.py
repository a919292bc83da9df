"""The zero-sway planner (crane_mj/sim/planner.py) and the planned tracker."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crane_mj.errors import UsageError
from crane_mj.plant import build_model, plant_from_scenario
from crane_mj.plant.analytic import nonlinear_rhs
from crane_mj.plant.model import travel_limits
from crane_mj.scenario import load_scenario
from crane_mj.sim.planner import hoist_pieces, minimum_travel_time, plan_axis

MOVE = ["reference.x=20", "reference.y=0", "drive_x.speed_limit=1.5", "drive_x.accel_limit=0.3", "sim.duration=30"]


@pytest.fixture(scope="module")
def rails():
    return travel_limits(build_model(plant_from_scenario(load_scenario(None, MOVE))))


def _period(sc):
    return 2 * math.pi * math.sqrt(sc.crane.rope_length / sc.crane.gravity)


@pytest.mark.parametrize("speed, accel, periods", [(1.5, 0.3, 1), (1.5, 0.15, 2), (0.05, 0.3, 1)])
def test_bang_coast_bang_phases_are_whole_periods_on_a_constant_rope(rails, speed, accel, periods):
    # Closed form (small angles): a constant acceleration a over k pendulum
    # periods P = 2 pi sqrt(l / g) (the pivot's motion prescribed) leaves no
    # sway; the move then takes D / v + k P. With 0.15 m/s^2 one period would
    # need (M + 2 m) v / P beyond the force share, so two periods. The planner
    # integrates the exact pendulum, whose phases differ from the small-angle
    # ones by O(theta^2), theta ~ a / g: 0.5 (a / g)^2 P bounds it (measured
    # 0.65 ms of 1.7 ms at 1.5 m/s; at 0.05 m/s it is 2e-6 s).
    sc = load_scenario(None, MOVE + [f"drive_x.accel_limit={accel}", f"drive_x.speed_limit={speed}"])
    plan = plan_axis(sc, "x", rails, 0.85, 0.97, kinds=("bang",))
    v, P = 0.97 * speed, _period(sc)
    a = v / (periods * P)
    assert plan.arrival == pytest.approx(20.0 / v + periods * P, abs=0.5 * (a / sc.crane.gravity) ** 2 * P + 1e-6)


def test_plan_keeps_every_limit_and_ends_at_rest(rails):
    sc = load_scenario("scripts/scenarios/realistic.toml", ["sim.duration=30"])
    c = sc.crane
    for axis in ("x", "y"):
        d = sc.drive(axis)
        plan = plan_axis(sc, axis, rails, 0.85, 0.97)
        pos, vel, th, rate, force = plan.columns
        f_max = d.accel_limit * (c.driven_mass(axis) + c.payload_mass)
        assert np.abs(force).max() <= 0.85 * f_max * (1 + 1e-9)
        assert np.abs(vel).max() <= 0.97 * d.speed_limit * (1 + 1e-12)
        assert np.abs(np.diff(vel)).max() / plan.dt <= f_max / c.driven_mass(axis)  # the trolley's own acceleration
        goal = getattr(sc.reference, axis)
        assert pos[-1] == pytest.approx(goal, abs=1e-12)
        after = plan.t >= plan.arrival
        # At rest with no sway after arrival: the shooting's 1e-5 m of end sway is 1e-6 rad on 5 m.
        assert np.abs(th[after]).max() < 3e-6 and np.abs(rate[after]).max() < 3e-6


def test_planned_force_moves_the_analytic_crane_without_residual_sway(rails):
    # The plan's force, open loop, on the exact nonlinear equations (constant
    # rope): the trolley arrives and the payload hangs still. The force is
    # sampled (here every 1 ms) and interpolated, so each of its four jumps
    # of about 55 kN is smeared over a step: an impulse error up to
    # dF dt / 4 = 14 N s each, 0.05 mm/s on 256 t, about 1 mm by the end.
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
    assert l * math.hypot(theta, rate / w) < 3e-4  # sway amplitude at the payload, m (0.09 mm measured)


def test_trolley_follows_from_the_payload_by_flatness(rails):
    # The payload p = x + l sin(theta) is the flat output: x = p + h p'' / (g - h''),
    # h = l cos(theta) its depth. Checked on the sampled plan with second
    # differences (10 ms: error of order dt^2 p'''' ~ 1e-6 m).
    sc = load_scenario(None, MOVE)
    plan = plan_axis(sc, "x", rails, 0.85, 0.97)
    x, _, th, _, _ = plan.columns
    l, g, dt = sc.crane.rope_length, sc.crane.gravity, plan.dt
    p, h = x + l * np.sin(th), l * np.cos(th)
    pdd = (p[2:] - 2 * p[1:-1] + p[:-2]) / dt**2
    hdd = (h[2:] - 2 * h[1:-1] + h[:-2]) / dt**2
    flat = p[1:-1] + h[1:-1] * pdd / (g - hdd)
    assert np.abs(flat - x[1:-1]).max() < 5e-6  # 2e-6 m measured


def test_minimum_travel_time_is_the_slowest_drive_trapezoid_or_the_hoist():
    sc = load_scenario("scripts/scenarios/realistic.toml")
    # x: 20 m at 1.5 m/s and 0.3 m/s^2: 20 / 1.5 + 1.5 / 0.3; y: 8 / 1 + 1 / 0.5; hoist ends at 4 + 5 / 0.5 + 0.5 / 0.2.
    assert minimum_travel_time(sc) == pytest.approx(20 / 1.5 + 1.5 / 0.3)
    assert hoist_pieces(sc)[-1][0] == pytest.approx(4 + 5 / 0.5 + 0.5 / 0.2)
    short = load_scenario(None, ["reference.x=0.1", "drive_x.speed_limit=1.5", "drive_x.accel_limit=0.3"])
    assert minimum_travel_time(short) == pytest.approx(2 * math.sqrt(0.1 / 0.3))  # triangular


def test_infeasible_requests_are_one_line_usage_errors(rails):
    far = load_scenario(None, MOVE)
    with pytest.raises(UsageError, match="beyond the runway"):
        plan_axis(far, "x", {"x": (-10.0, 15.0), "y": rails["y"]}, 0.85, 0.97)
    bare = load_scenario(None, ["reference.x=20"])
    with pytest.raises(UsageError, match="speed_limit"):
        plan_axis(bare, "x", rails, 0.85, 0.97)
    with pytest.raises(UsageError, match=r"\(0, 1\]"):
        plan_axis(far, "x", rails, 1.5, 0.97)


def test_cli_refuses_a_goal_beyond_the_rails_with_exit_2(capsys):
    from crane_mj.cli import main

    rc = main(["run", "scripts/scenarios/realistic.toml", "--quiet", "--set", "controller.name=planned",
               "--set", "reference.x=500"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "beyond" in err[0]
