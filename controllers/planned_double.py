"""The planned tracker of a hook crane: the double pendulum's plan as
feed-forward, an LQR on the 6-state error around it (issue #27).

The plan (crane_mj.sim.planner with ``model = "double"``, the minimum-time
OCP of crane_mj.sim.ocp_double) gives the 6-state [x, x', theta1, theta1',
theta2, theta2'] and the force at every sample. The tracker commands

    u = u_plan(t) - K (z_hat - z_plan(t)) - ki integral (x - x_plan) dt

with z_hat the 6-state as lqr-double estimates it (controllers.double:
the hook's measured state, the sling's angle and rate from a steady-state
Kalman filter at the control tick), K, ki the LQR on the 6-state model
augmented with the position error's integral, with the single tracker's
weights (controllers.planned.TRACKING_Q spread over both pendulums as
lqr-double spreads the thesis's, and INTEGRAL_WEIGHT: a friction the plan
does not know is a steady force, which a proportional law leaves as an
offset). The single tracker's payload-force observer is built on the
single pendulum and is not used here.
"""

from __future__ import annotations

import numpy as np

from .base import Controller, check_positive
from .double import DOUBLE_STATE, SlingEstimator, check_double_model, double_weight
from .lqr import THESIS_R
from .planned import INTEGRAL_WEIGHT, PLAN_FORCE_FRACTION, PLAN_SPEED_FRACTION, TRACKING_Q, DoubleAxisPlan


class DoublePlannedTracker(Controller):
    """``u = force_plan(t) - K (z_hat - z_plan(t)) - ki z``; see the module docstring.

    Parameters
    ----------
    plan : crane_mj.controllers.planned.DoubleAxisPlan
        The planned 6-state and force.
    K : array_like, shape (6,)
        The gain on the error state, N per unit.
    ki : float
        The gain on the position error's integral, N / (m s).
    estimator : crane_mj.controllers.double.SlingEstimator
        The 6-state's filter.
    """

    name = "planned"
    stateful = True

    def __init__(self, plan: DoubleAxisPlan, K, ki: float, estimator: SlingEstimator):
        self.plan = plan
        self.K = np.asarray(K, dtype=float).reshape(DOUBLE_STATE)
        self.ki = float(ki)
        self.estimator = estimator
        self.force_limit = estimator.force_limit
        self.reset()

    def reset(self):
        self.estimator.reset()
        self._z = 0.0
        self._t = None

    def __call__(self, t, s, r, l=None):
        """The force, N, at ``t`` s for the hook's state ``s`` [m, m/s, rad, rad/s] (``r``, ``l`` unused: the plan has them)."""
        z = self.estimator.update(t, s)
        e = z - self.plan.state_at(t)
        if self._t is not None:
            self._z += e[0] * (t - self._t)
        self._t = t
        u = self.plan.at(t)[4] - float(self.K @ e) - self.ki * self._z
        self.estimator.applied(u)
        return u


def integral_gain(A, B, W, R: float, weight: float = INTEGRAL_WEIGHT) -> tuple[np.ndarray, float]:
    """(K (6,), ki) of the continuous LQR on the 6-state model augmented with the position's integral.

    Parameters
    ----------
    A, B : numpy.ndarray
        6x6 and 6x1.
    W : numpy.ndarray, shape (6, 6)
        The state weight.
    R : float
        The input weight, per N^2.
    weight : float
        The integral's weight, per (m s)^2.

    Returns
    -------
    (numpy.ndarray, float)
    """
    import scipy.linalg

    n = DOUBLE_STATE
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n], Aa[n, 0] = A, 1.0
    Ba = np.vstack([B, [[0.0]]])
    Qa = scipy.linalg.block_diag(W, [[weight]])
    P = scipy.linalg.solve_continuous_are(Aa, Ba, Qa, np.array([[float(R)]]))
    K = (Ba.T @ P / float(R)).reshape(-1)
    return K[:n], float(K[n])


def planned_double(A, B, G, planner=None, force_limit=None, *, Q=None, R=None, plan_force_fraction=None,
                   plan_speed_fraction=None) -> DoublePlannedTracker:
    """Design the planned tracker of one axis of a hook crane.

    Parameters
    ----------
    A, B : array_like
        The 6-state double-pendulum model (crane_mj.plant.double), 6x6 and 6x1.
    G : array_like, shape (6, 2)
        The filter's noise inputs (drive force, force on the payload), per N.
    planner : callable
        ``planner(force_fraction, speed_fraction) -> DoubleAxisPlan``.
    force_limit : float or None
        The drive's force limit, N (the filter predicts with the clipped command).
    Q, R : keyword-only
        The 4-vector weight (TRACKING_Q by default; :func:`controllers.double.double_weight`)
        and the input weight (the thesis's 0.1).
    plan_force_fraction, plan_speed_fraction : float, keyword-only
        The plan's shares of the drive's limits (0.85, 0.97).

    Returns
    -------
    DoublePlannedTracker
    """
    if planner is None:
        raise ValueError("the planned controller needs a planner (the scenario's start, goal and limits)")
    A, B = check_double_model(A, B)
    W = double_weight(TRACKING_Q if Q is None else Q)
    R = check_positive(THESIS_R if R is None else R, "R")
    plan = planner(PLAN_FORCE_FRACTION if plan_force_fraction is None else plan_force_fraction,
                   PLAN_SPEED_FRACTION if plan_speed_fraction is None else plan_speed_fraction)
    if not isinstance(plan, DoubleAxisPlan):
        raise ValueError("the double pendulum's tracker follows a double plan (controller.plan_model = 'double')")
    if force_limit is not None:
        force_limit = check_positive(force_limit, "force_limit")
    K, ki = integral_gain(A, B, W, R)
    return DoublePlannedTracker(plan, K, ki, SlingEstimator(A, B, np.asarray(G, dtype=float), force_limit))
