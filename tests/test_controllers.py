"""Controller designs against closed forms and the thesis, and the closed
loop on MuJoCo (through scenarios, as every run is made).

Every tolerance says what was achieved when it was set and why its margin is
what it is; the closed-loop figures are deterministic (same MuJoCo, same inputs).
"""

import math

import numpy as np
import pytest

from crane_mj import controllers as ctl
from crane_mj import thesis
from crane_mj.controllers.lqr import THESIS_Q, THESIS_R
from crane_mj.analysis.simulate import simulate
from crane_mj.errors import DivergenceError, UsageError
from crane_mj.plant import build_model, plant_from_scenario
from crane_mj.plant.analytic import axis_matrices
from crane_mj.scenario import CraneParams, resolve
from crane_mj.sim.inputs import inputs_from_scenario
from crane_mj.sim.loop import run_closed_loop

PARAMS = CraneParams()
AX, BX = axis_matrices(PARAMS, "x")
DT = 1e-3  # the thesis's 1 kHz loop: one sample

# A chain of four integrators, x1' = x2, x2' = x3, x3' = x4, x4' = u: the
# 4-state model whose LQR and sliding surface have closed forms.
A4 = np.diag([1.0, 1.0, 1.0], 1)
B4 = np.array([[0.0], [0.0], [0.0], [1.0]])


#: Half a unit of the 4th decimal: the precision of every figure the thesis
#: prints with 4 decimals (gains, M, S, overshoot, MSE).
PRINTED = 0.5e-4


# ---- designs against closed forms -------------------------------------------


@pytest.mark.parametrize("q, r", [(1.0, 1.0), (16.0, 0.25), (5e8, 0.1)])
def test_lqr_of_a_quadruple_integrator_is_the_butterworth_design(q, r):
    # Q = diag(q, 0, 0, 0), R = r on 1/s^4: the symmetric root locus puts the
    # closed-loop poles on the 4th-order Butterworth pattern of radius
    # w = (q/r)^(1/8), so K holds the Butterworth polynomial's coefficients
    # s^4 + a w s^3 + (2 + sqrt 2) w^2 s^2 + a w^3 s + w^4, a = sqrt(4 + 2 sqrt 2);
    # K[0] = w^4 = sqrt(q/r), the scalar integrator's LQR gain.
    K, poles = ctl.lqr_gain(A4, B4, Q=(q, 0.0, 0.0, 0.0), R=r)
    w = (q / r) ** 0.125
    a = math.sqrt(4.0 + 2.0 * math.sqrt(2.0))
    # Achieved 2.8e-14 relative (scipy's Riccati solver); 1e-12 is ~35x.
    np.testing.assert_allclose(K, [w**4, a * w**3, (2.0 + math.sqrt(2.0)) * w**2, a * w], rtol=1e-12)
    butterworth = w * np.exp(1j * np.pi * (2 * np.arange(1, 5) + 3) / 8)
    # Achieved 1.6e-14 w; 1e-12 w.
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(butterworth), rtol=0, atol=1e-12 * w)


@pytest.mark.parametrize("axis", ["x", "y"])
@pytest.mark.parametrize("Q, R", [(THESIS_Q, THESIS_R), ((1e6, 1e3, 1e9, 1e4), 2.0)])
def test_lqr_position_gain_is_sqrt_q1_over_r(axis, Q, R):
    # The crane's A has a zero first column (the position feeds nothing), so
    # the (1,1) entry of A^T P + P A - P B B^T P / R + Q = 0 reduces to
    # (B^T P)_1^2 / R = q_1: K[0] = sqrt(q_1 / R), whatever the masses.
    A, B = axis_matrices(PARAMS, axis)
    K, _ = ctl.lqr_gain(A, B, Q=Q, R=R)
    # Achieved 4.5e-14 relative; 1e-12 is ~20x.
    assert K[0] == pytest.approx(math.sqrt(Q[0] / R), rel=1e-12)


@pytest.mark.parametrize("roots", [(-1.0, -2.0, -3.0), (-0.5, -1.0, -4.0)])
def test_sliding_surface_of_an_inverse_lqr_weight_places_its_poles(roots):
    # On the quadruple integrator the reduced problem is the LQR of the 3-chain
    # x1..x3 with x4 as input and weights (q1, q2, q3; q4 = 1). Its closed-loop
    # polynomial p = s^3 + a2 s^2 + a1 s + a0 obeys p(s) p(-s) = -s^6 +
    # q3 s^4 - q2 s^2 + q1, i.e. q1 = a0^2, q2 = a1^2 - 2 a0 a2, q3 = a2^2 - 2 a1:
    # weights built from chosen roots must give back those roots, and the
    # surface sigma = -(a0 x1 + a1 x2 + a2 x3 + x4) (T's last row is -B^T/|B| = -e4).
    a2, a1, a0 = np.poly(roots)[1:]
    Qs = (a0**2, a1**2 - 2 * a0 * a2, a2**2 - 2 * a1, 1.0)
    T, M, S = ctl.sliding_surface(A4, B4, Qs=Qs)
    # Achieved 1.8e-14 on entries up to 11; 1e-12 absolute.
    np.testing.assert_allclose(S, -np.array([a0, a1, a2, 1.0]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.sort(ctl.sliding_poles(A4, B4, Qs=Qs).real), np.sort(roots), rtol=0, atol=1e-12)
    np.testing.assert_allclose(ctl.sliding_poles(A4, B4, Qs=Qs).imag, 0.0, atol=1e-12)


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
        # One rounding of a 4-term dot product; 1e-12 relative.
        assert smc.sigma == pytest.approx(sigma, rel=1e-12)
        rate = smc.S @ (AX @ x + BX.ravel() * u)
        # The equivalent control cancels S A x (~1e0) to leave ~eta0: 1e-9 relative covers that cancellation.
        assert rate == pytest.approx(-(eta0 + eta1 * abs(smc.SB)) * np.sign(sigma), rel=1e-9)


def _state_with_sigma(S, sigma, r, rng):
    """A random state whose sliding variable S (x - [r, 0, 0, 0]) is ``sigma``."""
    x = rng.normal(size=4) * [1.0, 0.1, 0.05, 0.05]
    e = x - [r, 0, 0, 0]
    x[3] += (sigma - S @ e) / S[3]
    return x


@pytest.mark.parametrize("eta0, eta1", [(1.0, 0.0), (2.0, 5e2)])
def test_boundary_layer_law_gives_the_saturated_reaching_law(eta0, eta1):
    # sign(sigma) replaced by sat(sigma / phi): inside the layer sigma decays
    # as a first-order lag with time constant phi / (eta0 + eta1 |SB|).
    phi = 0.01
    smc = ctl.smc_boundary(AX, BX, eta0=eta0, eta1=eta1, phi=phi)
    gain = eta0 + eta1 * abs(smc.SB)
    rng = np.random.default_rng(2)
    for target in (-3.0 * phi, -0.5 * phi, 0.0, 0.2 * phi, 0.9 * phi, 2.0 * phi):
        r = rng.normal()
        x = _state_with_sigma(smc.S, target, r, rng)
        u = smc(0.0, x.tolist(), r)
        rate = smc.S @ (AX @ x + BX.ravel() * u)
        # As the classic law: the cancellation of S A x leaves ~gain * 1e-16 / phi.
        assert rate == pytest.approx(-gain * np.clip(smc.sigma / phi, -1.0, 1.0), rel=1e-9, abs=1e-12)


def test_explicit_super_twisting_is_the_textbook_law():
    # nu = -k1 |sigma|^(1/2) sign(sigma) + z, z' = -k2 sign(sigma) by forward
    # Euler; on the design model d sigma / dt = nu.
    k1, k2 = 1.5, 1.1
    st = ctl.smc_twisting(AX, BX, k1=k1, k2=k2, discretization="explicit")
    rng = np.random.default_rng(3)
    z = 0.0
    prev_sign = 0.0
    for k, target in enumerate((0.2, 0.15, -0.05, -0.3)):
        x = _state_with_sigma(st.S, target, 0.5, rng)
        u = st(k * DT, x.tolist(), 0.5)
        rate = st.S @ (AX @ x + BX.ravel() * u)
        if k >= 2:  # z holds the sum of the previous ticks' -k2 sign(sigma) h
            z -= k2 * prev_sign * DT
        assert rate == pytest.approx(-k1 * math.sqrt(abs(target)) * math.copysign(1.0, target) + z, rel=1e-9)
        prev_sign = math.copysign(1.0, target)


# ---- designs against the thesis's printed numbers ------------------------------


def test_lqr_gain_matches_thesis_eq_3_14():
    K, poles = ctl.lqr_gain(AX, BX)
    # Printed as [0.0707, 0.2509, -1.8549, -0.9979] x 1e6: half a unit of the
    # 4th decimal of the multiplied-out 1e6 is 50 N per unit (achieved 39.5).
    np.testing.assert_allclose(K, thesis.LQR_K, rtol=0, atol=PRINTED * 1e6)
    assert np.all(np.real(poles) < 0)


def test_sliding_surface_matches_thesis_eq_3_26_3_27():
    T, M, S = ctl.sliding_surface(AX, BX)
    # Printed to 4 decimals: half a unit of the 4th (achieved 4.6e-5 on M[0], 3.9e-5 on S).
    np.testing.assert_allclose(M, thesis.SMC_M, rtol=0, atol=PRINTED)
    np.testing.assert_allclose(S, thesis.SMC_S, rtol=0, atol=PRINTED)
    # T is orthogonal and puts B into regular form with the thesis's last
    # row. Achieved 3.2e-17, 3.3e-17 (relative to |B|) and 1.4e-17: rounding
    # of a Householder QR; 1e-15 is ~30x.
    np.testing.assert_allclose(T @ T.T, np.eye(4), rtol=0, atol=1e-15)
    TB = T @ BX
    assert np.abs(TB[:3]).max() < 1e-15 * np.abs(BX).max() and TB[3, 0] != 0
    np.testing.assert_allclose(T[-1], -BX.ravel() / np.linalg.norm(BX), rtol=0, atol=1e-15)


@pytest.mark.parametrize("masses", [(200_000.0, 40_000.0), (1_000.0, 40_000.0), (1e7, 5_000.0)])
def test_sliding_surface_does_not_depend_on_the_mass(masses):
    # Spec section 2 step 4: the same S for any driven mass. Exactly: the
    # mass enters A only through (m_p g / M) [0, 1, 0, -1/l]^T e3^T, which
    # lies in the range of B, and B's direction does not depend on M.
    bridge, trolley = masses
    p = CraneParams(bridge_mass=bridge, trolley_mass=trolley)
    _, _, Sx = ctl.sliding_surface(AX, BX)
    for axis in ("x", "y"):
        _, _, S = ctl.sliding_surface(*axis_matrices(p, axis))
        # Achieved 6.2e-13 relative (M = 41 t, the worst conditioned); 1e-11 is ~16x.
        np.testing.assert_allclose(S, Sx, rtol=1e-11)
    poles = np.sort_complex(ctl.sliding_poles(AX, BX))
    # Printed to 3 decimals (spec section 2): half a unit of the 3rd.
    np.testing.assert_allclose(poles, np.sort_complex([-0.517, -0.445 + 0.540j, -0.445 - 0.540j]), rtol=0, atol=5e-4)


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
        (lambda: ctl.GainScheduled([3.0, 3.0], [ctl.lqr(AX, BX)] * 2), "increase"),
        (lambda: ctl.GainScheduled([3.0], [ctl.lqr(AX, BX)]), "at least two"),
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
        # The cascade's K0/K1 * K1 regrouping costs a few roundings; 1e-12 relative.
        assert pid(k * DT, s, 0.7, 10.0) == pytest.approx(lqr(k * DT, s, 0.7, 10.0), rel=1e-12)


def test_gain_schedule_blends_the_designs_linearly_in_rope_length():
    # The rope length now comes with every call (the loop passes it).
    lengths = [3.0, 10.0, 20.0]
    designs = [ctl.lqr(*axis_matrices(PARAMS.replace(rope_length=l), "x")) for l in lengths]
    sched = ctl.GainScheduled(lengths, designs)
    s = (0.3, 0.1, 0.02, -0.01)
    u = [c(0.0, s, 1.0) for c in designs]
    assert len({round(v, 6) for v in u}) == 3  # the grid's designs really differ
    # On the grid: exactly that design (weight 0 or 1 multiplies the other).
    assert sched(0.0, s, 1.0, 3.0) == u[0]
    assert sched(0.0, s, 1.0, 10.0) == pytest.approx(u[1], rel=1e-15)
    assert sched(0.0, s, 1.0, 20.0) == pytest.approx(u[2], rel=1e-15)
    # Between: linear in the length (6.5 m is halfway between 3 and 10, 12.5 m a quarter of 10..20).
    assert sched(0.0, s, 1.0, 6.5) == pytest.approx(0.5 * u[0] + 0.5 * u[1], rel=1e-14)
    assert sched(0.0, s, 1.0, 12.5) == pytest.approx(0.75 * u[1] + 0.25 * u[2], rel=1e-14)
    # Outside: the nearest design alone.
    assert sched(0.0, s, 1.0, 1.0) == u[0] and sched(0.0, s, 1.0, 40.0) == pytest.approx(u[2], rel=1e-15)
    with pytest.raises(ValueError, match="rope length"):
        sched(0.0, s, 1.0)


# ---- closed loop on the MuJoCo model ----------------------------------------------

_CACHE = {}


def _scenario(name, axis, case="none", design_axis="x", **sections):
    """The thesis's protocol: a 1 m step on ``axis`` from rest at t = 0, 30 s,
    RK4 at 1 ms, ``case`` ("none" or "sine") in that axis's input path."""
    layer = {
        "reference": {"x": 1.0 if axis == "x" else 0.0, "y": 1.0 if axis == "y" else 0.0},
        "controller": {"name": name, "design_axis": design_axis},
        "sim": {"duration": 30.0, "timestep": 1e-3, "integrator": "RK4"},
    }
    if case == "sine":
        layer["disturbance"] = {"kind": "sine", "axes": [axis], "amplitude": thesis.SINE_AMPLITUDE,
                                "frequency": thesis.SINE_FREQUENCY}
    for section, table in sections.items():
        layer.setdefault(section, {}).update(table)
    return resolve((layer, "test"))


def _run(name, axis, case="none", design_axis="x"):
    """(trajectory, metrics of ``axis``) of a thesis-protocol run, cached."""
    key = (name, axis, case, design_axis)
    if key not in _CACHE:
        result = simulate(_scenario(name, axis, case, design_axis))
        _CACHE[key] = (result.trajectory, result.metrics[axis])
    return _CACHE[key]


@pytest.mark.parametrize("case, name, axis", thesis.REPRODUCED)
def test_reproduced_figures_match_thesis(case, name, axis):
    _, got = _run(name, axis, case)
    # The project's tolerance (thesis.TOLERANCE, the one table). Achieved on
    # the times: LQR within 1 ms of the thesis, SMC's rise 6 ms early (its
    # eta0 = 1 is ours: the thesis gives none).
    devs = thesis.deviations(case, name, axis, got)
    assert devs and all(within for _, _, within in devs.values()), devs
    # Beyond the project's tolerance (thesis.TOLERANCE): overshoot and MSE
    # agree with every digit the thesis prints, half a unit of its 4th decimal
    # (achieved 4.0e-5 at worst: LQR y's overshoot 0.00456 against 0.0046).
    for metric in ("overshoot", "mse"):
        if metric in devs:
            assert abs(devs[metric][0]) <= PRINTED, (metric, devs[metric])


def test_smc_on_y_with_the_x_design_gives_the_linear_models_mse():
    # Spec section 4: the thesis prints its x figures (MSE 0.0871) for SMC on y;
    # the linear model gives 0.0837. Achieved 0.08370 (1.7e-6 off), so within
    # half a unit of the 4th decimal, and clearly not the printed 0.0871.
    _, got = _run("lqr-smc", "y")
    assert got["mse"] == pytest.approx(thesis.LINEAR_SMC_Y_MSE, abs=PRINTED)
    assert abs(got["mse"] - thesis.NO_DISTURBANCE[("lqr-smc", "y")]["mse"]) > thesis.TOLERANCE["mse"]


def test_smc_reaches_the_surface_at_the_reaching_rate_and_stays():
    traj, _ = _run("lqr-smc", "x")
    sigma = traj["sigma_x"]
    eta0 = 1.0
    # The classic law gives d sigma/dt = -eta0 sign(sigma) on the design
    # model: |sigma| falls from |sigma(0)| to the band in (|sigma(0)| - band) / eta0.
    # Band: one step of that law, eta0 dt = 1e-3; after reaching it the
    # discrete limit cycle stays inside (achieved 6.6e-4).
    band = eta0 * DT
    inside = np.nonzero(np.abs(sigma) < band)[0]
    t_reach = traj.t[inside[0]]
    # Achieved 0.5 ms late (the first sample after the crossing); one sample.
    assert t_reach == pytest.approx((abs(sigma[0]) - band) / eta0, abs=DT)
    assert np.abs(sigma[inside[0]:]).max() < band


def test_classic_smc_chatters_as_the_thesis_reports():
    traj, _ = _run("lqr-smc", "x")
    u = traj["u_cmd_x"][traj.t > 15]
    smc = ctl.lqr_smc(AX, BX)
    # Spec section 2: about 5e5 N peak to peak at 1 kHz. The switching term
    # flips between +-eta0 / |SB|: 2 eta0 / |SB| = 4.776e5 N; the equivalent
    # control drifts by ~500 N over t > 15 s (achieved 1.0e-3 relative); 1e-2.
    assert u.max() - u.min() == pytest.approx(2 * smc.eta0 / abs(smc.SB), rel=1e-2)
    # ... switching at the loop's rate: the force's step changes sign at every
    # sample (achieved: all of them), a period-2 limit cycle.
    flips = np.mean(np.diff(np.sign(np.diff(u))) != 0)
    assert flips >= 0.99


# Issue tolerances for the chattering-free variants: MSE within 3 % of the
# classic law's, and the force's total variation 1000x smaller.
# Achieved: MSE within 0.07 % (boundary) and 1.9 % (super-twisting) of the
# classic law's; total variation 2.9e4 to 4.2e4 times smaller.
VARIANT_MSE_REL = 0.03
VARIANT_TV_RATIO = 1000


@pytest.mark.parametrize("variant", ["smc-boundary", "smc-twisting"])
@pytest.mark.parametrize("case", ["none", "sine"])
def test_chattering_free_variants_keep_mse_and_stop_chattering(variant, case):
    _, classic = _run("lqr-smc", "x", case)
    _, got = _run(variant, "x", case)
    assert got["mse"] == pytest.approx(classic["mse"], rel=VARIANT_MSE_REL)
    assert got["u_total_variation"] * VARIANT_TV_RATIO <= classic["u_total_variation"]


@pytest.mark.parametrize("variant", ["smc-boundary", "smc-twisting"])
def test_chattering_free_variants_on_y_with_own_design(variant):
    _, classic = _run("lqr-smc", "y", design_axis="own")
    _, got = _run(variant, "y", design_axis="own")
    assert got["mse"] == pytest.approx(classic["mse"], rel=VARIANT_MSE_REL)
    assert got["u_total_variation"] * VARIANT_TV_RATIO <= classic["u_total_variation"]


@pytest.mark.parametrize("axis", ["x", "y"])
def test_lqr_pid_keeps_the_thesis_ranking(axis):
    # Thesis section 4: LQR-PID stable on both axes, with a lower MSE than LQR
    # with no disturbance and with the sinusoid, a faster rise, and on x less
    # overshoot.
    for case in ("sine", "none"):  # the undisturbed runs are left in pid and lqr for the checks below
        traj, pid = _run("lqr-pid", axis, case)
        _, lqr = _run("lqr", axis, case)
        assert pid["mse"] < lqr["mse"]
        tail = traj[axis][traj.t > 25]
        assert np.abs(tail - 1.0).max() < 0.2  # converging, not drifting away
    assert pid["settling_time"] is not None
    assert pid["rise_time"] < lqr["rise_time"]  # thesis: 6.333 s < 7.512 s (x), 5.988 s < 15.047 s (y)
    if axis == "x":  # thesis: 0.0215 m < 0.0544 m; on y it reports more overshoot than LQR (0.0290 > 0.0046)
        assert pid["overshoot"] < lqr["overshoot"]


def test_control_period_must_be_a_multiple_of_the_step():
    with pytest.raises(UsageError, match="whole number of sim.timestep"):
        resolve(({"sim": {"control_period": 0.0015}}, "test"))


def test_slower_control_tick_holds_the_force():
    sc = _scenario("lqr", "x", sim={"duration": 2.0, "control_period": 0.01})
    u = simulate(sc).trajectory["u_cmd_x"]
    # Ten 1 ms steps per tick: held for samples 0..9, a new value at sample 10.
    assert np.all(u[1:10] == u[0]) and u[10] != u[0]
    assert np.all(u[11:20] == u[10])


class _Runaway(ctl.Controller):
    def __call__(self, t, s, r, l=None):
        return 1e12 * s[1] + 1e9


class _NaN(ctl.Controller):
    def __call__(self, t, s, r, l=None):
        return float("nan") if t > 0.5 else 0.0


def _run_raw(controller, duration=5.0):
    sc = _scenario("none", "x", sim={"duration": duration})
    plant = plant_from_scenario(sc)
    return run_closed_loop(build_model(plant), plant, {"x": controller}, inputs_from_scenario(sc, plant))


@pytest.mark.parametrize("controller", [_Runaway(), _NaN()])
def test_divergence_stops_the_run_and_says_when(controller):
    with pytest.raises(DivergenceError) as info:
        _run_raw(controller)
    assert 0 <= info.value.time <= 5.0
    assert f"t = {info.value.time:.3f} s" in str(info.value)
    if isinstance(controller, _NaN):
        # The first tick with t > 0.5 s, to the sample.
        assert info.value.time == pytest.approx(0.501, abs=1e-9)


@pytest.mark.parametrize("params", [dict(), dict(payload_mass=30_000.0, rope_length=6.0), dict(bridge_mass=60_000.0)])
@pytest.mark.parametrize("axis", ["x", "y"])
def test_lqr_gain_is_python_controls(params, axis):
    # Our design calls scipy's Riccati solver directly (python-control's
    # import costs 0.8 s); python-control's lqr is the reference.
    import control as ct

    from crane_mj.plant.analytic import axis_matrices
    from crane_mj.scenario import CraneParams

    A, B = axis_matrices(CraneParams(**params), axis)
    K, poles = ctl.lqr_gain(A, B)
    K_ref, _, poles_ref = ct.lqr(A, B, np.diag(THESIS_Q), THESIS_R)
    # Both solve the same Riccati equation with the same scipy routine: 1e-12 relative.
    np.testing.assert_allclose(K, np.asarray(K_ref).ravel(), rtol=1e-12)
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(np.asarray(poles_ref)), rtol=1e-9)
