"""The plan-tracking linear MPC of one axis of a hook crane, predicting with
the 6-state double pendulum (issue #27), solved by OSQP.

As controllers.mpc (its cost, its bounds, its hold of the first input, its
timing and misses: :func:`controllers.mpc.timed_solve`), on the state
z = [x, x', theta1, theta1', theta2, theta2'] of crane_mj.plant.double, at
``rate`` Hz over ``horizon`` s:

    minimise   sum_k |z_k - z_ref,k|^2_Q + R (u_k - u_ref,k)^2 + |z_N - z_ref,N|^2_P
               + rho (s_v,k^2 + s_a,k^2) + rho_1 (s_v,k + s_a,k)
    subject to z_0 = the estimate, z_k+1 = Ad z_k + Bd (u_k + d_u),
               |u_k| <= force limit (hard), |v_k| <= speed limit + s_v,k,
               |theta1_k| and |theta1_k + theta2_k| (the rope's and the
               payload's angle) <= max sway + s_a,k, s >= 0 (soft),

(Ad, Bd) the zero-order hold of the 6-state model at the period, P its
discrete Riccati solution, z_ref, u_ref the double plan (crane_mj.sim.planner
with model "double") and Q the tracking weight spread over both pendulums
as lqr-double spreads it (controllers.double.double_weight). The state's
sling half, which no sensor sees, is lqr-double's Kalman estimate
(controllers.double.SlingEstimator), updated at every call. d_u is a force
at the drive estimated from each solve's prediction gap (least squares,
filtered by controllers.mpc.DISTURBANCE_GAIN): the friction the plan does not
know, held by its steady target, the force -d_u. The model is the rope's
length at the design (t = 0); the single MPC's rope grid and payload-force
observer are the single pendulum's and are not used here.

The QP is condensed onto the inputs at design; a solve first takes its
unconstrained optimum and checks every bound (controllers.mpc's argument:
where none binds, that is the constrained optimum), and calls OSQP only
where one binds.
"""

from __future__ import annotations

import numpy as np

from .base import Controller, check_positive
from .double import DOUBLE_STATE, SlingEstimator, check_double_model, double_weight
from .lqr import THESIS_R
from .mpc import DISTURBANCE_GAIN, EPS, FEASIBLE, SLACK_LINEAR, SLACK_QUADRATIC, held_force, timed_solve
from .planned import PLAN_FORCE_FRACTION, PLAN_SPEED_FRACTION, TRACKING_Q, DoubleAxisPlan


def _discretised(A, B, period, force_limit):
    """(Ad, Bd per unit of the force limit) of the zero-order hold at ``period`` s."""
    import scipy.linalg

    n = DOUBLE_STATE
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = A, np.asarray(B).reshape(n, 1)
    E = scipy.linalg.expm(M * period)
    return E[:n, :n], E[:n, n] * force_limit


class DoubleMPC(Controller):
    """Plan-tracking linear MPC of one axis on the double pendulum; see the module docstring.

    Parameters
    ----------
    plan : crane_mj.controllers.planned.DoubleAxisPlan
    A, B, G : numpy.ndarray
        The 6-state model (6x6, 6x1) and the filter's noise inputs (6x2).
    force_limit, speed_limit : float
        N (hard) and m/s (soft).
    max_sway : float
        rad, soft, on the rope's and the payload's angles.
    Q : numpy.ndarray, shape (6, 6)
        State weight; ``R`` the input's, per N^2.
    rate, horizon : float
        Solves per second, Hz; the prediction, s.
    realtime : bool
        Drop a solve slower than its period (controllers.mpc.timed_solve).
    """

    name = "mpc"
    stateful = True

    def __init__(self, plan, A, B, G, *, force_limit, speed_limit, max_sway, Q, R, rate, horizon, realtime=False):
        import osqp  # noqa: F401 - fail at design time
        import scipy.linalg

        self.plan = plan
        self.force_limit = check_positive(force_limit, "force limit")
        self.speed_limit = check_positive(speed_limit, "speed limit")
        self.max_sway = check_positive(max_sway, "max sway")
        self.rate = check_positive(rate, "rate")
        self.period = 1.0 / self.rate
        self.steps = N = max(2, int(round(check_positive(horizon, "horizon") / self.period)))
        self.realtime = bool(realtime)
        self.estimator = SlingEstimator(A, B, G, self.force_limit)
        Qs = np.asarray(Q, dtype=float) / (check_positive(R, "R") * self.force_limit ** 2)
        self.Ad, self.bd = _discretised(A, B, self.period, self.force_limit)
        P = scipy.linalg.solve_discrete_are(self.Ad, self.bd[:, None], Qs, np.array([[1.0]]))
        self._condense(N, Qs, P)
        self._offsets = np.concatenate([np.arange(N + 1), np.arange(N) + 0.5]) * self.period
        self.reset()

    def _condense(self, N, Qs, P):
        """The predictions as maps of the inputs: z = Phi z0 + Gam (V + d_u), and the QP's Hessian."""
        n = DOUBLE_STATE
        powers = [np.eye(n)]
        for _ in range(N):
            powers.append(self.Ad @ powers[-1])
        self.Phi = np.vstack(powers)
        g = np.concatenate([p @ self.bd for p in powers])
        self.Gam = np.zeros((n * (N + 1), N))
        for j in range(N):
            self.Gam[n * (j + 1):, j] = g[:n * (N - j)]
        self.Qbar = _cost_blocks(N, Qs, P)
        self.QG = self.Qbar @ self.Gam
        self.H = self.Gam.T @ self.QG + np.eye(N)
        self.Hinv = np.linalg.inv(self.H)
        # Bounded rows of z_1..z_N: the speed, the rope's angle, the payload's (theta1 + theta2).
        S = np.zeros((3 * N, n * (N + 1)))
        for k in range(1, N + 1):
            S[k - 1, n * k + 1] = 1.0
            S[N + k - 1, n * k + 2] = 1.0
            S[2 * N + k - 1, [n * k + 2, n * k + 4]] = 1.0
        self.S = S
        self.SG, self.SP = S @ self.Gam, S @ self.Phi
        self.limits = np.concatenate([np.full(N, self.speed_limit), np.full(2 * N, self.max_sway)])

    def reset(self):
        self.estimator.reset()
        self.solve_times, self.misses, self.osqp_solves = [], 0, 0
        self._next, self._u, self._t_plan = 0.0, None, 0.0
        self._predicted = self._pending = None
        self._length = None
        self._d = 0.0  # the drive's force disturbance, in units of the force limit
        self._solver = None
        self.last_error = None

    def _solve(self, t, state, length):
        """The QP at ``t`` from the estimate: the input sequence N, or None."""
        z0 = self.estimator.estimate.copy()
        if self._predicted is not None:
            gap = z0 - self._predicted
            self._d += DISTURBANCE_GAIN * float(self.bd @ gap) / float(self.bd @ self.bd)
        N = self.steps
        ref = np.array([self.plan.state_at(float(s)) for s in t + self._offsets[:N + 1]])
        forces = np.array([self.plan.at(float(s))[4] for s in t + self._offsets[N + 1:]])
        w = forces / self.force_limit - self._d
        free = self.Phi @ z0 + self.Gam @ np.full(N, self._d)  # the prediction with V = 0
        lin = self.QG.T @ (ref.reshape(-1) - free) + w
        V = self.Hinv @ lin
        rows = self.SG @ V + self.S @ free
        if np.abs(V).max() > 1.0 + FEASIBLE or np.any(np.abs(rows) > self.limits * (1.0 + FEASIBLE)):
            V = self._osqp(lin, self.S @ free)
            if V is None:
                return None
        u = np.clip(V, -1.0, 1.0)
        self._pending = self.Ad @ z0 + self.bd * (u[0] + self._d)
        return u * self.force_limit

    def _osqp(self, lin, fixed):
        """The constrained QP by OSQP (variables V, speed and angle slacks): the scaled inputs, or None."""
        import osqp
        import scipy.sparse as sp

        N = self.steps
        lim = self.limits
        if self._solver is None:
            Pm = sp.triu(sp.block_diag([self.H, SLACK_QUADRATIC * np.eye(2 * N)]), format="csc")
            slack = np.zeros((3 * N, 2 * N))
            slack[:N, :N] = np.diag(lim[:N])
            slack[N:2 * N, N:] = slack[2 * N:, N:] = np.diag(lim[N:2 * N])
            SG, slack = sp.csc_matrix(self.SG), sp.csc_matrix(slack)
            A = sp.vstack([sp.hstack([SG, -slack]), sp.hstack([SG, slack]), sp.eye(3 * N)], format="csc")
            self._solver = osqp.OSQP()
            self._solver.setup(Pm, np.zeros(3 * N), A, np.zeros(9 * N), np.ones(9 * N), warm_starting=True,
                               verbose=False, eps_abs=EPS, eps_rel=EPS, polishing=False, max_iter=4000)
        inf = np.full(3 * N, np.inf)
        lower = np.concatenate([-inf, -lim - fixed, -np.ones(N), np.zeros(2 * N)])
        upper = np.concatenate([lim - fixed, inf, np.ones(N), np.full(2 * N, np.inf)])
        q = np.concatenate([-lin, np.full(2 * N, SLACK_LINEAR)])
        self._solver.update(q=q, l=lower, u=upper)
        self.osqp_solves += 1
        res = self._solver.solve(raise_error=False)
        if res.info.status_val not in (1, 2) or res.x is None or not np.all(np.isfinite(res.x)):
            return None
        return res.x[:N]

    def __call__(self, t, s, r, l=None):
        """The force, N, at ``t`` s for the hook's state ``s`` [m, m/s, rad, rad/s] (rope length ``l`` m)."""
        self.estimator.update(t, s)
        if t >= self._next - 1e-9:
            # The model is the design's rope length; the length only satisfies timed_solve's check.
            timed_solve(self, t, s, 1.0 if l is None else l, "MPC")
        u = held_force(self, t)
        self.estimator.applied(u)
        return u


def _cost_blocks(N: int, Qs, P) -> np.ndarray:
    """blockdiag(Qs x N, P): the cost of z_0..z_N."""
    import scipy.linalg

    return scipy.linalg.block_diag(*([Qs] * N + [P]))


def mpc_double(A, B, G, planner=None, limits=None, *, Q=None, R=None, plan_force_fraction=None,
               plan_speed_fraction=None, mpc_rate=None, mpc_horizon=None, mpc_max_sway=None,
               mpc_realtime=None) -> DoubleMPC:
    """Design the plan-tracking MPC of one axis of a hook crane.

    Parameters
    ----------
    A, B : array_like
        The 6-state model, 6x6 and 6x1.
    G : array_like, shape (6, 2)
        The filter's noise inputs.
    planner : callable
        ``planner(force_fraction, speed_fraction) -> DoubleAxisPlan``.
    limits : (force N, speed m/s)
        The drive's.
    Q, R, plan_force_fraction, plan_speed_fraction, mpc_rate, mpc_horizon, mpc_max_sway, mpc_realtime
        As :func:`controllers.mpc.mpc` (Q the 4-vector, spread by double_weight).

    Returns
    -------
    DoubleMPC
    """
    import math

    A, B = check_double_model(A, B)
    if planner is None or limits is None or None in tuple(limits):
        raise ValueError("the MPC needs a planner and the drive's force and speed limits (the scenario's)")
    plan = planner(PLAN_FORCE_FRACTION if plan_force_fraction is None else plan_force_fraction,
                   PLAN_SPEED_FRACTION if plan_speed_fraction is None else plan_speed_fraction)
    if not isinstance(plan, DoubleAxisPlan):
        raise ValueError("the double pendulum's MPC follows a double plan (controller.plan_model = 'double')")
    return DoubleMPC(plan, A, B, np.asarray(G, dtype=float), force_limit=limits[0], speed_limit=limits[1],
                     max_sway=math.radians(5.0) if mpc_max_sway is None else mpc_max_sway,
                     Q=double_weight(TRACKING_Q if Q is None else Q), R=THESIS_R if R is None else R,
                     rate=20.0 if mpc_rate is None else mpc_rate, horizon=3.0 if mpc_horizon is None else mpc_horizon,
                     realtime=bool(mpc_realtime))
