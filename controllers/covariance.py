"""The Kalman filter's recursion a block of ticks at a time (for
:class:`~controllers.estimators.KalmanFilter`).

Between sway samples the filter's covariance follows the encoder-only
Riccati recursion, P-(k+1) = Phi P+(k) Phi' + Qd, P+ = P- - P- h h' P- / (h' P- h + r),
which no measured value enters: only the rope length (the design) and the
samples fused (the branches' starts). So it need not run tick by tick. The
i-tick map from a posterior covariance to the prior i ticks on is again a
Riccati map, T_i(P) = A_i P (I + G_i P)^-1 A_i' + Q_i (the structure-preserving
doubling algorithm's form: A_i the error dynamics, G_i the encoder's
information, Q_i the noise gathered over the i ticks); :func:`riccati_maps`
makes T_1 .. T_n once per design by doubling, and :func:`block` applies all of
them to one covariance in a few batched numpy calls: the priors and gains of
the next n ticks. The estimates then need only their gains, a
matrix-vector product a tick in Python floats (:func:`x_step`; a branch's
only when it is looked at: its sample is gated, or arrives). Batched in numpy
instead, as one product of the ticks' affine maps taken pairwise, the 40
ticks of a branch cost more than the 40 float steps (92 against 64 us).

The maps are made and applied in coordinates scaled by a typical standard
deviation of each state (the filter's steady state): unscaled, with encoder
variances of 1e-8 m^2 beside a drive force's 1e6 N^2, the solve loses seven
digits; scaled, the gains agree with the tick-by-tick recursion to 3e-14 of
their size (an 80-bit reference, tests/test_kalman_blocks.py).
"""

from __future__ import annotations

from operator import mul

import numpy as np

#: Ticks a block of covariances covers (a branch lives latency + period
#: ticks, 100 on the realistic camera: one block each).
BLOCK_TICKS = 128


def _t(m):
    return np.swapaxes(m, -1, -2)


def compose(a, b):
    """The Riccati map b after a: each of ``a``, ``b`` an (A, G, Q) triple of
    (..., n, n) arrays for P -> A P (I + G P)^-1 A' + Q (either side batched)."""
    Aa, Ga, Qa = a
    Ab, Gb, Qb = b
    eye = np.eye(Aa.shape[-1])
    W = np.linalg.solve(eye + Qa @ Gb, Aa)
    V = np.linalg.solve(eye + Gb @ Qa, _t(Ab))
    G = Ga + _t(Aa) @ Gb @ W
    Q = Qb + Ab @ Qa @ V
    return Ab @ W, 0.5 * (G + _t(G)), 0.5 * (Q + _t(Q))


def riccati_maps(Phi, Qd, r: float, scale, ticks: int = BLOCK_TICKS):
    """T_1 .. T_ticks in the coordinates x / ``scale``: T_i maps a posterior
    covariance to the prior i ticks on, with the encoder (the first state,
    variance ``r``) fused at every tick between (the maps stacked: A, A', G,
    Q, each (ticks, n, n))."""
    n = Phi.shape[0]
    d = np.asarray(scale, dtype=float)
    phi, q = Phi * (d[None, :] / d[:, None]), Qd / np.outer(d, d)
    g = np.zeros((n, n))
    g[0, 0] = d[0] ** 2 / r
    step = (phi, g, q)
    R = (np.eye(n)[None], np.zeros((1, n, n)), np.zeros((1, n, n)))  # R^0 .. R^(m-1), R one tick
    while len(R[0]) < ticks - 1:
        Rm = compose(tuple(m[-1] for m in R), step)
        R = tuple(np.concatenate((m, w)) for m, w in zip(R, compose(Rm, R)))  # R^m then R^i: R^(m+i)
    A, G, Q = compose((phi, np.zeros((n, n)), q), tuple(m[:ticks] for m in R))  # predict, then R^i
    return A, _t(A).copy(), G, Q


class Maps:
    """:func:`riccati_maps` of one design, with what a block reads of them
    laid out entry by entry (each a vector over the block's ticks, so that
    a block's arithmetic is a few numpy calls on contiguous vectors)."""

    __slots__ = ("A", "AT", "G", "Q", "dd", "soa", "row", "column", "packed", "upper")

    def __init__(self, Phi, Qd, r: float, scale):
        self.A, self.AT, self.G, self.Q = riccati_maps(Phi, Qd, r, scale)
        self.dd = np.outer(scale, scale)
        n = len(Phi)
        self.row = np.ascontiguousarray(self.A[:, 0].T)  # A_i' e0, (n, ticks)
        self.column = np.ascontiguousarray(self.Q[:, :, 0].T)  # Q_i e0
        self.upper = np.triu_indices(n)
        self.packed = np.ascontiguousarray(self.G[:, self.upper[0], self.upper[1]].T)  # G_i's upper triangle, row by row
        self.soa = np.ascontiguousarray(self.A.transpose(1, 2, 0))  # A_i's entries, (n, n, ticks)


class Block:
    """The encoder's gains of one lane of the filter over ticks t0 + 1 .. end
    on one design, from its covariance ``P0`` at tick t0: ``gains[i]`` at
    tick t0 + 1 + i (numpy, and as lists of floats in ``rows``); the
    covariance at any of its ticks on demand (:meth:`posterior`).

    The prior's first column is all a gain needs: A_i (P0^-1 + G_i)^-1 A_i' e0 + Q_i e0,
    one linear solve per tick with a vector on the right, done for all the
    block's ticks at once by :func:`spd_solve` (LAPACK's per-matrix calls
    cost 1 us each: a block's 128 cost more than the rest of it)."""

    __slots__ = ("t0", "end", "P0", "gains", "rows", "design", "_maps", "_inverse")

    def __init__(self, t0: int, P0, design, maps: Maps, r: float):
        inverse = np.linalg.inv(P0 / maps.dd)
        y = spd_solve(maps.packed + inverse[maps.upper][:, None], maps.row)
        column = (maps.soa * y).sum(1) + maps.column  # A_i y_i + Q_i e0, (n, ticks)
        column *= maps.dd[0][:, None]  # the unscaled first column
        gains = (column / (column[0] + r)).T
        self.gains = gains
        self.t0, self.end, self.P0, self.design = t0, t0 + gains.shape[0], P0, design
        self.rows = gains.tolist()
        self._maps, self._inverse = maps, inverse

    def posterior(self, t: int):
        """The covariance at tick t (t0 <= t <= end) after its encoder sample."""
        if t == self.t0:
            return self.P0
        i = t - self.t0 - 1
        m = self._maps
        P = (m.A[i] @ np.linalg.solve(self._inverse + m.G[i], m.AT[i]) + m.Q[i]) * m.dd
        P = P - np.multiply.outer(self.gains[i], P[0])
        return 0.5 * (P + P.T)


def spd_solve(packed, b):
    """y = S^-1 b for symmetric positive definite S given by ``packed``, its
    upper triangle row by row, each entry a vector over a stack of
    matrices (n (n + 1) / 2, m), and b (n, m): Gaussian elimination without
    pivoting (stable for these), one numpy call per entry and row, whatever m."""
    n = len(b)
    rows, k = [], 0
    for i in range(n):  # rows[i][j] = S_ij, j >= i
        rows.append([None] * i + list(packed[k:k + n - i]))
        k += n - i
    y = [v.copy() for v in b]
    for p in range(n - 1):
        pivot = rows[p]
        for i in range(p + 1, n):
            f = pivot[i] / pivot[p]
            row = rows[i]
            for j in range(i, n):
                row[j] = row[j] - f * pivot[j]
            y[i] = y[i] - f * y[p]
    for p in range(n - 1, -1, -1):
        v = y[p]
        for j in range(p + 1, n):
            v = v - rows[p][j] * y[j]
        y[p] = v / rows[p][p]
    return np.array(y)


def x_step(rows, gamma, gain, x, u: float, z: float) -> tuple:
    """One tick of an estimate ``x`` (floats): predicted with the force ``u``
    through Phi's ``rows`` and ``gamma``, then corrected with the encoder's
    ``z`` through ``gain``."""
    if len(x) == 4:
        x0, x1, x2, x3 = x
        (a, b, c, d), (e, f, g, h), (i, j, k, l), (m, n, o, p) = rows
        g0, g1, g2, g3 = gamma
        k0, k1, k2, k3 = gain
        y0 = a * x0 + b * x1 + c * x2 + d * x3 + g0 * u
        nu = z - y0
        return (y0 + k0 * nu, e * x0 + f * x1 + g * x2 + h * x3 + g1 * u + k1 * nu,
                i * x0 + j * x1 + k * x2 + l * x3 + g2 * u + k2 * nu,
                m * x0 + n * x1 + o * x2 + p * x3 + g3 * u + k3 * nu)
    y = [sum(map(mul, row, x)) + gi * u for row, gi in zip(rows, gamma)]
    nu = z - y[0]
    return tuple(yi + ki * nu for yi, ki in zip(y, gain))


class Design:
    """One discretised model of a filter (a rope length of its grid): Phi,
    Gamma and Qd, Phi's rows and Gamma as floats (the estimate's tick), and
    the encoder's block maps per encoder variance and scale (made when first
    needed, :class:`Maps`)."""

    __slots__ = ("Phi", "PhiT", "Gamma", "Qd", "rows", "gamma", "_maps")

    def __init__(self, Phi, Gamma, Qd):
        self.Phi, self.PhiT, self.Gamma, self.Qd = Phi, Phi.T.copy(), Gamma, Qd
        self.rows, self.gamma = Phi.tolist(), Gamma.tolist()
        self._maps = {}

    def maps(self, r: float, scale) -> Maps:
        key = (r, scale.tobytes())
        if key not in self._maps:
            self._maps[key] = Maps(self.Phi, self.Qd, r, scale)
        return self._maps[key]


class Lane:
    """One run of the filter's recursion from a tick on: the estimate, or a
    branch with a sway sample on its way. ``x`` (floats) is known at
    ``tick``; ``blocks`` hold its covariances from that tick on."""

    __slots__ = ("tick", "x", "blocks")

    def __init__(self, tick: int, x, blocks: list):
        self.tick, self.x, self.blocks = tick, tuple(x), blocks

    def block_at(self, t: int) -> Block:
        """The block that holds tick ``t``'s prior and gain (t0 < t <= end),
        or the lane's first where ``t`` is its start."""
        for b in reversed(self.blocks):
            if b.t0 < t <= b.end or b.t0 == t == self.blocks[0].t0:
                return b
        raise AssertionError(f"no block of this lane holds tick {t}")  # pragma: no cover - a bookkeeping bug
