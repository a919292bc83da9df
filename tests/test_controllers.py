"""Controller designs against the thesis, and the closed loop on MuJoCo."""

import numpy as np
import pytest

import controllers as ctl
from crane_mj import thesis
from crane_mj.analytic import axis_matrices
from crane_mj.design import design_controllers
from crane_mj.errors import DivergenceError
from crane_mj.metrics import trajectory_metrics
from crane_mj.model import build_model
from crane_mj.params import CraneParams
from crane_mj.runner import run_closed_loop

PARAMS = CraneParams()
AX, BX = axis_matrices(PARAMS, "x")
AY, BY = axis_matrices(PARAMS, "y")
SINE = thesis.SINE_AMPLITUDE * np.sin(2 * np.pi * thesis.SINE_FREQUENCY * np.arange(30_001) * 1e-3)


def _sig4(a, b):
    """Equal to 4 significant digits (half a unit in the 4th digit)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.all(np.abs(a - b) <= 0.5 * 10 ** (np.floor(np.log10(np.abs(b))) - 3) + 1e-12)


def test_lqr_gain_matches_thesis_eq_3_14():
    K, poles = ctl.lqr_gain(AX, BX)
    # Printed as [0.0707, 0.2509, -1.8549, -0.9979] x 1e6: to half a unit of
    # the 4th decimal (4 significant digits but for 0.0707, which has 3).
    np.testing.assert_allclose(K, thesis.LQR_K, rtol=0, atol=50.0)
    assert np.all(np.real(poles) < 0)


def test_sliding_surface_matches_thesis_eq_3_26_3_27():
    T, M, S = ctl.sliding_surface(AX, BX)
    assert _sig4(M, thesis.SMC_M), M
    assert _sig4(S, thesis.SMC_S), S
    np.testing.assert_allclose(T @ T.T, np.eye(4), atol=1e-12)
    TB = T @ BX
    assert np.abs(TB[:3]).max() < 1e-18 and TB[3, 0] != 0
    np.testing.assert_allclose(T[-1], -BX.ravel() / np.linalg.norm(BX), atol=1e-15)


def test_sliding_surface_does_not_depend_on_the_mass():
    # Spec section 2 step 4: the same S for any driven mass.
    _, _, Sx = ctl.sliding_surface(AX, BX)
    _, _, Sy = ctl.sliding_surface(AY, BY)
    np.testing.assert_allclose(Sy, Sx, rtol=1e-6)
    poles = np.sort_complex(ctl.sliding_poles(AX, BX))
    np.testing.assert_allclose(poles, np.sort_complex([-0.517, -0.445 + 0.540j, -0.445 - 0.540j]), atol=1e-3)


@pytest.mark.parametrize("eta0, eta1", [(1.0, 0.0), (2.5, 3e3)])
def test_classic_law_gives_the_reaching_law(eta0, eta1):
    # Spec section 2 step 5: on the design model, the law of eq. 3.15 makes
    # d sigma / dt = S (A x + B u) = -(eta0 + eta1 |SB|) sign(sigma).
    smc = ctl.lqr_smc(AX, BX, eta0=eta0, eta1=eta1)
    rng = np.random.default_rng(1)
    for _ in range(6):
        x = rng.normal(size=4) * [1.0, 0.1, 0.05, 0.05]
        r = rng.normal()
        u = smc(0.0, x.tolist(), r)
        sigma = smc.S @ (x - [r, 0, 0, 0])
        assert smc.sigma == pytest.approx(sigma, rel=1e-12)
        rate = smc.S @ (AX @ x + BX.ravel() * u)
        assert rate == pytest.approx(-(eta0 + eta1 * abs(smc.SB)) * np.sign(sigma), rel=1e-9)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: ctl.lqr(AX, np.zeros((4, 1))), "not controllable"),
        # A force that only moves the position, never the pendulum: uncontrollable sway.
        (lambda: ctl.lqr(AX, np.array([[1.0], [0.0], [0.0], [0.0]])), "not controllable"),
        (lambda: ctl.lqr(AX, BX, Q=(-1, 1, 1, 1)), "semi-definite"),
        (lambda: ctl.lqr(AX, BX, R=0.0), "R must be positive"),
        (lambda: ctl.lqr(AX, BX, Q=np.ones((3, 3))), "Q must be 4x4"),
        (lambda: ctl.lqr_smc(AX, BX, eta0=0.0), "eta0"),
        (lambda: ctl.lqr_smc(AX, BX, eta1=-1.0), "eta1"),
        (lambda: ctl.lqr_smc(AX, BX, Qs=(1, 1, 1, 0)), "positive definite"),
        (lambda: ctl.smc_boundary(AX, BX, phi=-0.1), "phi"),
        (lambda: ctl.smc_twisting(AX, BX, k1=0.0), "k1"),
        (lambda: ctl.smc_twisting(AX, BX, discretization="tustin"), "discretization"),
        (lambda: ctl.PIDGains(Kp=1, Ki=0, Kd=0, N=0), "N must be positive"),
        (lambda: ctl.design("lqr", AX, BX, eta0=1.0), "no option 'eta0'"),
        (lambda: ctl.design("pid", AX, BX), "unknown controller"),
    ],
)
def test_design_errors_say_why(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_lqr_pid_with_unit_loops_is_the_lqr():
    unit = tuple(ctl.PIDGains(Kp=1.0, Ki=0.0, Kd=0.0) for _ in range(4))
    pid = ctl.lqr_pid(AX, BX, loops=unit)
    lqr = ctl.lqr(AX, BX)
    rng = np.random.default_rng(0)
    for k in range(10):
        s = rng.normal(size=4).tolist()
        assert pid(k * 1e-3, s, 0.7) == pytest.approx(lqr(k * 1e-3, s, 0.7), rel=1e-12)


# ---- closed loop on the MuJoCo model --------------------------------------------

_CACHE = {}


def _run(name, axis, disturbance=None, design_axis="x"):
    key = (name, axis, disturbance is not None, design_axis)
    if key not in _CACHE:
        m = build_model(PARAMS)
        ctrls = design_controllers(name, PARAMS, design_axis=design_axis, axes=(axis,))
        w = {axis: disturbance} if disturbance is not None else None
        traj = run_closed_loop(m, ctrls, duration=30.0, references={axis: 1.0}, matched_disturbance=w)
        _CACHE[key] = (traj, trajectory_metrics(traj)[axis])
    return _CACHE[key]


# Issue tolerances: times within 0.03 s, overshoot within 0.0005 m, MSE within 0.0005.
TOL = {"rise_time": 0.03, "settling_time": 0.03, "overshoot": 0.0005, "mse": 0.0005}


@pytest.mark.parametrize("name, axis", [("lqr", "x"), ("lqr", "y"), ("lqr-smc", "x")])
def test_step_response_matches_thesis(name, axis):
    _, got = _run(name, axis)
    for key, tol in TOL.items():
        assert got[key] == pytest.approx(thesis.NO_DISTURBANCE[(name, axis)][key], abs=tol), key


@pytest.mark.parametrize("axis", ["x", "y"])
def test_lqr_sinusoid_mse_matches_thesis(axis):
    _, got = _run("lqr", axis, SINE)
    assert got["mse"] == pytest.approx(thesis.SINUSOID[("lqr", axis)]["mse"], abs=TOL["mse"])


def test_smc_reaches_band_in_sigma0_over_eta0_and_stays():
    traj, _ = _run("lqr-smc", "x")
    sigma = traj.axis("x")["sigma"]
    eta0 = 1.0
    expected = abs(sigma[0]) / eta0
    # Band: one step of the classic law moves sigma by eta0 * dt = 1e-3; the
    # nonlinear plant and the ZOH widen the limit cycle by a few steps' worth.
    band = 5 * eta0 * 1e-3
    inside = np.nonzero(np.abs(sigma) < band)[0]
    t_reach = traj.t[inside[0]]
    assert t_reach == pytest.approx(expected, rel=0.05)
    assert np.abs(sigma[inside[0]:]).max() < band


def test_classic_smc_chatters_as_the_thesis_reports():
    traj, _ = _run("lqr-smc", "x")
    u = traj.axis("x")["force_command"][traj.t > 15]
    # Spec section 2: about 5e5 N peak to peak at 1 kHz (2 eta0 / |SB| = 4.8e5 N).
    assert u.max() - u.min() == pytest.approx(4.8e5, rel=0.1)


@pytest.mark.parametrize("variant", ["smc-boundary", "smc-twisting"])
@pytest.mark.parametrize("with_sine", [False, True])
def test_chattering_free_variants_keep_mse_and_stop_chattering(variant, with_sine):
    w = SINE if with_sine else None
    _, classic = _run("lqr-smc", "x", w)
    _, got = _run(variant, "x", w)
    assert got["mse"] == pytest.approx(classic["mse"], rel=0.03)  # issue: within 3 %
    assert got["u_total_variation"] * 1000 <= classic["u_total_variation"]  # issue: 1000x smaller


@pytest.mark.parametrize("variant", ["smc-boundary", "smc-twisting"])
def test_chattering_free_variants_on_y_with_own_design(variant):
    _, classic = _run("lqr-smc", "y", design_axis="own")
    _, got = _run(variant, "y", design_axis="own")
    assert got["mse"] == pytest.approx(classic["mse"], rel=0.03)
    assert got["u_total_variation"] * 1000 <= classic["u_total_variation"]


@pytest.mark.parametrize("axis", ["x", "y"])
def test_lqr_pid_keeps_the_thesis_ranking(axis):
    # Thesis section 4: LQR-PID stable on both axes, with a lower MSE than LQR
    # with no disturbance and with the sinusoid, a faster rise, and on x less
    # overshoot.
    for w in (SINE, None):  # the undisturbed runs are left in pid and lqr for the checks below
        traj, pid = _run("lqr-pid", axis, w)
        _, lqr = _run("lqr", axis, w)
        assert pid["mse"] < lqr["mse"]
        tail = traj.axis(axis)["position"][traj.t > 25]
        assert np.abs(tail - 1.0).max() < 0.2  # converging, not drifting away
    assert pid["settling_time"] is not None
    assert pid["rise_time"] < lqr["rise_time"]  # thesis: 6.333 s < 7.512 s (x), 5.988 s < 15.047 s (y)
    if axis == "x":  # thesis: 0.0215 m < 0.0544 m; on y it reports more overshoot than LQR (0.0290 > 0.0046)
        assert pid["overshoot"] < lqr["overshoot"]


def test_control_period_must_be_a_multiple_of_the_step():
    m = build_model()
    with pytest.raises(ValueError, match="integer multiple"):
        run_closed_loop(m, {}, duration=1.0, control_period=0.0015)


def test_slower_control_tick_holds_the_force():
    m = build_model()
    traj = run_closed_loop(m, design_controllers("lqr", PARAMS, axes=("x",)), duration=2.0, references={"x": 1.0}, control_period=0.01)
    u = traj.force_command[:, 0]
    assert np.all(u[1:10] == u[0]) and u[10] != u[0]


class _Runaway(ctl.Controller):
    def __call__(self, t, s, r):
        return 1e12 * s[1] + 1e9


class _NaN(ctl.Controller):
    def __call__(self, t, s, r):
        return float("nan") if t > 0.5 else 0.0


@pytest.mark.parametrize("controller", [_Runaway(), _NaN()])
def test_divergence_stops_the_run_and_says_when(controller):
    m = build_model()
    with pytest.raises(DivergenceError) as info:
        run_closed_loop(m, {"x": controller}, duration=5.0)
    assert 0 <= info.value.time <= 5.0
    assert "t =" in str(info.value)
