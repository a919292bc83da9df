"""The thesis's kinematic check (its figures 3.2/3.3): the trolley driven
along x_t(t) = t, y_t(t) = t (1 + sin t) with no feedback on the sway, payload
angles from the linear model against MuJoCo's nonlinear physics.

MuJoCo is driven through its motors (its own loop: no controller, no scenario): each step solves for the two
motor forces that give the slides the prescribed acceleration (computed
torque from MuJoCo's own mass matrix), plus a stiff PD on the slide error to
hold them on the path.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..plant import CraneState, Plant, build_model
from ..scenario import CraneParams


def path(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The check's trolley path x_t = t, y_t = t (1 + sin t).

    Parameters
    ----------
    t : array_like
        Times, s.

    Returns
    -------
    (position, velocity, acceleration)
        Each shaped (2, n): x and y, in m, m/s, m/s^2.
    """
    t = np.asarray(t, dtype=float)
    pos = np.stack([t, t * (1 + np.sin(t))])
    vel = np.stack([np.ones_like(t), 1 + np.sin(t) + t * np.cos(t)])
    acc = np.stack([np.zeros_like(t), 2 * np.cos(t) - t * np.sin(t)])
    return pos, vel, acc


def linear_angles(params: CraneParams, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The small-angle pendulum under the prescribed support motion:
    theta'' = -(g/l) theta - a/l.

    Parameters
    ----------
    params : CraneParams
        Its rope length (m) and gravity (m/s^2).
    t : numpy.ndarray
        Times, s.

    Returns
    -------
    (theta_x, theta_y)
        rad, each shaped as ``t``.
    """
    from scipy.integrate import solve_ivp  # here: 0.35 s of import, paid by the worker that runs the check

    g, l = params.gravity, params.rope_length

    def rhs(tt, s):
        _, _, acc = path(tt)
        return [s[1], -g / l * s[0] - acc[0] / l, s[3], -g / l * s[2] - acc[1] / l]

    sol = solve_ivp(rhs, (t[0], t[-1]), [0, 0, 0, 0], t_eval=t, rtol=1e-10, atol=1e-12)
    return sol.y[0], sol.y[2]


def mujoco_angles(plant: Plant, t_end: float, kp: float = 400.0, kd: float = 40.0):
    """MuJoCo's crane driven along the path by computed torque plus a PD on the slides.

    Parameters
    ----------
    plant : Plant
        The plant to compile.
    t_end : float
        The check's length, s.
    kp : float
        The PD's stiffness on the slide error, 1/s^2.
    kd : float
        Its damping, 1/s.

    Returns
    -------
    (t, theta_x, theta_y, tracking_error)
        Times s, the sway angles rad, and the largest slide error from the
        path, m.
    """
    model = build_model(plant)
    data = mujoco.MjData(model)
    crane = CraneState(model, data)
    _, vel0, _ = path(0.0)
    crane.set_generalized([0, 0, 0, 0, vel0[0], vel0[1], 0, 0])
    mujoco.mj_forward(model, data)
    n = int(round(t_end / plant.timestep))
    slides = [crane.dof_index["bridge_x"], crane.dof_index["trolley_y"]]
    qslides = [crane.qpos_index["bridge_x"], crane.qpos_index["trolley_y"]]
    acts = [crane.actuator_index["x"], crane.actuator_index["y"]]
    # qacc = qacc(u = 0) + G u with G = d qacc[slides] / d u (MuJoCo's M^-1 columns).
    M = np.zeros((model.nv, model.nv))
    out = np.zeros((n + 1, 3))
    err = 0.0
    for k in range(n + 1):
        t = k * plant.timestep
        out[k] = t, *crane.sway_angles()
        if k == n:
            break
        pos, vel, acc = path(t)
        q = data.qpos[qslides]
        v = data.qvel[slides]
        err = max(err, float(np.abs(q - pos).max()))
        target = acc + kp * (pos - q) + kd * (vel - v)
        data.ctrl[:] = 0.0
        mujoco.mj_forward(model, data)
        a0 = data.qacc[slides].copy()
        mujoco.mj_fullM(model, data, M)
        G = np.linalg.inv(M)[np.ix_(slides, slides)]
        u = np.linalg.solve(G, target - a0)
        data.ctrl[acts] = u
        mujoco.mj_step(model, data)
    return out[:, 0], out[:, 1], out[:, 2], err
