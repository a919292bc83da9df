"""A plain position servo with no sway feedback: the drive an operator (or an
input shaper) commands. It is the open-loop baseline for input shaping."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .base import Controller, check_model, check_positive

if TYPE_CHECKING:
    import numpy as np


class PositionServo(Controller):
    """u = M (w^2 (r - x) - 2 z w x_dot): a servo on the drive alone.

    Parameters
    ----------
    mass : float
        M, the driven mass, kg.
    bandwidth : float
        w, rad/s.
    damping : float
        z, the damping ratio.

    Attributes
    ----------
    mass : float
        M, kg.
    """

    name = "servo"

    def __init__(self, mass: float, bandwidth: float, damping: float):
        self.mass = mass
        self._kp = mass * bandwidth**2
        self._kd = mass * 2.0 * damping * bandwidth

    def __call__(self, t, s, r, l=None):
        return self._kp * (r - s[0]) - self._kd * s[1]


def servo(A: np.ndarray, B: np.ndarray, *, bandwidth: float = 3.0, damping: float = 1.0) -> PositionServo:
    """Design a position servo on the drive alone (no sway feedback).

    The driven mass is read from B[1] = 1/M; the pendulum is ignored on
    purpose: the open-loop baseline that input shaping commands.

    Parameters
    ----------
    A : array_like, shape (4, 4)
        The axis's state matrix, 1/s, for [position m, velocity m/s, angle
        rad, angular velocity rad/s].
    B : array_like, shape (4, 1)
        Its input matrix for the drive force, N.
    bandwidth : float
        rad/s (default 3: three times the 10 m pendulum's 1 rad/s, so the
        trolley follows a shaped reference closely).
    damping : float
        The damping ratio (default 1).

    Returns
    -------
    PositionServo

    Raises
    ------
    ValueError
        For an uncontrollable (A, B) or a non-positive bandwidth or damping.
    """
    A, B = check_model(A, B)
    bandwidth = check_positive(bandwidth, "bandwidth")
    damping = check_positive(damping, "damping")
    return PositionServo(1.0 / float(B[1, 0]), bandwidth, damping)
