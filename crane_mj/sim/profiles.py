"""Rest-to-rest motion profiles (m, m/s), sampled on a time grid."""

from __future__ import annotations

import math

import numpy as np


def trapezoid(t, start: float, distance: float, speed: float, accel: float):
    """Position and velocity of a rest-to-rest trapezoidal (or triangular)
    move of ``distance`` from ``start`` s within the speed and acceleration limits."""
    t = np.asarray(t, dtype=float) - start
    d = abs(distance)
    sign = 1.0 if distance >= 0 else -1.0
    ta = speed / accel
    if accel * ta * ta >= d:  # triangular: never reaches the speed limit
        ta = math.sqrt(d / accel)
        vpeak, tc = accel * ta, 0.0
    else:
        vpeak, tc = speed, (d - accel * ta * ta) / speed
    total = 2 * ta + tc
    pos = np.select([t <= 0, t < ta, t < ta + tc, t < total],
                    [0.0, 0.5 * accel * t**2, 0.5 * accel * ta**2 + vpeak * (t - ta), d - 0.5 * accel * (total - t) ** 2], d)
    vel = np.select([t <= 0, t < ta, t < ta + tc, t < total], [0.0, accel * t, vpeak, accel * (total - t)], 0.0)
    return sign * pos, sign * vel


def minimum_jerk(t, start: float, duration: float):
    """0 -> 1 over ``duration`` s from ``start``: s^3 (10 - 15 s + 6 s^2), s = (t - start) / duration."""
    s = np.clip((np.asarray(t, dtype=float) - start) / duration, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)
