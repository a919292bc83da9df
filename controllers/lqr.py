"""Linear-quadratic regulator (thesis eq. 3.14).

The gain comes from scipy's continuous algebraic Riccati solver, the one
python-control's ``lqr`` calls without slycot: importing python-control
costs 0.8 s (it pulls scipy.signal, scipy.stats and matplotlib), more than a
whole thesis run. python-control stays the reference: a test checks that
``lqr_gain`` equals ``control.lqr``. The solution is remembered across
processes (controllers.riccati), so that a run need not import scipy.
"""

from __future__ import annotations

import numpy as np

from .base import Controller, check_model, check_positive, check_weight
from .riccati import care

#: Thesis weights (spec section 2).
THESIS_Q = (5e8, 1e2, 5e11, 1e2)
THESIS_R = 0.1


class LQR(Controller):
    """The state feedback u = -K (x - x_ref), x_ref = [r, 0, 0, 0].

    Parameters
    ----------
    K : array_like, shape (4,)
        The gain, N per state unit (N/m, N s/m, N/rad, N s/rad).
    poles : array_like or None
        The closed loop's poles, 1/s (for reports).

    Attributes
    ----------
    K : numpy.ndarray, shape (4,)
        The gain.
    poles : numpy.ndarray or None
        The closed-loop poles.
    """

    name = "lqr"

    def __init__(self, K, poles=None):
        self.K = np.asarray(K, dtype=float).reshape(-1)
        self.poles = poles
        self._k = tuple(float(k) for k in self.K)

    def __call__(self, t, s, r, l=None):
        """The force -K (x - x_ref), N, for time ``t`` s, state ``s`` [m, m/s, rad,
        rad/s], set point ``r`` m (``l``, the rope length, is not used).
        """
        k0, k1, k2, k3 = self._k
        return -(k0 * (s[0] - r) + k1 * s[1] + k2 * s[2] + k3 * s[3])


def lqr_gain(A: np.ndarray, B: np.ndarray, *, Q=THESIS_Q, R: float = THESIS_R) -> tuple[np.ndarray, np.ndarray]:
    """The continuous LQR's gain and closed-loop poles.

    K = R^-1 B^T P with P the stabilising solution of
    A^T P + P A - P B R^-1 B^T P + Q = 0.

    Parameters
    ----------
    A : array_like, shape (4, 4)
        State matrix, 1/s.
    B : array_like, shape (4, 1)
        Input matrix for the force, N.
    Q : array_like
        State weight, 4x4 or its diagonal (thesis diag(5e8, 1e2, 5e11, 1e2)).
    R : float
        Input weight (thesis 0.1).

    Returns
    -------
    K : numpy.ndarray, shape (4,)
        The gain, N per state unit.
    poles : numpy.ndarray, shape (4,)
        The eigenvalues of A - B K, 1/s.

    Raises
    ------
    ValueError
        For an uncontrollable (A, B) or weights that are not (semi-)definite.
    """
    A, B = check_model(A, B)
    Q = check_weight(Q, "Q")
    R = check_positive(R, "R")
    P = care(A, B, Q, np.array([[R]]))
    K = (B.T @ P / R).reshape(-1)
    poles = np.linalg.eigvals(A - B @ K.reshape(1, -1))
    return K, poles


def lqr(A, B, *, Q=THESIS_Q, R=THESIS_R) -> LQR:
    """Design the thesis's LQR on (A, B).

    Parameters
    ----------
    A, B : array_like
        Axis model, state [position, velocity, angle, angular velocity], input N.
    Q : array_like, keyword-only
        State weight, 4x4 or its diagonal (thesis diag(5e8, 1e2, 5e11, 1e2)).
    R : float, keyword-only
        Input weight (thesis 0.1).
    """
    K, poles = lqr_gain(A, B, Q=Q, R=R)
    return LQR(K, poles)
