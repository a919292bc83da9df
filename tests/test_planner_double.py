"""The planner and the MPC on a hook crane's double pendulum (controller.plan_model = "double", issue #27):
the OCP's model against the independently derived 6-state model, the plan at rest in both modes under
an independent integration, its bounds, the closed loops on MuJoCo against their single-pendulum
counterparts, and the single-pendulum path unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crane_mj.errors import UsageError
from crane_mj.plant.double import double_pendulum_matrices, mode_frequencies
from crane_mj.scenario import load_scenario
from crane_mj.sim import ocp, ocp_double, planner

#: A held-out hook crane (none of its numbers is a scenario's or a default): a 30 t trolley, a 2 t hook
#: on 7 m, a 6 t box (inertia 9e3 kg m^2) on 2.5 m slings, an 8 m move within 20 kN, 1 m/s, 0.4 m/s^2.
HELD_OUT = dict(distance=8.0, driven_mass=3.0e4, payload_mass=6.0e3, gravity=9.79, rope=((0.0, 7.0, 0.0, 0.0),),
                force_limit=2.0e4, speed_limit=1.0, accel_limit=0.4, hook_mass=2.0e3, sling_length=2.5,
                payload_inertia=9.0e3)


@pytest.fixture(scope="module")
def held_out_solution():
    p = ocp_double.DoubleAxisOCP(**HELD_OUT)
    return p, ocp_double.solve(p, planner._double_guesses(p))


def test_the_ocp_model_linearises_to_the_six_state_model():
    # The OCP's exact planar equations (d'Alembert, crane_mj.sim.ocp_double) at rest against the 6-state model,
    # derived apart (the Lagrangian's M and K, crane_mj.plant.double, itself held to MuJoCo to 1e-10). A sign
    # or a factor wrong in the Jacobians, the hoist terms or the inverse shows at first order.
    import casadi as ca

    p = ocp_double.DoubleAxisOCP(**HELD_OUT)
    rhs, _ = ocp_double.rhs_functions("none", ca)
    z, u = ca.SX.sym("z", 6), ca.SX.sym("u")
    f = ca.Function("f", [z, u], [rhs(z, u, 0.0, ocp_double.parameters(p))])
    jac = ca.Function("j", [z, u], [ca.jacobian(f(z, u), z), ca.jacobian(f(z, u), u)])
    A, B = (np.asarray(m) for m in jac(np.zeros(6), 0.0))
    A0, B0 = double_pendulum_matrices(p.driven_mass, p.hook_mass, p.payload_mass, 7.0, p.sling_length, p.gravity,
                                      p.payload_inertia)
    assert np.abs(A - A0).max() <= 1e-12 * np.abs(A0).max()  # both exact: rounding only
    assert np.abs(B - B0).max() <= 1e-12 * np.abs(B0).max()
    # Away from rest the pendulum's own nonlinearity: a 0.2 rad swing's restoring acceleration is sin, not the angle.
    state = np.array([0.0, 0.0, 0.2, 0.0, 0.0, 0.0])
    assert np.asarray(f(state, 0.0))[3, 0] == pytest.approx((A0 @ state)[3], rel=0.03)
    assert np.asarray(f(state, 0.0))[3, 0] != pytest.approx((A0 @ state)[3], rel=1e-3)


def _textbook(p: ocp_double.DoubleAxisOCP, command, t_nodes) -> np.ndarray:
    """The held commands integrated on the textbook Lagrangian of the double pendulum on a cart, written
    here in the absolute angles (M(q) q'' = f with M12 = (m1 + m2) l1 cos a1, M23 = m2 l1 l2 cos(a1 - a2),
    ...), independently of the OCP's Jacobian form, by scipy's DOP853 at 1e-11: the end
    [x, x', theta1, theta1', theta2 (relative), theta2']."""
    from scipy.integrate import solve_ivp

    M, m1, m2, g = p.driven_mass, p.hook_mass, p.payload_mass, p.gravity
    l1, l2, J = p.rope[0][1], p.sling_length, p.payload_inertia
    m12 = m1 + m2

    def f(_, y, u):
        _, a1, a2, v, w1, w2 = y
        c12, s12 = math.cos(a1 - a2), math.sin(a1 - a2)
        mass = np.array([[M + m12, m12 * l1 * math.cos(a1), m2 * l2 * math.cos(a2)],
                         [m12 * l1 * math.cos(a1), m12 * l1 ** 2, m2 * l1 * l2 * c12],
                         [m2 * l2 * math.cos(a2), m2 * l1 * l2 * c12, m2 * l2 ** 2 + J]])
        rhs = np.array([u + m12 * l1 * math.sin(a1) * w1 ** 2 + m2 * l2 * math.sin(a2) * w2 ** 2,
                        -m2 * l1 * l2 * s12 * w2 ** 2 - m12 * g * l1 * math.sin(a1),
                        m2 * l1 * l2 * s12 * w1 ** 2 - m2 * g * l2 * math.sin(a2)])
        return np.concatenate([[v, w1, w2], np.linalg.solve(mass, rhs)])

    y = np.zeros(6)
    for u, t0, t1 in zip(command, t_nodes[:-1], t_nodes[1:]):
        y = solve_ivp(f, (t0, t1), y, args=(u,), method="DOP853", rtol=1e-11, atol=1e-12).y[:, -1]
    x, a1, a2, v, w1, w2 = y
    return np.array([x, v, a1, w1, a2 - a1, w2 - w1])


def test_the_double_plan_is_at_rest_in_both_modes(held_out_solution):
    # The plan's held commands on the independently written model: the payload's sway amplitude at the
    # end, both modes (ocp_double.end_sway), below 0.1 mm (measured 0.024 mm: the solve's RK4 steps against
    # DOP853's; a tenth of the plan's own tolerance ocp.END_SWAY_TOLERANCE; a wrong sign or term of the
    # model leaves hundreds of mm, as the single pendulum's plan below), the cart at the goal.
    p, sol = held_out_solution
    z = _textbook(p, sol.command, sol.t_nodes)
    assert z[0] == pytest.approx(p.distance, abs=1e-4)  # as the sway: RK4 against DOP853
    assert abs(z[1]) < 1e-4
    sway = ocp_double.end_sway(p, z, sol.end)
    assert sway < 1e-4, sway
    # The single pendulum's plan of all the rope carries on the rope, run on the same model, is not at
    # rest: the second mode (and the first's shift by the slings) is outside its model.
    single = {k: v for k, v in HELD_OUT.items() if k not in ("hook_mass", "sling_length", "payload_inertia")}
    single["payload_mass"] = HELD_OUT["payload_mass"] + HELD_OUT["hook_mass"]
    s_sol = ocp.solve(ocp.AxisOCP(**single), planner._guesses(ocp.AxisOCP(**single)))
    assert ocp_double.end_sway(p, _textbook(p, s_sol.command, s_sol.t_nodes), s_sol.end) > 100 * sway
    w1, w2 = mode_frequencies(math.inf, p.hook_mass, p.payload_mass, 7.0, p.sling_length, p.gravity, p.payload_inertia)
    assert w2 > 2 * w1  # two distinct modes: the test means both


def test_the_double_plan_keeps_its_bounds(held_out_solution):
    # Force, speed and the cart's acceleration along the fine re-integration (8x the solve's steps), not only
    # at the nodes and mid-intervals where they are imposed: the force to IPOPT's tolerance, the speed to
    # 0.3 % (its bulge between bounded points, ocp.py's reason); the acceleration to 3 %: under a held force
    # the sling's swing pulls the cart within an interval (measured 2.4 % over between the bounded points).
    import casadi as ca

    p, sol = held_out_solution
    assert np.abs(sol.command).max() <= p.force_limit * (1 + 1e-8)
    assert np.abs(sol.states[1]).max() <= p.speed_limit * 1.003
    _, xdd = ocp_double.rhs_functions("none", ca)
    k = np.clip(np.searchsorted(sol.t_nodes, sol.t_fine, side="right") - 1, 0, len(sol.command) - 1)
    acc = np.array([float(xdd(sol.states[:, i], sol.command[k[i]], sol.t_fine[i], ocp_double.parameters(p)))
                    for i in range(0, sol.states.shape[1], 7)])
    assert np.abs(acc).max() <= p.accel_limit * 1.03
    # The bounds bind (else the test would not see them): the move is at the acceleration limit somewhere.
    assert np.abs(acc).max() >= 0.97 * p.accel_limit


def _run(controller, options=None):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))
    import payload_table

    return payload_table.measure(payload_table.scenario([], controller, "none", duration=32.0, options=options))


@pytest.fixture(scope="module")
def hook_heavy_runs():
    # The single MPC with its observer on is left out: its QP's soft bounds are far violated, OSQP runs
    # its 4000 iterations in most of its solves (527 of 801 in the table's run), the longest run of the
    # table by far; docs/payload.md has its row (never settles).
    return {name: _run(name) for name in ("planned", "planned-double", "mpc-double")} | {
        name + "-off": _run(name, {"payload_observer": 0.0}) for name in ("planned", "mpc")}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["planned", "mpc"])
def test_the_double_designs_leave_less_sway_on_the_hook_heavy_crane(hook_heavy_runs, name):
    # docs/payload.md's table, hook-heavy case (5 t hook, 3 m slings, 8 t payload), on a 32 s run: the
    # double designs leave 0.7 mm at the payload (below 2: the plan is at rest in both modes, what is left
    # is the feedback's creep). The single designs (on all the rope carries at the rope's end) leave 34 mm
    # with their payload observer off, their plan's second mode and first-mode error (measured 45-48x the
    # double's on the table's 40 s run: at least 10x), and never settle with it on (the default; it is the
    # single pendulum's and rings with the slings).
    double, single_off = hook_heavy_runs[name + "-double"], hook_heavy_runs[name + "-off"]
    assert double["payload_mm"] is not None and double["payload_mm"] < 2.0
    assert single_off["payload_mm"] > 10.0 * double["payload_mm"]
    assert double["time_to_50mm"] < single_off["time_to_50mm"]
    single = hook_heavy_runs.get(name)
    if single is not None:  # the planned tracker with its (single-pendulum) payload observer on, the default
        assert single["payload_mm"] is None or single["payload_mm"] > 10.0 * double["payload_mm"]


def test_plan_model_is_refused_where_it_does_not_fit():
    with pytest.raises(UsageError, match="set crane.hook_mass"):
        load_scenario("realistic", ["controller.name=planned", "controller.plan_model=double"])
    def hook(name, sets=(), **options):
        sc = load_scenario("hook_heavy", list(sets)).with_controller(name)
        return sc.replace(controller=sc.controller.replace(plan_model="double", **options))

    assert hook("mpc").controller.plan_model == "double"
    with pytest.raises(UsageError, match="plans to rest"):
        hook("planned", plan_objective="band")
    with pytest.raises(UsageError, match="hoist.target_length"):
        hook("mpc", ["hoist.target_length=8"])
    with pytest.raises(UsageError, match="sensing.sway_sensor"):
        hook("mpc", ["sensing.estimator=measured", "sensing.sway_sensor=camera"])
    with pytest.raises(UsageError, match="payload_observer"):
        hook("planned", payload_observer=6.0)
    with pytest.raises(UsageError, match="not an option"):
        hook("nmpc")


def test_the_single_path_is_unchanged_without_a_hook():
    # plan_model unset and "single" are one design: the same tracker, the same plan and gains, to the bit
    # (each designed after a warm-up design: a plan's first solve of a grid is CasADi's graph, later ones its
    # expanded form, which round differently at 1e-10).
    from crane_mj import controllers as ctl
    from crane_mj.sim.run import controllers_for

    base = ["controller.name=planned"]
    controllers_for(load_scenario("realistic", base))
    a = controllers_for(load_scenario("realistic", base))
    b = controllers_for(load_scenario("realistic", [*base, "controller.plan_model=single"]))
    for axis in ("x", "y"):
        assert type(a[axis]) is type(b[axis]) is ctl.PlannedTracker
        assert type(a[axis].plan) is ctl.AxisPlan
        assert np.array_equal(a[axis].plan.columns, b[axis].plan.columns)
        laws = [getattr(c[axis].law, "controllers", [c[axis].law]) for c in (a, b)]  # realistic.toml schedules
        assert [(list(k.K), k.ki) for k in laws[0]] == [(list(k.K), k.ki) for k in laws[1]]
    # On a hook crane too, unset is the single pendulum's tracker.
    laws = controllers_for(load_scenario("hook_heavy", []).with_controller("planned"))
    assert all(type(law) is ctl.PlannedTracker for law in laws.values())


def test_the_double_mpc_keeps_its_bounds_where_they_bind():
    # A 1 m set-point step (a plan held at the goal from t = 0) on the linear 6-state plant of the
    # hook-heavy crane, exact zero-order hold at 10 ms, with a 0.15 m/s speed limit: the unconstrained
    # optimum asks for more than the drive's 70 kN and more speed, so OSQP solves (its path, not the
    # shortcut's: 118 of 600 solves); every solve succeeds, the force never passes the limit by more than
    # OSQP's tolerance (EPS of the limit), the speed stays at its soft bound (measured 2e-5 over), and the
    # payload (x + (l1 + l2) theta1 + l2 theta2) comes to rest at the goal (0.12 mm, rates 4e-4).
    import scipy.linalg

    from crane_mj.controllers.mpc import EPS
    from crane_mj.controllers.mpc_double import mpc_double
    from crane_mj.controllers.planned import DoubleAxisPlan
    from crane_mj.plant.double import double_axis_matrices, double_payload_input, has_hook

    params = load_scenario("hook_heavy", []).crane
    assert has_hook(params)
    A, B = double_axis_matrices(params, "x")
    G = np.hstack([B, double_payload_input(params, "x")])
    z0 = np.zeros(200)
    plan = DoubleAxisPlan(0.01, z0 + 1.0, z0, z0, z0, z0, 0.0, z0, z0)
    limit, speed = 7.0e4, 0.15
    c = mpc_double(A, B, G, lambda *_: plan, (limit, speed))
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, 7))]]) * 0.01)
    z, forces, speeds = np.zeros(6), [], []
    for t in np.arange(0.0, 30.0, 0.01):
        forces.append(c(t, z[:4], 1.0, params.rope_length))
        u = min(max(forces[-1], -limit), limit)
        z = E[:6, :6] @ z + E[:6, 6] * u
        speeds.append(z[1])
    assert c.osqp_solves > 0 and c.misses == 0
    assert np.abs(forces).max() <= limit * (1 + 10 * EPS)
    assert np.abs(forces).max() >= limit * (1 - 10 * EPS)  # the bound binds
    assert speed * 0.999 <= np.abs(speeds).max() <= speed * 1.001  # soft: the slack's price keeps it at the bound
    payload = z[0] + (params.rope_length + params.sling_length) * z[2] + params.sling_length * z[4]
    assert payload == pytest.approx(1.0, abs=5e-4)
    assert np.abs(z[1:]).max() < 1e-3


def test_an_axis_that_is_not_binding_arrives_at_rest_at_the_given_time():
    # Objective "effort" (planner.plan_axes's plan of the axis that is not binding): 3 m of the held-out crane
    # in exactly 14 s, at the least squared force, both modes at rest on the textbook model (measured
    # 0.015 mm; a tenth of ocp.END_SWAY_TOLERANCE allowed, as above), far below the force bound (3.2 kN of 20).
    p = ocp_double.DoubleAxisOCP(**{**HELD_OUT, "distance": 3.0, "objective": "effort", "duration": 14.0})
    sol = ocp_double.solve(p, [planner._Stretched(g, 14.0) for g in planner._double_guesses(p)])
    assert sol.end == pytest.approx(14.0, rel=1e-12)
    z = _textbook(p, sol.command, sol.t_nodes)
    assert z[0] == pytest.approx(3.0, abs=1e-4)
    assert ocp_double.end_sway(p, z, sol.end) < 1e-4
    assert np.abs(sol.command).max() < 0.25 * p.force_limit
