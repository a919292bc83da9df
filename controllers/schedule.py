"""Gain scheduling over rope length: one design per grid length, their
forces interpolated linearly at the current length."""

from __future__ import annotations

import bisect

from .base import Controller


class GainScheduled(Controller):
    """Blend of controllers designed at ``lengths`` (m, increasing).

    The rope length (m) comes with each call, as the closed loop passes it to
    every controller. Stateful designs (integrators, super-twisting's z) are
    all stepped each tick, so that they are current when the length moves
    into their interval; stateless ones only where they act (the two around
    the current length). Outside the grid the nearest design acts alone.

    Parameters
    ----------
    lengths : sequence of float
        The design rope lengths, m, increasing (at least two).
    controllers : sequence of Controller
        One design per length.

    Raises
    ------
    ValueError
        For fewer than two lengths, a count that differs from the designs'
        or lengths that do not increase.
    """

    def __init__(self, lengths, controllers):
        lengths = [float(v) for v in lengths]
        if len(lengths) != len(controllers) or len(lengths) < 2:
            raise ValueError("gain scheduling needs at least two grid lengths, one design each")
        if any(b <= a for a, b in zip(lengths, lengths[1:])):
            raise ValueError(f"grid lengths must increase, got {lengths}")
        self.lengths = lengths
        self.controllers = list(controllers)
        self.name = f"{controllers[0].name} (scheduled)"
        self.has_sliding_variable = any(c.has_sliding_variable for c in controllers)
        self.stateful = any(c.stateful for c in controllers)
        self.sigma = None

    def reset(self):
        for c in self.controllers:
            c.reset()
        self.sigma = None

    def weights(self, length: float) -> tuple[int, float]:
        """Where a rope length falls on the grid.

        Parameters
        ----------
        length : float
            The rope length, m.

        Returns
        -------
        (int, float)
            Index i and weight w: the force is (1 - w) u_i + w u_(i+1) (w = 0
            outside the grid, the nearest design alone).
        """
        ls = self.lengths
        if length <= ls[0]:
            return 0, 0.0
        if length >= ls[-1]:
            return len(ls) - 2, 1.0
        i = bisect.bisect_right(ls, length) - 1
        return i, (length - ls[i]) / (ls[i + 1] - ls[i])

    def __call__(self, t, s, r, l=None):
        if l is None:
            raise ValueError("a gain-scheduled controller needs the rope length with each call")
        i, w = self.weights(l)
        lo, hi = self.controllers[i], self.controllers[i + 1]
        if self.stateful:
            forces = [c(t, s, r, l) for c in self.controllers]
            u_lo, u_hi = forces[i], forces[i + 1]
        else:
            u_lo, u_hi = lo(t, s, r, l), hi(t, s, r, l)
        if self.has_sliding_variable:
            a, b = lo.sigma, hi.sigma
            self.sigma = None if a is None or b is None else (1 - w) * a + w * b
        return (1 - w) * u_lo + w * u_hi
