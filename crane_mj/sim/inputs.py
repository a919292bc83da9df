"""Everything a run feeds the crane per sample, computed before it starts:
set points, matched disturbances, the hoist's plan, the wind, a payload
force. The closed loop only indexes these."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..plant import Plant
from ..scenario import AXES, Scenario
from .disturbance import matched_disturbance, payload_force, wind_velocity
from .profiles import trapezoid
from .reference import references


@dataclasses.dataclass(frozen=True)
class Inputs:
    """Per-sample inputs of a run of ``len(t) - 1`` physics steps.

    reference: {axis: (n,) m}; matched: {axis: (n,) N} added to the drive
    command; rope_length: (n,) planned rope length, m; hoist_ctrl: (n,)
    control of the hoist servo (None without a hoist); wind: (n, 2) m/s or
    None; payload_force: (n, 3) N or None; initial: generalised state.
    """

    t: np.ndarray
    reference: dict
    matched: dict
    rope_length: np.ndarray
    hoist_ctrl: np.ndarray | None = None
    wind: np.ndarray | None = None
    payload_force: np.ndarray | None = None
    initial: tuple = (0.0,) * 8
    control_ratio: int = 1
    max_sway: float = np.radians(60.0)

    @property
    def steps(self) -> int:
        return len(self.t) - 1


def rope_length_plan(sc: Scenario, t: np.ndarray):
    """Planned rope length, speed and acceleration per sample (m, m/s, m/s^2)."""
    l0 = sc.crane.rope_length
    h = sc.hoist
    if h.target_length is None:
        return np.full_like(t, l0), np.zeros_like(t), np.zeros_like(t)
    pos, vel = trapezoid(t, h.start, h.target_length - l0, h.speed_limit, h.accel_limit)
    return l0 + pos, vel, np.gradient(vel, t)


def hoist_control(plant: Plant, length, speed, accel) -> np.ndarray:
    """The hoist servo's ctrl per sample: the planned slide position with
    the planned acceleration and gravity fed forward.

    The servo is F = kp (ctrl - q) - kd q_dot with kp = m w^2, kd = 2 m w;
    F = m (a_p + w^2 (q_p - q) + 2 w (v_p - q_dot) - g) needs
    ctrl = q_p + (a_p + 2 w v_p - g) / w^2. Gravity is fed forward as if the
    rope hung straight: at a sway angle theta the servo holds the rest,
    g (1 - cos theta) / w^2 (0.4 mm at 5 deg with w = 10 rad/s).
    """
    w, g = plant.hoist.bandwidth, plant.crane.gravity
    return (length - plant.crane.rope_length) + (accel + 2.0 * w * speed - g) / w**2


def inputs_from_scenario(sc: Scenario, plant: Plant) -> Inputs:
    n = sc.sim.steps
    t = np.arange(n + 1) * sc.sim.timestep
    length, speed, accel = rope_length_plan(sc, t)
    wind = None if sc.wind.is_calm() else wind_velocity(sc.wind, t)
    return Inputs(
        t=t,
        reference=references(sc, t, length),
        matched=matched_disturbance(sc.disturbance, t),
        rope_length=length,
        hoist_ctrl=hoist_control(plant, length, speed, accel) if plant.hoist is not None else None,
        wind=wind,
        payload_force=payload_force(sc.disturbance, t),
        initial=sc.initial.generalized(),
        control_ratio=sc.sim.control_ratio,
        max_sway=sc.sim.max_sway,
    )


def per_axis(values: dict, axis: str, n: int) -> list:
    """values[axis] (or zeros) as a list of n floats."""
    v = values.get(axis)
    if v is None:
        return [0.0] * n
    v = np.asarray(v, dtype=float)
    if v.shape != (n,):
        raise ValueError(f"{axis}: expected {n} samples, got shape {v.shape}")
    return v.tolist()


__all__ = ["AXES", "Inputs", "hoist_control", "inputs_from_scenario", "per_axis", "rope_length_plan"]
