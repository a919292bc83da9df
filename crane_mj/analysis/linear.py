"""The thesis's own experiment: one axis of the linear model (eq. 3.6/3.7)
under a controller at 1 kHz with a zero-order hold, discretised exactly.

What the thesis simulated in Simulink, and a fast stand-in for MuJoCo when a
search needs thousands of runs (scripts/noise_fit.py, scripts/pid_search.py;
their best candidates are then confirmed on MuJoCo). The controllers are the
very objects the MuJoCo loop calls.
"""

from __future__ import annotations

import numpy as np

from .metrics import axis_metrics


def zoh(A, B, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: Ad = e^(A dt), Bd = int_0^dt e^(A s) ds B.

    Both from one matrix exponential of the augmented [[A, B], [0, 0]] dt
    (Van Loan), which is what scipy.signal.cont2discrete's "zoh" computes.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix, 1/s.
    B : array_like, shape (n, 1)
        Input matrix.
    dt : float
        The hold, s.

    Returns
    -------
    Ad : numpy.ndarray, shape (n, n)
    Bd : numpy.ndarray, shape (n,)
    """
    import scipy.linalg

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1, 1)
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n]


def run_linear(controller, A, B, *, reference: float = 1.0, duration: float = 30.0, dt: float = 1e-3,
               disturbance=None) -> dict:
    """A step of the position set point from rest on the linear model.

    Parameters
    ----------
    controller : crane_mj.controllers.Controller, called every step as
        ``u = controller(t, (x, x_dot, theta, theta_dot), reference)``.
    A, B : the axis model (the plant: may differ from the design's).
    reference : set point, m (a step at t = 0).
    duration, dt : s; ``duration / dt`` steps, ``+ 1`` samples.
    disturbance : (samples,) matched force added to the command, N, or None.

    Returns
    -------
    {"t", "position", "velocity", "angle", "rate", "force"} arrays per
    sample (the last sample's force is its control tick, as the MuJoCo loop's).
    """
    Ad, Bd = zoh(A, B, dt)
    a = [[float(v) for v in row] for row in Ad]
    b = [float(v) for v in Bd]
    n = int(round(duration / dt))
    w = np.zeros(n + 1) if disturbance is None else np.asarray(disturbance, dtype=float)
    if w.shape != (n + 1,):
        raise ValueError(f"disturbance: expected {n + 1} samples, got shape {w.shape}")
    controller.reset()
    law = controller.__call__
    wl = w.tolist()
    x0 = x1 = x2 = x3 = 0.0
    rows = [None] * (n + 1)
    (a00, a01, a02, a03), (a10, a11, a12, a13), (a20, a21, a22, a23), (a30, a31, a32, a33) = a
    b0, b1, b2, b3 = b
    for k in range(n + 1):
        s = (x0, x1, x2, x3)
        u = law(k * dt, s, reference, None)
        rows[k] = (x0, x1, x2, x3, u)
        f = u + wl[k]
        x0, x1, x2, x3 = (a00 * x0 + a01 * x1 + a02 * x2 + a03 * x3 + b0 * f,
                          a10 * x0 + a11 * x1 + a12 * x2 + a13 * x3 + b1 * f,
                          a20 * x0 + a21 * x1 + a22 * x2 + a23 * x3 + b2 * f,
                          a30 * x0 + a31 * x1 + a32 * x2 + a33 * x3 + b3 * f)
    r = np.asarray(rows)
    return {"t": np.arange(n + 1) * dt, "position": r[:, 0], "velocity": r[:, 1], "angle": r[:, 2], "rate": r[:, 3],
            "force": r[:, 4]}


def linear_metrics(run: dict, reference: float = 1.0) -> dict:
    """The step metrics of a :func:`run_linear` result.

    Parameters
    ----------
    run : dict
        As :func:`run_linear` returns it.
    reference : float
        The set point, m.

    Returns
    -------
    dict
        crane_mj.analysis.metrics.axis_metrics (s, m, m^2, deg, N, N/s, J).
    """
    return axis_metrics(run["t"], run["position"], reference, run["angle"], run["force"], run["velocity"])
