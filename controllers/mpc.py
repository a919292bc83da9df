"""Linear model predictive control of one axis, solved by OSQP.

The crane's linear model (thesis eq. 3.6/3.7) is two decoupled axes, and
every constraint here (drive force, drive speed, sway angle) is per axis,
so the MPC over both axes, with block-diagonal dynamics and a cost that is
a sum over the axes, splits exactly into two independent QPs of one axis
each: solving them apart is the same optimum at less cost.

Each solve, at ``rate`` Hz when the call's time reaches it:

    minimise   sum_k |x_k - x_plan,k|^2_Q + R (u_k - u_plan,k)^2 + |x_N - x_plan,N|^2_P
               + rho (s_v,k^2 + s_a,k^2) + rho_1 (s_v,k + s_a,k)
    subject to x_0 = measured state, x_k+1 = Ad x_k + Bd u_k,
               |u_k| <= force limit (hard),
               |v_k| <= speed limit + s_v,k, |theta_k| <= max sway + s_a,k, s >= 0 (soft: a gust
               may push the state beyond them, and the QP must stay feasible),

with (Ad, Bd) the zero-order-hold discretisation at the period of the model
re-linearised at the measured rope length (on a 1 % grid), P the discrete Riccati solution
there (the infinite-horizon cost beyond the horizon), and x_plan, u_plan
the planned trajectory and its force. OSQP (an ADMM solver for sparse
convex QPs: maintained, Apache-2.0, warm-started from the last solution
(OSQP's warm_starting), and its matrices' values updatable in place
when the model is re-linearised) solves it. The first input is held until the next
solve. A solve that fails (OSQP does not converge within its iteration
budget, or raises) is dropped: the last plan's next input is used instead,
and the miss counted. Every solve's wall-clock time is kept; one longer
than its period is counted, and with ``realtime`` dropped too (a real
controller would not have had its answer in time; the first, cold solve
excepted, before the crane moves). ``realtime`` is off by default because
it makes a run depend on how busy the machine is: off, the same scenario
gives the same trajectory.

Offset-free: what the model does not know (the friction, the gust, a
payload of another mass) shows as the gap between the state measured at a
solve and the one the last solve predicted for it; its least-squares
projection on the input direction, filtered (:data:`DISTURBANCE_GAIN`), is
an estimated force d added to the dynamics, x_k+1 = Ad x_k + Bd (u_k + d),
so that the steady friction leaves no position offset (without it, 3 kN
of friction would).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .base import Controller, check_positive, check_weight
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
#: Relative step of the rope-length grid the model is re-linearised on (1 %).
LENGTH_STEP = 0.01


class MPC(Controller):
    """Plan-tracking linear MPC of one axis; see the module docstring.

    Parameters
    ----------
    plan : crane_mj.controllers.planned.AxisPlan
        The planned state and force.
    model : callable
        ``model(rope_length) -> (A, B)``: the axis's continuous linear model.
    force_limit, speed_limit : float
        Hard force bound (N) and soft speed bound (m/s), the drive's.
    max_sway : float
        Soft sway-angle bound, rad.
    Q, R : state weight (4, or 4x4) and input weight, per N^2.
    rate : solves per second, Hz.
    horizon : prediction horizon, s (rounded to whole periods).
    realtime : drop a solve that took longer than its period (wall clock).
    """

    name = "mpc"
    stateful = True

    def __init__(self, plan, model, *, force_limit, speed_limit, max_sway, Q, R, rate, horizon, realtime=False):
        import osqp  # noqa: F401 - fail at design time, not at the first solve

        self.plan, self.model = plan, model
        self.force_limit = check_positive(force_limit, "force limit")
        self.speed_limit = check_positive(speed_limit, "speed limit")
        self.max_sway = check_positive(max_sway, "max sway")
        self.Q = check_weight(Q, "Q")
        self.R = check_positive(R, "R")
        self.period = 1.0 / check_positive(rate, "rate")
        self.steps = max(2, int(round(check_positive(horizon, "horizon") / self.period)))
        self.realtime = bool(realtime)
        self.reset()

    # ---- bookkeeping -------------------------------------------------------------------------

    def reset(self):
        self.solve_times = []  # (t s, seconds the solve took, accepted)
        self.misses = 0  # solves dropped (failed, or too slow with realtime): the last plan held
        self._next = 0.0
        self._u = None  # the last accepted plan of inputs, N
        self._t_plan = 0.0
        self._solver = None
        self._length = None
        self._models = {}  # (Ad, Bd, P) per grid rope length
        self._d = 0.0  # estimated input disturbance, in units of the force limit
        self._predicted = None  # the state the last accepted solve predicted for the next solve
        self.last_error = None  # the last solver exception's message, if any

    # ---- the QP ------------------------------------------------------------------------------

    def _discrete(self, length):
        """(Ad, Bd scaled to the force limit, P) at ``length``, m."""
        import scipy.linalg

        A, B = self.model(length)
        A = np.asarray(A, dtype=float)
        B = np.asarray(B, dtype=float).reshape(4, 1)
        M = np.zeros((5, 5))
        M[:4, :4], M[:4, 4:] = A, B
        E = scipy.linalg.expm(M * self.period)
        Ad, Bd = E[:4, :4], E[:4, 4:] * self.force_limit  # the input scaled to the force limit
        P = scipy.linalg.solve_discrete_are(Ad, Bd, self._Qs, np.array([[self._Rs]]))
        return Ad, Bd, P

    def _grid_length(self, length) -> float:
        """The rope length the model is linearised at: ``length`` on a
        geometric grid of LENGTH_STEP (the model's error there is below the
        rope's own stretch; re-linearising at every solve while hoisting
        would cost a new factorisation each time)."""
        k = round(math.log(length) / math.log1p(LENGTH_STEP))
        return math.exp(k * math.log1p(LENGTH_STEP))

    def _setup(self, length):
        import osqp
        import scipy.sparse as sp

        N = self.steps
        # Scaling: the input in units of the force limit, the cost over R's.
        self._Rs = 1.0
        self._Qs = self.Q / (self.R * self.force_limit**2)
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
        sel_v = sp.kron(sp.eye(N + 1), np.array([[0.0, 1.0, 0.0, 0.0]]))
        sel_a = sp.kron(sp.eye(N + 1), np.array([[0.0, 0.0, 1.0, 0.0]]))
        zu, zs = sp.csc_matrix((N + 1, nu)), sp.csc_matrix((N + 1, ns))
        vs, as_ = self.speed_limit * sp.eye(N + 1), self.max_sway * sp.eye(N + 1)
        rows = [sp.hstack([sel_v, zu, -vs, zs]), sp.hstack([sel_v, zu, vs, zs]),
                sp.hstack([sel_a, zu, zs, -as_]), sp.hstack([sel_a, zu, zs, as_])]
        inf = np.inf
        lo = [np.full(N + 1, -inf), np.full(N + 1, -self.speed_limit), np.full(N + 1, -inf), np.full(N + 1, -self.max_sway)]
        hi = [np.full(N + 1, self.speed_limit), np.full(N + 1, inf), np.full(N + 1, self.max_sway), np.full(N + 1, inf)]
        bounds = sp.hstack([sp.csc_matrix((nu + 2 * ns, nx)), sp.eye(nu + 2 * ns)])
        A = sp.vstack([A_eq, *rows, bounds], format="csc")
        A.sort_indices()
        Pm.sort_indices()
        self._A, self._P = A, Pm
        self._slots_a = [np.nonzero(A.data == -v)[0] for v in mark_a.flat]
        self._slots_b = [np.nonzero(A.data == -v)[0] for v in mark_b.flat]
        self._slots_p = [(np.nonzero(Pm.data == v)[0], i) for i, v in enumerate(np.triu(mark_p).flat) if v]
        self._l = np.concatenate([np.zeros(nx), *lo, -np.ones(nu), np.zeros(2 * ns)])
        self._u_bound = np.concatenate([np.zeros(nx), *hi, np.ones(nu), np.full(2 * ns, inf)])
        self._nvar = A.shape[1]
        self._fill(length)
        self._solver = osqp.OSQP()
        self._solver.setup(self._P, np.zeros(self._nvar), self._A, self._l, self._u_bound, warm_starting=True,
                           verbose=False, eps_abs=EPS, eps_rel=EPS, polishing=False, max_iter=4000)

    def _fill(self, length):
        """Write the model at ``length`` (on the grid) into the QP's data."""
        if length not in self._models:
            self._models[length] = self._discrete(length)
        Ad, Bd, P = self._models[length]
        for slot, v in zip(self._slots_a, Ad.flat):
            self._A.data[slot] = -v
        for slot, v in zip(self._slots_b, Bd.flat):
            self._A.data[slot] = -v
        for slot, i in self._slots_p:
            self._P.data[slot] = P.flat[i]
        self._Bd, self._terminal, self._length = Bd, P, length

    def _update_model(self, length):
        """Re-linearise at ``length``: new values in the same sparsity."""
        self._fill(length)
        self._solver.update(Px=self._P.data, Ax=self._A.data)

    def _solve(self, t, state, length):
        """The QP at ``t`` from ``state``: the scaled input sequence, or None."""
        N = self.steps
        nx, nu, _ = self._n
        Bd = self._Bd
        Ad = self._models[self._length][0]
        if self._predicted is not None:  # the disturbance estimate: the last prediction's gap on the input direction
            gap = state - self._predicted
            self._d += DISTURBANCE_GAIN * float(np.linalg.lstsq(Bd, gap, rcond=None)[0][0])
        xr = np.array([self.plan.at(t + k * self.period)[:4] for k in range(N + 1)])
        # The planned force over each hold (its value at the period's middle),
        # less the estimated disturbance: holding the plan against a steady
        # force then costs nothing (offset-free).
        ur = np.array([self.plan.at(t + (k + 0.5) * self.period)[4] for k in range(N)]) / self.force_limit - self._d
        q = np.zeros(self._nvar)
        q[:4 * N] = -(xr[:N] @ self._Qs).reshape(-1)
        q[4 * N:4 * N + 4] = -self._terminal @ xr[N]
        q[nx:nx + nu] = -self._Rs * ur
        q[nx + nu:] = SLACK_LINEAR
        l, u = self._l.copy(), self._u_bound.copy()
        l[:4] = u[:4] = state
        # The disturbance enters each step's dynamics as a known input: x_k+1 - Ad x_k - Bd u_k = Bd d.
        rhs = np.tile(Bd[:, 0] * self._d, N)
        l[4:nx], u[4:nx] = rhs, rhs
        self._solver.update(q=q, l=l, u=u)
        res = self._solver.solve(raise_error=False)
        self.last_info = res.info  # OSQP's status, iterations and times of the last solve
        if res.info.status_val not in (1, 2) or res.x is None or not np.all(np.isfinite(res.x)):
            return None
        u_seq = np.clip(res.x[nx:nx + nu], -1.0, 1.0)
        # What the model predicts for the next solve from the input applied
        # (exactly: the QP's x_1 holds the dynamics only to OSQP's tolerance).
        self._pending = Ad @ state + Bd[:, 0] * (u_seq[0] + self._d)
        return u_seq * self.force_limit

    # ---- the control law ---------------------------------------------------------------------

    def __call__(self, t, s, r, l=None):
        if t >= self._next - 1e-9:
            self._next = t + self.period
            try:
                length = self._length if l is None else self._grid_length(float(l))
                if length is None:
                    raise ValueError("the MPC needs the rope length with each call")
            except (TypeError, ValueError) as exc:
                length = None
                self.last_error = f"{type(exc).__name__}: {exc}"
            if self._solver is None and length is not None:
                self._setup(length)  # once, before the first solve: a design-time cost, not a tick's
            t0 = time.perf_counter()
            try:
                if length is None:
                    raise ValueError(self.last_error)
                if length != self._length:
                    self._update_model(length)
                u = self._solve(t, np.asarray(s, dtype=float), length)
            except Exception as exc:  # noqa: BLE001 - any solver failure: hold the last plan, count it
                self.last_error = f"{type(exc).__name__}: {exc}"
                u = None
            took = time.perf_counter() - t0
            # The first solve starts cold (no warm start: thousands of ADMM
            # iterations, tens of ms) while the crane waits at rest for its
            # controller: it has no deadline. Every later one has its period.
            on_time = took <= self.period or not self.solve_times
            accepted = u is not None and (on_time or not self.realtime)
            self.solve_times.append((t, took, accepted))
            if accepted:
                self._u, self._t_plan = u, t
                self._predicted = self._pending
            else:
                self.misses += 1
                self._predicted = None  # the held plan's prediction is not this solve's
        if self._u is None:  # no plan yet (the first solve failed): the planned force
            return float(np.clip(self.plan.at(t)[4], -self.force_limit, self.force_limit))
        k = min(int((t - self._t_plan) / self.period + 1e-9), len(self._u) - 1)
        return float(self._u[k])


def mpc(A, B, planner=None, model=None, limits=None, *, Q=None, R=None, plan_force_fraction=None,
        plan_speed_fraction=None, mpc_rate=None, mpc_horizon=None, mpc_max_sway=None, mpc_realtime=None):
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
    Q, R : keyword-only
        Tracking weights (default crane_mj.controllers.planned.TRACKING_Q and the thesis's R = 0.1).
    plan_force_fraction, plan_speed_fraction : keyword-only
        The plan's shares of the limits (see crane_mj.controllers.planned).
    mpc_rate : Hz (20); mpc_horizon : s (3); mpc_max_sway : rad (5 deg);
    mpc_realtime : drop solves slower than their period (False).
    """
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
               realtime=bool(mpc_realtime))
