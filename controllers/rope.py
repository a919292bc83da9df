"""The hoist's planned rope length as the controllers see it: a known
function of time (no MuJoCo here; crane_mj.sim.inputs.hoist_plan makes
the pieces from a scenario)."""

from __future__ import annotations

import numpy as np


class RopePlan:
    """Rope length l(t) made of pieces of constant l''.

    Parameters
    ----------
    pieces : sequence of (t_start s, l m, l' m/s, l'' m/s^2)
        Each piece from its start time to the next's (the last one for
        ever); before the first, the first's length at rest.
    """

    def __init__(self, pieces):
        p = np.array(pieces, dtype=float).reshape(-1, 4)
        if not len(p) or not np.isfinite(p).all() or (p[:, 1] <= 0).any() or (np.diff(p[:, 0]) < 0).any():
            raise ValueError("a rope plan needs pieces (t_start s, l m > 0, l' m/s, l'' m/s^2) in time order")
        self.pieces = p

    @classmethod
    def constant(cls, length: float) -> "RopePlan":
        """A rope held at one length.

        Parameters
        ----------
        length : float
            m.

        Returns
        -------
        RopePlan
        """
        return cls([(0.0, length, 0.0, 0.0)])

    def __call__(self, t):
        """(l m, l' m/s, l'' m/s^2) at ``t`` (s; a number or an array)."""
        t = np.asarray(t, dtype=float)
        p = self.pieces
        k = np.clip(np.searchsorted(p[:, 0], t, side="right") - 1, 0, len(p) - 1)
        s = np.maximum(t - p[k, 0], 0.0)
        return p[k, 1] + p[k, 2] * s + 0.5 * p[k, 3] * s * s, p[k, 2] + p[k, 3] * s, p[k, 3] + 0.0 * s

    def lengths(self) -> tuple[float, float]:
        """The shortest and longest rope the plan passes through.

        Returns
        -------
        (float, float)
            m (the last piece held from its start).
        """
        p = self.pieces
        times = [*p[:, 0]]
        for k, (t0, _, v, a) in enumerate(p[:-1]):
            if a != 0 and 0 < -v / a < p[k + 1, 0] - t0:  # l' = 0 inside the piece
                times.append(t0 - v / a)
        l = self(np.array(times))[0]
        return float(l.min()), float(l.max())
