"""Pins on the planned tracker's and the MPC's defaults and on the one hoist
plan: each test here fails for a deliberate change that the older tests let
through (scripts/mutants.py lists them): the plan's share of the force and
speed limits, the tracker's integral weight, the MPC's force bound before
its output is clipped, and the hoist's ramp."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from crane_mj.controllers import MPC, AxisPlan
from crane_mj.plant.analytic import axis_matrices
from crane_mj.scenario import load_scenario
from crane_mj.sim.inputs import hoist_plan, rope_length_plan
from crane_mj.sim.run import controllers_for

REALISTIC = "scripts/scenarios/realistic.toml"


@pytest.fixture(scope="module")
def realistic():
    sc = load_scenario(REALISTIC, ["controller.name=planned"])
    return sc, controllers_for(sc)  # both axes planned (about 6 CPU s of IPOPT), shared by the tests below


def _limits(sc, axis):
    c = sc.crane
    return sc.drive(axis).effective_force_limit(c.driven_mass(axis) + c.payload_mass), sc.drive(axis).speed_limit


def test_the_default_plan_leaves_the_feedback_15_percent_of_the_force(realistic):
    # The realistic x move is force-bound while it speeds up and slows down:
    # the plan uses its whole share, 0.85 of the drive's limit, and no more
    # (IPOPT meets the bound to 1e-8; measured 0.85000001). A share of 0.9
    # would plan 0.9 and leave the feedback 10 % against the unknown friction.
    sc, ctls = realistic
    f_max, _ = _limits(sc, "x")
    force = np.abs(ctls["x"].plan.columns[4]).max() / f_max
    assert 0.85 * (1 - 1e-4) <= force <= 0.85 * (1 + 1e-6)


def test_the_default_plan_leaves_the_drive_3_percent_of_its_speed(realistic):
    # The x move cruises at the speed share, 0.97 of 1.5 m/s. The OCP bounds
    # the speed at its shooting nodes; the plan sampled between them rises
    # 0.5 % above (measured 0.9745), so [0.97, 0.98]. A share of 1.0 plans
    # 1.0045: the speed governor would act on the plan itself.
    sc, ctls = realistic
    _, v_max = _limits(sc, "x")
    speed = np.abs(ctls["x"].plan.columns[1]).max() / v_max
    assert 0.97 <= speed <= 0.98


def test_the_tracker_takes_an_unknown_steady_push_out_within_20_s(realistic):
    # At the goal, a 5 kN push the plan does not know (the realistic crane's
    # friction at full speed is about that): the designed tracker (the
    # scheduled integral LQR) on the linear x model at the 5 m rope the move
    # ends with, ZOH at 10 ms. Its integral of the position error takes the
    # offset out with a slowest closed-loop pole at 0.22 rad/s: measured a
    # 21.3 mm peak, 0.70 mm left after 20 s. With the integral weight 1e6 in
    # place of 1e8 (pole 0.022 rad/s) the peak is 34 mm and 24 mm is left.
    sc, ctls = realistic
    tracker = ctls["x"]
    tracker.reset()
    length = sc.hoist.target_length
    A, B = axis_matrices(sc.design_params().replace(rope_length=length), "x")
    dt, push = 0.01, 5000.0
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4] = A, np.reshape(B, 4)
    E = scipy.linalg.expm(M * dt)
    goal = tracker.plan.at(1e9)  # the plan's held end: at the goal, at rest
    t0 = tracker.plan.arrival + 1.0
    x = np.array(goal[:4], dtype=float)
    err = []
    for k in range(int(round(20.0 / dt)) + 1):
        u = tracker(t0 + k * dt, tuple(x), 0.0, length)
        x = E[:4, :4] @ x + E[:4, 4] * (u + push)
        err.append(x[0] - goal[0])
    err = np.abs(err)
    assert 0.015 < err.max() < 0.025  # measured 21.3 mm: the proportional part's stiffness
    assert err[-1] < 0.002  # measured 0.70 mm; 24 mm with the integral 100x lighter


def test_the_mpc_plans_within_the_force_limit_before_any_clip():
    # 15 m from its plan's point with a 2 deg sway, the QP saturates: its own
    # input sequence (planned_force, before the clip that guards the drive)
    # stays within the limit to OSQP's tolerance (EPS = 1e-5 of the limit,
    # scaled), and does use it all. A QP bound of 1.2x the limit would plan
    # 1.2x and only the clip would hide it.
    params = load_scenario(None).crane
    force = 0.3 * (params.driven_mass("x") + params.payload_mass)

    def model(length):
        return axis_matrices(params.replace(rope_length=length), "x")

    z = np.zeros(4000)
    c = MPC(AxisPlan(0.01, z + 15.0, z, z, z, z, 0.0), model, force_limit=force, speed_limit=1.5,
            max_sway=np.radians(5.0), Q=(2e9, 1e2, 5e11, 1e2), R=0.1, rate=20.0, horizon=3.0)
    A, B = model(10.0)
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4:] = A, B
    E = scipy.linalg.expm(M * c.period)
    x, top = np.array([0.0, 0.0, np.radians(2.0), 0.0]), 0.0
    for k in range(60):  # 3 s of the saturated start
        u = c(k * c.period, tuple(x), 0.0, 10.0)
        top = max(top, np.abs(c.planned_force).max())
        x = E[:4, :4] @ x + E[:4, 4] * u
    assert force * (1 - 1e-3) <= top <= force * (1 + 1e-4)


def test_the_hoist_plan_is_the_trapezoid_at_the_hoists_limits():
    # Realistic: 10 m -> 5 m from hoist.start at 0.5 m/s and 0.2 m/s^2; the
    # one plan the servo and the planner both read. It uses the whole
    # acceleration and speed and ends at start + d / v + v / a (the minimum
    # time within them): 2.5 s ramps, 12.5 s in all. A ramp twice as long
    # (half the acceleration) ends 2.5 s later.
    sc = load_scenario(REALISTIC)
    h = sc.hoist
    d = sc.crane.rope_length - h.target_length
    end = h.start + d / h.speed_limit + h.speed_limit / h.accel_limit
    pieces = hoist_plan(sc)
    assert pieces[-1][0] == pytest.approx(end, abs=1e-12)
    assert pieces[-1][1] == pytest.approx(h.target_length, abs=1e-12) and pieces[-1][2] == 0.0
    t = np.arange(0.0, end + 2.0, 1e-3)
    length, speed, accel = rope_length_plan(sc, t)
    assert np.abs(np.diff(speed)).max() / 1e-3 == pytest.approx(h.accel_limit, rel=1e-9)
    assert np.abs(speed).max() == pytest.approx(h.speed_limit, rel=1e-9)
    ramp = (t > h.start) & (t < h.start + h.speed_limit / h.accel_limit - 1e-3)
    assert np.all(np.abs(speed[ramp]) > 0) and math.isclose(length[-1], h.target_length, abs_tol=1e-12)
