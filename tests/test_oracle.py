"""Independent oracles for the closed loop and its metrics: python-control's
step_info for the step metrics, and the exact zero-order-hold discretisation
of the linear model (scipy's expm) for the whole MuJoCo closed loop.

Neither shares code with crane_mj's loop or metrics; each tolerance says what
was achieved when it was set and why its margin is what it is.
"""

import numpy as np
import pytest
import scipy.linalg

from crane_mj import controllers as ctl
from crane_mj.analysis.metrics import axis_metrics
from crane_mj.analysis.simulate import simulate
from crane_mj.plant.analytic import axis_matrices
from crane_mj.scenario import CraneParams, resolve

DT = 1e-3  # the thesis's 1 kHz loop: one sample
PARAMS = CraneParams()
_CACHE = {}


def _run(name, axis, step=1.0):
    """(trajectory, metrics of ``axis``): a step of ``step`` m on ``axis`` from
    rest, 30 s, RK4 at 1 ms, designed on the x-axis model (the thesis's protocol)."""
    key = (name, axis, step)
    if key not in _CACHE:
        sc = resolve(({"reference": {"x": step if axis == "x" else 0.0, "y": step if axis == "y" else 0.0},
                       "controller": {"name": name, "design_axis": "x"},
                       "sim": {"duration": 30.0, "timestep": DT, "integrator": "RK4"}}, "test"))
        result = simulate(sc)
        _CACHE[key] = (result.trajectory, result.metrics[axis])
    return _CACHE[key]


@pytest.mark.parametrize("name, axis", [("lqr", "x"), ("lqr", "y"), ("lqr-smc", "x")])
def test_step_metrics_agree_with_python_control_step_info(name, axis):
    # python-control's step_info with the thesis's definitions (0-100 % rise,
    # 2 % settling). Valid here: every run is a positive step from 0
    # (shared/library-notes.md: from a non-zero start or for a negative step
    # it is wrong unless normalised), and yfinal is the set point.
    import control as ct

    traj, got = _run(name, axis)
    y = traj[axis]
    r = traj[f"ref_{axis}"][-1]
    assert y[0] == 0.0 and r > 0
    info = ct.step_info(y, traj.t, yfinal=r, SettlingTimeThreshold=0.02, RiseTimeLimits=(0, 1))
    # Both take the first sample at or past the set point: the same sample.
    # Half a sample of tolerance (within the brief's one sample), so that an
    # off-by-one sample in our metric fails.
    assert got["rise_time"] == pytest.approx(info["RiseTime"], abs=DT / 2)
    # step_info counts a sample exactly on the 2 % edge as outside (>=), ours
    # as inside (>), which could move the settling time by one sample; no
    # sample lies exactly on the edge here, so again the same sample.
    assert not np.any(np.abs(y - r) == 0.02 * r)
    assert got["settling_time"] == pytest.approx(info["SettlingTime"], abs=DT / 2)
    # step_info's Overshoot is in percent of the final value; ours in metres.
    # The same maximum of the same samples, so only rounding differs (1e-12 m).
    assert got["overshoot"] == pytest.approx(info["Overshoot"] / 100.0 * r, abs=1e-12)


def _linear_zoh_closed_loop(name, axis, step, n=30_000):
    """The thesis's closed loop on the linear model of ``axis``, discretised
    exactly (zero-order hold at 1 ms) and designed on the x-axis model:
    state rows [position, velocity, angle, rate] and the force per sample."""
    A, B = axis_matrices(PARAMS, axis)
    controller = ctl.design(name, *axis_matrices(PARAMS, "x"))
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, 5))]]) * DT)
    Ad, bd = E[:4, :4], E[:4, 4]
    x = np.zeros(4)
    X = np.empty((n + 1, 4))
    U = np.empty(n + 1)
    for k in range(n + 1):
        X[k] = x
        U[k] = controller(k * DT, x.tolist(), step, PARAMS.rope_length)
        x = Ad @ x + bd * U[k]
    return X, U


@pytest.mark.parametrize("name, axis", [("lqr", "x"), ("lqr", "y"), ("lqr-smc", "x")])
def test_mujoco_closed_loop_is_the_linear_zoh_loop_up_to_the_cubic_nonlinearity(name, axis):
    # The MuJoCo loop (the controller sees the state at t_k, holds its force
    # over [t_k, t_k+1), MuJoCo integrates the nonlinear crane) against the
    # exact ZOH discretisation of the linear model. What may differ is the
    # pendulum's nonlinearity only, which is cubic in the amplitude: at the
    # 1 m step (0.75 deg of sway) achieved 3.0e-6 m (lqr x), 4.3e-6 m (lqr y),
    # 5.0e-6 m (smc x) in position. A one-sample delay in the loop would give
    # 1.8e-4 m, 60 times more.
    traj, _ = _run(name, axis)
    X, U = _linear_zoh_closed_loop(name, axis, 1.0)
    err = np.abs(traj.state(axis) - X).max(axis=0)
    assert err[0] < 1e-5 and err[1] < 1e-5  # m, m/s; ~2-3x the achieved
    assert err[2] < 1e-6 and err[3] < 1e-6  # rad, rad/s; achieved 3.5e-7 at worst


def test_the_difference_from_the_linear_loop_is_cubic_in_the_step():
    # The same LQR x run at 1 m and at 1 cm: a cubic nonlinearity shrinks the
    # difference by 1e6 (achieved 0.99982e6; integration and rounding errors
    # would not scale so). At 1 cm the MuJoCo loop is the linear one to 3e-12 m.
    errs = []
    for step in (1.0, 0.01):
        traj, _ = _run("lqr", "x", step)
        X, _ = _linear_zoh_closed_loop("lqr", "x", step)
        errs.append(np.abs(traj.state("x")[:, 0] - X[:, 0]).max())
    assert errs[1] < 1e-11  # achieved 2.97e-12
    assert errs[0] / errs[1] == pytest.approx(1e6, rel=1e-3)


def test_linear_zoh_loop_reproduces_the_spec_figures():
    # Spec section 4, "checked here on the linear model (exact zero-order
    # hold, 1 kHz)": LQR x 7.511 s, 13.979 s, 0.0544 m, 0.0908. Our metrics on
    # that oracle trajectory: the same rise, overshoot and MSE at the printed
    # precision. Settling: 13.980, the first sample back inside the band
    # (ours and step_info's convention); the spec's 13.979 is the last sample
    # outside it, one sample earlier.
    X, U = _linear_zoh_closed_loop("lqr", "x", 1.0)
    t = np.arange(len(X)) * DT
    m = axis_metrics(t, X[:, 0], np.ones_like(t), X[:, 2], U, X[:, 1])
    assert m["rise_time"] == pytest.approx(7.511, abs=DT / 2)
    outside = np.nonzero(np.abs(X[:, 0] - 1.0) > 0.02)[0]
    assert t[outside[-1]] == pytest.approx(13.979, abs=DT / 2)
    assert m["settling_time"] == pytest.approx(13.979 + DT, abs=DT / 2)
    assert m["overshoot"] == pytest.approx(0.0544, abs=0.5e-4)
    assert m["mse"] == pytest.approx(0.0908, abs=0.5e-4)
