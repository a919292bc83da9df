"""State estimators for one axis, designed on the analytic linear model: what
the controllers act on when the crane is sensed as a real one is (encoders,
a slow and late sway sensor, the drive's own force) instead of read exactly.

- :class:`KalmanFilter`: a discrete Kalman filter on the per-axis model
  x' = A(l) x + B u + G w at the control tick, the rope length l scheduled
  from the hoist's encoder, a late sway sample fused at its own time and its
  correction carried forward through the inputs since (replayed on arrival,
  :meth:`~KalmanFilter.fuse_angle`, or, handed over when taken, stepped in a
  branch beside the estimate until it arrives, :meth:`~KalmanFilter.sample_angle`;
  the covariances a block of ticks at a time, :mod:`controllers.covariance`), lost
  samples skipped and samples far from the prediction gated out. Without a
  sway sensor it is the *sensorless* observer: the sway is observable from
  the cart's position alone through the coupling term m g / M of the cart's
  equation. Optionally a fifth state estimates a slowly drifting unknown
  force on the drive (friction, a matched disturbance).
- :class:`FilteredDifferentiator`: the naive baseline, raw samples held and
  differentiated through a first-order filter.

The steady-state covariance comes from scipy's discrete Riccati solver (as
the LQR's from its continuous one; python-control's ``dlqe`` is the
reference the tests compare with); the filter starts from it and then runs
the textbook predict / update recursion, which a multi-rate sensor with
dropouts, gating and a changing rope length needs. No MuJoCo here.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from .base import STATE_SIZE, check_positive
from .covariance import Block, Design, Lane, x_step

ANGLE = 2  # index of the sway angle in the state
#: How unsure of the sway a filter starts, rad: a crane may start swinging
#: by a few degrees (and a few deg/s).
INITIAL_SWAY_STD = math.radians(3.0)
#: Discretised designs by their model, noise and period: the matrix
#: exponentials and the block maps (3.7 ms a design) cost more than a tick
#: (runs of one crane share them). At most this many are kept (a design
#: with its maps holds 0.1-0.3 MB; a hoisting run of realistic.toml meets 140).
_DESIGNS: dict = {}
MAX_DESIGNS = 512
#: Sway samples gated out in a row before the filter doubts itself instead.
MAX_REJECTED = 3


def discretize(A, B, G, Qc, period: float):
    """Zero-order-hold Phi, Gamma and the process noise covariance Qd of
    x' = A x + B u + G w, E[w w'] = Qc delta(t), over ``period`` s
    (Van Loan's method: both from matrix exponentials)."""
    from scipy.linalg import expm

    A, B, G = (np.asarray(m, dtype=float) for m in (A, B, G))
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * period)
    Phi, Gamma = E[:n, :n], E[:n, n:]
    V = np.zeros((2 * n, 2 * n))
    V[:n, :n], V[:n, n:], V[n:, n:] = -A, G @ np.atleast_2d(Qc) @ G.T, A.T
    F = expm(V * period)
    Qd = F[n:, n:].T @ F[:n, n:]
    return Phi, Gamma, 0.5 * (Qd + Qd.T)


def steady_state_covariance(Phi, Qd, H, R) -> np.ndarray:
    """The a-priori error covariance P of the steady-state filter:
    P = Phi (P - P H' (H P H' + R)^-1 H P) Phi' + Qd (scipy's DARE solver)."""
    from scipy.linalg import solve_discrete_are

    H = np.atleast_2d(H)
    return solve_discrete_are(Phi.T, H.T, Qd, np.atleast_2d(R))


class KalmanFilter:
    """A discrete Kalman filter for one axis at the control tick.

    Parameters
    ----------
    model : callable ``model(rope_length) -> (A, B, E)``, the 4x4 and 4x1
        linear model for a rope length in m (state [position m, velocity
        m/s, angle rad, angular velocity rad/s], input the drive force N) and
        E (4x1) the input of a horizontal force on the payload, N (wind).
    period : the control tick, s.
    force_noise : N/sqrt(Hz), spectral density of the unknown force on the drive.
    payload_force_noise : N/sqrt(Hz), of an unknown horizontal force on the payload.
    position_variance : m^2, of the encoder (resolution^2 / 12 for a quantiser).
    angle_variance : rad^2, of a sway sample (None: no sway sensor, the
        sensorless observer).
    disturbance_drift : N/sqrt(s); if set, a fifth state estimates an unknown
        force on the drive that drifts as a random walk of this intensity.
    gate : a sway sample whose innovation exceeds ``gate`` standard
        deviations of its prediction is ignored, unless :data:`MAX_REJECTED`
        were in a row: then the filter forgets what it knew of the sway (adds
        the initial uncertainty) and takes the sample.
    history : ticks of history kept for late samples (the sensor's latency
        in ticks, at least).
    initial_sway_std : rad, how unsure the filter is of the sway at the start
        (it starts at zero): on top of the steady state's covariance, so that
        the first sway samples of a crane that starts swinging are not gated
        out as outliers (and the rate's, times the 10 m pendulum's 1 rad/s).

    Notes
    -----
    The recursion is the textbook one, computed in another order: the
    covariances of each lane (the estimate, and a branch per sway sample on
    its way) a block of ticks at once (:mod:`controllers.covariance`), the
    estimate a tick at a time in floats, a branch's estimate only when it is
    looked at (a sample is gated, or it arrives).
    """

    def __init__(self, model, period: float, *, force_noise: float, position_variance: float,
                 payload_force_noise: float = 0.0,
                 angle_variance: float | None = None, disturbance_drift: float | None = None, gate: float = 4.0,
                 history: int = 1, rope_length: float = 10.0, reschedule: float = 1e-2,
                 initial_sway_std: float = INITIAL_SWAY_STD):
        self.model, self.period = model, check_positive(period, "period")
        self.force_noise = check_positive(force_noise, "force_noise")
        self.payload_noise = check_positive(payload_force_noise, "payload_force_noise", allow_zero=True)
        self.r_pos = max(float(position_variance), 1e-12)  # an exact encoder still needs a finite gain
        self.r_ang = None if angle_variance is None else max(float(angle_variance), 1e-12)
        self.drift = disturbance_drift
        self.n = STATE_SIZE + (disturbance_drift is not None)
        self.gate2 = float(gate) ** 2
        self.size = max(int(history) + 2, 2)
        self.reschedule = reschedule
        self.initial_sway_std = check_positive(initial_sway_std, "initial_sway_std", allow_zero=True)
        self._cache = {}
        self._start = {}  # the steady state's covariance per design, where a filter starts
        self.scale = None  # each state's standard deviation in the steady state: the blocks' coordinates
        self._schedule(rope_length)
        self.reset()

    def _design(self, rope_length) -> Design:
        A, B, E = (np.asarray(m, float) for m in self.model(rope_length))
        B, E = B.reshape(-1), E.reshape(-1)
        n = self.n
        # Noise inputs: a force on the drive, a force on the payload, the drift of the estimated force.
        Aa, Ba, G = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((n, 3))
        Aa[:4, :4], Ba[:4, 0] = A, B
        G[:4, 0], G[:4, 1] = B, E
        Qc = np.diag([self.force_noise**2, self.payload_noise**2, 0.0])
        if n > STATE_SIZE:
            Aa[:4, 4] = B  # the estimated force adds to the drive's
            G[4, 2] = 1.0
            Qc[2, 2] = self.drift**2
        key = (Aa.tobytes(), Ba.tobytes(), G.tobytes(), Qc.tobytes(), self.period)
        if key not in _DESIGNS:
            if len(_DESIGNS) >= MAX_DESIGNS:
                _DESIGNS.clear()
            Phi, Gamma, Qd = discretize(Aa, Ba, G, Qc, self.period)
            _DESIGNS[key] = Design(Phi, Gamma[:, 0].copy(), Qd)
        return _DESIGNS[key]

    def _schedule(self, rope_length):
        # The starting rope length is designed for exactly; others on a
        # geometric grid of rope lengths (steps of ``reschedule``, 1 %: the
        # pendulum's frequency within 0.25 %), each computed once per process
        # (runs of the same crane share them): hoisting 10 m -> 5 m takes 70.
        if not self._cache:
            self.start_length = rope_length
        step = math.log1p(self.reschedule)
        key = "start" if rope_length == self.start_length else round(math.log(rope_length) / step)
        if key not in self._cache:
            if len(self._cache) > 4096:
                self._cache = {"start": self._cache["start"]}
            self._cache[key] = self._design(self.start_length if key == "start" else math.exp(key * step))
        self._use(self._cache[key])
        self.key = key
        self.design_length = rope_length

    def _use(self, design: Design):
        self.design = design
        self.Phi, self.PhiT, self.Gamma, self.Qd = design.Phi, design.PhiT, design.Gamma, design.Qd

    def steady_state(self) -> np.ndarray:
        """The a-priori covariance of the steady-state filter with every
        sensor sampled every tick (the filter's starting covariance)."""
        H = [[1.0] + [0.0] * (self.n - 1)]
        R = [[self.r_pos]]
        if self.r_ang is not None:
            H.append([0.0, 0.0, 1.0] + [0.0] * (self.n - 3))
            R = [[self.r_pos, 0.0], [0.0, self.r_ang]]
        return steady_state_covariance(self.Phi, self.Qd, np.array(H), np.array(R))

    def reset(self, position: float = 0.0) -> None:
        """Start at rest at the encoder's ``position`` m, the sway unknown
        and taken as zero: the steady state's prior covariance, updated with
        that first encoder sample (a sway sample comes with fuse_angle)."""
        x = np.zeros(self.n)
        x[0] = position
        if self.key not in self._start:  # a DARE per design, not per reset
            self._start[self.key] = self.steady_state()
        P = self._start[self.key].copy()
        if self.scale is None:
            d = np.sqrt(np.diag(P))
            self.scale = np.where(d > 0.0, d, 1.0)
        P[ANGLE, ANGLE] += self.initial_sway_std**2
        P[ANGLE + 1, ANGLE + 1] += self.initial_sway_std**2
        x, P = self._update(x, P, 0, position, self.r_pos)
        self.k = self._base = 0
        self._u, self._z = [0.0], [position]  # each tick's force and encoder sample, from tick _base on
        self._changes, self._keys = [0], [self.key]  # the ticks the design changed at, and to which
        self._lane = Lane(0, x.tolist(), [self._block(0, P, self.design)])  # the estimate
        self._branches, self._due = [], []  # a lane per sample on its way, and the tick each arrives at
        self._hist = [(self._lane.x, self._lane.blocks[0])] * self.size  # the estimate at past ticks
        self.rejected = self.accepted = self.reopened = self.streak = 0

    @property
    def state(self) -> np.ndarray:
        """The current estimate [position, velocity, angle, rate(, force)]."""
        return np.array(self._lane.x)

    @property
    def estimate(self) -> tuple:
        """:attr:`state` as a tuple of floats (m, m/s, rad, rad/s(, N))."""
        return self._lane.x

    def _block(self, t0: int, P, design: Design) -> Block:
        return Block(t0, P, design, design.maps(self.r_pos, self.scale), self.r_pos)

    def _design_at(self, t: int) -> Design:
        """The design of tick ``t``'s prediction (the latest for ticks to come)."""
        return self._cache[self._keys[bisect.bisect_right(self._changes, t) - 1]]

    def _extend(self, lane: Lane, upto: int) -> None:
        """Blocks for ``lane`` up to tick ``upto``, each on the design of its
        ticks (a new block where the rope's design changed)."""
        b = lane.blocks[-1]
        while b.end < upto:
            t0 = b.end
            b = self._block(t0, b.posterior(t0), self._design_at(t0 + 1))
            i = bisect.bisect_right(self._changes, t0 + 1)
            if i < len(self._changes):
                b.end = min(b.end, self._changes[i] - 1)
            lane.blocks.append(b)
        while len(lane.blocks) > 1 and lane.blocks[0].end < lane.tick:
            del lane.blocks[0]

    def _changed(self, k: int) -> None:
        """The design changed at tick ``k``: every lane's covariances from
        tick k on again, on the new design."""
        self._changes.append(k)
        self._keys.append(self.key)
        for lane in (self._lane, *self._branches):
            lane.blocks = [b for b in lane.blocks if b.t0 < k]
            lane.blocks[-1].end = k - 1
            self._extend(lane, k)

    def _advance(self, lane: Lane, t: int) -> None:
        """A branch's estimate carried to tick ``t`` through the inputs and
        encoder samples since its last."""
        self._extend(lane, t)
        x, a, base = lane.x, lane.tick, self._base
        for b in lane.blocks:
            rows, gamma, gains = b.design.rows, b.design.gamma, b.rows
            for s in range(max(a, b.t0) + 1, min(t, b.end) + 1):
                x = x_step(rows, gamma, gains[s - b.t0 - 1], x, self._u[s - base], self._z[s - base])
                a = s
        lane.x, lane.tick = x, t

    @staticmethod
    def _update(x, P, i, z, r):
        gain = P[:, i] / (P[i, i] + r)
        x = x + gain * (z - x[i])
        P = P - np.multiply.outer(gain, P[i])
        return x, 0.5 * (P + P.T)

    def step(self, u: float, position: float, rope_length: float | None = None) -> np.ndarray:
        """Advance one tick: predict with the force ``u`` N the drive applied
        over the last tick, then fuse the encoder's ``position`` m (in the
        estimate and in every branch of a sample on its way, see
        :meth:`sample_angle`; a branch whose sample arrives now becomes the
        estimate). Returns the new estimate (see :meth:`advance`)."""
        return np.array(self.advance(u, position, rope_length))

    def advance(self, u: float, position: float, rope_length: float | None = None) -> tuple:
        """:meth:`step`, the estimate returned as a tuple of floats
        [position m, velocity m/s, angle rad, rate rad/s(, force N)] (no numpy)."""
        k = self.k = self.k + 1
        if rope_length is not None and rope_length != self.design_length:
            key = self.key
            self._schedule(rope_length)
            if self.key != key:
                self._changed(k)
        self._u.append(u)
        self._z.append(position)
        due = self._due
        if due and due[0] <= self.k:  # a branch's sample arrives: the branch is the estimate
            arrived = sum(d <= k for d in due)
            lane = self._branches[arrived - 1]
            self._advance(lane, k)
            self._lane, self._branches, self._due = lane, self._branches[arrived:], due[arrived:]
            b = lane.block_at(k)
        else:
            lane = self._lane
            b = lane.blocks[-1]
            if k > b.end:
                self._extend(lane, k)
                b = lane.blocks[-1]
            d = b.design
            lane.x, lane.tick = x_step(d.rows, d.gamma, b.rows[k - b.t0 - 1], lane.x, u, position), k
        self._hist[k % self.size] = lane.x, b
        if k - self._base >= 4096:
            self._forget()
        return lane.x

    def _forget(self) -> None:
        """Drop the inputs no lane and no late sample can need any more."""
        keep = min([self.k - self.size, *(lane.tick for lane in self._branches)])
        if keep > self._base:
            del self._u[:keep - self._base], self._z[:keep - self._base]
            self._base = keep
            i = bisect.bisect_right(self._changes, keep) - 1
            del self._changes[:i], self._keys[:i]

    def _gated(self, x, P, angle):
        """``P`` to fuse the sway sample ``angle`` rad with (the sway's
        uncertainty reopened after :data:`MAX_REJECTED` gated out in a row),
        or None for a sample gated out now; the counters told."""
        innovation = angle - x[ANGLE]
        if innovation * innovation > self.gate2 * (P[ANGLE, ANGLE] + self.r_ang):
            self.rejected += 1
            self.streak += 1
            if self.streak <= MAX_REJECTED:
                return None
            # So many in a row: the estimate is wrong, not the sensor (a gated-in
            # outlier, a push the model lacks). Forget the sway, take the sample.
            P = P.copy()
            P[ANGLE, ANGLE] += self.initial_sway_std**2
            P[ANGLE + 1, ANGLE + 1] += self.initial_sway_std**2
            self.reopened += 1
        self.streak = 0
        self.accepted += 1
        return P

    def _fused(self, x, P, angle: float, t: int) -> Lane | None:
        """A lane from tick ``t`` with the sway sample ``angle`` fused into
        the estimate ``x`` (floats) and covariance ``P`` of that tick, or
        None where the gate keeps it out."""
        P = self._gated(x, P, angle)
        if P is None:
            return None
        x, P = self._update(np.array(x), P, ANGLE, angle, self.r_ang)
        lane = Lane(t, x.tolist(), [self._block(t, P, self._design_at(t + 1))])
        i = bisect.bisect_right(self._changes, t + 1)
        if i < len(self._changes):  # (a sample fused in the past: its ticks' designs since)
            lane.blocks[0].end = min(lane.blocks[0].end, self._changes[i] - 1)
        return lane

    def sample_angle(self, angle: float, delay: int) -> bool:
        """Hand over a sway sample when it is taken, to be fused as on its arrival.

        A simulator knows a late sample at once: this is what
        :meth:`fuse_angle` would make of it ``delay`` ticks later, computed
        ahead. The sample is gated and fused now in a branch of the estimate
        (on top of every sample taken before it); :meth:`step` carries the
        branch's covariance forward with the estimate's in blocks of ticks,
        and the branch's estimate through the same forces and encoder
        samples when it is next looked at (the replay's arithmetic, without
        replaying); at the step ``delay`` ticks on the branch becomes the
        estimate. Until then :attr:`state` is the estimate without it. Not
        to be mixed with :meth:`fuse_angle` while a branch is on its way.

        Parameters
        ----------
        angle : float
            The sway sample, rad.
        delay : int
            Control ticks until it arrives (0: now); samples arrive in the
            order they were taken.

        Returns
        -------
        bool
            False for a sample gated out.
        """
        if self.r_ang is None:
            raise ValueError("this filter has no sway sensor")
        if self._due and self.k + max(int(delay), 0) < self._due[-1]:
            raise ValueError(f"a sway sample {delay} ticks late would arrive before one taken earlier "
                             f"(at tick {self._due[-1]}); samples arrive in the order they were taken")
        k = self.k
        last = self._branches[-1] if self._branches else self._lane  # every sample taken before this one fused
        self._advance(last, k)
        lane = self._fused(last.x, last.block_at(k).posterior(k), angle, k)
        if lane is None:
            return False
        if delay <= 0:  # arrives now: the estimate (every earlier sample has arrived)
            self._lane, self._branches, self._due = lane, [], []
            self._hist[k % self.size] = lane.x, lane.blocks[0]
        else:
            self._branches.append(lane)
            self._due.append(k + int(delay))
        return True

    def fuse_angle(self, angle: float, ticks_ago: int) -> bool:
        """Fuse a sway sample ``angle`` rad taken ``ticks_ago`` ticks before
        now at that time, and carry the correction forward through the
        inputs and encoder samples since (replayed). Returns False for a
        sample gated out (or too old for the history)."""
        if self.r_ang is None:
            raise ValueError("this filter has no sway sensor")
        if self._due:
            raise ValueError("fuse_angle cannot follow sample_angle while a sample is on its way")
        if ticks_ago >= self.size - 1 or ticks_ago > self.k:
            self.rejected += 1
            return False
        s = self.k - ticks_ago
        x, b = self._hist[s % self.size]
        lane = self._fused(x, b.posterior(s), angle, s)
        if lane is None:
            return False
        self._hist[s % self.size] = lane.x, lane.blocks[0]
        self._extend(lane, self.k)
        x, base = lane.x, self._base
        for t in range(s + 1, self.k + 1):  # the replay, each tick kept for a sample later still
            b = lane.block_at(t)
            x = x_step(b.design.rows, b.design.gamma, b.rows[t - b.t0 - 1], x, self._u[t - base], self._z[t - base])
            self._hist[t % self.size] = x, b
        lane.x, lane.tick = x, self.k
        self._lane = lane
        return True


class FilteredDifferentiator:
    """y = s / (tau s + 1) of a sampled signal, backward Euler at ``period``."""

    def __init__(self, tau: float, period: float):
        self.a = tau / (tau + period)
        self.b = 1.0 / (tau + period)
        self.reset(0.0)

    def reset(self, value: float) -> None:
        self.last, self.rate = value, 0.0

    def __call__(self, value: float) -> float:
        self.rate = self.a * self.rate + self.b * (value - self.last)
        self.last = value
        return self.rate


def angle_from_offset(dx: float, dy: float, dz: float) -> tuple[float, float]:
    """The sway angles (theta_x, theta_y) rad of a payload at (dx, dy, dz) m
    from the pivot (dz < 0 below it): the inverse of thesis eq. 3.1,
    dx = l sin theta_x, dy = l cos theta_x sin theta_y, dz = -l cos theta_x cos theta_y."""
    return math.atan2(dx, math.hypot(dy, dz)), math.atan2(dy, -dz)
