"""Closed loop: controllers act on the MuJoCo crane only through its motors.

Every control tick the runner reads each axis's state by name, calls that
axis's controller, holds the force (zero-order hold) on the axis's motor with
any matched disturbance added, and steps MuJoCo. The trajectory is gathered
in a flat array of doubles and moved into numpy arrays every few hundred
steps, when the run is also checked for divergence.
"""

from __future__ import annotations

import array
import dataclasses
import math

import mujoco
import numpy as np

from .errors import DivergenceError
from .model import AXIS_ACTUATORS, AXIS_JOINTS, CraneState
from .params import AXES

#: Column order of :attr:`Trajectory.state` (and of the CSV).
STATE_COLUMNS = ("x", "x_dot", "theta_x", "theta_x_dot", "y", "y_dot", "theta_y", "theta_y_dot")

# Warnings, diverging states and resets are looked for once per this many steps.
_CHECK_EVERY = 250


@dataclasses.dataclass
class Trajectory:
    """A recorded run, one row per physics step (t = 0 included).

    Attributes
    ----------
    t : (n,) s
    state : (n, 8) in :data:`STATE_COLUMNS` order (m, m/s, rad, rad/s)
    reference : (n, 2) position set points of x and y, m
    force_command : (n, 2) controllers' output, N
    force_applied : (n, 2) force written to the motors (command plus matched
        disturbance), N
    sigma : (n, 2) sliding variable (NaN for controllers without one)
    payload_force : (n, 3) force applied to the payload, N (zeros if none)
    """

    t: np.ndarray
    state: np.ndarray
    reference: np.ndarray
    force_command: np.ndarray
    force_applied: np.ndarray
    sigma: np.ndarray
    payload_force: np.ndarray
    #: (n,) rope length in m when it changes (hoisting), else None.
    rope_length: np.ndarray | None = None
    #: (n, 2) force the drives deliver before the matched disturbance, N
    #: (None: ideal drives, the same as force_command).
    force_drive: np.ndarray | None = None

    def rope_lengths(self, nominal: float) -> np.ndarray:
        """(n,) rope length, m: the recorded one, or ``nominal`` throughout."""
        return np.full(len(self.t), nominal) if self.rope_length is None else self.rope_length

    def payload_offset(self, nominal_length: float) -> np.ndarray:
        """(n, 2) horizontal position of the payload relative to the trolley, m (eq. 3.1)."""
        l = self.rope_lengths(nominal_length)
        tx, ty = self.state[:, 2], self.state[:, 6]
        return np.column_stack([l * np.sin(tx), l * np.cos(tx) * np.sin(ty)])

    def axis(self, axis: str) -> dict[str, np.ndarray]:
        """Signals of one axis: position, velocity, angle, rate, reference, forces, sigma."""
        k = AXES.index(axis)
        s = self.state[:, 4 * k : 4 * k + 4]
        return {
            "position": s[:, 0], "velocity": s[:, 1], "angle": s[:, 2], "rate": s[:, 3],
            "reference": self.reference[:, k], "force_command": self.force_command[:, k],
            "force_applied": self.force_applied[:, k], "sigma": self.sigma[:, k],
        }


def _layout(model, crane, samples):
    """Indices the loops need, and the [qpos] / [qvel] recording buffers.

    Returns (qpos indices x, theta_x, y, theta_y), (dof indices, same order),
    (actuator x, y), the columns that pick STATE_COLUMNS out of [qpos, qvel],
    and the two buffers.
    """
    iqx, iqax = crane.axis_qpos_indices("x")
    iqy, iqay = crane.axis_qpos_indices("y")
    ivx, ivax = crane.axis_dof_indices("x")
    ivy, ivay = crane.axis_dof_indices("y")
    nq, nv = model.nq, model.nv
    columns = [iqx, nq + ivx, iqax, nq + ivax, iqy, nq + ivy, iqay, nq + ivay]
    return ((iqx, iqax, iqy, iqay), (ivx, ivax, ivy, ivay), (crane.actuator_index["x"], crane.actuator_index["y"]),
            columns, np.full((samples, nq), np.nan), np.full((samples, nv), np.nan))


def _per_step(value, n: int, name: str) -> list:
    """A scalar, or an array of n values, as a Python list of n floats."""
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)) if np.ndim(value) == 0 else np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have {n} samples, got shape {arr.shape}")
    return arr.tolist()


def run_closed_loop(
    model: mujoco.MjModel,
    controllers: dict,
    *,
    duration: float,
    references=None,
    control_period: float | None = None,
    matched_disturbance=None,
    payload_force=None,
    initial=None,
    data: mujoco.MjData | None = None,
    extras=None,
) -> Trajectory:
    """Run the crane in closed loop for ``duration`` s.

    Parameters
    ----------
    model : MjModel of the crane (``crane_mj.model.build_model``).
    controllers : {"x": Controller or None, "y": ...}; a missing or None axis
        gets no force from a controller.
    duration : s, rounded to whole physics steps.
    references : {"x": r, "y": r}, position set points in m, each a scalar or
        one value per recorded sample (``round(duration / timestep) + 1``).
    control_period : s, an integer multiple of the physics step (default one step).
    matched_disturbance : {"x": w, ...} N added to the motor force, scalar or
        one value per sample.
    payload_force : (samples, 3) N applied to the payload in world axes, or None.
    initial : generalised state [x, y, theta_x, theta_y, rates...], or None
        for rest at the origin.
    extras : :class:`crane_mj.runner_ext.Extras` (drives, wind, hoisting,
        gain scheduling), or None for the thesis's ideal crane. With extras
        the loop is the slower general one of :mod:`crane_mj.runner_ext`.

    Raises
    ------
    DivergenceError : a non-finite state or a MuJoCo warning, with the time.
    ValueError : inconsistent arguments.
    """
    dt = float(model.opt.timestep)
    n = int(round(duration / dt))
    if n < 1:
        raise ValueError(f"duration must be at least one physics step ({dt} s), got {duration}")
    cp = dt if control_period is None else float(control_period)
    ratio = int(round(cp / dt))
    if ratio < 1 or abs(ratio * dt - cp) > 1e-9 * cp:
        raise ValueError(f"control_period {cp} s must be an integer multiple of the physics step {dt} s")
    samples = n + 1
    controllers = controllers or {}
    unknown = set(controllers) - set(AXES)
    if unknown:
        raise ValueError(f"controllers for unknown axes {sorted(unknown)}; axes are x and y")
    references = references or {}
    matched_disturbance = matched_disturbance or {}

    d = data if data is not None else mujoco.MjData(model)
    mujoco.mj_resetData(model, d)
    crane = CraneState(model, d)
    if initial is not None:
        crane.set_generalized(initial)
    mujoco.mj_forward(model, d)
    for c in controllers.values():
        if c is not None:
            c.reset()

    cx, cy = controllers.get("x"), controllers.get("y")
    if extras is not None and not extras.is_empty():
        from .runner_ext import run_extended

        return run_extended(model, d, crane, cx, cy, extras, n=n, dt=dt, ratio=ratio, references=references,
                            matched_disturbance=matched_disturbance, payload_force=payload_force)
    rx = _per_step(references.get("x", 0.0), samples, "reference x")
    ry = _per_step(references.get("y", 0.0), samples, "reference y")
    wx = _per_step(matched_disturbance.get("x", 0.0), samples, "disturbance x")
    wy = _per_step(matched_disturbance.get("y", 0.0), samples, "disturbance y")
    pf = None
    if payload_force is not None:
        pf = np.asarray(payload_force, dtype=float)
        if pf.shape != (samples, 3):
            raise ValueError(f"payload_force must have shape ({samples}, 3), got {pf.shape}")
    payload_body = model.body("payload").id

    (iqx, iqax, iqy, iqay), (ivx, ivax, ivy, ivay), (iux, iuy), columns, rec_q, rec_v = _layout(model, crane, samples)
    nq, nv = model.nq, model.nv
    qpos, qvel, ctrl, xfrc = d.qpos, d.qvel, d.ctrl, d.xfrc_applied
    step = mujoco.mj_step
    nan = math.nan
    ux = uy = 0.0
    sx = sy = nan
    warnings_before = int(d.warning.number.sum())
    # Bound methods, looked up once: calling them skips the instance's __call__ lookup.
    fx = None if cx is None else cx.__call__
    fy = None if cy is None else cy.__call__

    tick = ratio == 1
    # Sliding variables are recorded only when a controller has one.
    gx, gy = (c if c is not None and c.has_sliding_variable else None for c in (cx, cy))
    with_sigma = gx is not None or gy is not None
    nf = 4 if with_sigma else 2
    rec_f = np.full((samples, nf), np.nan)

    # The hot loop. Per step it costs two list copies of the state, the two
    # controller calls, two ctrl writes and three appends to a flat C array of
    # doubles (array.array: cheaper per step than numpy row writes, and no
    # Python objects kept), which is moved into the numpy arrays, and
    # checked, once per _CHECK_EVERY steps.
    # The last sample (t = duration) is recorded with its control tick but
    # not stepped.
    width = nq + nv + nf
    start = 0
    while start < samples:
        stop = min(start + _CHECK_EVERY, samples)
        buf = array.array("d")
        put = buf.fromlist
        for k in range(start, stop):
            q = qpos.tolist()
            v = qvel.tolist()
            if tick or k % ratio == 0:
                t = k * dt
                if fx is not None:
                    ux = fx(t, (q[iqx], v[ivx], q[iqax], v[ivax]), rx[k])
                if fy is not None:
                    uy = fy(t, (q[iqy], v[ivy], q[iqay], v[ivay]), ry[k])
                if with_sigma:
                    sx = gx.sigma if gx is not None else nan
                    sy = gy.sigma if gy is not None else nan
                    if sx is None:
                        sx = nan
                    if sy is None:
                        sy = nan
            ctrl[iux] = ux + wx[k]
            ctrl[iuy] = uy + wy[k]
            put(q)
            put(v)
            put([ux, uy, sx, sy] if with_sigma else [ux, uy])
            if k == n:
                break
            if pf is not None:
                xfrc[payload_body, :3] = pf[k]
            step(model, d)
        block = np.frombuffer(buf, float).reshape(-1, width)
        rec_q[start:stop] = block[:, :nq]
        rec_v[start:stop] = block[:, nq : nq + nv]
        rec_f[start:stop] = block[:, nq + nv :]
        if stop <= n:
            _check(model, d, stop, dt, warnings_before, rec_q, rec_v, rec_f, columns)
        start = stop

    state, command = _finish(model, d, n, dt, warnings_before, rec_q, rec_v, rec_f, columns)
    return Trajectory(
        t=np.arange(samples) * dt,
        state=state,
        reference=np.column_stack([rx, ry]),
        force_command=command,
        force_applied=command + np.column_stack([wx, wy]),
        sigma=rec_f[:, 2:4].copy() if with_sigma else np.full((samples, 2), np.nan),
        payload_force=np.zeros((samples, 3)) if pf is None else pf.copy(),
    )


_WARNING_NAMES = {int(v): k for k, v in mujoco.mjtWarning.__members__.items() if k != "mjNWARNING"}


def _check(model, d, steps, dt, warnings_before, rec_q, rec_v, rec_f, columns):
    """Raise DivergenceError if MuJoCo warned, reset itself, or the state blew up."""
    total = int(d.warning.number.sum())
    expected_time = steps * dt
    if total == warnings_before and abs(d.time - expected_time) < 0.5 * dt and np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all():
        return
    state = np.hstack([rec_q[:steps], rec_v[:steps]])[:, columns]
    forces = rec_f[:steps, :2]
    bad = np.nonzero(~np.isfinite(state).all(axis=1) | ~np.isfinite(forces).all(axis=1))[0]
    first = (bad[0] if len(bad) else len(state)) * dt
    kinds = [f"{_WARNING_NAMES.get(i, i)} (x{c})" for i, c in enumerate(d.warning.number.tolist()) if c]
    why = "MuJoCo warned: " + ", ".join(kinds) if kinds else "the state became non-finite"
    if len(bad) and not kinds:
        why = "a controller or the state produced a non-finite value"
    last_good = max(0, (bad[0] if len(bad) else len(state)) - 1)
    peak = np.abs(state[: last_good + 1]).max(axis=0) if last_good else np.zeros(8)
    raise DivergenceError(
        f"at t = {first:.3f} s (checked between {max(0, steps - _CHECK_EVERY) * dt:.3f} and {steps * dt:.3f} s): {why}; "
        f"largest |x|, |theta_x|, |y|, |theta_y| before it: {peak[0]:.3g} m, {peak[2]:.3g} rad, {peak[4]:.3g} m, {peak[6]:.3g} rad",
        time=first,
    )


def _finish(model, d, n, dt, warnings_before, rec_q, rec_v, rec_f, columns):
    """Last checks of a run; the state in STATE_COLUMNS order and the commands."""
    _check(model, d, n, dt, warnings_before, rec_q, rec_v, rec_f, columns)
    state = np.hstack([rec_q, rec_v])[:, columns]
    command = rec_f[:, 0:2].copy()
    _check_final(state, command, dt)
    return state, command


def _check_final(state, forces, dt):
    if np.isfinite(state).all() and np.isfinite(forces).all():
        return
    bad = np.nonzero(~np.isfinite(state).all(axis=1) | ~np.isfinite(forces).all(axis=1))[0][0]
    raise DivergenceError(f"at t = {bad * dt:.3f} s: a controller or the state produced a non-finite value", time=bad * dt)
