"""The general closed loop: real drives, wind drag, hoisting and gain
scheduling on top of :func:`crane_mj.runner.run_closed_loop`'s ideal one.

It keeps the same order of events per physics step (read state, control at
ticks, write motors, step) and the same divergence checks; it is slower
because every extra is evaluated in Python each step.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from .drive import Drive
from .runner import _CHECK_EVERY, Trajectory, _check, _finish, _layout, _per_step
from .wind import WindSpec


@dataclasses.dataclass
class Hoist:
    """Planned rope length: ``length`` (m), ``speed`` (m/s), ``accel``
    (m/s^2) per sample, followed by a stiff servo on the hoist motor
    (natural frequency ``omega`` rad/s, critically damped) with gravity
    feed-forward; ``force_limit`` N on the hoist motor."""

    length: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    payload_mass: float
    gravity: float
    omega: float = 10.0
    force_limit: float | None = None


@dataclasses.dataclass
class Extras:
    drives: dict = dataclasses.field(default_factory=dict)  # axis -> Drive
    wind: WindSpec | None = None
    hoist: Hoist | None = None
    rope_length: float = 10.0  # the model's rope length at hoist = 0, m

    def is_empty(self) -> bool:
        return (not any(d is not None for d in self.drives.values()) and (self.wind is None or self.wind.is_calm())
                and self.hoist is None)


def run_extended(model, d, crane, cx, cy, extras: Extras, *, n, dt, ratio, references, matched_disturbance, payload_force):
    samples = n + 1
    rx = _per_step(references.get("x", 0.0), samples, "reference x")
    ry = _per_step(references.get("y", 0.0), samples, "reference y")
    wx = _per_step(matched_disturbance.get("x", 0.0), samples, "disturbance x")
    wy = _per_step(matched_disturbance.get("y", 0.0), samples, "disturbance y")
    pf = None if payload_force is None else np.asarray(payload_force, dtype=float)
    t_all = np.arange(samples) * dt
    wind = extras.wind if extras.wind is not None and not extras.wind.is_calm() else None
    wind_v = wind.velocity(t_all).tolist() if wind else None
    gain = wind.drag_gain if wind else 0.0
    hoist = extras.hoist
    load_body = model.body("load").id if hoist else model.body("payload").id
    if hoist:
        ih = int(model.joint("hoist").qposadr[0])
        ivh = int(model.joint("hoist").dofadr[0])
        iuh = model.actuator("drive_hoist").id
        h_len = (hoist.length - extras.rope_length).tolist()
        h_spd, h_acc = hoist.speed.tolist(), hoist.accel.tolist()
        kp, kd = hoist.omega**2, 2.0 * hoist.omega
        hmax = hoist.force_limit
    drives = {a: extras.drives.get(a) for a in ("x", "y")}
    for drv in drives.values():
        if drv is not None:
            drv.reset()
    dx, dy = drives["x"], drives["y"]
    scheduled = [c for c in (cx, cy) if c is not None and getattr(c, "scheduled", False)]

    (iqx, iqax, iqy, iqay), (ivx, ivax, ivy, ivay), (iux, iuy), columns, rec_q, rec_v = _layout(model, crane, samples)
    rec_f = np.full((samples, 11), np.nan)  # command x y, drive x y, sigma x y, rope, wind force xyz, hoist force
    qpos, qvel, ctrl, xfrc = d.qpos, d.qvel, d.ctrl, d.xfrc_applied
    l0 = extras.rope_length
    ux = uy = 0.0
    sx = sy = math.nan
    warnings_before = int(d.warning.number.sum())
    for k in range(samples):
        q = qpos.tolist()
        v = qvel.tolist()
        l = l0 + q[ih] if hoist else l0
        ldot = v[ivh] if hoist else 0.0
        if k % ratio == 0:
            t = k * dt
            for c in scheduled:
                c.rope_length = l
            if cx is not None:
                ux = cx(t, (q[iqx], v[ivx], q[iqax], v[ivax]), rx[k])
                sx = math.nan if cx.sigma is None else cx.sigma
            if cy is not None:
                uy = cy(t, (q[iqy], v[ivy], q[iqay], v[ivay]), ry[k])
                sy = math.nan if cy.sigma is None else cy.sigma
        fx = dx(ux, v[ivx]) if dx is not None else ux
        fy = dy(uy, v[ivy]) if dy is not None else uy
        ctrl[iux] = fx + wx[k]
        ctrl[iuy] = fy + wy[k]
        a, b, da, db = q[iqax], q[iqay], v[ivax], v[ivay]
        fh = math.nan
        if hoist:
            # Servo on the planned length with gravity feed-forward along the rope.
            acc = h_acc[k] + kp * (h_len[k] - q[ih]) + kd * (h_spd[k] - ldot)
            fh = hoist.payload_mass * (acc - hoist.gravity * math.cos(a) * math.cos(b))
            if hmax is not None:
                fh = max(-hmax, min(hmax, fh))
            ctrl[iuh] = fh
        fwx = fwy = 0.0
        if wind:
            sa, ca, sb, cb = math.sin(a), math.cos(a), math.sin(b), math.cos(b)
            vpx = v[ivx] + ldot * sa + l * ca * da
            vpy = v[ivy] + ldot * ca * sb - l * sa * sb * da + l * ca * cb * db
            relx, rely = wind_v[k][0] - vpx, wind_v[k][1] - vpy
            speed = math.hypot(relx, rely)
            fwx, fwy = gain * speed * relx, gain * speed * rely
        px, py, pz = (pf[k] if pf is not None else (0.0, 0.0, 0.0))
        xfrc[load_body, 0] = fwx + px
        xfrc[load_body, 1] = fwy + py
        xfrc[load_body, 2] = pz
        rec_q[k] = qpos
        rec_v[k] = qvel
        rec_f[k] = (ux, uy, fx, fy, sx, sy, l, fwx + px, fwy + py, pz, fh)
        if k == n:
            break
        mujoco.mj_step(model, d)
        if k % _CHECK_EVERY == _CHECK_EVERY - 1:
            _check(model, d, k + 1, dt, warnings_before, rec_q, rec_v, rec_f, columns)
    state, command = _finish(model, d, n, dt, warnings_before, rec_q, rec_v, rec_f, columns)
    drive = rec_f[:, 2:4].copy()
    return Trajectory(
        t=t_all, state=state, reference=np.column_stack([rx, ry]), force_command=command,
        force_applied=drive + np.column_stack([wx, wy]), sigma=rec_f[:, 4:6].copy(), payload_force=rec_f[:, 7:10].copy(),
        rope_length=rec_f[:, 6].copy() if hoist else None, force_drive=drive,
    )
