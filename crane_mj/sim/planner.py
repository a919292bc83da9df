"""Near-minimum-time travel with zero residual sway: the plan the planned
tracker and the MPC follow.

Per axis the drive speeds up, coasts at the speed v and slows down. Each
phase is one of two shapes (:func:`phase_segments`): a constant
acceleration v / T (bang-coast-bang), which on a rope of constant length l
leaves no residual sway exactly when T is a whole number of pendulum
periods 2 pi sqrt(l / g) (the closed form the tests check), or a rectangle
convolved with two half impulses half a period apart (ZV), longer by half a
period but with no overshoot of the payload's acceleration, so that its
rectangle may be higher. The shorter of the two whose planned force M x'' +
m p'' (the horizontal momentum of drive and payload, p the payload's
position) stays within its share of the drive's force limit is taken.
While the rope is hoisted the period changes during each phase, so the
phases' free lengths are found by shooting: the exact planar pendulum on a
moving pivot with a varying rope,

    l theta'' + 2 l' theta' + x'' cos(theta) + g sin(theta) = 0,

is integrated (scipy's DOP853) from rest, and scipy.optimize.least_squares
drives the sway angle and rate at the end of the move to zero.

The payload's position is the pendulum-on-cart's flat output: the trolley
position follows from it as x = p + h p'' / (g - h''), h the payload's depth
below the pivot (a test checks the plan against it on a constant rope). The
plan is made from the trolley's side because the hoist's trapezoid has
steps in l'': through the flat map those are steps in the trolley's
position, which no drive can make.

The axes are planned apart: in eq. 3.1 the sway of one axis enters the
other's only through products of both angles (below 1e-3 of the terms kept
at the few degrees of a planned move).
"""

from __future__ import annotations

import math

import numpy as np

from ..controllers.planned import AxisPlan
from ..errors import UsageError
from ..scenario import Scenario, check_axis

#: Grid of the sampled plan, s: 100 samples per second, interpolated linearly
#: (the planned force's corners are the only non-smooth points).
PLAN_STEP = 0.01
#: Residual sway accepted from the shooting, as payload offset l * |theta|
#: plus l * |theta'| / omega, m: far below the 20 mm the crane must reach.
SWAY_TOLERANCE = 1e-5


def hoist_pieces(sc: Scenario) -> list[tuple[float, float, float, float]]:
    """The planned rope length as pieces (t_start s, l m, l' m/s, l'' m/s^2)
    of constant l'', the same trapezoid as crane_mj.sim.inputs.rope_length_plan."""
    l0 = sc.crane.rope_length
    h = sc.hoist
    if h.target_length is None or h.target_length == l0:
        return [(0.0, l0, 0.0, 0.0)]
    d = h.target_length - l0
    sign = 1.0 if d > 0 else -1.0
    ta = h.speed_limit / h.accel_limit
    if h.accel_limit * ta * ta >= abs(d):
        ta = math.sqrt(abs(d) / h.accel_limit)
        tc = 0.0
    else:
        tc = (abs(d) - h.accel_limit * ta * ta) / h.speed_limit
    a, v = sign * h.accel_limit, sign * h.accel_limit * ta
    t1, t2, t3 = h.start + ta, h.start + ta + tc, h.start + 2 * ta + tc
    l1 = l0 + 0.5 * a * ta**2
    l2 = l1 + v * tc
    pieces = [(0.0, l0, 0.0, 0.0), (h.start, l0, 0.0, a), (t1, l1, v, 0.0), (t2, l2, v, -a), (t3, h.target_length, 0.0, 0.0)]
    return [p for k, p in enumerate(pieces) if k == len(pieces) - 1 or pieces[k + 1][0] > p[0]]


def _rope(pieces, t):
    """(l, l', l'') at t s."""
    for t0, l, v, a in reversed(pieces):
        if t >= t0:
            s = t - t0
            return l + v * s + 0.5 * a * s * s, v + a * s, a
    return pieces[0][1], 0.0, 0.0


def _trapezoid_time(distance, speed, accel) -> float:
    d = abs(distance)
    if d == 0:
        return 0.0
    if d <= speed * speed / accel:
        return 2.0 * math.sqrt(d / accel)
    return d / speed + speed / accel


def minimum_travel_time(sc: Scenario) -> float:
    """The drive-limited minimum travel time, s: the longest of each moving
    axis's trapezoid at its drive's speed and acceleration limits (what the
    drive alone needs, sway ignored) and the end of the hoist's move."""
    times = []
    for axis in ("x", "y"):
        distance = getattr(sc.reference, axis) - getattr(sc.initial, axis)
        if distance == 0:
            continue
        drive = sc.drive(axis)
        if drive.speed_limit is None or drive.accel_limit is None:
            raise UsageError(f"the minimum travel time needs drive_{axis}.speed_limit and drive_{axis}.accel_limit")
        times.append(_trapezoid_time(distance, drive.speed_limit, drive.accel_limit))
    pieces = hoist_pieces(sc)
    times.append(pieces[-1][0] if len(pieces) > 1 else 0.0)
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


class _Axis:
    """The exact planar pendulum of one axis under a planned drive."""

    def __init__(self, pieces, g, M, m):
        self.pieces, self.g, self.M, self.m = pieces, g, M, m

    def shoot(self, move: Move, grid=None):
        """Sway (theta, theta') from rest at the end of the move, integrated
        segment by segment (each ends where the drive's or the hoist's
        acceleration jumps, so no step straddles a jump); with ``grid`` (s,
        within the move) also (theta, theta') there, shape (2, len(grid))."""
        from scipy.integrate import solve_ivp

        g, pieces = self.g, self.pieces
        y = np.zeros(2)
        times = sorted({0.0, *(float(e) for e in move.ends), *(p[0] for p in pieces if 0 < p[0] < move.end)})
        times = [t for t in times if t <= move.end]
        sampled = None if grid is None else np.zeros((2, len(grid)))
        for a, b in zip(times, times[1:]):
            if b - a <= 0:
                continue
            acc = float(move.accel(np.array([0.5 * (a + b)]))[0])

            def rhs(t, s, acc=acc):
                l, dl, _ = _rope(pieces, t)
                return (s[1], -(acc * math.cos(s[0]) + g * math.sin(s[0]) + 2.0 * dl * s[1]) / l)

            sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=1e-10, atol=1e-12, dense_output=grid is not None)
            if grid is not None:
                inside = (grid >= a) & (grid < b)
                if inside.any():
                    sampled[:, inside] = sol.sol(grid[inside])
            y = sol.y[:, -1]
        return y, sampled

    def residual(self, move: Move):
        """The end sway as payload offsets (m): l theta and l theta' / omega."""
        (th, dth), _ = self.shoot(move)
        l = _rope(self.pieces, move.end)[0]
        return np.array([l * th, l * dth / math.sqrt(self.g / l)])


def _period(pieces, g, t) -> float:
    return 2.0 * math.pi * math.sqrt(_rope(pieces, t)[0] / g)


def plan_axis(sc: Scenario, axis: str, limits, force_fraction: float, speed_fraction: float, *,
              step: float = PLAN_STEP, kinds=None) -> AxisPlan:
    """The planned move of ``axis`` from ``initial`` to ``reference``.

    Parameters
    ----------
    sc : the scenario (its start, goal, drive limits, hoist plan; the
        crane the controller is designed for: ``sc.design_params()``).
    limits : {axis: (low m, high m)}, the rails (crane_mj.plant.model.travel_limits).
    force_fraction, speed_fraction : shares (0, 1] of the drive's force and
        speed limits the plan may use.
    step : grid step of the sampled plan, s.
    kinds : the phase shapes allowed (default :data:`KINDS`, the shortest taken).

    Raises
    ------
    UsageError : the goal is beyond the rails, the drive has no speed or
        acceleration limit, the fractions are out of (0, 1], or no zero-sway
        move fits the limits.
    """
    check_axis(axis)
    for name, f in (("plan_force_fraction", force_fraction), ("plan_speed_fraction", speed_fraction)):
        if not 0.0 < f <= 1.0:
            raise UsageError(f"controller.{name} = {f:g} must be in (0, 1]: the share of the drive's limit the plan uses")
    start, goal = getattr(sc.initial, axis), getattr(sc.reference, axis)
    low, high = limits[axis]
    where = "the runway" if axis == "x" else "the bridge's girders"
    if not (low <= goal <= high and low <= start <= high):
        far = goal if not low <= goal <= high else start
        raise UsageError(f"the planner cannot reach {axis} = {far:g} m: it is beyond {where}, [{low:g}, {high:g}] m")
    if sc.reference.waypoints:
        raise UsageError("the planner plans one move from initial to reference; reference.waypoints cannot be planned")
    params = sc.design_params()
    g, m, M = params.gravity, params.payload_mass, params.driven_mass(axis)
    pieces = hoist_pieces(sc)
    n = int(math.ceil(sc.sim.duration / step)) + 1
    distance = goal - start
    if distance == 0:
        z = np.zeros(n)
        return AxisPlan(step, z + start, z, z, z, z, 0.0)
    drive = sc.drive(axis)
    if drive.mode != "force":
        raise UsageError(f"the planner's feed-forward is a force: drive_{axis}.mode must be 'force', got {drive.mode!r}")
    if drive.speed_limit is None or drive.accel_limit is None:
        raise UsageError(f"the planner needs drive_{axis}.speed_limit and drive_{axis}.accel_limit (it plans within them)")
    c = sc.crane
    f_max = force_fraction * drive.effective_force_limit(c.driven_mass(axis) + c.payload_mass)
    v_max = speed_fraction * drive.speed_limit
    body = _Axis(pieces, g, M, m)
    move = _solve(body, abs(distance), v_max, f_max, kinds)
    # The grid covers the run and the move (a short run ends mid-move: an MPC
    # looking past it must see the rest of the move, not a frozen moving state).
    n = max(n, int(math.ceil(move.end / step)) + 2)
    return _sample(body, move, start, 1.0 if distance > 0 else -1.0, step, n)


#: How each phase may change the speed, the shortest taken: a constant
#: acceleration over whole periods, or a ZV-shaped rectangle (half a period
#: longer than the rectangle, but the payload's acceleration does not
#: overshoot the drive's, so the rectangle may be higher).
KINDS = ("bang", "zv")


def _candidates(kinds, v, P, f_max, M, m):
    """(estimated duration s, kind, first guess of the free parameter, accel) per allowed phase shape, shortest first."""
    out = []
    if "bang" in kinds:
        # Constant a over k periods: the payload's acceleration a (1 - cos w t)
        # peaks at 2 a, so the force at (M + 2 m) a.
        k = max(1, math.ceil(v * (M + 2 * m) / (f_max * P) - 1e-9))
        out.append((k * P, "bang", k * P, v / (k * P)))
    if "zv" in kinds:
        a = f_max / (M + m)  # shaped, the payload's acceleration stays at or below the drive's
        out.append((v / a + 0.5 * P, "zv", 0.5 * P, a))
    return sorted(out)


def _build(spec1, spec2, p, v, D):
    up = phase_segments(spec1[1], p[0], v, spec1[3])
    down = phase_segments(spec2[1], p[1], v, spec2[3])
    dur = sum(d for d, _ in up) + sum(d for d, _ in down)
    return Move(up, D / v - 0.5 * dur, down)


def _solve(body, D, v_max, f_max, kinds=None) -> Move:
    """The shortest move of D m (among the candidate shapes) whose shot sway
    is zero at the end and whose planned force stays within f_max."""
    from scipy.optimize import least_squares

    kinds = KINDS if kinds is None else tuple(kinds)
    g, M, m, pieces = body.g, body.M, body.m, body.pieces
    v, scale = v_max, [1.0, 1.0]
    for _ in range(24):
        P1 = _period(pieces, g, 0.0)
        spec1 = _candidates(kinds, v, P1, scale[0] * f_max, M, m)[0]
        P2 = _period(pieces, g, D / v + 0.5 * spec1[0])
        spec2 = _candidates(kinds, v, P2, scale[1] * f_max, M, m)[0]
        if D / v < 0.5 * (spec1[0] + spec2[0]):  # no room to coast: slower, until the phases fit
            v = 0.99 * 2.0 * D / (spec1[0] + spec2[0])
            continue
        guess = np.array([spec1[2], spec2[2]])
        fit = least_squares(lambda p: body.residual(_build(spec1, spec2, p, v, D)), guess, x_scale=guess,
                            bounds=(0.5 * guess, 1.5 * guess), xtol=1e-12, ftol=1e-12, gtol=1e-12)
        move = _build(spec1, spec2, fit.x, v, D)
        if np.abs(fit.fun).sum() > SWAY_TOLERANCE:
            raise UsageError(f"the planner found no zero-sway move for a {D:g} m travel within the drive's limits "
                             f"(end sway {1e3 * np.abs(fit.fun).sum():.3g} mm)")
        if move.down_start < move.up_end:  # the solved phases overlap: slower
            v *= 0.97
            continue
        peak = _peak_forces(body, move)
        if all(f <= f_max * (1 + 1e-9) for f in peak):
            return move
        for k in (0, 1):  # over the limit: a lower rectangle, or (constant) a period more, next round
            if peak[k] > f_max:
                scale[k] *= 0.995 * f_max / peak[k]
    raise UsageError(f"the planner cannot meet the drive's limits for a {D:g} m travel: no zero-sway move found within "
                     f"{f_max:.4g} N (controller.plan_force_fraction of the force limit) and the speed limit")


def _peak_forces(body, move: Move):
    """The largest planned force during the speed-up and the slow-down, N."""
    grid = np.linspace(0.0, move.end, 4001)[:-1]
    f = _kinematics(body, move, 0.0, 1.0, grid)[4]
    return np.abs(f[grid < move.up_end]).max(), np.abs(f[grid >= move.down_start]).max()


def _kinematics(body, move: Move, start, sign, grid):
    """Trolley position, velocity, sway, rate and the planned force on ``grid``."""
    pos, vel = move.kinematics(grid)
    acc = move.accel(grid)
    inside = grid < move.end
    th, dth = np.zeros(len(grid)), np.zeros(len(grid))
    if inside.any():
        _, sway = body.shoot(move, grid[inside])
        th[inside], dth[inside] = sway
    l, dl, ddl = (np.array(col) for col in zip(*(_rope(body.pieces, tk) for tk in grid)))
    g = body.g
    # theta'' from the pendulum's equation; the payload's horizontal acceleration
    # p'' = x'' + d^2/dt^2 (l sin theta); the drive force M x'' + m p''.
    ddth = -(acc * np.cos(th) + g * np.sin(th) + 2.0 * dl * dth) / l
    p_acc = acc + ddl * np.sin(th) + 2.0 * dl * np.cos(th) * dth - l * np.sin(th) * dth**2 + l * np.cos(th) * ddth
    force = body.M * acc + body.m * p_acc
    return start + sign * pos, sign * vel, sign * th, sign * dth, sign * force


def _sample(body, move, start, sign, step, n) -> AxisPlan:
    grid = np.arange(n) * step
    pos, vel, th, dth, force = _kinematics(body, move, start, sign, grid)
    return AxisPlan(step, pos, vel, th, dth, force, move.end)


__all__ = ["KINDS", "Move", "PLAN_STEP", "hoist_pieces", "minimum_travel_time", "phase_segments", "plan_axis"]
