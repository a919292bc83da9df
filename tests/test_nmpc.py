"""The nonlinear MPC (controllers/nmpc.py): its model against the exact
pendulum, its answers against the linear MPC's where the two must agree,
its bounds, warm start and iteration cap, and a whole run."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from crane_mj.controllers import MPC, NMPC, AxisPlan
from crane_mj.plant.analytic import axis_matrices
from crane_mj.scenario import load_scenario

PARAMS = load_scenario(None).crane
M, m, g = PARAMS.driven_mass("x"), PARAMS.payload_mass, PARAMS.gravity
FORCE = 0.3 * (M + m)  # N: the realistic x drive's limit
OPTS = dict(force_limit=FORCE, speed_limit=1.5, max_sway=np.radians(5.0), Q=(2e9, 1e2, 5e11, 1e2), R=0.1,
            rate=10.0, horizon=3.0)
nmpc_module = sys.modules["crane_mj.controllers.nmpc"]


def _model(length):
    return axis_matrices(PARAMS.replace(rope_length=length), "x")


def _still_plan(goal, n=6000, dt=0.01):
    """A plan that says: be at ``goal``, at rest, with no force."""
    z = np.zeros(n)
    return AxisPlan(dt, z + goal, z, z, z, z, 0.0)


def _nmpc(plan, **kw):
    return NMPC(plan, _model, (M, m, g), None, **{**OPTS, **kw})


def _exact_step(x0, u, d, rope, period, force=FORCE):
    """The module docstring's equations, integrated to 1e-12 (the mass
    matrix solved numerically, not the model's closed-form inverse)."""
    fu, fp = force * (u + d[0]), force * d[1] * m / M

    def f(t, s):
        l, dl, ddl = rope[0] + rope[1] * t + 0.5 * rope[2] * t * t, rope[1] + rope[2] * t, rope[2]
        _, v, th, om = s
        mass = np.array([[M + m, m * l * np.cos(th)], [np.cos(th), l]])
        rhs = np.array([fu + fp - m * (-l * om**2 * np.sin(th) + 2 * dl * om * np.cos(th) + ddl * np.sin(th)),
                        fp * np.cos(th) / m - 2 * dl * om - g * np.sin(th)])
        acc = np.linalg.solve(mass, rhs)
        return [v, acc[0], om, acc[1]]

    return solve_ivp(f, (0.0, period), x0, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]


def _cases(n=12, seed=0):
    """Random states up to 30 deg of sway with the rope hoisting, inputs and disturbances."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x0 = np.array([rng.uniform(-5, 5), rng.uniform(-2, 2), np.radians(rng.uniform(-30, 30)), rng.uniform(-1, 1)])
        rope = np.array([rng.uniform(4, 20), rng.uniform(-0.5, 0.5), rng.uniform(-0.2, 0.2)])
        yield x0, rng.uniform(-1, 1), rng.uniform(-0.3, 0.3, 2), rope


def test_one_step_prediction_is_the_exact_pendulum_to_rk4s_error():
    errors = {}
    for substeps in (2, 4):
        step, _ = nmpc_module.pendulum_functions(M, m, g, 0.1, substeps, FORCE, 3)
        errors[substeps] = max(np.abs(np.asarray(step(x0, u, d, rope)).ravel() - _exact_step(x0, u, d, rope, 0.1)).max()
                               for x0, u, d, rope in _cases())
    # RK4 at 0.05 s on a 4-20 m pendulum: measured 1.2e-7 (m, m/s, rad, rad/s) over these
    # cases; a wrong term (a sign, l' or l'' dropped) gives 1e-4 or more.
    assert errors[2] < 3e-7
    # and its error is RK4's: halving the step divides it by about 2^4 (measured 18x-50x).
    assert errors[4] < errors[2] / 10


def test_the_linear_models_error_at_large_angle_is_what_the_nonlinear_one_removes():
    # The same exact step against the linear model's ZOH step at 25 deg: the
    # linear model is off by far more than the nonlinear one's RK4 error.
    step, _ = nmpc_module.pendulum_functions(M, m, g, 0.1, 2, FORCE, 3)
    x0, u, d, rope = np.array([0.0, 1.0, np.radians(25.0), 0.3]), 0.8, np.zeros(2), np.array([10.0, 0.0, 0.0])
    A, B = _model(10.0)
    E = scipy.linalg.expm(np.block([[A, B * FORCE], [np.zeros((1, 5))]]) * 0.1)
    exact = _exact_step(x0, u, d, rope, 0.1)
    linear = E[:4, :4] @ x0 + E[:4, 4] * u
    nonlinear = np.asarray(step(x0, u, d, rope)).ravel()
    assert np.abs(linear - exact).max() > 1e3 * np.abs(nonlinear - exact).max()


def test_the_linearisation_is_the_steps_derivative():
    N = 3
    step, lin = nmpc_module.pendulum_functions(M, m, g, 0.1, 2, FORCE, N)
    cases = list(_cases(N, seed=1))
    X = np.column_stack([c[0] for c in cases])
    U = np.array([[c[1] for c in cases]])
    d = cases[0][2]
    R = np.column_stack([c[3] for c in cases])
    Xn, A, B = (np.asarray(v) for v in lin(X, U, d, R))
    h = 1e-6
    for k in range(N):
        x0, u, rope = X[:, k], U[0, k], R[:, k]
        assert np.allclose(Xn[:, k], np.asarray(step(x0, u, d, rope)).ravel(), rtol=0, atol=1e-14)
        fd = np.column_stack([(np.asarray(step(x0 + h * e, u, d, rope)) - np.asarray(step(x0 - h * e, u, d, rope))).ravel()
                              / (2 * h) for e in np.eye(4)])
        fdu = (np.asarray(step(x0, u + h, d, rope)) - np.asarray(step(x0, u - h, d, rope))).ravel() / (2 * h)
        # Central differences at h = 1e-6: their own error about 1e-9.
        assert np.allclose(A[:, 4 * k:4 * k + 4], fd, rtol=0, atol=1e-7)
        assert np.allclose(B[:, k], fdu, rtol=0, atol=1e-7)


def _run_linear_plant(c, x0, seconds, length=10.0):
    """Closed loop on the exact ZOH discretisation of the linear model at the
    controller's period: (states, applied forces, each solve's largest unclipped force)."""
    A, B = _model(length)
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, 5))]]) * c.period)
    x, xs, us, peaks = np.array(x0, dtype=float), [], [], []
    for k in range(int(round(seconds / c.period))):
        u = c(k * c.period, tuple(x), 0.0, length)
        xs.append(x.copy())
        us.append(u)
        peaks.append(np.abs(c.planned_force).max())
        x = E[:4, :4] @ x + E[:4, 4] * u
    return np.array(xs), np.array(us), np.array(peaks)


def test_on_a_small_move_it_is_the_linear_mpc():
    # 0.5 m, under 0.6 deg of sway: the nonlinear terms are ~theta^3, so the two
    # MPCs (same weights, bounds, rate and horizon) must act alike. Measured:
    # forces within 0.19 % of the limit, positions within 0.26 mm.
    lin, nl = MPC(_still_plan(0.5), _model, **OPTS), _nmpc(_still_plan(0.5))
    xl, ul, _ = _run_linear_plant(lin, (0, 0, 0, 0), 30.0)
    xn, un, _ = _run_linear_plant(nl, (0, 0, 0, 0), 30.0)
    assert np.abs(ul - un).max() < 0.005 * FORCE
    assert np.abs(xl[:, 0] - xn[:, 0]).max() < 1e-3
    assert abs(xn[-1, 0] - 0.5) < 1e-4 and nl.misses == 0 and nl.last_error is None


def test_the_force_bound_holds_before_clipping_from_far_off():
    # 15 m from the plan's point with 2 deg of sway: the QP must saturate.
    c = _nmpc(_still_plan(15.0))
    x, us, peaks = _run_linear_plant(c, (0.0, 0.0, np.radians(2.0), 0.0), 40.0)
    assert np.isclose(np.abs(us).max(), FORCE)  # it used the whole drive
    # The QP's own input, unclipped: OSQP's polished answer meets the bound to
    # its tolerance (measured 5.8e-5 of the limit where a polish fell back to ADMM's).
    assert peaks.max() <= FORCE * (1 + 2e-4)
    assert abs(x[-1, 0] - 15.0) < 0.01 and abs(x[-1, 2]) < np.radians(0.01)


def test_the_speed_bound_is_soft_and_held():
    c = _nmpc(_still_plan(40.0), speed_limit=1.0)
    x, _, _ = _run_linear_plant(c, (0.0, 0.0, 0.0, 0.0), 50.0)
    # Soft: within 2 % of the limit (as the linear MPC's, the same slack penalty).
    assert 0.9 < np.abs(x[:, 1]).max() <= 1.02


def test_the_real_time_iteration_is_warm_started_from_the_last_solution(monkeypatch):
    c = _nmpc(_still_plan(15.0))
    seen = []
    real = NMPC._qp_step

    def spy(self, X, U, *args):
        seen.append((X.copy(), U.copy()))
        return real(self, X, U, *args)

    monkeypatch.setattr(NMPC, "_qp_step", spy)
    state = (0.0, 0.0, 0.0, 0.0)
    c(0.0, state, 0.0, 10.0)
    cold = len(seen)
    first_U = np.array(c.planned_force) / FORCE
    assert 1 < cold <= nmpc_module.COLD_ITERATIONS  # the first solve from the plan, iterated to convergence
    c(c.period, (0.01, 0.05, -0.002, -0.01), 0.0, 10.0)
    assert len(seen) == cold + 1  # then one QP per solve
    X, U = seen[-1]
    # Its linearisation point: the last input sequence shifted by one period (the last repeated),
    assert np.allclose(U, np.concatenate([np.clip(first_U[1:], -1, 1), np.clip(first_U[-1:], -1, 1)]), atol=1e-12)
    assert np.allclose(X[0], (0.01, 0.05, -0.002, -0.01))  # from the measured state
    assert c.iteration_counts == [cold, 1]


def test_the_iteration_cap_is_kept_and_convergence_stops_early():
    c = _nmpc(_still_plan(15.0), iterations=4)
    _run_linear_plant(c, (0.0, 0.0, np.radians(2.0), 0.0), 20.0)
    counts = np.array(c.iteration_counts[1:])
    assert counts.max() == 4  # the cap is reached while the input saturates and the iterate moves
    assert (counts < 4).mean() > 0.3  # and most solves converge before it (measured: 2 iterations each)
    # Here one warm OSQP stalls at its iteration budget on a QP a fresh one
    # solves (1575 iterations): it is set up afresh, and no solve is lost.
    assert c.fresh_starts >= 1 and c.misses == 0 and c.qp_failures == 0


def test_a_failing_solver_is_survived(monkeypatch):
    c = _nmpc(_still_plan(1.0))
    c(0.0, (0.0, 0.0, 0.0, 0.0), 0.0, 10.0)
    held = list(c._u)

    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(c._solver, "solve", broken)
    assert c(c.period, (0.0, 0.0, 0.0, 0.0), 0.0, 10.0) == held[1]  # the held plan's next input
    assert c.misses == 1 and "solver exploded" in c.last_error
    # and the next solve starts from that plan, shifted once more.
    monkeypatch.undo()
    c._solver = None
    c(2 * c.period, (0.0, 0.0, 0.0, 0.0), 0.0, 10.0)
    assert c.misses == 1 and c.iteration_counts[-1] == 1


def test_bad_options_say_what_is_allowed():
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="iterations must be a whole number >= 1"):
            _nmpc(_still_plan(0.0), iterations=bad)


def test_a_bad_scenario_option_is_one_line(capsys):
    from crane_mj.cli import main

    assert main(["run", "scripts/scenarios/realistic.toml", "--quiet", "--set", "controller.name=nmpc",
                 "--set", "controller.nmpc_iterations=0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "controller.nmpc_iterations must be positive, got 0" in err
    assert "Traceback" not in err


def test_without_drive_limits_it_says_which(capsys):
    from crane_mj.cli import main

    assert main(["run", "--quiet", "--set", "controller.name=nmpc", "--set", "reference.x=2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "controller.name = 'nmpc' needs drive_x.speed_limit" in err


@pytest.mark.slow
def test_realistic_with_its_gust_arrives():
    import crane_mj
    from crane_mj.analysis.metrics import payload_metrics

    sc = load_scenario("realistic", ["controller.name=nmpc", "sim.duration=25"])
    r = crane_mj.simulate(sc)
    p = payload_metrics(r.trajectory)
    # The linear MPC arrives at 18.60 s on it; the NMPC measured 18.63 s, 4.5 mm residual sway.
    assert p["time_to_50mm"] is not None and p["time_to_50mm"] < 19.2
    assert p["residual_sway_mm"] <= 20.0
    final = r.trajectory.columns
    assert abs(final["x"][-1] - 20.0) < 0.05 and abs(final["y"][-1] - 8.0) < 0.05
    assert np.isfinite(final["solve_ms_x"]).sum() == 251  # every 0.1 s, both ends


def _bench():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "scripts" / "bench_nmpc.py"
    spec = importlib.util.spec_from_file_location("bench_nmpc", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_the_benchmark_prints_both_mpcs_side_by_side(capsys):
    # Slow: seven designs, each with its planner's optimal-control solve. No timing is asserted (the script measures): the rows, their columns, and a bad case refused.
    bench = _bench()
    assert bench.main(["--cases", "realistic", "--duration", "1", "--loop", "--loop-seconds", "0.05",
                       "--repeats", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines if line.startswith("realistic (gust)")]
    assert [r[2] for r in rows] == ["mpc", "nmpc"] and all(len(r) == 12 for r in rows)
    assert all(r[3] == r[4] == "-" for r in rows)  # 1 s: not arrived, not stopped
    loops = {line[:26].strip(): line.split()[-2] for line in lines if line.startswith("  ")}
    assert set(loops) == {"bare mj_step", "closed loop lqr", "closed loop mpc", "closed loop nmpc"}
    assert loops["bare mj_step"] == "1.00x"
    with pytest.raises(SystemExit) as exc:
        bench.main(["--cases", "nowhere"])
    assert exc.value.code == 2 and "unknown nowhere" in capsys.readouterr().err
