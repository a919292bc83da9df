"""LQR designed on the double pendulum (hook block and payload on slings, issue
#27), with the sensing a real crane has: the hook's sway, not the payload's.

Sensing. The hook's sway is measured (a rope inclinometer, or a trolley
camera on a target on the hook block: the load below changes from lift to
lift; the slings' angle is not measured), so the controller is given what every per-axis controller of the project is given,
``[position, velocity, rope angle, its rate]`` of the hook (exact, or the
project's estimator's), and estimates the two states it cannot see, the
sling's angle relative to the rope and its rate, with a steady-state Kalman
filter on the 6-state model at the control tick. The sling is observable
through the rope: the payload's swing pulls the hook (the model's A[3, 4]).

The filter predicts with the force the drive can give (the command clipped
to ``force_limit``, the drive's limit where the scenario has one): with the
unclipped command it would believe in a force the saturated drive never made.

Weights. Q is the thesis's 4-vector (position, velocity, angle, rate): the
angle and rate weights apply to the hook's (rope's) angle and again to the
payload's absolute angle theta1 + theta2, so that the thesis's numbers mean
the same on both pendulums; R as the thesis.
"""

from __future__ import annotations

import math

import numpy as np

from .base import Controller, check_positive, check_weight
from .lqr import THESIS_Q, THESIS_R
from .riccati import care

#: The 6-state's size and the measured part: [x, x_dot, theta1, theta1_dot] (the hook's).
DOUBLE_STATE = 6
MEASURED = 4
#: The filter's noise model, per axis (its defaults; docs/payload.md): the
#: unknown drive force and the unknown horizontal force on the payload (N per
#: root Hz, as sensing.force_noise and sensing.payload_force_noise), and the
#: standard deviations of the measured hook state (1 mm encoder, 0.01 m/s,
#: 0.1 deg camera, 0.01 rad/s) per control tick.
FORCE_NOISE = 5.0e3
PAYLOAD_FORCE_NOISE = 1.0e3
MEASUREMENT_STD = (1e-3, 1e-2, math.radians(0.1), 1e-2)


def double_weight(Q) -> np.ndarray:
    """The 6x6 state weight from the thesis's 4-vector.

    Parameters
    ----------
    Q : array_like, shape (4,)
        [position, velocity, angle, rate] weights (thesis 5e8, 1e2, 5e11, 1e2).

    Returns
    -------
    numpy.ndarray, shape (6, 6)
        diag(q0, q1, q2, q3, 0, 0) + q2 e e^T + q3 f f^T, e and f picking the
        payload's absolute angle theta1 + theta2 and its rate.
    """
    q = np.diag(check_weight(Q, "Q"))
    W = np.diag([q[0], q[1], q[2], q[3], 0.0, 0.0])
    for weight, (i, j) in ((q[2], (2, 4)), (q[3], (3, 5))):
        e = np.zeros(DOUBLE_STATE)
        e[[i, j]] = 1.0
        W += weight * np.outer(e, e)
    return W


def check_double_model(A, B) -> tuple[np.ndarray, np.ndarray]:
    """A 6-state double-pendulum model, checked (shapes, finite, controllable).

    Parameters
    ----------
    A : array_like, shape (6, 6)
    B : array_like, shape (6, 1)

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)

    Raises
    ------
    ValueError
        For other shapes, non-finite values or an uncontrollable pair.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1, 1)
    n = DOUBLE_STATE
    if A.shape != (n, n) or B.shape != (n, 1):
        raise ValueError(f"lqr-double needs the 6-state double-pendulum model (A 6x6, B 6x1), got A {A.shape} "
                         f"and B {B.shape}: set crane.hook_mass and crane.sling_length")
    if not (np.isfinite(A).all() and np.isfinite(B).all()):
        raise ValueError("A and B must be finite")
    ctrb = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(n)])
    norms = np.linalg.norm(ctrb, axis=0)
    if np.any(norms == 0) or np.linalg.matrix_rank(ctrb / norms, tol=1e-9) < n:
        raise ValueError("(A, B) is not controllable: the design needs a controllable pair")
    return A, B


class DoubleLQR(Controller):
    """u = -K (z_hat - [r, 0, 0, 0, 0, 0]) on the Kalman estimate z_hat of the 6-state.

    Parameters
    ----------
    K : array_like, shape (6,)
        The gain, N per state unit.
    A, B : numpy.ndarray
        The design model (6x6, 6x1) the filter predicts with.
    G : numpy.ndarray, shape (6, 2)
        Inputs of the filter's process noise (drive force, force on the payload), per N.
    force_limit : float or None
        The drive's force limit, N: the filter predicts with the clipped command.
    poles : numpy.ndarray or None
        The closed loop's poles with the state known, 1/s.

    Attributes
    ----------
    estimate : numpy.ndarray, shape (6,)
        The filter's last corrected estimate (m, m/s, rad, rad/s).
    """

    name = "lqr-double"
    stateful = True

    def __init__(self, K, A, B, G, force_limit=None, poles=None):
        self.K = np.asarray(K, dtype=float).reshape(-1)
        self.A, self.B, self.G = A, B, G
        self.force_limit = force_limit
        self.poles = poles
        self.filter_ = SlingEstimator(A, B, G, force_limit)
        self.reset()

    def reset(self) -> None:
        self.filter_.reset()

    @property
    def estimate(self) -> np.ndarray:
        return self.filter_.estimate

    def filter(self, period: float):
        """(Phi, Gamma, L): the model's zero-order hold over ``period`` s and the steady-state Kalman gain."""
        return self.filter_.filter(period)

    def __call__(self, t, s, r, l=None):
        """The force, N, at time ``t`` s for the hook's measured state ``s`` [m, m/s, rad, rad/s] and set point ``r`` m."""
        err = self.filter_.update(t, s).copy()
        err[0] -= r
        u = -float(self.K @ err)
        self.filter_.applied(u)
        return u


class SlingEstimator:
    """The steady-state Kalman filter of the 6-state from the hook's measured
    4-state (the module's docstring), one per axis: lqr-double's, and the
    double pendulum's planned tracker's and MPC's.

    Parameters
    ----------
    A, B : numpy.ndarray
        The 6-state model (6x6, 6x1) it predicts with.
    G : numpy.ndarray, shape (6, 2)
        The process noise's inputs (drive force, force on the payload), per N.
    force_limit : float or None
        The drive's force limit, N: the prediction takes the applied force clipped to it.

    Attributes
    ----------
    estimate : numpy.ndarray, shape (6,)
        The last corrected estimate (m, m/s, rad, rad/s, rad, rad/s).
    """

    def __init__(self, A, B, G, force_limit=None):
        self.A, self.B, self.G = A, B, G
        self.force_limit = force_limit
        self._tick = {}  # period -> (Phi, Gamma, L)
        self.reset()

    def reset(self) -> None:
        self.estimate = np.zeros(DOUBLE_STATE)
        self._t = None
        self._u = 0.0

    def filter(self, period: float):
        """(Phi, Gamma, L): the model's zero-order hold over ``period`` s and the steady-state Kalman gain."""
        key = round(period, 12)
        if key not in self._tick:
            self._tick[key] = _kalman(self.A, self.B, self.G, period)
        return self._tick[key]

    def update(self, t: float, s) -> np.ndarray:
        """The estimate at ``t`` s corrected by the hook's state ``s`` [m, m/s, rad, rad/s] (the array itself, kept)."""
        y = np.array(s[:MEASURED], dtype=float)
        z = self.estimate
        if self._t is None or t <= self._t:
            z[:MEASURED], z[MEASURED:] = y, 0.0  # the first tick: the sling taken at rest under the hook
        else:
            Phi, Gamma, L = self.filter(t - self._t)
            z[:] = Phi @ z + Gamma[:, 0] * self._u
            z += L @ (y - z[:MEASURED])
        self._t = t
        return z

    def applied(self, u: float) -> None:
        """The force ``u`` N commanded until the next update (clipped to the drive's limit)."""
        lim = self.force_limit
        self._u = u if lim is None else min(max(u, -lim), lim)


def _kalman(A, B, G, period):
    """Zero-order hold and steady-state Kalman gain (the a-posteriori form) of the 6-state at ``period`` s."""
    from .estimators import discretize, steady_state_covariance

    Qc = np.diag([FORCE_NOISE ** 2, PAYLOAD_FORCE_NOISE ** 2])
    Phi, Gamma, Qd = discretize(A, B, G, Qc, period)
    H = np.eye(MEASURED, DOUBLE_STATE)
    R = np.diag(np.square(MEASUREMENT_STD))
    P = steady_state_covariance(Phi, Qd, H, R)
    L = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    return Phi, Gamma, L


def lqr_double(A, B, G=None, force_limit=None, *, Q=THESIS_Q, R=THESIS_R) -> DoubleLQR:
    """Design the LQR on the 6-state double-pendulum model, with its Kalman filter.

    Parameters
    ----------
    A : array_like, shape (6, 6)
        For [x, x_dot, theta1, theta1_dot, theta2, theta2_dot] (theta2 the
        sling's angle relative to the rope; crane_mj.plant.double).
    B : array_like, shape (6, 1)
        For the drive force, N.
    G : array_like, shape (6, 2) or None
        The filter's noise inputs (drive force, horizontal force on the
        payload), per N; None: the drive force's alone (B) twice.
    force_limit : float or None
        The drive's force limit, N (None: none).
    Q : array_like, keyword-only
        The thesis's 4-vector of weights (:func:`double_weight`).
    R : float, keyword-only
        The input weight (thesis 0.1).

    Returns
    -------
    DoubleLQR
    """
    A, B = check_double_model(A, B)
    W = double_weight(Q)
    R = check_positive(R, "R")
    G = np.hstack([B, B]) if G is None else np.asarray(G, dtype=float).reshape(DOUBLE_STATE, 2)
    P = care(A, B, W, np.array([[R]]))
    K = (B.T @ P / R).reshape(-1)
    poles = np.linalg.eigvals(A - B @ K.reshape(1, -1))
    if force_limit is not None:
        force_limit = check_positive(force_limit, "force_limit")
    return DoubleLQR(K, A, B, G, force_limit, poles)
