"""Set-point trajectories per axis: the thesis's step, and beyond it
waypoints with smooth (minimum-jerk) or trapezoidal (drive-limited) moves,
optionally input-shaped."""

from __future__ import annotations

import numpy as np

from .drive import trapezoid
from .shaping import shape


def _unit_move(t, start, profile, smooth_time, distance=None, speed=None, accel=None):
    """0 -> 1 from ``start`` s in the given profile."""
    tau = t - start
    if profile == "step":
        return (tau >= 0).astype(float)
    if profile == "smooth":
        s = np.clip(tau / smooth_time, 0.0, 1.0)
        return s**3 * (10 - 15 * s + 6 * s**2)
    if distance == 0:
        return np.zeros_like(t)
    pos, _ = trapezoid(t, start, distance, speed, accel)
    return pos / distance


def shaping_gravity(sc: dict, axis: str) -> float:
    """The g of the shaper's sqrt(g / l), m/s^2.

    "pendulum": g itself; the payload's frequency on a trolley that follows
    its position reference (a stiff drive), whatever the payload's mass.
    "coupled": g (1 + m_p / M), the frequency with the drive force held (the
    thesis's sqrt(-A[3,2])), for a soft drive; it depends on the payload.
    """
    c = sc["crane"]
    g = c["gravity"]
    if sc["shaping"]["frequency"] == "pendulum":
        return g
    driven = c["bridge_mass"] + c["trolley_mass"] if axis == "x" else c["trolley_mass"]
    return g * (1.0 + c["payload_mass"] / driven)


def references(sc: dict, t: np.ndarray, rope_length_plan: np.ndarray) -> dict[str, np.ndarray]:
    """{"x": r(t), "y": r(t)} in m for a resolved scenario."""
    ref, ini = sc["reference"], sc["initial"]
    targets = [(0.0, ref["x"], ref["y"])] + [tuple(w) for w in ref["waypoints"]]
    out = {}
    for k, axis in enumerate(("x", "y")):
        r = np.full_like(t, ini[axis])
        previous = ini[axis]
        drive = sc[f"drive_{axis}"]
        for target in targets:
            delta = target[1 + k] - previous
            if delta:
                r += delta * _unit_move(t, target[0], ref["profile"], ref["smooth_time"], delta,
                                        drive["speed_limit"], drive["accel_limit"])
            previous = target[1 + k]
        out[axis] = shape(r, t[1] - t[0], sc["shaping"]["shaper"], rope_length_plan, shaping_gravity(sc, axis),
                          sc["shaping"]["vtol"])
    return out
