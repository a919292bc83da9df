"""Input shaping of the position reference (ZV, ZVD, EI), the operator-in-the-
loop method industry uses: each reference change is split into impulses
timed on the pendulum's half period, so that the sway they excite cancels.

Tuned from the pendulum frequency sqrt(g / l), undamped; while hoisting the
impulses are spaced in the pendulum's phase, the integral of sqrt(g / l(t))
over the planned rope length, so that they stay half a swing apart; the scenario
chooses g or the payload-dependent g (1 + m_p / M) (crane_mj.sim.reference).
"""

from __future__ import annotations

import numpy as np

SHAPERS = ("none", "zv", "zvd", "ei")


def impulses(kind: str, vtol: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """An undamped shaper's impulses.

    Parameters
    ----------
    kind : {"zv", "zvd", "ei"}
        The shaper: zero vibration, zero vibration and derivative, extra
        insensitive.
    vtol : float
        The EI shaper's tolerated residual vibration, a fraction (0.05: 5 %).

    Returns
    -------
    amplitudes : numpy.ndarray
        Summing to 1.
    times : numpy.ndarray
        In half periods of the pendulum.

    Raises
    ------
    ValueError
        For another kind.
    """
    if kind == "zv":
        return np.array([0.5, 0.5]), np.array([0.0, 1.0])
    if kind == "zvd":
        return np.array([0.25, 0.5, 0.25]), np.array([0.0, 1.0, 2.0])
    if kind == "ei":
        return np.array([(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4]), np.array([0.0, 1.0, 2.0])
    raise ValueError(f"shaper must be one of {', '.join(SHAPERS[1:])}, got {kind!r}")


def pendulum_half_period(rope_length: float | np.ndarray, gravity: float) -> float | np.ndarray:
    """The pendulum's half period pi / sqrt(g / l).

    Parameters
    ----------
    rope_length : float or numpy.ndarray
        l, m.
    gravity : float
        g, m/s^2 (see crane_mj.sim.reference.shaping_gravity).

    Returns
    -------
    float or numpy.ndarray
        s.
    """
    return np.pi / np.sqrt(gravity / np.asarray(rope_length, dtype=float))


def shape(reference: np.ndarray, dt: float, kind: str, rope_length, gravity: float, vtol: float = 0.05,
          before: float | None = None) -> np.ndarray:
    """The shaped set point r_s(t) = sum_i A_i r(t - t_i(l(t))).

    Parameters
    ----------
    reference : numpy.ndarray, shape (n,)
        The set point, m, one sample per physics step.
    dt : float
        The step, s.
    kind : {"zv", "zvd", "ei"}
        The shaper: zero vibration, zero vibration and derivative, extra
        insensitive.
    rope_length : float or numpy.ndarray, shape (n,)
        m, constant or per sample (hoisting: the impulses' delays follow the
        pendulum's phase).
    gravity : float
        m/s^2.
    vtol : float
        The EI shaper's tolerated residual vibration, a fraction (0.05: 5 %).
    before : float or None
        The set point before t = 0 (the start position; default r[0]): an
        impulse delayed past t = 0 reads it, so that a set-point step at t = 0
        is shaped like any other.

    Returns
    -------
    numpy.ndarray, shape (n,)
        m.
    """
    if kind == "none":
        return np.asarray(reference, dtype=float)
    r = np.asarray(reference, dtype=float)
    amps, halves = impulses(kind, vtol)
    k = np.arange(len(r))
    out = np.zeros_like(r)
    first = r[0] if before is None else float(before)
    lengths = np.broadcast_to(np.asarray(rope_length, dtype=float), r.shape)
    if np.all(lengths == lengths[0]):
        half = pendulum_half_period(lengths[0], gravity)
        for a, h in zip(amps, halves):
            idx = k - np.rint(h * half / dt).astype(int)
            out += a * np.where(idx < 0, first, r[np.clip(idx, 0, None)])
        return out
    # A changing rope: the impulses are half a swing apart in the pendulum's
    # phase, phi(t) = int sqrt(g / l(t)) dt, not in time; the set point is
    # read between samples (linearly), so that a copy compressed in time
    # moves smoothly instead of by one sample or two per step.
    phase = np.concatenate([[0.0], np.cumsum(np.sqrt(gravity / lengths[:-1]) * dt)])
    for a, h in zip(amps, halves):
        back = phase - h * np.pi
        out += a * np.where(back < 0.0, first, np.interp(back, phase, r))
    return out


def compression(kind: str, rope_length, dt: float, gravity: float, vtol: float = 0.05) -> float:
    """How much faster than the set point a shaped set point can move.

    The largest d t_i / d t of a delayed impulse, t_i(t) the time half a swing
    (or a whole one) before t in the pendulum's phase: a move planned at the
    drive's limits must be planned at speed / c and acceleration / c^2 for the
    shaped one to stay within them.

    Parameters
    ----------
    kind : {"zv", "zvd", "ei"}
        The shaper: zero vibration, zero vibration and derivative, extra
        insensitive.
    rope_length : float or numpy.ndarray
        m, constant or per sample.
    dt : float
        The step, s.
    gravity : float
        m/s^2.
    vtol : float
        The EI shaper's tolerated residual vibration, a fraction (0.05: 5 %).

    Returns
    -------
    float
        c: 1 for a constant rope, above 1 while hoisting shortens the rope.
    """
    lengths = np.asarray(rope_length, dtype=float)
    if kind == "none" or lengths.ndim == 0 or np.all(lengths == lengths[0]):
        return 1.0
    _, halves = impulses(kind, vtol)
    omega = np.sqrt(gravity / lengths)
    phase = np.concatenate([[0.0], np.cumsum(omega[:-1] * dt)])
    worst = 1.0
    for h in halves[1:]:
        back = phase - h * np.pi
        inside = back >= 0.0
        if inside.any():
            j = np.clip(np.searchsorted(phase, back[inside]), 0, len(phase) - 1)
            worst = max(worst, float(np.max(omega[inside] / omega[j])))
    return worst

