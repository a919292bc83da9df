"""The LQR-PID structures (controllers/pid_structures.py): each reduces to the
LQR where that is true, the set-point weights and the EnI band act as their
definitions say, and the scenario's option names follow the controller's."""

import dataclasses

import numpy as np
import pytest

from crane_mj import controllers as ctl
from crane_mj.analysis.linear import run_linear
from crane_mj.controllers.pid_structures import ENI_RULES, STRUCTURES
from crane_mj.plant.analytic import axis_matrices
from crane_mj.scenario import CraneParams, resolve
from crane_mj.scenario.sections import Controller

AX, BX = axis_matrices(CraneParams(), "x")
K, _ = ctl.lqr_gain(AX, BX)
G = ctl.PIDGains
UNIT = tuple(G(Kp=1.0, Ki=0.0, Kd=0.0) for _ in range(4))
ZERO = tuple(G(Kp=0.0, Ki=0.0, Kd=0.0) for _ in range(4))
DT = 1e-3


@pytest.mark.parametrize("eni", ENI_RULES)
@pytest.mark.parametrize("structure", STRUCTURES)
def test_each_structure_with_unit_loops_is_the_lqr(structure, eni):
    # Unit loops (Kp = 1, Ki = Kd = 0) make every structure u = K e; "beside"
    # adds its PIDs to the LQR law, so there it is zero loops.
    loops = ZERO if structure == "beside" else UNIT
    pid, lqr = ctl.LQRPID(K, loops, structure=structure, eni=eni), ctl.lqr(AX, BX)
    rng = np.random.default_rng(1)
    for k in range(50):
        s = rng.normal(size=4).tolist()
        r = 0.7 if k < 25 else -2.0  # a second move: the band and latches change, the law must not
        # The cascade's K0/K1 * K1 regrouping costs a few roundings: 1e-12 relative.
        assert pid(k * DT, s, r) == pytest.approx(lqr(k * DT, s, r), rel=1e-12, abs=1e-9), (k, s)


def test_unit_loops_do_not_make_beside_the_lqr():
    # ...because there the PIDs add to K e: unit loops add e itself (N per m), a
    # difference of exactly sum(e).
    pid, lqr = ctl.LQRPID(K, UNIT, structure="beside"), ctl.lqr(AX, BX)
    s = (0.1, 0.2, 0.01, -0.02)
    assert pid(0.0, s, 1.0) - lqr(0.0, s, 1.0) == pytest.approx((1.0 - 0.1) - 0.2 - 0.01 + 0.02, rel=1e-6)


@pytest.mark.parametrize("eni", ["force", "position"])
def test_the_readable_cascade_is_the_fast_one(eni):
    # The shipped cascade (controllers/pid.py, one straight-line pass) and the
    # same structure written loop by loop (controllers/pid_structures.py) on a
    # whole thesis step: the same forces to rounding (1e-9 of the 1.3e5 N peak).
    class Readable(ctl.Controller):
        def reset(self):
            from crane_mj.controllers.pid_structures import structured_law

            self.law = structured_law(K, ctl.THESIS_PID, "cascade", eni)

        def __call__(self, t, s, r, l=None):
            return self.law(t, s, r, l)

    fast = run_linear(ctl.LQRPID(K, eni=eni), AX, BX, duration=20.0)["force"]
    slow = run_linear(Readable(), AX, BX, duration=20.0)["force"]
    assert np.abs(fast - slow).max() < 1e-9 * np.abs(fast).max()


def _with(loops, i, **changes):
    return tuple(dataclasses.replace(g, **changes) if j == i else g for j, g in enumerate(loops))


@pytest.mark.parametrize("structure", ["cascade", "parallel", "output"])
def test_setpoint_weight_b_scales_the_proportional_reference(structure):
    # Eq. 2.11: P acts on b r - y. At the first tick (no integral yet, the
    # derivative started at rest) the force moves by K0 Kp0 (b - 1) r, times the
    # velocity loop's Kp1 in the cascade (v_ref goes through it).
    loops = _with(ctl.THESIS_PID, 0, Kp=1.2)
    s, r, b = (0.2, 0.1, 0.01, -0.03), 1.5, 0.4
    u1 = ctl.LQRPID(K, loops, structure=structure)(0.0, s, r)
    ub = ctl.LQRPID(K, _with(loops, 0, b=b), structure=structure)(0.0, s, r)
    gain = {"cascade": K[0] * 1.2 * loops[1].Kp, "parallel": K[0] * 1.2, "output": 1.2 * K[0]}[structure]
    assert ub - u1 == pytest.approx(gain * (b - 1.0) * r, rel=1e-9)


@pytest.mark.parametrize("structure", ["cascade", "parallel"])
def test_setpoint_weight_c_zero_is_derivative_on_measurement(structure):
    # Eq. 2.12: D acts on c r - y through Kd N s/(s + N) (backward Euler). A set-point
    # step dr with the crane still: c = 0 gives no derivative kick, c = 1 one of
    # Kd N dr / (1 + N dt), the filter's first sample of a step (times K0, and Kp1
    # through the cascade).
    kd, n = 0.5, 20.0
    loops = _with(ctl.THESIS_PID, 0, Kd=kd, N=n)
    s, dr = (0.0, 0.0, 0.0, 0.0), 1.0
    kicks = {}
    for c in (1.0, 0.0):
        law = ctl.LQRPID(K, _with(loops, 0, c=c), structure=structure)
        law(0.0, s, 0.0)
        kicks[c] = law(DT, s, dr)
    no_d = ctl.LQRPID(K, _with(loops, 0, Kd=0.0), structure=structure)
    no_d(0.0, s, 0.0)
    base = no_d(DT, s, dr)
    gain = K[0] * (loops[1].Kp if structure == "cascade" else 1.0)
    assert kicks[0.0] == pytest.approx(base, rel=1e-12)
    assert kicks[1.0] - base == pytest.approx(gain * kd * n * dr / (1 + n * DT), rel=1e-9)


def _position_integrator_only(eni=0.2):
    return (G(Kp=0.0, Ki=1.0, Kd=0.0, EnI=eni), G(0.0, 0.0, 0.0), G(0.0, 0.0, 0.0), G(0.0, 0.0, 0.0))


@pytest.mark.parametrize("structure", ["cascade", "parallel"])
def test_the_eni_band_is_each_moves_own(structure):
    # Only a position integrator (Ki = 1, EnI = 20 %), the crane held where its
    # error is 10 % of the move: the weight is 1 - 0.1 / 0.2 = 1/2 whatever the
    # move's size, so the force grows at K0 * e * 1/2 per second.
    law = ctl.LQRPID(K, _position_integrator_only(), structure=structure)
    ticks = 1000
    # A 20 m move from rest at 0 (its size is measured from there), then the crane held 2 m short.
    law(0.0, (0.0, 0.0, 0.0, 0.0), 20.0)
    for k in range(1, ticks + 1):
        u = law(k * DT, (18.0, 0.0, 0.0, 0.0), 20.0)
    assert u == pytest.approx(K[0] * 2.0 * 0.5 * ticks * DT, rel=1e-9)
    # Then a 1 m move, from 18 m to 17 m, and the crane held at 17.1 m: 10 % again.
    law((ticks + 1) * DT, (18.0, 0.0, 0.0, 0.0), 17.0)
    base = law((ticks + 2) * DT, (17.1, 0.0, 0.0, 0.0), 17.0)
    for k in range(ticks + 3, 2 * ticks + 3):
        u = law(k * DT, (17.1, 0.0, 0.0, 0.0), 17.0)
    assert u - base == pytest.approx(K[0] * -0.1 * 0.5 * ticks * DT, rel=1e-6)


def test_the_eni_band_grows_through_a_ramped_move():
    # A set point ramped 0 -> 20 m over 20 s, then held; the crane at 90 % of the
    # way after it: the band is the whole 20 m move, as for a step.
    law = ctl.LQRPID(K, _position_integrator_only())
    ramp = 20_000
    for k in range(ramp + 1):
        law(k * DT, (0.0, 0.0, 0.0, 0.0), 20.0 * k / ramp)
    before = law((ramp + 1) * DT, (18.0, 0.0, 0.0, 0.0), 20.0)
    after = law((ramp + 1001) * DT, (18.0, 0.0, 0.0, 0.0), 20.0)
    assert after - before == pytest.approx(K[0] * 2.0 * 0.5 * 1000 * DT, rel=1e-6)


@pytest.mark.parametrize("eni,weight", [("force", 0.5), ("position", 0.5), ("off", 1.0)])
def test_eni_rules_weigh_the_velocity_integral_as_defined(eni, weight):
    # A velocity integrator (Ki = 1, EnI = 50 %) in the parallel structure, the
    # crane moving at a speed whose force K1 v is a quarter of the 1 m band's
    # K0 and its position 25 % short: force rule 1 - 0.25/0.5, position rule
    # 1 - 0.25/0.5 too (|K0 e0| = K0/4), off 1.
    loops = (G(0.0, 0.0, 0.0), G(Kp=0.0, Ki=1.0, Kd=0.0, EnI=0.5), G(0.0, 0.0, 0.0), G(0.0, 0.0, 0.0))
    v = 0.25 * abs(K[0] / K[1])
    law = ctl.LQRPID(K, loops, structure="parallel", eni=eni)
    law(0.0, (0.0, 0.0, 0.0, 0.0), 1.0)  # the move: 1 m from 0
    u = [law(k * DT, (0.75, v, 0.0, 0.0), 1.0) for k in range(1, 101)]
    assert u[-1] - u[0] == pytest.approx(K[1] * -v * weight * 99 * DT, rel=1e-9)


def test_latch_integrates_fully_once_inside_its_band():
    # Outside the band (|K0 e0| > EnI band) it does not integrate; once the error
    # has been inside, it integrates at full weight, even outside again.
    law = ctl.LQRPID(K, _position_integrator_only(), structure="parallel", eni="latch")
    law(0.0, (0.0, 0.0, 0.0, 0.0), 1.0)
    out = [law(k * DT, (0.5, 0.0, 0.0, 0.0), 1.0) for k in range(1, 50)]
    assert out[-1] == out[0] == 0.0  # 0.5 m short of a 1 m move: outside the 20 % band
    law(50 * DT, (0.9, 0.0, 0.0, 0.0), 1.0)  # inside: the latch closes
    u = [law(k * DT, (0.5, 0.0, 0.0, 0.0), 1.0) for k in range(51, 101)]
    assert u[-1] - u[0] == pytest.approx(K[0] * 0.5 * 49 * DT, rel=1e-9)


def test_scenario_options_name_the_controllers_structures_and_rules():
    fields = {f.name: f for f in dataclasses.fields(Controller)}
    assert fields["structure"].metadata["choices"] == STRUCTURES
    assert fields["eni"].metadata["choices"] == ENI_RULES
    sc = resolve(({"controller": {"name": "lqr-pid", "structure": "parallel", "eni": "latch"}}, "test"))
    assert sc.controller.options() == {"structure": "parallel", "eni": "latch"}
    from crane_mj.sim.run import controllers_for

    c = controllers_for(sc)["x"]
    assert (c.structure, c.eni) == ("parallel", "latch")


def test_unknown_structure_is_refused_naming_the_allowed():
    with pytest.raises(ValueError, match="structure must be one of cascade, cascade-inner"):
        ctl.lqr_pid(AX, BX, structure="series")
    with pytest.raises(ValueError, match="EnI rule must be one of force, position, latch, off"):
        ctl.lqr_pid(AX, BX, eni="adaptive")


def _script(name):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_search_measures_the_rms_relative_distance_to_all_fourteen_figures():
    ps = _script("pid_search")
    figures = {f: ps.thesis_figure(*f) for f in ps.FIGURES}
    assert len(figures) == 14 and ps.fit_measure(figures) == 0.0
    # One figure 50 % off: sqrt(0.5^2 / 14); one missing (never settles): sqrt(1 / 14).
    off = {**figures, ("none", "x", "mse"): 1.5 * figures[("none", "x", "mse")]}
    assert ps.fit_measure(off) == pytest.approx(0.5 / np.sqrt(14), rel=1e-12)
    gone = {**figures, ("none", "y", "settling_time"): None}
    assert ps.fit_measure(gone) == pytest.approx(1 / np.sqrt(14), rel=1e-12)
