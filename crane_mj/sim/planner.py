"""Minimum-time travel with zero residual sway: the plan the planned
tracker and the MPC follow.

Each axis's move is a minimum-time optimal-control problem
(crane_mj.sim.ocp: CasADi + IPOPT, direct multiple shooting): the exact
planar pendulum on a moving pivot with the hoist's known rope plan
(:func:`crane_mj.sim.inputs.hoist_plan`; its l' and l'' enter the
equations), the drive's lag and the scenario's friction (smoothed), bounds
on the force (its share ``plan_force_fraction`` of the drive's limit),
speed (``plan_speed_fraction``) and acceleration, free final time, rest to
rest. ``objective = "band"`` minimises instead the time after which the
payload stays within ``band`` of the goal. The axis that is not binding is
planned again to arrive with the binding one at the least squared force.

The solve is warm-started from the closed forms of a constant rope
(:func:`closed_form_move`): a constant acceleration over whole pendulum
periods (bang-coast-bang), or a ZV-shaped rectangle; if IPOPT does not
converge from one, the next is tried. The bang-coast-bang closed form is the
tests' oracle: where the acceleration bound binds it is the optimum; where
the force binds the OCP beats it (it shapes the payload's acceleration).

The axes are planned apart: in eq. 3.1 the sway of one axis enters the
other's only through products of both angles (below 1e-3 of the terms kept
at the few degrees of a planned move).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..controllers.planned import AxisPlan, DoubleAxisPlan
from ..errors import UsageError
from ..scenario import Scenario, check_axis
from . import ocp, ocp_double
from .inputs import hoist_plan

#: Grid of the sampled plan, s: 100 samples per second (cubic between the
#: solver's fine re-integration, linear between the samples in AxisPlan.at).
PLAN_STEP = 0.01


def _trapezoid_time(distance, speed, accel) -> float:
    d = abs(distance)
    if d == 0:
        return 0.0
    if d <= speed * speed / accel:
        return 2.0 * math.sqrt(d / accel)
    return d / speed + speed / accel


def minimum_travel_time(sc: Scenario, axis: str | None = None) -> float:
    """The drive-limited minimum travel time, s: the longest of each moving
    axis's trapezoid at its drive's speed and acceleration limits (what the
    drive alone needs, sway ignored), or that of ``axis`` alone. The hoist's
    move is not counted: the payload may arrive while the rope still moves
    (hanging still it stays still whatever the rope does)."""
    times = [0.0]
    for name in ("x", "y") if axis is None else (axis,):
        check_axis(name)
        distance = getattr(sc.reference, name) - getattr(sc.initial, name)
        if distance == 0:
            continue
        drive = sc.drive(name)
        if drive.speed_limit is None or drive.accel_limit is None:
            raise UsageError(f"the minimum travel time needs drive_{name}.speed_limit and drive_{name}.accel_limit")
        times.append(_trapezoid_time(distance, drive.speed_limit, drive.accel_limit))
    return max(times)


def phase_segments(kind: str, param: float, v: float, accel: float):
    """[(duration s, acceleration m/s^2), ...] of one speed change by v > 0.

    ``"bang"``: a constant acceleration v / T for T = ``param``.
    ``"zv"``: a rectangle of ``accel`` for w = v / accel convolved with two
    half impulses ``param`` = tau apart (the ZV shaper: zero sway on a
    constant rope for tau = half a period, whatever w).
    """
    if kind == "bang":
        return [(param, v / param)]
    w, tau = v / accel, param
    if tau <= w:
        return [(tau, 0.5 * accel), (w - tau, accel), (tau, 0.5 * accel)]
    return [(w, 0.5 * accel), (tau - w, 0.0), (w, 0.5 * accel)]


class Move:
    """Piecewise-constant drive acceleration: speed-up, coast, slow-down.

    ``up`` and ``down`` are phase_segments; ``coast`` the coast's duration, s.
    The profile of each phase is symmetric in time, so a phase of duration T
    covers v T / 2.
    """

    def __init__(self, up, coast, down):
        self.segments = [*up, (coast, 0.0), *((d, -a) for d, a in down)]
        self.ends = np.cumsum([d for d, _ in self.segments])
        self.end = float(self.ends[-1])
        self.up_end = float(sum(d for d, _ in up))
        self.down_start = self.up_end + coast

    def accel(self, t):
        """Acceleration at t (array), m/s^2."""
        t = np.asarray(t, dtype=float)
        out = np.zeros_like(t)
        start = 0.0
        for (d, a), end in zip(self.segments, self.ends):
            out[(t >= start) & (t < end)] = a
            start = end
        return out

    def kinematics(self, t):
        """Position (from 0) and velocity at t (array), m and m/s."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.end)
        pos, vel = np.zeros_like(t), np.zeros_like(t)
        start, p0, v0 = 0.0, 0.0, 0.0
        for (d, a), end in zip(self.segments, self.ends):
            s = np.clip(t - start, 0.0, d)
            here = t >= start
            pos = np.where(here, p0 + v0 * s + 0.5 * a * s * s, pos)
            vel = np.where(here, v0 + a * s, vel)
            p0, v0, start = p0 + v0 * d + 0.5 * a * d * d, v0 + a * d, end
        return pos, vel


#: How each phase may change the speed, the shortest taken: a constant
#: acceleration over whole periods, or a ZV-shaped rectangle (half a period
#: longer than the rectangle, but the payload's acceleration does not
#: overshoot the drive's, so the rectangle may be higher).
KINDS = ("bang", "zv")
#: The plan objectives (controller.plan_objective): at rest at the goal, or
#: the payload within controller.plan_band of it for good.
OBJECTIVES = ("rest", "band")
#: The share of the band each axis's "band" plan keeps to (the rest is the tracker's):
#: at the full band the payload entered it at the plan's edge, and closed-loop
#: errors of a few mm pushed it out again (a 17 m rope: 1.30x the plan's optimum).
BAND_SHARE = 0.7
#: The default of controller.plan_band, m: the +/- 50 mm a crane's arrival is measured by.
PLAN_BAND = 0.05


def _candidates(kinds, v, P, f_max, M, m, a_max=math.inf):
    """(estimated duration s, kind, first guess of the free parameter, accel) per allowed phase shape, shortest first."""
    out = []
    if "bang" in kinds:
        # Constant a over k periods: the payload's acceleration a (1 - cos w t)
        # peaks at 2 a, so the force at (M + 2 m) a.
        k = max(1, math.ceil(v * (M + 2 * m) / (f_max * P) - 1e-9), math.ceil(v / (a_max * P) - 1e-9))
        out.append((k * P, "bang", k * P, v / (k * P)))
    if "zv" in kinds:
        a = min(a_max, f_max / (M + m))  # shaped, the payload's acceleration stays at or below the drive's
        out.append((v / a + 0.5 * P, "zv", 0.5 * P, a))
    return sorted(out)


def closed_form_move(distance: float, speed: float, force: float, driven_mass: float, payload_mass: float,
                     period: float, kinds=KINDS, accel: float = math.inf) -> Move:
    """The closed-form zero-sway move on a rope of constant length (small angles).

    Parameters
    ----------
    distance : m (> 0).
    speed, force, accel : the speed (m/s), force (N) and trolley acceleration
        (m/s^2) the move may use.
    driven_mass, payload_mass : kg.
    period : the pendulum's period 2 pi sqrt(l / g), s.
    kinds : the phase shapes allowed (:data:`KINDS`), the shortest taken.

    Both speed changes take the same shape; with no room to coast the
    speed is lowered until they fit.
    """
    v = speed
    for _ in range(2000):
        spec = _candidates(tuple(kinds), v, period, force, driven_mass, payload_mass, accel)[0]
        if distance / v >= spec[0]:
            return _build(spec, spec, (spec[2], spec[2]), v, distance)
        v = 0.99 * distance / spec[0]
    raise UsageError(f"no closed-form move of {distance:g} m fits a {period:g} s pendulum")


def _build(spec1, spec2, p, v, D):
    up = phase_segments(spec1[1], p[0], v, spec1[3])
    down = phase_segments(spec2[1], p[1], v, spec2[3])
    dur = sum(d for d, _ in up) + sum(d for d, _ in down)
    return Move(up, D / v - 0.5 * dur, down)


class _MoveGuess:
    """A closed-form move as the solver's initial guess: (states, commands N) at t s."""

    def __init__(self, problem: ocp.AxisOCP, move: Move):
        self.problem, self.move, self.duration = problem, move, move.end

    def __call__(self, t):
        p = self.problem
        x, v = self.move.kinematics(t)
        command = ((p.driven_mass + p.payload_mass) * self.move.accel(t) + p.viscous * v
                   + p.coulomb * np.tanh(v / ocp.FRICTION_SMOOTHING))
        states = np.zeros((4 + p.lag_states, len(t)))
        states[0], states[1] = x, v
        if p.lag_states:
            states[4] = command
        return states, command


def _guesses(p: ocp.AxisOCP) -> list:
    """Initial guesses, tried in turn: the ZV closed form, bang-coast-bang,
    and a trapezoid at half the speed and force (far from every bound)."""
    period = 2.0 * math.pi * math.sqrt(p.rope[0][1] / p.gravity)
    spare = p.force_limit - p.coulomb
    speed = p.speed_limit if p.viscous == 0 else min(p.speed_limit, 0.8 * spare / p.viscous)
    spare -= p.viscous * speed
    out = []
    for kinds, share in ((("zv",), 0.9), (("bang",), 0.9), (("zv",), 0.5)):
        move = closed_form_move(p.distance, share * speed, share * spare, p.driven_mass, p.payload_mass, period,
                                kinds, share * p.accel_limit)
        out.append(_MoveGuess(p, move))
    return out


class _PaddedGuess:
    """A single-pendulum guess as the double pendulum's: the sling's angle and rate zero."""

    def __init__(self, guess):
        self.guess, self.duration = guess, guess.duration

    def __call__(self, t):
        states, command = self.guess(t)
        return np.insert(states, [4, 4], 0.0, axis=0), command


def _double_guesses(p: ocp_double.DoubleAxisOCP) -> list:
    """The single pendulum's guesses (:func:`_guesses`) of all the rope carries on the rope, padded."""
    single = {f.name: getattr(p, f.name) for f in dataclasses.fields(ocp.AxisOCP)}
    single.update(payload_mass=p.payload_mass + p.hook_mass, objective="rest", duration=None)
    return [_PaddedGuess(g) for g in _guesses(ocp.AxisOCP(**single))]


def axis_problem(sc: Scenario, axis: str, force_fraction: float, speed_fraction: float, *,
                 objective: str = "rest", band: float = PLAN_BAND, duration: float | None = None) -> ocp.AxisOCP:
    """The move of ``axis`` (its length as a positive distance) as an
    optimal-control problem: the designed-for crane (``sc.design_params()``),
    the hoist plan, the drive's lag and limits, the scenario's friction.
    ``duration`` (s): arrive then at the least squared force (objective "effort")."""
    params, c, drive, fr = sc.design_params(), sc.crane, sc.drive(axis), sc.friction
    M, m = params.driven_mass(axis), params.payload_mass
    distance = abs(getattr(sc.reference, axis) - getattr(sc.initial, axis))
    return ocp.AxisOCP(
        distance=distance, driven_mass=M, payload_mass=m, gravity=params.gravity, rope=tuple(hoist_plan(sc)),
        force_limit=force_fraction * drive.effective_force_limit(c.driven_mass(axis) + c.payload_mass),
        speed_limit=speed_fraction * drive.speed_limit, accel_limit=drive.accel_limit, lag=drive.lag,
        time_constant=drive.time_constant, natural_frequency=drive.natural_frequency,
        damping_ratio=drive.damping_ratio, viscous=getattr(fr, f"viscous_{axis}"),
        coulomb=getattr(fr, f"coulomb_{axis}"), objective="effort" if duration is not None else objective,
        band=band, duration=duration)


def double_axis_problem(sc: Scenario, axis: str, force_fraction: float, speed_fraction: float, *,
                        objective: str = "rest", duration: float | None = None) -> ocp_double.DoubleAxisOCP:
    """:func:`axis_problem` on the double pendulum of a hook crane (crane_mj.sim.ocp_double): the
    payload on its slings below the hook block; the force share of the drive's limit counts all the
    rope carries (hook and payload) in the moved mass."""
    from ..plant.double import payload_inertia

    params, c = sc.design_params(), sc.crane
    single = axis_problem(sc, axis, force_fraction, speed_fraction, objective=objective, duration=duration)
    fields = {f.name: getattr(single, f.name) for f in dataclasses.fields(ocp.AxisOCP)}
    fields["force_limit"] = force_fraction * sc.drive(axis).effective_force_limit(c.driven_mass(axis) + c.hanging_mass)
    return ocp_double.DoubleAxisOCP(**fields, hook_mass=params.hook_mass, sling_length=params.sling_length,
                                    payload_inertia=payload_inertia(params, axis))


def _check_request(sc: Scenario, axis: str, limits, force_fraction: float, speed_fraction: float, objective: str):
    check_axis(axis)
    for name, f in (("plan_force_fraction", force_fraction), ("plan_speed_fraction", speed_fraction)):
        if not 0.0 < f <= 1.0:
            raise UsageError(f"controller.{name} = {f:g} must be in (0, 1]: the share of the drive's limit the plan uses")
    if objective not in OBJECTIVES:
        raise UsageError(f"controller.plan_objective = {objective!r}; allowed: {', '.join(OBJECTIVES)}")
    start, goal = getattr(sc.initial, axis), getattr(sc.reference, axis)
    low, high = limits[axis]
    where = "the runway" if axis == "x" else "the bridge's girders"
    if not (low <= goal <= high and low <= start <= high):
        far = goal if not low <= goal <= high else start
        raise UsageError(f"the planner cannot reach {axis} = {far:g} m: it is beyond {where}, [{low:g}, {high:g}] m")
    if sc.reference.waypoints:
        raise UsageError("the planner plans one move from initial to reference; reference.waypoints cannot be planned")
    if goal == start:
        return
    drive = sc.drive(axis)
    if drive.mode != "force":
        raise UsageError(f"the planner's feed-forward is a force: drive_{axis}.mode must be 'force', got {drive.mode!r}")
    if drive.speed_limit is None or drive.accel_limit is None:
        raise UsageError(f"the planner needs drive_{axis}.speed_limit and drive_{axis}.accel_limit (it plans within them)")
    c = sc.crane
    force = force_fraction * drive.effective_force_limit(c.driven_mass(axis) + c.payload_mass)
    coulomb = getattr(sc.friction, f"coulomb_{axis}")
    if force <= coulomb:
        raise UsageError(f"the planner cannot move {axis}: the plan's force, {force:.4g} N (controller.plan_force_fraction "
                         f"of drive_{axis}'s limit), does not overcome the slide friction friction.coulomb_{axis} = {coulomb:g} N")


def plan_axis(sc: Scenario, axis: str, limits, force_fraction: float, speed_fraction: float, *,
              step: float = PLAN_STEP, objective: str = "rest", band: float = PLAN_BAND,
              arrive_at: float | None = None, model: str = "single") -> AxisPlan:
    """The planned move of ``axis`` from ``initial`` to ``reference``.

    Parameters
    ----------
    sc : the scenario (its start, goal, drive limits, hoist plan, friction;
        the crane the controller is designed for: ``sc.design_params()``).
    limits : {axis: (low m, high m)}, the rails (crane_mj.plant.model.travel_limits).
    force_fraction, speed_fraction : shares (0, 1] of the drive's force and
        speed limits the plan may use.
    step : grid step of the sampled plan, s.
    objective : "rest" (at rest at the goal, soonest) or "band" (the payload
        within ``band`` m of the goal for good, soonest).
    arrive_at : s; arrive at rest then with the least squared force (an axis
        that is not binding), in place of the objective.
    model : "single" (the pendulum of the payload on the rope, crane_mj.sim.ocp)
        or "double" (a hook crane's double pendulum, crane_mj.sim.ocp_double:
        both modes at rest at the end; objective "rest" only).

    Returns
    -------
    AxisPlan whose ``optimum`` is the objective's optimal time T_opt, s.

    Raises
    ------
    UsageError : the goal is beyond the rails, the drive has no speed or
        acceleration limit or its force cannot overcome the friction, the
        fractions are out of (0, 1], or IPOPT found no move from any guess.
    """
    _check_request(sc, axis, limits, force_fraction, speed_fraction, objective)
    start, goal = getattr(sc.initial, axis), getattr(sc.reference, axis)
    n = int(math.ceil(sc.sim.duration / step)) + 1
    double = _double_model(model, objective)
    if goal == start:
        z = np.zeros(n)
        if double:
            return DoubleAxisPlan(step, z + start, z, z, z, z, 0.0, z, z, optimum=0.0, objective=objective)
        return AxisPlan(step, z + start, z, z, z, z, 0.0, optimum=0.0, objective=objective)
    if double:
        p = double_axis_problem(sc, axis, force_fraction, speed_fraction, duration=arrive_at)
        guesses = _double_guesses(p)
    else:
        p = axis_problem(sc, axis, force_fraction, speed_fraction, objective=objective, band=band, duration=arrive_at)
        guesses = _guesses(p)
    if arrive_at is not None:
        guesses = [_Stretched(g, arrive_at) for g in guesses]
    try:
        sol = (ocp_double.solve if double else ocp.solve)(p, guesses)
    except ocp.SolveFailed as exc:
        raise UsageError(f"the planner found no move of {p.distance:g} m on {axis} within its limits (force "
                         f"{p.force_limit:.4g} N, speed {p.speed_limit:g} m/s, acceleration {p.accel_limit:g} m/s^2"
                         + (f", arriving at {arrive_at:g} s" if arrive_at else "") + f"): {exc}") from None
    if sol.end_sway > ocp.END_SWAY_TOLERANCE:
        raise UsageError(f"the planner's move of {p.distance:g} m on {axis} ends with {1e3 * sol.end_sway:.3g} mm of sway "
                         f"on its finest grid (tolerance {1e3 * ocp.END_SWAY_TOLERANCE:g} mm)")
    n = max(n, int(math.ceil(sol.end / step)) + 2)
    return _sample(sol, start, 1.0 if goal > start else -1.0, p.distance, step, n, objective if arrive_at is None else "effort",
                   double)


#: The models a plan can be made on (controller.plan_model).
PLAN_MODELS = ("single", "double")


def _double_model(model: str, objective: str) -> bool:
    if model not in PLAN_MODELS:
        raise UsageError(f"controller.plan_model = {model!r}; allowed: {', '.join(PLAN_MODELS)}")
    if model == "double" and objective != "rest":
        raise UsageError(f'controller.plan_model = "double" plans to rest (controller.plan_objective = "rest"); '
                         f'"{objective}" is planned on the single pendulum only')
    return model == "double"


class _Stretched:
    """A guess stretched in time to ``duration`` s (a fixed-time problem)."""

    def __init__(self, guess, duration: float):
        self.guess, self.duration = guess, duration

    def __call__(self, t):
        k = self.guess.duration / self.duration
        states, command = self.guess(t * k)
        states[1] *= k
        return states, command


def _sample(sol: ocp.Solution, start, sign, distance, step, n, objective, double=False) -> AxisPlan:
    """The solution on a uniform grid of ``step`` s: states interpolated from
    the fine re-integration, the held command; at rest at the goal after the end."""
    from scipy.interpolate import CubicHermiteSpline, CubicSpline

    grid = np.arange(n) * step
    inside = grid < sol.end
    cols = np.zeros((5, n))
    t = np.clip(grid, 0.0, sol.t_fine[-1])
    x, v, th, w = sol.states[:4]
    # Cubic between the fine steps (a few ms apart): positions and angles
    # with their rates as slopes, so that the plan's second differences are
    # its accelerations (linear interpolation would make them zero and spikes).
    cols[0], cols[2] = CubicHermiteSpline(sol.t_fine, x, v)(t), CubicHermiteSpline(sol.t_fine, th, w)(t)
    cols[1], cols[3] = CubicSpline(sol.t_fine, v)(t), CubicSpline(sol.t_fine, w)(t)
    # The fine re-integration ends within a fraction of a mm of the goal (the
    # solve's coarser steps reach it exactly): that error spread smoothly over
    # the move (zero speed change at both ends), so the plan does not jump
    # onto the goal at its end (0.15 mm in one 10 ms step is 1.5 m/s^2).
    tau = np.clip(t / sol.end, 0.0, 1.0) if sol.end > 0 else np.ones_like(t)
    miss = distance - x[-1]
    cols[0] += miss * tau * tau * (3.0 - 2.0 * tau)
    cols[1] += miss * 6.0 * tau * (1.0 - tau) / max(sol.end, 1e-9)
    cols[0, ~inside], cols[1:4, ~inside] = distance, 0.0
    k = np.clip(np.searchsorted(sol.t_nodes, grid, side="right") - 1, 0, len(sol.command) - 1)
    cols[4] = np.where(inside, sol.command[k], 0.0)
    head = (step, start + sign * cols[0], sign * cols[1], sign * cols[2], sign * cols[3], sign * cols[4], sol.end)
    if double:  # the sling's angle and rate, as the rope's
        th2, w2 = sol.states[4:6]
        sling = np.where(inside, CubicHermiteSpline(sol.t_fine, th2, w2)(t), 0.0)
        rate = np.where(inside, CubicSpline(sol.t_fine, w2)(t), 0.0)
        plan = DoubleAxisPlan(*head, sign * sling, sign * rate, optimum=sol.optimum, objective=objective)
    else:
        plan = AxisPlan(*head, optimum=sol.optimum, objective=objective)
    plan.solve_seconds = sol.solve_seconds
    return plan


def plan_axes(sc: Scenario, limits, force_fraction: float, speed_fraction: float, *, objective: str = "rest",
              band: float = PLAN_BAND, step: float = PLAN_STEP, model: str = "single") -> dict:
    """{axis: AxisPlan} of both axes: each moving axis at its optimum, then
    every axis that is not binding (its optimum 1 % or more below the
    slowest's) planned again to arrive at rest with the binding axis's T_opt
    at the least squared force (less sway, less energy). Its ``optimum``
    stays its own minimum time.

    With ``objective = "band"`` each axis is planned within
    :data:`BAND_SHARE` of ``band`` over sqrt(moving axes): the band is a
    circle at the payload (both axes' errors together), and the tracker's
    error must find room inside it. ``model``: as :func:`plan_axis`."""
    moving = sum(getattr(sc.reference, a) != getattr(sc.initial, a) for a in ("x", "y"))
    axis_band = band * BAND_SHARE / math.sqrt(max(moving, 1))
    plans = {axis: plan_axis(sc, axis, limits, force_fraction, speed_fraction, step=step, objective=objective,
                             band=axis_band, model=model) for axis in ("x", "y")}
    binding = max(plan.optimum for plan in plans.values())
    for axis, plan in plans.items():
        if 0.0 < plan.optimum < 0.99 * binding:
            try:
                slow = plan_axis(sc, axis, limits, force_fraction, speed_fraction, step=step, arrive_at=binding,
                                 model=model)
            except UsageError:
                continue  # the fastest plan still arrives in time
            slow.optimum = plan.optimum
            slow.solve_seconds += plan.solve_seconds
            plans[axis] = slow
    return plans


__all__ = ["KINDS", "Move", "OBJECTIVES", "PLAN_BAND", "PLAN_MODELS", "double_axis_problem", "PLAN_STEP", "axis_problem", "closed_form_move",
           "minimum_travel_time", "phase_segments", "plan_axes", "plan_axis"]
