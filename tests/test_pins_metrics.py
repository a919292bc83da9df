"""Pins on the figures the reports print and on one controller default: the
residual sway's window, the chattering index's normalisation, the
"stopped" speed, the boundary layer's default width. Each test fails for a
deliberate change the older tests let through (scripts/mutants.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crane_mj import controllers as ctl
from crane_mj.analysis import metrics
from crane_mj.analysis.metrics import axis_metrics, payload_metrics, total_variation_rate
from crane_mj.controllers.smc import BOUNDARY_LAYER, BoundaryLayerSMC, sliding_surface
from crane_mj.plant import Plant
from crane_mj.plant.analytic import axis_matrices
from crane_mj.scenario import CraneParams
from crane_mj.sim.trajectory import Trajectory


# ---- the residual sway: from the settling time on, that instant included ----------------

def test_residual_sway_is_the_largest_sway_from_the_settling_time_on():
    """A step that settles at 4 s with a 5 deg sway during the travel and a
    decaying 1 deg one after: the residual sway is the largest from the
    settling instant on (the 1 deg at that instant), not the travel's."""
    t = np.arange(0.0, 10.0 + 1e-9, 1e-3)
    x = np.where(t < 4.0, t / 4.0 * 0.9, 1.0)  # outside the 2 % band until t = 4 s
    sway = np.where(t < 4.0, math.radians(5.0) * np.sin(3 * t), math.radians(1.0) * np.exp(-(t - 4.0)))
    m = axis_metrics(t, x, 1.0, sway, np.zeros_like(t), np.gradient(x, t))
    assert m["settling_time"] == pytest.approx(4.0, abs=1e-9)
    assert m["max_sway_deg"] == pytest.approx(5.0, rel=1e-6)
    assert m["residual_sway_deg"] == pytest.approx(1.0, rel=1e-12)  # the settling instant's, not one later
    # Never settled: no residual sway.
    assert axis_metrics(t, np.zeros_like(t), 1.0, sway, np.zeros_like(t), np.zeros_like(t))["residual_sway_deg"] is None


# ---- the chattering index: variation per second, whatever the sampling and the window ----

@pytest.mark.parametrize("dt", [1e-3, 2.5e-4])
@pytest.mark.parametrize("t0, seconds", [(0.0, 4.0), (2.0, 2.0)])
def test_chattering_index_is_the_force_variation_per_second(dt, t0, seconds):
    """A force switching between +/- 500 N five times a second varies by
    4 A f = 10 kN/s: over any window and at any sampling rate."""
    A, f = 500.0, 5.0
    n = int(round(seconds / dt))
    t = t0 + dt * np.arange(n + 1)
    u = A * np.where(np.floor(2 * f * (t - t0) + 0.5) % 2 == 0, 1.0, -1.0)  # switches at (k + 1/2) / (2 f)
    assert total_variation_rate(t, u) == pytest.approx(4 * A * f, rel=1e-9)
    m = axis_metrics(t, np.zeros_like(t), 0.0, np.zeros_like(t), u, np.zeros_like(t))
    assert m["u_total_variation"] == pytest.approx(4 * A * f, rel=1e-9)


# ---- one "stopped" speed: 2 cm/s --------------------------------------------------------

def _made(t, speed):
    n = len(t)
    zeros = np.zeros(n)
    x = np.cumsum(speed) * (t[1] - t[0])
    columns = {"x": x, "x_dot": speed, "y": zeros, "y_dot": zeros, "payload_dx": zeros, "payload_dy": zeros,
               "payload_x": x, "payload_y": zeros, "ref_x": np.full(n, x[-1]), "ref_y": zeros}
    return Trajectory(t=t, columns=columns, plant=Plant(), pivot=(0.0, 0.0, 0.0))


def test_the_travel_counts_as_stopped_below_2_cm_per_s():
    """A bridge slowing as e^-t m/s has stopped when it stays below 2 cm/s,
    at t = ln 50 = 3.91 s: the one stopped speed (metrics.STOP_SPEED)."""
    t = np.arange(0.0, 8.0, 1e-3)
    m = payload_metrics(_made(t, np.exp(-t)))
    assert m["stop_time"] == pytest.approx(math.log(50.0), abs=1e-3)
    assert metrics.STOP_SPEED == 0.02
    # The trolley counts with the bridge: their combined speed.
    both = _made(t, np.exp(-t) / math.sqrt(2))
    both.columns["y_dot"] = both.columns["x_dot"]
    assert payload_metrics(both)["stop_time"] == pytest.approx(math.log(50.0), abs=1e-3)


# ---- the boundary layer's default width ---------------------------------------------------

def test_the_boundary_layer_default_is_one_constant():
    A, B = axis_matrices(CraneParams(), "x")
    _, _, S = sliding_surface(A, B)
    assert ctl.smc_boundary(A, B).phi == BoundaryLayerSMC(A, B, S).phi == BOUNDARY_LAYER
    assert ctl.design("smc-boundary", A, B).phi == BOUNDARY_LAYER


def test_the_default_boundary_layer_holds_sigma_at_its_documented_offset():
    """Under a constant matched disturbance w the boundary-layer law settles
    at sigma = phi S B w / eta0 inside the layer, phi = 0.01 by default:
    run on the discretised linear crane, not read from the object."""
    import control

    A, B = axis_matrices(CraneParams(), "x")
    c = ctl.smc_boundary(A, B)
    d = control.c2d(control.ss(A, B, np.eye(4), 0), 1e-3, method="zoh")
    Phi, Gamma = np.asarray(d.A), np.asarray(d.B)[:, 0]
    w = 5.0e4  # N: S B w = -0.21, inside the default layer
    x = np.zeros(4)
    for k in range(30_000):
        u = c(k * 1e-3, x, 0.0)
        x = Phi @ x + Gamma * (u + w)
    expected = 0.01 * c.SB * w / 1.0
    assert abs(expected) < 0.01  # inside the layer
    # The 1 kHz loop's fixed point is the continuous one's to O(eta0 h / phi).
    assert c.sigma == pytest.approx(expected, rel=0.02)


# ---- the rise time: 0-100 % of the step (the thesis's), not 10-90 % or 0-90 % -------------

@pytest.mark.parametrize("x0, goal", [(0.0, 2.0), (3.0, -1.0)], ids=["up", "down"])
def test_rise_time_is_when_the_position_first_reaches_the_reference(x0, goal):
    """A ramp from x0 reaching the goal at 8 s (0.9 of the way at 7.2 s),
    overshooting and coming back: the rise time is 8 s, in either direction."""
    t = np.arange(0.0, 12.0 + 1e-9, 1e-3)
    s = np.where(t < 10.0, t / 8.0, 1.25 - 0.1 * (t - 10.0))  # 1.25 at 10 s, then back towards the goal
    x = x0 + (goal - x0) * s
    ref = np.full_like(t, goal)
    assert metrics.rise_time(t, x, ref) == pytest.approx(8.0, abs=1e-3)  # the first sample at or past it
    assert metrics.rise_time(t, np.full_like(t, x0), ref) is None  # never there


# ---- the settling band, the overshoot's direction, the mean squared error ---------------

def test_settling_time_is_the_last_entry_into_the_2_percent_tube():
    """x = 2 (1 - e^-t): within 2 % of the 2 m step from ln 50 = 3.912 s on
    (5 % would be ln 20 = 3.0 s); the first 1 ms sample inside it."""
    t = np.arange(0.0, 10.0 + 1e-9, 1e-3)
    x = 2.0 * (1.0 - np.exp(-t))
    assert metrics.settling_time(t, x, np.full_like(t, 2.0)) == pytest.approx(math.log(50.0), abs=1e-3)
    assert axis_metrics(t, x, np.full_like(t, 2.0), 0 * t, 0 * t, np.gradient(x, t))["settling_time"] == \
        pytest.approx(math.log(50.0), abs=1e-3)


def test_overshoot_is_measured_in_the_steps_direction():
    """A step down from 3 m to -1 m that dips to -1.5 m: 0.5 m of overshoot
    (the excursion past -1 m downwards), not the start's 4 m above it."""
    t = np.linspace(0.0, 10.0, 1001)
    x = np.where(t < 5.0, 3.0 - 0.9 * t, -1.5 + 0.1 * (t - 5.0))
    assert metrics.overshoot(x, np.full_like(t, -1.0)) == pytest.approx(0.5, abs=1e-12)


def test_mse_is_the_mean_of_the_squared_error_not_its_root():
    # Errors of 2 m and 0 m in equal parts: mean of squares 2 m^2 (its root would be 1.41 m).
    assert metrics.mse(np.array([0.0, 2.0, 0.0, 2.0]), np.array([2.0, 2.0, 2.0, 2.0])) == pytest.approx(2.0, rel=1e-15)


def test_drive_energy_counts_braking_as_energy_spent():
    # 1 kN for 10 s while moving at 1 m/s, the last 5 s of it against the motion
    # (braking): 10 kJ through the drive, not the signed 0 J.
    t = np.linspace(0.0, 10.0, 10001)
    v = np.where(t <= 5.0, 1.0, -1.0)
    assert metrics.drive_energy(t, np.full_like(t, 1e3), v) == pytest.approx(1e4, rel=1e-3)
