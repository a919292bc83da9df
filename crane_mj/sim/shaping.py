"""Input shaping of the position reference (ZV, ZVD, EI), the operator-in-the-
loop method industry uses: each reference change is split into impulses
timed on the pendulum's half period, so that the sway they excite cancels.

Tuned from the pendulum frequency sqrt(g / l) of the rope length planned at
each instant (a hoisting crane re-tunes as it goes), undamped; the scenario
chooses g or the payload-dependent g (1 + m_p / M) (crane_mj.sim.reference).
"""

from __future__ import annotations

import numpy as np

SHAPERS = ("none", "zv", "zvd", "ei")


def impulses(kind: str, vtol: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Amplitudes and times (in half periods) of an undamped shaper."""
    if kind == "zv":
        return np.array([0.5, 0.5]), np.array([0.0, 1.0])
    if kind == "zvd":
        return np.array([0.25, 0.5, 0.25]), np.array([0.0, 1.0, 2.0])
    if kind == "ei":
        return np.array([(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4]), np.array([0.0, 1.0, 2.0])
    raise ValueError(f"shaper must be one of {', '.join(SHAPERS[1:])}, got {kind!r}")


def pendulum_half_period(rope_length, gravity: float):
    """pi / sqrt(g / l), s."""
    return np.pi / np.sqrt(gravity / np.asarray(rope_length, dtype=float))


def shape(reference: np.ndarray, dt: float, kind: str, rope_length, gravity: float, vtol: float = 0.05,
          before: float | None = None) -> np.ndarray:
    """r_s(t) = sum_i A_i r(t - t_i(l(t))); ``rope_length`` scalar or per sample.

    ``before`` is the reference before t = 0 (the start position; default
    r[0]): an impulse delayed past t = 0 reads it, so that a set-point step
    at t = 0 is shaped like any other.
    """
    if kind == "none":
        return np.asarray(reference, dtype=float)
    r = np.asarray(reference, dtype=float)
    amps, halves = impulses(kind, vtol)
    half = np.broadcast_to(pendulum_half_period(rope_length, gravity), r.shape)
    k = np.arange(len(r))
    out = np.zeros_like(r)
    first = r[0] if before is None else float(before)
    for a, h in zip(amps, halves):
        idx = k - np.rint(h * half / dt).astype(int)
        out += a * np.where(idx < 0, first, r[np.clip(idx, 0, None)])
    return out
