"""Linear model predictive control of one axis, solved by OSQP.

The crane's linear model (thesis eq. 3.6/3.7) is two decoupled axes, and
every constraint here (drive force, drive speed, sway angle) is per axis,
so the MPC over both axes, with block-diagonal dynamics and a cost that is
a sum over the axes, splits exactly into two independent QPs of one axis
each: solving them apart is the same optimum at less cost.

Each solve, at ``rate`` Hz when the call's time reaches it:

    minimise   sum_k |x_k - x_ref,k|^2_Q + R (u_k - u_ref,k)^2 + |x_N - x_ref,N|^2_P
               + rho (s_v,k^2 + s_a,k^2) + rho_1 (s_v,k + s_a,k)
    subject to x_0 = measured state, x_k+1 = Ad x_k + Bd u_k + c,
               |u_k| <= force limit (hard),
               |v_k| <= speed limit + s_v,k, |theta_k| <= max sway + s_a,k, s >= 0 (soft: a gust
               may push the state beyond them, and the QP must stay feasible),

with (Ad, Bd) the zero-order-hold discretisation at the period of the model
re-linearised at the measured rope length (on a 1 % grid) with the sway's
damping -2 (l'/l) theta' at the hoist plan's rate l'/l then (on a grid of
HOIST_RATE_STEP), P the discrete Riccati solution
there (the infinite-horizon cost beyond the horizon), x_ref, u_ref the
planned trajectory and its force shifted by the disturbance's steady
target (below), and c the estimated disturbance's effect per period.

The models of the grid points a hoist plan passes through (``rope``) are
made once, at design: the discretisation, P, and the QP condensed onto the
inputs (the states eliminated through the dynamics). Each solve first takes
the condensed QP's unconstrained optimum (one matrix-vector product) and
checks it against every bound over the horizon: where none binds it is the
constrained QP's optimum too (a convex QP's KKT conditions hold with every
multiplier zero and the slacks at zero, their cost's gradient rho_1 > 0),
and OSQP is not called. Only a solve where a bound binds goes to OSQP (an
ADMM solver for sparse convex QPs: maintained, Apache-2.0, warm-started
from its last solution, its matrices' values updatable in place when the
model is re-linearised). The first input is held until the next solve. A
solve that fails (OSQP does not converge within its iteration budget, or
raises) is dropped: the last plan's next input is used instead, and the
miss counted. Every solve's wall-clock time is kept; one longer than its
period is counted, and with ``realtime`` dropped too (a real controller
would not have had its answer in time; the first solve excepted, before the
crane moves). ``realtime`` is off by default because it makes a run depend
on how busy the machine is: off, the same scenario gives the same trajectory.

Offset-free: what the model does not know shows as the gap between the
state measured at a solve and the one the last solve predicted for it. Two
disturbances are estimated from it (least squares, filtered by
:data:`DISTURBANCE_GAIN`): a force at the drive d_u (the friction, a
payload of another mass) and an unmatched force on the payload d_p (the
wind's gust: it enters the sway's acceleration only, direction [0, 0, 0, 1]
of the linear model). Both enter the prediction, c = Bd d_u + Ed d_p, and
the reference is shifted by their steady target: the state and force
(dx, du) at which the disturbed model rests with the *payload* (x + l theta)
where the plan puts it, so that a steady friction leaves no position
offset (3 kN of it would leave 30 mm) and a steady wind on the payload is
held with the trolley upwind and the payload on its goal.

With the payload observer (``payload_observer``, the default;
crane_mj.controllers.payload_force), d_p is instead the observer's force,
updated at every call from the payload's own equation (blind to the drive
and the friction), and only d_u comes from the gap. The prediction lets
that force go on changing at the observer's rate for :data:`RAMP_SECONDS`
and then holds it: each predicted state's target is that of its own
force, the offset's rate enters the reference speeds, and each period has
its own effect c_k (the condensed QP takes the sequence). A gust rises
and falls over seconds: held constant over the horizon, the estimate
left a light payload swinging 30 mm as the gust faded (Sobol case 5 of
scripts/bench_planning.py), ramped 14 mm.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .base import Controller, check_positive, check_single_model, check_weight
from .planned import PLAN_FORCE_FRACTION, PLAN_SPEED_FRACTION, TRACKING_Q

#: Soft-constraint penalties on the scaled slacks (speed in units of the speed
#: limit, angle in units of the sway limit): large against the tracking cost
#: (about 1 per unit), so the slack is used only where nothing else is feasible.
SLACK_QUADRATIC = 1e4
SLACK_LINEAR = 1e3
#: OSQP's tolerances: the force is found to about 1e-4 of its limit, a few
#: newtons, far below the drive's own ripple.
EPS = 1e-5
#: Share of each solve's prediction gap taken into the disturbance estimate:
#: a first-order filter of about 1 / 0.2 = 5 periods (0.25 s at 20 Hz),
#: slow against the sensor's noise, fast against the friction's changes.
DISTURBANCE_GAIN = 0.2
#: How long the MPC's prediction lets an estimated payload force go on
#: changing at its estimated rate before it holds it, s: a gust's rise or
#: fall lasts a few seconds (the realistic one's 4 s), a longer ramp would
#: overshoot its peak.
RAMP_SECONDS = 1.0
#: Relative step of the rope-length grid the model is re-linearised on (1 %).
LENGTH_STEP = 0.01
#: Step of the grid of the hoisting rate l'/l (1/s) the model is made on: the
#: sway's damping term -2 (l'/l) theta' is then within 0.001 1/s of the
#: rope's, a change of 0.3 % over a 3 s horizon.
HOIST_RATE_STEP = 0.002
#: How far (relative) the unconstrained optimum may pass a bound and still be
#: taken as the QP's answer: rounding only, far below OSQP's own EPS.
FEASIBLE = 1e-9


def sample_plan(plan, times) -> np.ndarray:
    """The plan's (position m, velocity m/s, angle rad, rate rad/s, force N)
    at each of ``times`` (s), shape (5, len(times)): ``AxisPlan.at``
    vectorised (linear between samples, the last sample held after them)."""
    times = np.asarray(times, dtype=float)
    cols, dt = getattr(plan, "columns", None), getattr(plan, "dt", None)
    if cols is None or dt is None:  # any object with .at(t)
        return np.array([plan.at(float(t)) for t in times], dtype=float).T
    n = cols.shape[1]
    x = np.maximum(times / dt, 0.0)
    k = np.minimum(x.astype(np.intp), n - 2)
    w = np.minimum(x - k, 1.0)
    return cols[:, k] * (1.0 - w) + cols[:, k + 1] * w


def grid_index(length: float) -> int:
    """The index of the grid length nearest ``length`` (m) on the geometric
    grid of :data:`LENGTH_STEP`: the model's error there is below the
    rope's own stretch, and re-linearising at every solve while hoisting
    would cost a new factorisation each time."""
    return round(math.log(length) / math.log1p(LENGTH_STEP))


def grid_length(k: int) -> float:
    """The rope length (m) of grid index ``k``."""
    return math.exp(k * math.log1p(LENGTH_STEP))


class LinearModel:
    """One grid length's discretised model and its QP's matrices (the
    module's docstring), built once per design.

    Attributes: ``Ad`` (4x4), ``Bd`` (4x1, per unit of the force limit),
    ``Ed`` (4, the payload disturbance's, per unit of the sway
    acceleration the force limit gives), ``P`` (4x4, the discrete Riccati
    solution), ``estimate`` (2x4: the gap's least-squares (d_u, d_p)),
    ``target`` (5x2: the steady (dx, du) per unit (d_u, d_p)), and the
    condensed QP's ``gain`` and ``check`` (see :meth:`unconstrained`).
    """

    def __init__(self, A, B, length, *, period, steps, force_limit, Qs, Rs, hoist_rate=0.0):
        import scipy.linalg

        A = np.array(A, dtype=float)
        A[3, 3] -= 2.0 * hoist_rate  # a rope changing length: l theta'' + 2 l' theta' + ... = 0
        B = np.asarray(B, dtype=float).reshape(4, 1)
        M = np.zeros((6, 6))
        M[:4, :4], M[:4, 4:5] = A, B
        M[3, 5] = abs(B[3, 0])  # the payload's force: a sway acceleration, in units of the force limit's
        E = scipy.linalg.expm(M * period)
        self.length = float(length)
        self.Ad, self.Bd, self.Ed = E[:4, :4], E[:4, 4:5] * force_limit, E[:4, 5] * force_limit
        self.P = scipy.linalg.solve_discrete_are(self.Ad, self.Bd, Qs, np.array([[Rs]]))
        D = np.column_stack([self.Bd[:, 0], self.Ed])
        self.estimate = np.linalg.pinv(D)
        self.drive_estimate = np.linalg.pinv(self.Bd)[0]  # the gap's d_u where d_p is known
        # d_p per unit of the payload's F / m (m/s^2): theta'' += F / (m l) = d_p force_limit |B_3|.
        self.per_acceleration = 1.0 / (self.length * force_limit * abs(B[3, 0]))
        K = np.zeros((5, 5))
        K[:4, :4], K[:4, 4] = self.Ad - np.eye(4), self.Bd[:, 0]
        K[4, 0], K[4, 2] = 1.0, self.length  # the payload's position, x + l theta, stays the plan's
        self.target = np.linalg.solve(K, np.vstack([-D, np.zeros((1, 2))]))
        self._condense(steps, Qs, Rs)

    def _condense(self, N, Qs, Rs):
        """The inputs' unconstrained optimum and the bounded rows as linear maps."""
        Ad, bd = self.Ad, self.Bd[:, 0]
        powers = [np.eye(4)]
        for _ in range(N):
            powers.append(Ad @ powers[-1])
        Phi = np.vstack(powers)  # x_k = Ad^k x_0 + ...
        g = np.concatenate([p @ bd for p in powers])
        Gam = np.zeros((4 * (N + 1), N))
        for j in range(N):
            Gam[4 * (j + 1):, j] = g[:4 * (N - j)]
        Lam = np.vstack([np.zeros((4, 4)), np.cumsum(np.array(powers[:N]), axis=0).reshape(4 * N, 4)])
        Qbar = np.zeros((4 * (N + 1), 4 * (N + 1)))
        for k in range(N):
            Qbar[4 * k:4 * k + 4, 4 * k:4 * k + 4] = Qs
        Qbar[4 * N:, 4 * N:] = self.P
        QG = Qbar @ Gam
        H = Gam.T @ QG + Rs * np.eye(N)
        Kw = np.linalg.solve(H, QG.T)  # V* = Kw (W - Phi x0 - Lam c) + Rs H^-1 w
        # One map from z = [W (4(N+1)), w (N), x0 (4), c (4)] to V*:
        self.gain = np.hstack([Kw, Rs * np.linalg.inv(H), -Kw @ Phi, -Kw @ Lam])
        # The speed and angle rows of x_1..x_N, from z and V*:
        rows = np.concatenate([4 * np.arange(1, N + 1) + 1, 4 * np.arange(1, N + 1) + 2])
        self.check = (Gam[rows], Phi[rows], Lam[rows])
        # A disturbance's effect that changes over the horizon, c_0..c_N-1: x_k gets sum_j<k Ad^(k-1-j) c_j.
        lag = np.arange(N + 1)[:, None] - 1 - np.arange(N)[None, :]  # k - 1 - j
        blocks = np.where((lag >= 0)[:, :, None, None], np.array(powers[:N])[np.maximum(lag, 0)], 0.0)
        Cseq = blocks.transpose(0, 2, 1, 3).reshape(4 * (N + 1), 4 * N)
        self.gain_seq, self.check_seq = -Kw @ Cseq, Cseq[rows]

    def unconstrained(self, W, w, x0, c):
        """(V*, the speeds and angles of x_1..x_N it predicts): the condensed QP's
        unconstrained optimum for the reference states W (N+1, 4), inputs w
        (N, scaled), the state x0 and the disturbance's effect c per period
        (4,), or per period of the horizon (N, 4)."""
        G, Phi, Lam = self.check
        if np.ndim(c) == 2:
            c = np.asarray(c).reshape(-1)
            V = self.gain[:, :-4] @ np.concatenate([W.reshape(-1), w, x0]) + self.gain_seq @ c
            return V, G @ V + Phi @ x0 + self.check_seq @ c
        z = np.concatenate([W.reshape(-1), w, x0, c])
        V = self.gain @ z
        return V, G @ V + Phi @ x0 + Lam @ c


class MPC(Controller):
    """Plan-tracking linear MPC of one axis; see the module docstring.

    Parameters
    ----------
    plan : crane_mj.controllers.planned.AxisPlan
        The planned state and force.
    model : callable
        ``model(rope_length m) -> (A, B)``: the axis's continuous linear model.
    force_limit, speed_limit : float
        Hard force bound (N) and soft speed bound (m/s), the drive's.
    max_sway : float
        Soft sway-angle bound, rad.
    Q, R : state weight (4, or 4x4) and input weight, per N^2.
    rate : solves per second, Hz.
    horizon : prediction horizon, s (rounded to whole periods).
    realtime : drop a solve that took longer than its period (wall clock).
    rope : crane_mj.controllers.RopePlan or None
        The hoist's planned rope length: the model at each solve has its
        hoisting rate l'/l (the sway's damping term -2 (l'/l) theta'), and
        the models of the (length, rate) grid points it passes through are
        made here, at design; another is made when first met (and kept).
        None: the rope is taken as held (l' = 0).
    observer : crane_mj.controllers.payload_force.PayloadForceObserver or None
        The estimate of the force on the payload, updated at every call
        (blind to the drive and the friction): d_p is its F at each solve,
        and only d_u is taken from the prediction's gap. None: both from
        the gap.
    """

    name = "mpc"
    stateful = True

    def __init__(self, plan, model, *, force_limit, speed_limit, max_sway, Q, R, rate, horizon, realtime=False,
                 rope=None, observer=None):
        import osqp  # noqa: F401 - fail at design time, not at the first solve

        self.plan, self.model = plan, model
        self.force_limit = check_positive(force_limit, "force limit")
        self.speed_limit = check_positive(speed_limit, "speed limit")
        self.max_sway = check_positive(max_sway, "max sway")
        self.Q = check_weight(Q, "Q")
        self.R = check_positive(R, "R")
        self.rate = check_positive(rate, "rate")
        self.period = 1.0 / self.rate
        self.steps = max(2, int(round(check_positive(horizon, "horizon") / self.period)))
        self.realtime = bool(realtime)
        self.observer = observer
        # Scaling: the input in units of the force limit, the cost over R's.
        self._Rs = 1.0
        self._Qs = self.Q / (self.R * self.force_limit**2)
        N = self.steps
        self._offsets = np.concatenate([np.arange(N + 1), np.arange(N) + 0.5]) * self.period
        self._models = {}  # LinearModel per (grid rope length m, grid l'/l 1/s): design data, kept across runs
        self.rope = rope
        if rope is not None:
            self._hoist_models(rope)
        self._build_qp()
        self.reset()

    # ---- bookkeeping -------------------------------------------------------------------------

    def reset(self):
        self.solve_times = []  # (t s, seconds the solve took, accepted)
        self.misses = 0  # solves dropped (failed, or too slow with realtime): the last plan held
        self.osqp_solves = 0  # solves where a bound bound and OSQP was called
        self.unbounded_solves = 0  # OSQP did not converge: the unconstrained optimum, clipped, acted
        self._next = 0.0
        self._u = None  # the last accepted plan of inputs, N (a list)
        self.planned_force = None  # the last accepted solve's own input sequence, N, before any clipping
        self._t_plan = 0.0
        self._solver = None
        self._length = None
        self._d = np.zeros(2)  # estimated (drive, payload) disturbances, in units of the force limit
        self._predicted = None  # the state the last accepted solve predicted for the next solve
        self.last_error = None  # the last solver exception's message, if any
        if self.observer is not None:
            self.observer.reset()

    def _grid(self, length, t, rate=None):
        """(grid length m, grid l'/l 1/s) for the measured ``length`` at ``t``
        (the rate the rope plan has then, unless ``rate`` is given)."""
        if rate is None:
            rate = 0.0 if self.rope is None else float(self.rope(t)[1]) / length
        return grid_length(grid_index(length)), round(rate / HOIST_RATE_STEP) * HOIST_RATE_STEP

    def _linear(self, length, rate=0.0) -> LinearModel:
        """The model at grid ``length`` (m) and hoisting rate ``rate`` (l'/l, 1/s), made once."""
        m = self._models.get((length, rate))
        if m is None:
            A, B = self.model(length)
            m = self._models[(length, rate)] = LinearModel(A, B, length, period=self.period, steps=self.steps,
                                                           force_limit=self.force_limit, Qs=self._Qs, Rs=self._Rs,
                                                           hoist_rate=rate)
        return m

    def _hoist_models(self, rope):
        """The models of the grid points of the hoist's plan, sampled at the
        solves' times, each BLAS on one thread: the models are small (4x4,
        a 60-step horizon), and a second OpenBLAS thread only waits for
        work, 8x the process time of one (measured 88 against 11 ms a model on
        two loaded cores; scipy's OpenBLAS, loaded by the first design, starts
        with a thread per core whatever limit was set before it was loaded)."""
        import scipy.linalg  # noqa: F401 - loaded before the limit is set, so that the limit reaches it
        from threadpoolctl import threadpool_limits

        t = np.arange(0.0, rope.pieces[-1, 0] + self.period, self.period)
        with threadpool_limits(1, user_api="blas"):
            for l, v in zip(*rope(t)[:2]):
                self._linear(*self._grid(l, t=None, rate=v / l))

    # ---- the QP ------------------------------------------------------------------------------

    def _build_qp(self):
        """OSQP's sparse data, with marker values where Ad, Bd and P sit."""
        import scipy.sparse as sp

        N = self.steps
        nx, nu, ns = 4 * (N + 1), N, N + 1
        self._n = (nx, nu, ns)
        # Built once with marker values where Ad, Bd and P sit (no other entry
        # is near 1e6), so that a new linearisation writes its values into the
        # same sparse data in place.
        mark_a = 1e6 + np.arange(16.0).reshape(4, 4)
        mark_b = 2e6 + np.arange(4.0).reshape(4, 1)
        mark_p = 3e6 + np.arange(16.0).reshape(4, 4)
        mark_p = np.triu(mark_p) + np.triu(mark_p, 1).T
        # Variables [x_0..x_N, u_0..u_N-1, s_v,0..N, s_a,0..N].
        Pm = sp.triu(sp.block_diag([sp.kron(sp.eye(N), self._Qs), mark_p, self._Rs * sp.eye(N),
                                    SLACK_QUADRATIC * sp.eye(2 * ns)], format="csc"), format="csc")
        Ax = sp.kron(sp.eye(N + 1), sp.eye(4)) - sp.kron(sp.eye(N + 1, k=-1), mark_a)
        Bu = -sp.kron(sp.vstack([sp.csc_matrix((1, N)), sp.eye(N)]), mark_b)
        A_eq = sp.hstack([Ax, Bu, sp.csc_matrix((nx, 2 * ns))])
        # |v_k| <= v_lim (1 + s_v,k), |theta_k| <= theta_lim (1 + s_a,k), the slacks scaled to the limits.
        rows, lo, hi, bounds = soft_bound_rows(N, nx, nu, ns, self.speed_limit, self.max_sway)
        A = sp.vstack([A_eq, *rows, bounds], format="csc")
        A.sort_indices()
        Pm.sort_indices()
        self._A, self._P = A, Pm
        self._slots_a = [np.nonzero(A.data == -v)[0] for v in mark_a.flat]
        self._slots_b = [np.nonzero(A.data == -v)[0] for v in mark_b.flat]
        self._slots_p = [(np.nonzero(Pm.data == v)[0], i) for i, v in enumerate(np.triu(mark_p).flat) if v]
        self._l = np.concatenate([np.zeros(nx), *lo, -np.ones(nu), np.zeros(2 * ns)])
        self._u_bound = np.concatenate([np.zeros(nx), *hi, np.ones(nu), np.full(2 * ns, np.inf)])
        self._nvar = A.shape[1]

    def _setup(self):
        """A fresh OSQP (per run: the same scenario gives the same trajectory) at the current model."""
        import osqp

        self._solver = osqp.OSQP()
        self._solver.setup(self._P, np.zeros(self._nvar), self._A, self._l, self._u_bound, warm_starting=True,
                           verbose=False, eps_abs=EPS, eps_rel=EPS, polishing=False, max_iter=4000)

    def _fill(self, m: LinearModel):
        """Write the model ``m`` into the QP's data."""
        for slot, v in zip(self._slots_a, m.Ad.flat):
            self._A.data[slot] = -v
        for slot, v in zip(self._slots_b, m.Bd.flat):
            self._A.data[slot] = -v
        for slot, i in self._slots_p:
            self._P.data[slot] = m.P.flat[i]
        self._qp_model = m

    def _reference(self, t, m: LinearModel):
        """(W (N+1, 4), w (N,) scaled, c (4,)): the plan from ``t`` shifted by
        the disturbance's steady target, and the disturbance's effect per period."""
        N = self.steps
        ref = sample_plan(self.plan, t + self._offsets)
        shift = m.target @ self._d
        W = ref[:4, :N + 1].T + shift[:4]
        # The planned force over each hold (its value at the period's middle), plus the target's.
        w = ref[4, N + 1:] / self.force_limit + shift[4]
        c = m.Bd[:, 0] * self._d[0] + m.Ed * self._d[1]
        if self.observer is not None:
            return self._ramped(ref, m, c)
        return W, w, c

    def _ramped(self, ref, m: LinearModel, c):
        """The reference and disturbance of a payload force that goes on
        changing at its estimated rate for :data:`RAMP_SECONDS`, then holds:
        each step's shift the target of its own force, the offset's rate in
        the speeds, and each period's effect (N, 4)."""
        N = self.steps
        obs = self.observer
        rate = obs.rate * m.per_acceleration  # d_p per s
        tau = self._offsets[:N + 1]
        ramp = np.minimum(tau, RAMP_SECONDS)
        d_p = self._d[1] + rate * ramp
        shift = m.target @ np.vstack([np.full(N + 1, self._d[0]), d_p])  # (5, N + 1)
        W = ref[:4, :N + 1].T + shift[:4].T
        moving = tau < RAMP_SECONDS
        W[:, 1] += np.where(moving, -m.length * obs.rate / obs.gravity, 0.0)
        W[:, 3] += np.where(moving, obs.rate / obs.gravity, 0.0)
        mid = np.minimum(self._offsets[N + 1:], RAMP_SECONDS)  # each hold's middle
        d_mid = self._d[1] + rate * mid
        w = ref[4, N + 1:] / self.force_limit + (m.target[4] @ np.vstack([np.full(N, self._d[0]), d_mid]))
        cseq = np.outer(np.ones(N), m.Bd[:, 0] * self._d[0]) + np.outer(d_mid, m.Ed)
        return W, w, cseq

    def _solve(self, t, state, length):
        """The QP at ``t`` from ``state`` at the measured rope ``length`` m: the input sequence (N), or None."""
        m = self._linear(*self._grid(length, t))
        self._estimate(state, m)
        W, w, c = self._reference(t, m)
        V, rows = m.unconstrained(W, w, state, c)
        N = self.steps
        lim = 1.0 + FEASIBLE
        if (np.abs(V).max() > lim or np.abs(rows[:N]).max() > self.speed_limit * lim
                or np.abs(rows[N:]).max() > self.max_sway * lim):
            bounded = self._osqp(W, w, state, c, m)
            if bounded is None:
                # OSQP did not converge (a soft bound far violated, e.g. from a large start sway: thousands
                # of ADMM iterations): the tracking optimum without the soft bounds, its force clipped, acts
                # rather than the last plan, which knows nothing of the state it meets. Its plan is the
                # clipped sequence: planned_force is what a solve planned within the hard bound.
                self.unbounded_solves += 1
                V = np.clip(V, -1.0, 1.0)
            else:
                V = bounded
        self.planned_force = V * self.force_limit
        u_seq = np.clip(V, -1.0, 1.0)  # OSQP meets the bound to its tolerance, EPS
        # What the model predicts for the next solve from the input applied.
        self._pending = m.Ad @ state + m.Bd[:, 0] * u_seq[0] + (c[0] if np.ndim(c) == 2 else c)
        return u_seq * self.force_limit

    def _estimate(self, state, m: LinearModel):
        """The disturbances (d_u, d_p) at a solve: the last prediction's gap,
        least squares, filtered; d_p the observer's where there is one."""
        if self.observer is None:
            if self._predicted is not None:
                self._d = self._d + DISTURBANCE_GAIN * (m.estimate @ (state - self._predicted))
            return
        d_p = self.observer.acceleration * m.per_acceleration
        if self._predicted is not None:  # the gap less what the payload's new estimate explains
            gap = state - self._predicted - m.Ed * (d_p - self._d[1])
            self._d[0] += DISTURBANCE_GAIN * float(m.drive_estimate @ gap)
        self._d[1] = d_p

    def _osqp(self, W, w, state, c, m: LinearModel):
        """The constrained QP by OSQP: the scaled input sequence, or None."""
        N = self.steps
        nx, nu, _ = self._n
        if self._solver is None or self._qp_model is not m:
            self._fill(m)
            if self._solver is None:
                self._setup()
            else:
                self._solver.update(Px=self._P.data, Ax=self._A.data)
        q = np.zeros(self._nvar)
        q[:4 * N] = -(W[:N] @ self._Qs).reshape(-1)
        q[4 * N:4 * N + 4] = -m.P @ W[N]
        q[nx:nx + nu] = -self._Rs * w
        q[nx + nu:] = SLACK_LINEAR
        l, u = self._l.copy(), self._u_bound.copy()
        l[:4] = u[:4] = state
        # The disturbance enters each step's dynamics as a known input: x_k+1 - Ad x_k - Bd u_k = c.
        l[4:nx] = u[4:nx] = np.asarray(c).reshape(-1) if np.ndim(c) == 2 else np.tile(c, N)
        self._solver.update(q=q, l=l, u=u)
        self.osqp_solves += 1
        res = self._solver.solve(raise_error=False)
        self.last_info = res.info  # OSQP's status, iterations and times of the last solve
        if res.info.status_val not in (1, 2) or res.x is None or not np.all(np.isfinite(res.x)):
            return None
        return res.x[nx:nx + nu]

    # ---- the control law ---------------------------------------------------------------------

    def _tick(self, t, s, l):
        """A solve at ``t``: its plan kept, or the miss counted."""
        timed_solve(self, t, s, l, "MPC")

    def __call__(self, t, s, r, l=None):
        if self.observer is not None:
            length = self._length if l is None else l
            if length is not None:
                self.observer(t, s, length)
        if t >= self._next - 1e-9:
            self._tick(t, s, l)
        return held_force(self, t)


def timed_solve(ctl, t: float, s, l, what: str) -> bool:
    """One solve of a receding-horizon controller at ``t`` (the MPC's and the NMPC's).

    Calls ``ctl._solve(t, state, rope_length)``, times it and keeps its
    plan (``ctl._u`` N per period from ``ctl._t_plan``, ``ctl._predicted``
    from ``ctl._pending``) when it succeeded in time; a failure or, with
    ``ctl.realtime``, a solve past ``ctl.period`` holds the last plan and is
    counted in ``ctl.misses`` (the first solve has no deadline: the crane
    waits at rest for its controller). Every solve is in ``ctl.solve_times``.

    Parameters
    ----------
    ctl : MPC or NMPC
    t : float
        s.
    s : sequence of float
        The axis's state.
    l : float or None
        The rope length, m (None: the last one given).
    what : str
        The controller's name, for the error without a rope length.

    Returns
    -------
    bool
        Whether the solve's plan was kept.
    """
    ctl._next = t + ctl.period
    t0 = time.perf_counter()
    try:
        if l is not None:
            ctl._length = check_positive(float(l), "rope length")
        if ctl._length is None:
            raise ValueError(f"the {what} needs the rope length with each call")
        u = ctl._solve(t, np.asarray(s, dtype=float), ctl._length)
    except Exception as exc:  # noqa: BLE001 - any solver failure: hold the last plan, count it
        ctl.last_error = f"{type(exc).__name__}: {exc}"
        u = None
    took = time.perf_counter() - t0
    on_time = took <= ctl.period or not ctl.solve_times
    accepted = u is not None and (on_time or not ctl.realtime)
    ctl.solve_times.append((t, took, accepted))
    if accepted:
        ctl._u, ctl._t_plan = u.tolist(), t
        ctl._predicted = ctl._pending
    else:
        ctl.misses += 1
        ctl._predicted = None  # the held plan's prediction is not this solve's
    return accepted


def held_force(ctl, t: float) -> float:
    """The force of the plan a receding-horizon controller holds at ``t``, N:
    its period's entry (the last one past the horizon), or the planned force
    within the drive's limit while no solve has succeeded yet."""
    u = ctl._u
    if u is None:
        return float(np.clip(ctl.plan.at(t)[4], -ctl.force_limit, ctl.force_limit))
    k = int((t - ctl._t_plan) * ctl.rate + 1e-9)
    return u[k] if k < len(u) else u[-1]


def mpc(A, B, planner=None, model=None, limits=None, rope=None, *, Q=None, R=None, plan_force_fraction=None,
        plan_speed_fraction=None, mpc_rate=None, mpc_horizon=None, mpc_max_sway=None, mpc_realtime=None,
        payload_observer=None, plan_model=None):
    """Design the plan-tracking MPC of one axis.

    Parameters
    ----------
    A, B : array_like
        The axis's model at the design rope length (checked; the MPC
        re-linearises through ``model`` at each solve).
    planner : callable
        ``planner(force_fraction, speed_fraction) -> AxisPlan``.
    model : callable
        ``model(rope_length m) -> (A, B)``.
    limits : (force N, speed m/s)
        The drive's limits: the force is a hard bound, the speed a soft one.
    rope : crane_mj.controllers.RopePlan, optional
        The hoist's planned rope length (see :class:`MPC`).
    Q, R : keyword-only
        Tracking weights (default crane_mj.controllers.planned.TRACKING_Q and the thesis's R = 0.1).
    plan_force_fraction, plan_speed_fraction : keyword-only
        The plan's shares of the limits (see crane_mj.controllers.planned).
    mpc_rate : Hz (20); mpc_horizon : s (3); mpc_max_sway : rad (5 deg);
    mpc_realtime : drop solves slower than their period (False).
    payload_observer : bandwidth of the estimate of the force on the payload,
        rad/s (crane_mj.controllers.payload_force; default
        PAYLOAD_OBSERVER_BANDWIDTH); 0: the payload's force from the
        prediction's gap, as the drive's.
    plan_model : {None, "single"}, keyword-only
        The model (controller.plan_model): this design is the single
        pendulum's; "double" is refused here (controllers.mpc_double.mpc_double).
    """
    check_single_model(plan_model, "controllers.mpc_double.mpc_double")
    from .planned import payload_observer_for
    from .base import check_model
    from .lqr import THESIS_R

    check_model(A, B)
    if planner is None or model is None or limits is None:
        raise ValueError("the MPC needs a planner, a model of the rope length and the drive's limits (the scenario's)")
    force_limit, speed_limit = limits
    if force_limit is None or speed_limit is None:
        raise ValueError("the MPC needs the drive's force and speed limits")
    plan = planner(PLAN_FORCE_FRACTION if plan_force_fraction is None else plan_force_fraction,
                   PLAN_SPEED_FRACTION if plan_speed_fraction is None else plan_speed_fraction)
    return MPC(plan, model, force_limit=force_limit, speed_limit=speed_limit,
               max_sway=math.radians(5.0) if mpc_max_sway is None else mpc_max_sway,
               Q=TRACKING_Q if Q is None else Q, R=THESIS_R if R is None else R,
               rate=20.0 if mpc_rate is None else mpc_rate, horizon=3.0 if mpc_horizon is None else mpc_horizon,
               realtime=bool(mpc_realtime), rope=rope, observer=payload_observer_for(A, B, payload_observer, rope))


def soft_bound_rows(N: int, nx: int, nu: int, ns: int, speed_limit: float, max_sway: float):
    """The condensed QP's soft bounds (the linear and the nonlinear MPC share
    them): |v_k| <= v_lim (1 + s_v,k) and |theta_k| <= theta_lim (1 + s_a,k),
    the slacks scaled to the limits, over the N + 1 predicted states of 4
    (the variables: nx states, nu inputs, ns speed and ns sway slacks).

    Returns
    -------
    rows : list of scipy.sparse matrices
        The four constraint row blocks (speed from below, above; sway from below, above).
    lo, hi : list of numpy.ndarray
        Their bounds (m/s, rad; inf where open).
    bounds : scipy.sparse matrix
        The rows that bound the inputs and slacks themselves.
    """
    import scipy.sparse as sp

    sel_v = sp.kron(sp.eye(N + 1), np.array([[0.0, 1.0, 0.0, 0.0]]))
    sel_a = sp.kron(sp.eye(N + 1), np.array([[0.0, 0.0, 1.0, 0.0]]))
    zu, zs = sp.csc_matrix((N + 1, nu)), sp.csc_matrix((N + 1, ns))
    vs, as_ = speed_limit * sp.eye(N + 1), max_sway * sp.eye(N + 1)
    rows = [sp.hstack([sel_v, zu, -vs, zs]), sp.hstack([sel_v, zu, vs, zs]),
            sp.hstack([sel_a, zu, zs, -as_]), sp.hstack([sel_a, zu, zs, as_])]
    inf = np.inf
    lo = [np.full(N + 1, -inf), np.full(N + 1, -speed_limit), np.full(N + 1, -inf), np.full(N + 1, -max_sway)]
    hi = [np.full(N + 1, speed_limit), np.full(N + 1, inf), np.full(N + 1, max_sway), np.full(N + 1, inf)]
    return rows, lo, hi, sp.hstack([sp.csc_matrix((nu + 2 * ns, nx)), sp.eye(nu + 2 * ns)])
