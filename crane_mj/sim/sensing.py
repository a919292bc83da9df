"""What the controllers see when the crane is sensed instead of read
exactly: encoders on the bridge, trolley and hoist, a sway sensor (a camera
on the trolley or an inclinometer on the rope) sampled on the control clock,
late, noisy, sometimes lost or wrong, and the estimator that turns these
into the state each axis's controller acts on.

The sensor values come from MuJoCo: the encoders are the slide joints'
positions (what a jointpos sensor reads), quantised; the sway sensor reads
the payload and pivot sites after MuJoCo's kinematics at the sample time.
Noise, dropouts and outliers are drawn before the run from a generator
seeded by ``sensing.seed`` and the axis, so a run is reproducible.
"""

from __future__ import annotations

import collections
import math

import mujoco
import numpy as np

from ..controllers.estimators import FilteredDifferentiator, KalmanFilter, angle_from_offset
from ..plant.analytic import axis_matrices
from ..plant.model import AXIS_ACTUATORS
from ..scenario import AXES, Scenario

#: Columns the observer adds to the trajectory: the estimate the controllers
#: act on, and the raw measurements (a sway sample at the time it was taken,
#: NaN at ticks without one or where it was lost).
ESTIMATE_COLUMNS = tuple(f"est_{n}" for a in AXES for n in (a, f"{a}_dot", f"theta_{a}", f"theta_{a}_dot"))
MEASURED_COLUMNS = ("meas_x", "meas_y", "meas_theta_x", "meas_theta_y", "meas_rope_length")
COLUMNS = ESTIMATE_COLUMNS + MEASURED_COLUMNS
#: Columns that are NaN where there is nothing to record.
SPARSE_COLUMNS = ("meas_theta_x", "meas_theta_y")


def _axis_model(params, axis: str, rope_length: float):
    """(A, B, E) of one axis at ``rope_length``: the thesis's model and the
    input of a horizontal force F on the payload, theta'' += F / (m l) (the
    cart's equation is unchanged to first order: the rope carries F to it
    only through the angle)."""
    A, B = axis_matrices(params.replace(rope_length=rope_length), axis)
    return A, B, np.array([0.0, 0.0, 0.0, 1.0 / (params.payload_mass * rope_length)])


def _quantise(value: float, resolution: float) -> float:
    return resolution * round(value / resolution) if resolution > 0 else value


class Observer:
    """Per control tick: sample the sensors, run the estimator, give each
    axis's controller its state.

    ``__call__(k, q, v)`` at physics step ``k`` (a control tick) with the
    generalised positions ``q`` and velocities ``v`` as lists returns
    ``(state_x, state_y, rope_length)``; ``row`` holds the values of
    :data:`COLUMNS` at the last tick, ``held`` those of its later steps (no
    new sensor sample).
    """

    columns = COLUMNS
    sparse = SPARSE_COLUMNS

    def __init__(self, sc: Scenario, model: mujoco.MjModel, data: mujoco.MjData, indices: dict, *, rope_length: float,
                 has_hoist: bool, hoist_index: int):
        s = sc.sensing
        self.sensing = s
        self.model, self.data = model, data
        dt = sc.sim.timestep
        ratio = sc.sim.control_ratio
        self.period = period = dt * ratio
        self.ratio = ratio
        self.indices = indices  # axis -> (iq, iv, iqa, iva)
        self.l0, self.has_hoist, self.ih = rope_length, has_hoist, hoist_index
        self.actuators = [model.actuator(AXIS_ACTUATORS[a]).id for a in AXES]
        # What the sway sensor sees: the camera the load (the payload's centre);
        # the inclinometer, on the rope, the rope's angle: under a hook block
        # the hook (without one the rope ends at the payload, as before).
        seen = "hook" if s.sway_sensor == "inclinometer" and sc.crane.hook_mass is not None else "payload"
        self.pivot, self.payload = model.site("pivot").id, model.site(seen).id
        self.sway = s.uses_sway_sensor()
        self.every = max(1, int(round(1.0 / (s.sway_rate * period))))  # ticks between sway samples
        self.latency = int(round(s.sway_latency / period))  # ticks
        ticks = sc.sim.steps // ratio + 2
        samples = ticks // self.every + 2
        self.noise, self.lost, self.wrong = {}, {}, {}
        for i, axis in enumerate(AXES):
            rng = np.random.default_rng([s.seed, i])
            self.noise[axis] = (s.sway_noise * rng.standard_normal(samples) + s.sway_bias).tolist()
            draw = rng.random(samples)
            sign = np.where(rng.random(samples) < 0.5, -1.0, 1.0)
            self.lost[axis] = (draw < s.dropout).tolist()
            self.wrong[axis] = np.where((draw >= s.dropout) & (draw < s.dropout + s.outlier), sign * s.outlier_size,
                                        0.0).tolist()
        params = sc.design_params()
        self.filters = {}
        if s.estimator in ("kalman", "sensorless"):
            for axis in AXES:
                self.filters[axis] = KalmanFilter(
                    lambda l, axis=axis: _axis_model(params, axis, l), period,
                    force_noise=s.force_noise, payload_force_noise=s.payload_force_noise,
                    position_variance=s.encoder_resolution**2 / 12.0,
                    angle_variance=s.sway_noise**2 if s.estimator == "kalman" else None,
                    disturbance_drift=s.disturbance_drift if s.disturbance_state else None, gate=s.gate,
                    history=self.latency + 1, rope_length=rope_length)
        elif s.estimator == "measured":
            self.diff = {axis: (FilteredDifferentiator(s.differentiator, period),
                                FilteredDifferentiator(s.differentiator, period)) for axis in AXES}
        self.reset()

    def reset(self) -> None:
        self.queue = collections.deque()  # (due tick, taken tick, axis values)
        self.last = {axis: 0.0 for axis in AXES}  # the latest sway sample (estimator = measured)
        self.row = self.held = [math.nan] * len(COLUMNS)

    def _sway_sample(self, n: int):
        """The sway sensor's reading at tick ``n``: {axis: rad or None (lost)}."""
        mujoco.mj_kinematics(self.model, self.data)  # the sites at this instant, not at the last step's start
        x = self.data.site_xpos
        dx, dy, dz = (x[self.payload] - x[self.pivot]).tolist()
        true = dict(zip(AXES, angle_from_offset(dx, dy, dz)))
        j = n // self.every
        return {a: None if self.lost[a][j] else true[a] + self.noise[a][j] + self.wrong[a][j] for a in AXES}

    def __call__(self, k: int, q, v):
        s = self.sensing
        n = k // self.ratio
        l = _quantise(self.l0 + q[self.ih], s.hoist_resolution) if self.has_hoist else self.l0
        z = [_quantise(q[self.indices[a][0]], s.encoder_resolution) for a in AXES]
        fresh = [math.nan, math.nan]
        sample = None
        if self.sway and n % self.every == 0:
            sample = self._sway_sample(n)
            fresh = [math.nan if sample[a] is None else sample[a] for a in AXES]
            self.queue.append((n + self.latency, n, sample))
        if self.filters:
            states = self._filtered(n, z, l, sample)
        elif s.estimator == "measured":
            states = self._measured(n, z)
        else:  # pragma: no cover - the loop builds no observer for perfect sensing
            raise ValueError("perfect sensing needs no observer")
        est = [*states[0], *states[1], *z]
        self.row = est + [*fresh, l]
        self.held = est + [math.nan, math.nan, l]  # the tick's later steps
        return states[0], states[1], l

    def _filtered(self, n: int, z: list, l: float, sample) -> list:
        """Each axis's Kalman filter at tick ``n``: started or stepped with the
        drive's force and the encoder's ``z`` m, a sway ``sample`` taken now
        handed over with the tick it arrives at; its estimate (4 floats)."""
        force = self.data.actuator_force.tolist()
        states = []
        for i, axis in enumerate(AXES):
            f = self.filters[axis]
            if n == 0:
                f.reset(z[i])
            else:
                f.advance(force[self.actuators[i]], z[i], l)
            if sample is not None and sample[axis] is not None:
                # Fused on its way, the estimate at its arrival (the filter's
                # replay, computed ahead: its covariances in blocks, its estimate when next looked at).
                f.sample_angle(sample[axis], self.queue[-1][0] - n)
            x = f.estimate
            states.append(x if len(x) == 4 else x[:4])
        self.queue.clear()  # the filters hold what is on its way
        return states

    def _measured(self, n: int, z: list) -> list:
        """Each axis's raw samples (the latest sway sample that arrived) and
        their filtered derivatives at tick ``n``."""
        arrived = []
        while self.queue and self.queue[0][0] <= n:
            arrived.append(self.queue.popleft())
        states = []
        for i, axis in enumerate(AXES):
            for _, _, sample in arrived:
                if sample[axis] is not None:
                    self.last[axis] = sample[axis]
            dp, da = self.diff[axis]
            if n == 0:
                dp.reset(z[i])
                da.reset(self.last[axis])
            states.append((z[i], dp(z[i]), self.last[axis], da(self.last[axis])))
        return states


def build_observer(sc: Scenario, model, data, crane, *, has_hoist: bool) -> Observer | None:
    """The run's observer.

    Parameters
    ----------
    sc : Scenario
        Its ``[sensing]``: sensors, noise (deg, N), latency (s), rates (Hz),
        the estimator.
    model : mujoco.MjModel
        The compiled model.
    data : mujoco.MjData
        Its data.
    crane : crane_mj.plant.CraneState
        Named indices into it.
    has_hoist : bool
        Whether the rope length changes (the hoist's encoder is read).

    Returns
    -------
    Observer or None
        None for perfect sensing (the exact state).
    """
    if sc.sensing.is_perfect():
        return None
    indices = {a: crane.axis_indices(a) for a in AXES}
    return Observer(sc, model, data, indices, rope_length=sc.crane.rope_length, has_hoist=has_hoist,
                    hoist_index=crane.qpos_index["hoist"] if has_hoist else 0)
