"""One axis's move as a minimum-time optimal-control problem (CasADi + IPOPT).

The model is the exact planar pendulum on a moving pivot with the hoist's
known rope plan l(t) (its l' and l'' enter the equations), the trolley's
mass M and the payload's m, the drive's lag (first or second order, where
the scenario has one) and the scenario's slide friction, the Coulomb part
smoothed as F_c tanh(v / FRICTION_SMOOTHING):

    (M + m s^2) x'' = F - b v - F_c tanh(v / eps) - m s (l'' - g c - l theta'^2)
    l theta'' = -(x'' c + g s + 2 l' theta')          (s, c: sin, cos theta)

(the second line is the pendulum's; the first the horizontal momentum
M x'' + m p'' = F - friction with p = x + l sin theta eliminated by it).
The controls are the drive's commanded force, held over each of N intervals
of a grid that stretches with the free final time T (direct multiple
shooting, RK4 with substeps). Bounds: |command| <= the force share, |x'| <=
the speed share, |x''| <= the drive's acceleration limit at every node and in
the middle of every interval;
rest-to-rest: x(T) = D, x' = theta = theta' = 0 and the drive's force at rest.

Objectives (:class:`AxisOCP`): ``"rest"`` minimises T; ``"band"`` minimises
the time T1 after which the payload p stays within ``band`` of the goal
(a second phase of free length T2 keeps |p - D| <= band at its nodes and
ends at rest); ``"effort"`` (an axis that is not binding) arrives at rest at
a fixed T with the least integral of the squared command.

After the solve the plan is integrated again with 8x finer RK4 steps under
the same held commands: its end sway is the plan's own error, checked
before the plan is used (:data:`END_SWAY_TOLERANCE`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .profiles import pieces_at

#: Velocity scale of the smoothed Coulomb friction, m/s: tanh(v / 0.01)
#: reaches 0.995 of the full friction at 3 cm/s.
FRICTION_SMOOTHING = 0.01
#: Residual sway of a plan re-integrated with finer steps, as the payload's
#: sway amplitude l hypot(theta, theta' / omega), m: a twentieth of the 20 mm
#: a move must end within. A coarser plan is solved again on a finer grid.
END_SWAY_TOLERANCE = 1e-3
#: Intervals per shortest pendulum period of the move, and the grid's limits.
INTERVALS_PER_PERIOD = 12
MIN_INTERVALS, MAX_INTERVALS = 50, 400


@dataclasses.dataclass(frozen=True)
class AxisOCP:
    """One axis's move of ``distance`` m (> 0; the caller mirrors a move back).

    Masses kg, gravity m/s^2, ``rope`` the hoist plan's pieces
    (crane_mj.sim.inputs.hoist_plan), force N, speed m/s, acceleration
    m/s^2, lag time constant s / natural frequency rad/s, friction N s/m and N,
    ``band`` m (objective "band"), ``duration`` s (objective "effort").
    """

    distance: float
    driven_mass: float
    payload_mass: float
    gravity: float
    rope: tuple
    force_limit: float
    speed_limit: float
    accel_limit: float
    lag: str = "none"
    time_constant: float = 0.1
    natural_frequency: float = 10.0
    damping_ratio: float = 0.7
    viscous: float = 0.0
    coulomb: float = 0.0
    objective: str = "rest"
    band: float = 0.05
    duration: float | None = None

    @property
    def lag_states(self) -> int:
        return {"none": 0, "first": 1, "second": 2}[self.lag]

    def shortest_period(self) -> float:
        """The shortest pendulum period of the rope plan, s."""
        return 2.0 * math.pi * math.sqrt(min(min(p[1] for p in self.rope), self.rope[-1][1]) / self.gravity)


@dataclasses.dataclass
class Solution:
    """A solved move: node times s, held commands N (per interval), the
    fine re-integration (times s, states [x, v, theta, theta', lag...]),
    the objective's optimum s, the end of the move s, its end sway m."""

    t_nodes: np.ndarray
    command: np.ndarray
    t_fine: np.ndarray
    states: np.ndarray
    optimum: float
    end: float
    end_sway: float
    solve_seconds: float


#: Pieces of the rope plan the solver takes (a trapezoid has at most five;
#: fewer are padded with copies of the last).
ROPE_PIECES = 5


def physical_parameters(p: AxisOCP) -> np.ndarray:
    """The model's numbers as the solver's parameter vector: M, m, g, b, F_c,
    the lag's tau, omega_n, zeta, then the rope's pieces (t0, l, l', l'')."""
    rope = list(p.rope) + [p.rope[-1]] * (ROPE_PIECES - len(p.rope))
    if len(rope) != ROPE_PIECES:
        raise ValueError(f"a rope plan of at most {ROPE_PIECES} pieces, got {len(p.rope)}")
    head = [p.driven_mass, p.payload_mass, p.gravity, p.viscous, p.coulomb, p.time_constant, p.natural_frequency,
            p.damping_ratio]
    return np.array(head + [x for piece in rope for x in piece], dtype=float)


def _rhs(lag: str, ca):
    """CasADi SX functions (state, command N, t s, parameters) -> the state's
    derivative, and -> the trolley's acceleration m/s^2."""
    nx = 4 + {"none": 0, "first": 1, "second": 2}[lag]
    s_x, u, t = ca.SX.sym("x", nx), ca.SX.sym("u"), ca.SX.sym("t")
    par = ca.SX.sym("par", 8 + 4 * ROPE_PIECES)
    M, m, g, b, fc, tau, wn, z = (par[k] for k in range(8))
    rope = [tuple(par[8 + 4 * k + j] for j in range(4)) for k in range(ROPE_PIECES)]
    v, th, w = s_x[1], s_x[2], s_x[3]
    l, dl, ddl = pieces_at(rope, t, ca.if_else)
    force = u if lag == "none" else s_x[4]
    sn, cs = ca.sin(th), ca.cos(th)
    friction = b * v + fc * ca.tanh(v / FRICTION_SMOOTHING)
    xdd = (force - friction - m * sn * (ddl - g * cs - l * w * w)) / (M + m * sn * sn)
    wdd = -(xdd * cs + g * sn + 2.0 * dl * w) / l
    out = [v, xdd, w, wdd]
    if lag == "first":
        out.append((u - s_x[4]) / tau)
    elif lag == "second":
        out += [s_x[5], wn * wn * (u - s_x[4]) - 2.0 * z * wn * s_x[5]]
    args = [s_x, u, t, par]
    return ca.Function("rhs", args, [ca.vertcat(*out)]), ca.Function("xdd", args, [xdd])


def _stepper(rhs, nx: int, substeps: int, ca, dense: bool = False):
    """RK4 over one interval (state, command, t0, h, parameters) -> end state
    (and, with ``dense``, the states after each substep, nx x substeps)."""
    x0, u, t0, h = ca.MX.sym("x0", nx), ca.MX.sym("u"), ca.MX.sym("t0"), ca.MX.sym("h")
    par = ca.MX.sym("par", rhs.size1_in(3))
    x, dt, kept = x0, h / substeps, []
    for j in range(substeps):
        t = t0 + j * dt
        k1 = rhs(x, u, t, par)
        k2 = rhs(x + 0.5 * dt * k1, u, t + 0.5 * dt, par)
        k3 = rhs(x + 0.5 * dt * k2, u, t + 0.5 * dt, par)
        k4 = rhs(x + dt * k3, u, t + dt, par)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        kept.append(x)
    outs = [x, ca.horzcat(*kept)] if dense else [x]
    return ca.Function("step", [x0, u, t0, h, par], outs)


def substeps_for(p: AxisOCP, h: float) -> int:
    """RK4 substeps per interval of h s: each at most a tenth of the shortest
    period and the lag's time constant (or 1 / natural frequency)."""
    fast = p.shortest_period() / 10.0
    if p.lag == "first":
        fast = min(fast, p.time_constant)
    elif p.lag == "second":
        fast = min(fast, 1.0 / p.natural_frequency)
    return max(2, int(math.ceil(h / fast)))


def intervals_for(p: AxisOCP, duration: float) -> int:
    """The grid's intervals for a move of about ``duration`` s."""
    n = int(math.ceil(INTERVALS_PER_PERIOD * duration / p.shortest_period()))
    n = MIN_INTERVALS * (1 << max(0, math.ceil(math.log2(max(n, 1) / MIN_INTERVALS))))  # few structures
    return min(MAX_INTERVALS, n)


def _scales(p: AxisOCP) -> np.ndarray:
    """Scale of each state in the NLP (m, m/s, rad, rad/s, N, N/s): IPOPT
    sees every variable near 1 (the speed's scale is its limit)."""
    s = [max(p.distance, 1.0), p.speed_limit, 0.1, 0.1]
    if p.lag_states:
        s.append(p.force_limit)
    if p.lag_states == 2:
        s.append(p.force_limit * p.natural_frequency)
    return np.array(s)


def _trapezoid_bound(p: AxisOCP) -> float:
    """The drive-limited travel time (speed and acceleration limits), s."""
    d, v, a = p.distance, p.speed_limit, p.accel_limit
    return 2.0 * math.sqrt(d / a) if d <= v * v / a else d / v + v / a


#: IPOPT's iterations per solve before it gives up (and the next guess is tried).
MAX_ITER = 3000

#: Problems by structure (lag, objective, intervals, substeps). A structure
#: met the first time is solved as CasADi's expression graph (MX: cheap to
#: build, its derivatives slower to evaluate; the interval's RK4 inside it
#: is SX, mapped over the intervals); met again (a sweep, a benchmark, the
#: MPC's re-plans) it is expanded to scalar expressions once (SX: about 10 s
#: to build and differentiate at 100 intervals, then each solve about 4x
#: faster) and kept, each solve setting only its parameters and initial
#: guess. A move solved before, in any process, is read back instead
#: (crane_mj.sim.ocp_cache).
_PROBLEMS: dict = {}
_SEEN: set = set()


class _Problem:
    """The Opti problem of one structure; its numbers are parameters."""

    def __init__(self, ca, lag: str, objective: str, n: int, substeps: int, expand: bool = True):
        rhs, xdd = _rhs(lag, ca)
        nx = rhs.size1_in(0)
        opti = self.opti = ca.Opti()
        self.n, self.objective = n, objective
        self.Xs, self.Us = opti.variable(nx, n + 1), opti.variable(1, n)
        self.par, self.scale = opti.parameter(rhs.size1_in(3)), opti.parameter(nx)
        self.goal, self.force, self.accel = opti.parameter(), opti.parameter(), opti.parameter()
        self.band, self.duration, self.lower, self.upper = (opti.parameter() for _ in range(4))
        self.period = opti.parameter()
        X = self.Xs * ca.repmat(self.scale, 1, n + 1)
        self.h, t0, self.t_opt, self.free = self._grid(ca)
        # The interval's RK4 expanded to scalar expressions (SX) before it is
        # mapped: unexpanded, the same MX graph's derivatives cost 1.6x the
        # process time per solve (measured 5.0 against 8.2 s on realistic.toml's x).
        step = _stepper(rhs, nx, substeps, ca, dense=True).expand().map(n)
        u = self.Us * self.force
        nxt, dense = step(X[:, :-1], u, t0, self.h, self.par)
        opti.subject_to(self.Xs[:, 1:] == nxt / ca.repmat(self.scale, 1, n))
        opti.subject_to(self.Xs[:, 0] == 0)
        opti.subject_to(self.Xs[0, n] == self.goal / self.scale[0])
        opti.subject_to(self.Xs[1:, n] == 0)
        opti.subject_to(opti.bounded(-1.0, self.Us, 1.0))
        opti.subject_to(opti.bounded(-1.0, self.Xs[1, :], 1.0))
        opti.subject_to(opti.bounded(-1.0, xdd.map(n)(X[:, :-1], u, t0, self.par) / self.accel, 1.0))
        self._between_nodes(ca, xdd, dense, u, t0, substeps)
        if objective == "band":
            self._band(ca, X, t0)
        self.expand = expand
        self.set_max_iter(MAX_ITER)

    def set_max_iter(self, max_iter: int):
        """IPOPT's options, with at most ``max_iter`` iterations per solve."""
        self.opti.solver("ipopt", {"print_time": False, "expand": self.expand, "ipopt.sb": "yes"},
                         {"print_level": 0, "max_iter": int(max_iter), "tol": 1e-9, "acceptable_tol": 1e-6})

    def _between_nodes(self, ca, xdd, dense, u, t0, substeps):
        """Speed and acceleration bounded in the middle of every interval too:
        bounded at the nodes alone, a minimum-time solution exceeds them in
        between (measured 0.5 % over the speed bound while coasting: the
        held force lets the speed bulge between two nodes at the bound).
        Every substep bounded cost 6x the solve time for the last 0.1 %."""
        j = substeps // 2 - 1  # the substep ending nearest the middle
        mid = dense[:, j::substeps]
        t = t0 + self.h * ((j + 1) / substeps)
        self.opti.subject_to(self.opti.bounded(-1.0, mid[1, :] / self.scale[1], 1.0))
        self.opti.subject_to(self.opti.bounded(-1.0, xdd.map(self.n)(mid, u, t, self.par) / self.accel, 1.0))

    def _grid(self, ca):
        """(h per interval, interval start times, the objective's time, the free times)."""
        opti, n = self.opti, self.n
        if self.objective == "effort":
            h = ca.repmat(self.duration / n, 1, n)
            opti.minimize(ca.sumsqr(self.Us) / n)
            return h, ca.linspace(0, 1, n + 1)[:-1].T * self.duration, self.duration, []
        if self.objective == "rest":
            T = opti.variable()
            opti.subject_to(T >= self.lower)
            opti.subject_to(T <= self.upper)
            opti.minimize(T)
            return ca.repmat(T / n, 1, n), ca.linspace(0, 1, n + 1)[:-1].T * T, T, [T]
        n1 = (3 * n) // 4
        n2 = n - n1
        T1, T2 = opti.variable(), opti.variable()
        opti.subject_to(T1 >= 0.2 * self.lower)
        opti.subject_to(T1 <= self.upper)
        opti.subject_to(T2 >= 0.05 * self.period)
        opti.subject_to(T2 <= 2.0 * self.period)
        opti.minimize(T1 + 0.01 * T2)
        h = ca.horzcat(ca.repmat(T1 / n1, 1, n1), ca.repmat(T2 / n2, 1, n2))
        t0 = ca.horzcat(ca.linspace(0, 1, n1 + 1)[:-1].T * T1, T1 + ca.linspace(0, 1, n2 + 1)[:-1].T * T2)
        return h, t0, T1, [T1, T2]

    def _band(self, ca, X, t0):
        """The payload within the band of the goal at every node of the second phase."""
        n1 = (3 * self.n) // 4
        ts, par = ca.SX.sym("t"), ca.SX.sym("par", self.par.shape[0])
        rope = [tuple(par[8 + 4 * k + j] for j in range(4)) for k in range(ROPE_PIECES)]
        length = ca.Function("l", [ts, par], [pieces_at(rope, ts, ca.if_else)[0]]).map(self.n - n1 + 1)
        tb = ca.horzcat(t0[:, n1:], ca.sum2(self.h))
        payload = X[0, n1:] + length(tb, self.par) * ca.sin(X[2, n1:])
        self.opti.subject_to(payload - self.goal <= self.band)
        self.opti.subject_to(payload - self.goal >= -self.band)

    def solve(self, p: AxisOCP, guess):
        """Set the numbers of ``p`` and the guess; the solved (h, commands N, T_opt)."""
        opti = self.opti
        scale = _scales(p)
        bound = _trapezoid_bound(p)
        values = {self.par: physical_parameters(p), self.scale: scale, self.goal: p.distance, self.force: p.force_limit,
                  self.accel: p.accel_limit, self.band: p.band, self.duration: p.duration or guess.duration,
                  self.lower: 0.5 * bound, self.upper: 20.0 * max(guess.duration, bound),
                  self.period: 2.0 * math.pi * math.sqrt(p.rope[-1][1] / p.gravity)}
        for k, v in values.items():
            opti.set_value(k, v)
        t = np.linspace(0.0, guess.duration, self.n + 1)
        states, command = guess(t)
        opti.set_initial(self.Xs, states / scale[:, None])
        opti.set_initial(self.Us, np.clip(command[:-1] / p.force_limit, -1.0, 1.0))
        for T, share in zip(self.free, (0.9, 0.1) if len(self.free) == 2 else (1.0,)):
            opti.set_initial(T, share * guess.duration)
        sol = opti.solve()
        h = np.atleast_1d(np.asarray(sol.value(self.h), dtype=float)).reshape(-1)
        u = np.atleast_1d(np.asarray(sol.value(self.Us), dtype=float)).reshape(-1) * p.force_limit
        return h, u, float(sol.value(self.t_opt))


def _problem(ca, p: AxisOCP, n: int, substeps: int) -> _Problem:
    key = (p.lag, p.objective, n, substeps)
    if key in _PROBLEMS:
        return _PROBLEMS[key]
    if key not in _SEEN:
        _SEEN.add(key)
        return _Problem(ca, p.lag, p.objective, n, substeps, expand=False)
    _PROBLEMS[key] = _Problem(ca, p.lag, p.objective, n, substeps)
    return _PROBLEMS[key]


class SolveFailed(RuntimeError):
    """IPOPT found no move from any initial guess (the message says how it ended)."""


def solve(p: AxisOCP, guesses, *, intervals: int | None = None) -> Solution:
    """Solve ``p`` from the first of ``guesses`` that converges (each a
    callable t -> (states, commands) with a ``duration`` s); refine the grid
    (twice the intervals, warm-started from the last solution) while the
    re-integrated plan's end sway exceeds :data:`END_SWAY_TOLERANCE`.

    Raises
    ------
    SolveFailed : no guess converged.
    """
    import time

    import casadi as ca

    from . import ocp_cache

    start = time.perf_counter()
    n = intervals or intervals_for(p, guesses[0].duration)
    memo = ocp_cache.key(p, n, guesses)
    hit = ocp_cache.load(memo, p)
    sol = _solution(p, *hit) if hit is not None else None
    if sol is not None and _arrives(p, sol):
        sol.solve_seconds = time.perf_counter() - start
        return sol
    reasons = []
    for guess in guesses:
        try:
            sol = _solve_once(ca, p, n, guess)
        except SolveFailed as exc:
            reasons.append(str(exc))
            continue
        while sol.end_sway > END_SWAY_TOLERANCE and n < MAX_INTERVALS:
            n = min(MAX_INTERVALS, 2 * n)
            try:
                sol = _solve_once(ca, p, n, _Resume(sol))
            except SolveFailed:
                break
        sol.solve_seconds = time.perf_counter() - start
        ocp_cache.store(memo, sol.t_nodes, sol.command, sol.optimum)
        return sol
    raise SolveFailed("; ".join(dict.fromkeys(reasons)))


def _solve_once(ca, p: AxisOCP, n: int, guess) -> Solution:
    problem = _problem(ca, p, n, substeps_for(p, guess.duration / n))
    try:
        h, u, optimum = problem.solve(p, guess)
    except RuntimeError as exc:
        raise SolveFailed(f"IPOPT: {_how_it_ended(problem.opti, exc)}") from None
    return _solution(p, np.concatenate([[0.0], np.cumsum(h)]), u, optimum)


def _solution(p: AxisOCP, t_nodes, u, optimum: float) -> Solution:
    """The solved commands ``u`` (N) held between ``t_nodes`` (s), re-integrated."""
    t_fine, states = integrate(p, u, np.diff(t_nodes))
    end = float(t_nodes[-1])
    return Solution(t_nodes, u, t_fine, states, optimum, end, _end_sway(p, states[:, -1], end), 0.0)


def _arrives(p: AxisOCP, sol: Solution) -> bool:
    """Whether the re-integrated move ends at the goal and at rest there,
    within the plan's end-sway tolerance (in m, and in m/s for the speed):
    the check of a remembered answer (crane_mj.sim.ocp_cache)."""
    end = sol.states[:, -1]
    return bool(abs(end[0] - p.distance) <= END_SWAY_TOLERANCE and abs(end[1]) <= END_SWAY_TOLERANCE
                and sol.end_sway <= END_SWAY_TOLERANCE)


def _how_it_ended(opti, exc: Exception) -> str:
    """IPOPT's return status, or (where it never ran: invalid numbers in the
    initial guess) the first line of CasADi's error."""
    for stats in (lambda: opti.stats(), lambda: opti.debug.stats()):
        try:
            return str(stats()["return_status"])
        except (RuntimeError, KeyError):
            pass
    else:
        lines = [s.strip() for s in str(exc).splitlines() if s.strip()]
        useful = [s for s in lines if not s.startswith(("Error in", "Notify"))]
        return (useful or lines or ["failed"])[0][:160]


class _Resume:
    """A solution as the initial guess of a finer grid."""

    def __init__(self, sol: Solution):
        self.sol, self.duration = sol, sol.end

    def __call__(self, t):
        s = self.sol
        scale = t[-1] / s.end if s.end > 0 else 1.0
        tt = t / scale
        states = np.array([np.interp(tt, s.t_fine, row) for row in s.states])
        k = np.clip(np.searchsorted(s.t_nodes, tt, side="right") - 1, 0, len(s.command) - 1)
        return states, s.command[k]


def integrate(p: AxisOCP, command, h, fine: int = 8):
    """The move under held ``command`` (N per interval of ``h`` s) integrated
    with ``fine`` x the solve's RK4 substeps: (times s, states (nx, len))."""
    import casadi as ca

    rhs, _ = _rhs(p.lag, ca)
    nx = 4 + p.lag_states
    n = len(command)
    sub = fine * substeps_for(p, float(np.max(h)))
    step = _stepper(rhs, nx, sub, ca, dense=True).mapaccum(n)
    t0 = np.concatenate([[0.0], np.cumsum(h)[:-1]])
    _, dense = step(np.zeros(nx), np.asarray(command)[None, :], t0[None, :], np.asarray(h)[None, :],
                    physical_parameters(p))
    dense = np.asarray(dense)
    t = (t0[:, None] + np.outer(h, np.arange(1, sub + 1) / sub)).reshape(-1)
    return np.concatenate([[0.0], t]), np.hstack([np.zeros((nx, 1)), dense])


def _end_sway(p: AxisOCP, state, t: float) -> float:
    """The sway amplitude at the payload, m, of ``state`` at t s."""
    l = float(pieces_at(p.rope, t)[0])
    return l * math.hypot(float(state[2]), float(state[3]) / math.sqrt(p.gravity / l))


__all__ = ["AxisOCP", "END_SWAY_TOLERANCE", "FRICTION_SMOOTHING", "SolveFailed", "Solution", "integrate", "intervals_for", "solve", "substeps_for"]
