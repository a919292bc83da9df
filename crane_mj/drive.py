"""Real drives between a controller and a motor (beyond the thesis's ideal
actuators): transport delay, first- or second-order lag, force limit,
acceleration limit (as the force it takes) and speed limit.

Evaluated once per control tick, in this order:
command -> delay -> lag -> speed limit -> force limit.
"""

from __future__ import annotations

import collections
import dataclasses
import math

LAGS = ("none", "first", "second")


@dataclasses.dataclass
class DriveSpec:
    """One axis's drive. All limits None (or lag "none") mean ideal.

    force_limit N; speed_limit m/s; accel_limit m/s^2 (turned into the force
    limit (driven mass + payload) * accel_limit); lag "first" with
    time_constant s, or "second" with natural_frequency rad/s and
    damping_ratio; delay s (transport delay of the control signal).
    """

    force_limit: float | None = None
    speed_limit: float | None = None
    accel_limit: float | None = None
    lag: str = "none"
    time_constant: float = 0.1
    natural_frequency: float = 10.0
    damping_ratio: float = 0.7
    delay: float = 0.0

    def is_ideal(self) -> bool:
        return (self.force_limit is None and self.speed_limit is None and self.accel_limit is None
                and self.lag == "none" and self.delay == 0)

    def effective_force_limit(self, moved_mass: float) -> float | None:
        """The tighter of the force limit and moved_mass * accel_limit (N)."""
        limits = [f for f in (self.force_limit, None if self.accel_limit is None else moved_mass * self.accel_limit) if f is not None]
        return min(limits) if limits else None


class Drive:
    """State of one axis's drive during a run."""

    # Time constant (s) of the speed governor that holds |v| at the speed limit.
    SPEED_GOVERNOR_TAU = 0.05

    def __init__(self, spec: DriveSpec, moved_mass: float, dt: float):
        if spec.lag not in LAGS:
            raise ValueError(f"lag must be one of {', '.join(LAGS)}, got {spec.lag!r}")
        self.spec = spec
        self.moved_mass = moved_mass
        self.dt = dt
        self.force_limit = spec.effective_force_limit(moved_mass)
        n = int(round(spec.delay / dt))
        self._queue = collections.deque([0.0] * n) if n else None
        self._alpha = 1.0 - math.exp(-dt / spec.time_constant) if spec.lag == "first" else 0.0
        self.reset()

    def reset(self):
        self._u = 0.0
        self._du = 0.0
        if self._queue is not None:
            self._queue = collections.deque([0.0] * len(self._queue))

    def __call__(self, command: float, velocity: float) -> float:
        u = command
        if self._queue is not None:
            self._queue.append(u)
            u = self._queue.popleft()
        lag = self.spec.lag
        if lag == "first":
            self._u += self._alpha * (u - self._u)
            u = self._u
        elif lag == "second":
            w, z, h = self.spec.natural_frequency, self.spec.damping_ratio, self.dt
            # Semi-implicit Euler of u'' = w^2 (c - u) - 2 z w u'.
            self._du += h * (w * w * (u - self._u) - 2.0 * z * w * self._du)
            self._u += h * self._du
            u = self._u
        vmax = self.spec.speed_limit
        if vmax is not None and abs(velocity) >= vmax * 0.98:
            # Past the speed limit the drive only lets the force that brings
            # the speed back to it (a stiff speed governor) push further.
            governor = -self.moved_mass / self.SPEED_GOVERNOR_TAU * (velocity - math.copysign(vmax, velocity))
            u = min(u, governor) if velocity > 0 else max(u, governor)
        f = self.force_limit
        if f is not None:
            u = f if u > f else (-f if u < -f else u)
        return u


def trapezoid(t, start: float, distance: float, speed: float, accel: float):
    """Position, velocity of a rest-to-rest trapezoidal (or triangular) move of
    ``distance`` from ``start`` s with the given speed and acceleration limits."""
    import numpy as np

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
    pos = np.where(t <= 0, 0.0,
          np.where(t < ta, 0.5 * accel * t**2,
          np.where(t < ta + tc, 0.5 * accel * ta**2 + vpeak * (t - ta),
          np.where(t < total, d - 0.5 * accel * (total - t) ** 2, d))))
    vel = np.where(t <= 0, 0.0, np.where(t < ta, accel * t, np.where(t < ta + tc, vpeak,
          np.where(t < total, accel * (total - t), 0.0))))
    return sign * pos, sign * vel
