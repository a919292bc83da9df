"""A plain position servo with no sway feedback: the drive an operator (or an
input shaper) commands. It is the open-loop baseline for input shaping."""

from __future__ import annotations

from .base import Controller, check_model, check_positive


class PositionServo(Controller):
    """u = M (w^2 (r - x) - 2 z w x_dot), M = 1 / B[1] (driven mass, kg)."""

    name = "servo"

    def __init__(self, mass: float, bandwidth: float, damping: float):
        self.mass = mass
        self._kp = mass * bandwidth**2
        self._kd = mass * 2.0 * damping * bandwidth

    def __call__(self, t, s, r, l=None):
        return self._kp * (r - s[0]) - self._kd * s[1]


def servo(A, B, *, bandwidth=3.0, damping=1.0) -> PositionServo:
    """Position servo on the drive alone (no sway feedback).

    bandwidth rad/s (default 3: three times the 10 m pendulum's 1 rad/s, so
    the trolley follows a shaped reference closely), damping ratio (default 1).
    The driven mass is read from B[1] = 1/M; the pendulum is ignored on purpose.
    """
    A, B = check_model(A, B)
    bandwidth = check_positive(bandwidth, "bandwidth")
    damping = check_positive(damping, "damping")
    return PositionServo(1.0 / float(B[1, 0]), bandwidth, damping)
