"""One axis's move on a hook crane as a minimum-time optimal-control problem:
the double pendulum (hook block on the rope, payload on the slings) on the
moving pivot, CasADi + IPOPT (issue #27; the single pendulum's is
crane_mj.sim.ocp, whose helpers this reuses).

The model is exact and planar: the cart (driven mass M, the drive's force
F less the smoothed friction of crane_mj.sim.ocp), the hook block m1 at the
end of the rope l1(t) (the hoist's known plan: l1' and l1'' enter the
equations), the payload m2 with inertia J2 about its centre at l2 (the
slings', constant) below the hook, angles a1 (the rope's) and a2 (the
payload's, absolute) from the vertical. With the hook p1 = (x + l1 sin a1,
-l1 cos a1) and the payload p2 = p1 + (l2 sin a2, -l2 cos a2), each
acceleration is p_i'' = J_i q'' + b_i for q = [x, a1, a2] (J_i the
Jacobian of p_i, b_i its velocity and hoisting terms), and d'Alembert's
principle gives

    (diag(M, 0, 0) + m1 J1^T J1 + m2 J2^T J2 + J2_box e3 e3^T) q''
        = [F - friction, 0, 0] + m1 J1^T (g_vec - b1) + m2 J2^T (g_vec - b2)

with g_vec = (0, -g): linearised at rest it is the 6-state model of
crane_mj.plant.double (tests/test_planner_double.py holds the two to each
other). The state is [x, x', theta1, theta1', theta2, theta2', lag...]
with theta1 = a1 the rope's (the hook's) angle and theta2 = a2 - a1 the
sling's relative to it, MuJoCo's joints one for one.

The problem is ocp.py's, with both modes at rest at the end: x(T) = D and
x' = theta1 = theta1' = theta2 = theta2' = 0, the drive's force at rest;
|command| <= the force share, |x'| <= the speed share, |x''| <= the
acceleration limit at every node and in the middle of every interval;
objective "rest" (minimum T) or "effort" (a fixed T, the least squared
command). The grid has :data:`INTERVALS_PER_PERIOD` intervals per period
of the faster (second) mode, RK4 substeps at a tenth of it.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from . import ocp
from .profiles import pieces_at

#: Intervals per period of the second (faster) mode: the held command has
#: to shape both modes, and the second mode's period is the shorter (2 s for
#: the hook-heavy crane's 3.2 rad/s, 0.63 s for a 1 t hook on 2 m slings).
#: 6 puts a 20 s move of the latter on 200 intervals (8 took it to 400, 4x
#: the solve time); a plan whose end sway misses ocp.END_SWAY_TOLERANCE is
#: solved again on twice the intervals.
INTERVALS_PER_PERIOD = 6
#: The objectives this module solves (the band objective is the single pendulum's alone).
OBJECTIVES = ("rest", "effort")
#: Extra parameters after ocp.physical_parameters: m1 kg, l2 m, J2 kg m^2.
EXTRA = 3


@dataclasses.dataclass(frozen=True)
class DoubleAxisOCP(ocp.AxisOCP):
    """:class:`crane_mj.sim.ocp.AxisOCP` with the hook block: ``payload_mass``
    is the payload alone (m2, kg), ``rope`` the rope's plan (pivot to hook),
    ``hook_mass`` m1 kg, ``sling_length`` l2 m (hook to the payload's centre),
    ``payload_inertia`` J2 kg m^2 (0: a point payload)."""

    hook_mass: float = 1.0
    sling_length: float = 1.0
    payload_inertia: float = 0.0

    def mode_frequencies(self) -> tuple[float, float]:
        """(omega_1, omega_2) rad/s at the shortest rope of the plan, the cart free (the higher pair)."""
        from ..plant.double import mode_frequencies

        l1 = min(min(piece[1] for piece in self.rope), self.rope[-1][1])
        return mode_frequencies(self.driven_mass, self.hook_mass, self.payload_mass, l1, self.sling_length,
                                self.gravity, self.payload_inertia)

    def shortest_period(self) -> float:
        """The second mode's period at the shortest rope, s."""
        return 2.0 * math.pi / self.mode_frequencies()[1]


def parameters(p: DoubleAxisOCP) -> np.ndarray:
    """ocp.physical_parameters of ``p`` then m1, l2, J2."""
    return np.concatenate([ocp.physical_parameters(p), [p.hook_mass, p.sling_length, p.payload_inertia]])


def _accelerations(ca, s_x, force, t, par):
    """(x'', theta1'', theta2'') of the exact planar double pendulum (the module's docstring)."""
    M, m2, g, b, fc = (par[k] for k in range(5))
    base = 8 + 4 * ocp.ROPE_PIECES
    m1, l2, J2 = par[base], par[base + 1], par[base + 2]
    rope = [tuple(par[8 + 4 * k + j] for j in range(4)) for k in range(ocp.ROPE_PIECES)]
    l, dl, ddl = pieces_at(rope, t, ca.if_else)
    v, a1, w1 = s_x[1], s_x[2], s_x[3]
    a2, w2 = s_x[2] + s_x[4], s_x[3] + s_x[5]
    s1, c1, s2, c2 = ca.sin(a1), ca.cos(a1), ca.sin(a2), ca.cos(a2)
    J1 = ca.vertcat(ca.horzcat(1, l * c1, 0), ca.horzcat(0, l * s1, 0))
    Jp = ca.vertcat(ca.horzcat(1, l * c1, l2 * c2), ca.horzcat(0, l * s1, l2 * s2))
    b1 = ca.vertcat(ddl * s1 + 2 * dl * c1 * w1 - l * s1 * w1 * w1, -ddl * c1 + 2 * dl * s1 * w1 + l * c1 * w1 * w1)
    b2 = b1 + ca.vertcat(-l2 * s2 * w2 * w2, l2 * c2 * w2 * w2)
    gvec = ca.vertcat(0, -g)
    mass = m1 * (J1.T @ J1) + m2 * (Jp.T @ Jp) + ca.diag(ca.vertcat(M, 0, J2))
    friction = b * v + fc * ca.tanh(v / ocp.FRICTION_SMOOTHING)
    rhs = ca.vertcat(force - friction, 0, 0) + m1 * (J1.T @ (gvec - b1)) + m2 * (Jp.T @ (gvec - b2))
    qdd = _solve3(ca, mass, rhs)
    return qdd[0], qdd[1], qdd[2] - qdd[1]


def _solve3(ca, A, b):
    """A^-1 b for a 3x3 symbolic A by Cramer's rule: small expressions to
    differentiate (CasADi's symbolic solve grows them: 4x the solve time)."""
    def det(m):
        return (m[0, 0] * (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]) - m[0, 1] * (m[1, 0] * m[2, 2] - m[1, 2] * m[2, 0])
                + m[0, 2] * (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]))

    d = det(A)
    out = []
    for j in range(3):
        cols = [b if k == j else A[:, k] for k in range(3)]
        out.append(det(ca.horzcat(*cols)) / d)
    return out


def rhs_functions(lag: str, ca):
    """CasADi functions (state, command N, t s, parameters) -> the state's
    derivative, and -> the cart's acceleration m/s^2 (ocp.py's layout)."""
    nl = {"none": 0, "first": 1, "second": 2}[lag]
    s_x, u, t = ca.SX.sym("x", 6 + nl), ca.SX.sym("u"), ca.SX.sym("t")
    par = ca.SX.sym("par", 8 + 4 * ocp.ROPE_PIECES + EXTRA)
    tau, wn, z = par[5], par[6], par[7]
    force = u if lag == "none" else s_x[6]
    xdd, t1dd, t2dd = _accelerations(ca, s_x, force, t, par)
    out = [s_x[1], xdd, s_x[3], t1dd, s_x[5], t2dd]
    if lag == "first":
        out.append((u - s_x[6]) / tau)
    elif lag == "second":
        out += [s_x[7], wn * wn * (u - s_x[6]) - 2.0 * z * wn * s_x[7]]
    args = [s_x, u, t, par]
    return ca.Function("rhs", args, [ca.vertcat(*out)]), ca.Function("xdd", args, [xdd])


def intervals_for(p: DoubleAxisOCP, duration: float) -> int:
    """The grid's intervals for a move of about ``duration`` s (50 x a power of 2, at most ocp.MAX_INTERVALS)."""
    n = int(math.ceil(INTERVALS_PER_PERIOD * duration / p.shortest_period()))
    n = ocp.MIN_INTERVALS * (1 << max(0, math.ceil(math.log2(max(n, 1) / ocp.MIN_INTERVALS))))
    return min(ocp.MAX_INTERVALS, n)


def _scales(p: DoubleAxisOCP) -> np.ndarray:
    """Each state's scale in the NLP (m, m/s, rad, rad/s, rad, rad/s, N, N/s)."""
    s = [max(p.distance, 1.0), p.speed_limit, 0.1, 0.1, 0.1, 0.3]
    if p.lag_states:
        s.append(p.force_limit)
    if p.lag_states == 2:
        s.append(p.force_limit * p.natural_frequency)
    return np.array(s)


_PROBLEMS: dict = {}


class _Problem:
    """The Opti problem of one structure (lag, objective, intervals, substeps); its numbers are parameters."""

    def __init__(self, ca, lag: str, objective: str, n: int, substeps: int):
        rhs, xdd = rhs_functions(lag, ca)
        nx = rhs.size1_in(0)
        opti = self.opti = ca.Opti()
        self.n = n
        self.Xs, self.Us = opti.variable(nx, n + 1), opti.variable(1, n)
        self.par, self.scale = opti.parameter(rhs.size1_in(3)), opti.parameter(nx)
        self.goal, self.force, self.accel = opti.parameter(), opti.parameter(), opti.parameter()
        self.duration, self.lower, self.upper = opti.parameter(), opti.parameter(), opti.parameter()
        if objective == "effort":
            self.T = None
            T = self.duration
            opti.minimize(ca.sumsqr(self.Us) / n)
        else:
            self.T = T = opti.variable()
            opti.subject_to(opti.bounded(self.lower, T, self.upper))
            opti.minimize(T)
        h = T / n
        t0 = ca.linspace(0, 1, n + 1)[:-1].T * T
        X = self.Xs * ca.repmat(self.scale, 1, n + 1)
        u = self.Us * self.force
        nxt, dense = ocp._stepper(rhs, nx, substeps, ca, dense=True).map(n)(X[:, :-1], u, t0, ca.repmat(h, 1, n),
                                                                            self.par)
        opti.subject_to(self.Xs[:, 1:] == nxt / ca.repmat(self.scale, 1, n))
        opti.subject_to(self.Xs[:, 0] == 0)
        opti.subject_to(self.Xs[0, n] == self.goal / self.scale[0])
        opti.subject_to(self.Xs[1:, n] == 0)  # both modes, and the drive, at rest
        opti.subject_to(opti.bounded(-1.0, self.Us, 1.0))
        opti.subject_to(opti.bounded(-1.0, self.Xs[1, :], 1.0))
        opti.subject_to(opti.bounded(-1.0, xdd.map(n)(X[:, :-1], u, t0, self.par) / self.accel, 1.0))
        # Speed and acceleration in the middle of every interval too (ocp.py's reason: they bulge there).
        j = substeps // 2 - 1
        mid = dense[:, j::substeps]
        opti.subject_to(opti.bounded(-1.0, mid[1, :] / self.scale[1], 1.0))
        tm = t0 + h * ((j + 1) / substeps)
        opti.subject_to(opti.bounded(-1.0, xdd.map(n)(mid, u, tm, self.par) / self.accel, 1.0))
        self.h = h
        opti.solver("ipopt", {"print_time": False, "expand": True, "ipopt.sb": "yes"},
                    {"print_level": 0, "max_iter": ocp.MAX_ITER, "tol": 1e-9, "acceptable_tol": 1e-6})

    def solve(self, p: DoubleAxisOCP, guess):
        """Set the numbers of ``p`` and the guess; the solved (h s, commands N, T s)."""
        opti, scale = self.opti, _scales(p)
        bound = ocp._trapezoid_bound(p)
        values = {self.par: parameters(p), self.scale: scale, self.goal: p.distance, self.force: p.force_limit,
                  self.accel: p.accel_limit, self.duration: p.duration or guess.duration,
                  self.lower: 0.5 * bound, self.upper: 20.0 * max(guess.duration, bound)}
        for k, v in values.items():
            opti.set_value(k, v)
        states, command = guess(np.linspace(0.0, guess.duration, self.n + 1))
        opti.set_initial(self.Xs, states / scale[:, None])
        opti.set_initial(self.Us, np.clip(command[:-1] / p.force_limit, -1.0, 1.0))
        if self.T is not None:
            opti.set_initial(self.T, guess.duration)
        sol = opti.solve()
        T = float(sol.value(self.h)) * self.n
        u = np.atleast_1d(np.asarray(sol.value(self.Us), dtype=float)).reshape(-1) * p.force_limit
        return np.full(self.n, T / self.n), u, T


def solve(p: DoubleAxisOCP, guesses, *, intervals: int | None = None) -> ocp.Solution:
    """Solve ``p`` from the first of ``guesses`` that converges (callables
    t -> (states, commands) with a ``duration``), refining the grid (twice the
    intervals, warm-started) while the re-integrated plan's end sway exceeds
    ocp.END_SWAY_TOLERANCE.

    Returns
    -------
    crane_mj.sim.ocp.Solution
        Its states are [x, x', theta1, theta1', theta2, theta2', lag...].

    Raises
    ------
    crane_mj.sim.ocp.SolveFailed : no guess converged.
    """
    import casadi as ca

    if p.objective not in OBJECTIVES:
        raise ValueError(f"the double pendulum's planner solves objectives {', '.join(OBJECTIVES)}, got {p.objective!r}")
    start = time.perf_counter()
    n = intervals or intervals_for(p, guesses[0].duration)
    reasons = []
    for guess in guesses:
        try:
            sol = _solve_once(ca, p, n, guess)
        except ocp.SolveFailed as exc:
            reasons.append(str(exc))
            continue
        while sol.end_sway > ocp.END_SWAY_TOLERANCE and n < ocp.MAX_INTERVALS:
            n = min(ocp.MAX_INTERVALS, 2 * n)
            try:
                sol = _solve_once(ca, p, n, ocp._Resume(sol))
            except ocp.SolveFailed:
                break
        sol.solve_seconds = time.perf_counter() - start
        return sol
    raise ocp.SolveFailed("; ".join(dict.fromkeys(reasons)))


def _solve_once(ca, p: DoubleAxisOCP, n: int, guess) -> ocp.Solution:
    substeps = ocp.substeps_for(p, guess.duration / n)
    key = (p.lag, p.objective, n, substeps)
    if key not in _PROBLEMS:
        _PROBLEMS[key] = _Problem(ca, p.lag, p.objective, n, substeps)
    problem = _PROBLEMS[key]
    try:
        h, u, optimum = problem.solve(p, guess)
    except RuntimeError as exc:
        raise ocp.SolveFailed(f"IPOPT: {ocp._how_it_ended(problem.opti, exc)}") from None
    t_nodes = np.concatenate([[0.0], np.cumsum(h)])
    t_fine, states = integrate(p, u, h)
    end = float(t_nodes[-1])
    return ocp.Solution(t_nodes, u, t_fine, states, optimum, end, end_sway(p, states[:, -1], end), 0.0)


def integrate(p: DoubleAxisOCP, command, h, fine: int = 8):
    """The move under held ``command`` (N per interval of ``h`` s), RK4 at
    ``fine`` x the solve's substeps: (times s, states (nx, len))."""
    import casadi as ca

    rhs, _ = rhs_functions(p.lag, ca)
    nx = 6 + p.lag_states
    sub = fine * ocp.substeps_for(p, float(np.max(h)))
    step = ocp._stepper(rhs, nx, sub, ca, dense=True).mapaccum(len(command))
    t0 = np.concatenate([[0.0], np.cumsum(h)[:-1]])
    _, dense = step(np.zeros(nx), np.asarray(command)[None, :], t0[None, :], np.asarray(h)[None, :], parameters(p))
    t = (t0[:, None] + np.outer(h, np.arange(1, sub + 1) / sub)).reshape(-1)
    return np.concatenate([[0.0], t]), np.hstack([np.zeros((nx, 1)), np.asarray(dense)])


def end_sway(p: DoubleAxisOCP, state, t: float) -> float:
    """The payload's sway amplitude left by ``state`` at ``t`` s, m: the
    linearised fixed-pivot double pendulum's two modes, each mode's
    amplitude times its payload offset (l1 + l2) phi1 + l2 phi2 per unit,
    summed (an upper bound of the payload's swing)."""
    from ..plant.double import double_pendulum_mk

    l1 = float(pieces_at(p.rope, t)[0])
    Mq, Kq = double_pendulum_mk(math.inf, p.hook_mass, p.payload_mass, l1, p.sling_length, p.gravity,
                                p.payload_inertia)
    lam, vecs = np.linalg.eig(np.linalg.solve(Mq, Kq))
    lam, vecs = lam.real, vecs.real
    angles, rates = np.array([state[2], state[4]], dtype=float), np.array([state[3], state[5]], dtype=float)
    c, s = np.linalg.solve(vecs, angles), np.linalg.solve(vecs, rates) / np.sqrt(lam)
    offset = np.array([l1 + p.sling_length, p.sling_length]) @ vecs  # payload offset per unit of each mode
    return float(np.sum(np.abs(offset) * np.hypot(c, s)))


__all__ = ["DoubleAxisOCP", "INTERVALS_PER_PERIOD", "OBJECTIVES", "end_sway", "integrate", "intervals_for",
           "parameters", "rhs_functions", "solve"]
