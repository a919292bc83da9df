"""The Kalman filter computed in blocks (controllers/covariance.py, the lanes
of controllers/estimators.py) against the same filter written out plainly
here: a predict and update of x and P every tick, each late sway sample
fused at the tick it was taken on its arrival and every tick since re-run
(the replay), the design of each tick from its rope length. On runs where
everything the fast path must follow happens at once (a camera 60 ticks
late every 40 ticks, lost samples, outliers gated out and a reopening, the
hoist rescheduling the design every few ticks, with and without the
disturbance state) the estimates agree at every tick to rounding; a replay
a tick short, a gain of the wrong tick or of the wrong design errs by 1e-4
of the range or more."""

from __future__ import annotations

import math

import numpy as np
import pytest

import crane_mj.scenario as scn
import crane_mj.sim.sensing as sensing
from crane_mj.analysis.simulate import simulate
from crane_mj.controllers.covariance import BLOCK_TICKS, Maps, spd_solve
from crane_mj.controllers.estimators import ANGLE, MAX_REJECTED, KalmanFilter
from crane_mj.plant.analytic import axis_matrices

DT = 1e-3
PARAMS = scn.CraneParams()
R_POS, R_ANG = 1e-6 / 12, math.radians(0.1) ** 2
LATENCY, EVERY = 60, 40


def _model(l, axis="x"):
    A, B = axis_matrices(PARAMS.replace(rope_length=l), axis)
    return A, B, np.array([0.0, 0.0, 0.0, 1.0 / (PARAMS.payload_mass * l)])


class Replay:
    """The filter of ``f`` stepped plainly, every late sample fused on
    arrival by re-running the ticks since. Its designs and its starting
    covariance are the filter's own (tests/test_pins_kalman.py holds those
    to python-control and quadrature): what is checked is the recursion."""

    def __init__(self, f: KalmanFilter, z0: float, l0: float):
        self.f, self.l0 = f, l0
        self.step_log = math.log1p(f.reschedule)
        P = f._start["start"].copy()
        P[ANGLE, ANGLE] += f.initial_sway_std**2
        P[ANGLE + 1, ANGLE + 1] += f.initial_sway_std**2
        x = np.zeros(f.n)
        x[0] = z0
        x, P = self.update(x, P, 0, z0, f.r_pos)
        self.x, self.P, self.u, self.z, self.l = [x], [P], [0.0], [z0], [l0]
        self.streak = self.rejected = self.accepted = self.reopened = 0

    def design(self, l):
        if l == self.l0:
            return self.f._design(self.l0)
        return self.f._design(math.exp(round(math.log(l) / self.step_log) * self.step_log))

    @staticmethod
    def update(x, P, i, z, r):
        K = P[:, i] / (P[i, i] + r)
        P = P - np.outer(K, P[i])
        return x + K * (z - x[i]), 0.5 * (P + P.T)

    def tick(self, j):
        d = self.design(self.l[j])
        x = d.Phi @ self.x[j - 1] + d.Gamma * self.u[j]
        P = d.Phi @ self.P[j - 1] @ d.Phi.T + d.Qd
        self.x[j], self.P[j] = self.update(x, P, 0, self.z[j], self.f.r_pos)

    def step(self, u, z, l):
        self.u.append(u), self.z.append(z), self.l.append(l), self.x.append(None), self.P.append(None)
        self.tick(len(self.u) - 1)

    def fuse(self, angle, taken):
        """The sample taken at tick ``taken`` arrives now: gated, fused there, the ticks since re-run."""
        x, P = self.x[taken], self.P[taken]
        innovation = angle - x[ANGLE]
        if innovation**2 > self.f.gate2 * (P[ANGLE, ANGLE] + self.f.r_ang):
            self.rejected += 1
            self.streak += 1
            if self.streak <= MAX_REJECTED:
                return
            P = P.copy()
            P[ANGLE, ANGLE] += self.f.initial_sway_std**2
            P[ANGLE + 1, ANGLE + 1] += self.f.initial_sway_std**2
            self.reopened += 1
        self.streak, self.accepted = 0, self.accepted + 1
        self.x[taken], self.P[taken] = self.update(x, P, ANGLE, angle, self.f.r_ang)
        for j in range(taken + 1, len(self.u)):
            self.tick(j)


def _inputs(ticks, seed):
    """A force, encoder samples of a swinging cart, sway samples with 10 %
    lost and outliers (one run of MAX_REJECTED + 1 in a row: the reopening),
    and a rope hoisted 10 m -> 6 m through a 1 mm encoder from tick 300."""
    rng = np.random.default_rng(seed)
    t = np.arange(ticks) * DT
    u = 3e3 * np.sin(0.7 * t) + 500.0 * rng.standard_normal(ticks)
    z = np.round((0.5 * t**2 + 0.01 * np.sin(2.0 * t)) / 1e-3) * 1e-3
    angle = 0.03 * np.sin(1.0 * t + 0.3) + math.sqrt(R_ANG) * rng.standard_normal(ticks)
    lost = rng.random(ticks) < 0.1
    wrong = np.zeros(ticks)
    wrong[[200 + EVERY * i for i in range(MAX_REJECTED + 1)]] = 0.2
    wrong[rng.random(ticks) < 0.03] = -0.1
    rope = np.round((10.0 - 4.0 * np.clip((np.arange(ticks) - 300) / 600, 0.0, 1.0)) / 1e-3) * 1e-3
    return u, z, angle + wrong, lost, rope


@pytest.mark.parametrize("drift", [None, 50.0], ids=["4 states", "disturbance state"])
@pytest.mark.parametrize("ahead", [True, False], ids=["sample_angle", "fuse_angle"])
def test_the_block_filter_is_the_plain_one_with_its_replays(drift, ahead):
    ticks = 1400
    u, z, angle, lost, rope = _inputs(ticks, seed=7)
    f = KalmanFilter(_model, DT, force_noise=2e4, payload_force_noise=2e3, position_variance=R_POS,
                     angle_variance=R_ANG, disturbance_drift=drift, gate=3.0, history=LATENCY + 1)
    f.reset(z[0])
    ref = Replay(f, z[0], 10.0)
    est, plain = [f.state], [ref.x[0]]
    for n in range(ticks):
        if n:
            f.step(u[n], z[n], rope[n])
            ref.step(u[n], z[n], rope[n])
        if ahead and n % EVERY == 0 and not lost[n] and n + LATENCY < ticks:  # (arrives within the run)
            f.sample_angle(angle[n], LATENCY)
        k = n - LATENCY
        if k >= 0 and k % EVERY == 0 and not lost[k]:
            ref.fuse(angle[k], k)
            if not ahead:
                f.fuse_angle(angle[k], LATENCY)
        if n:
            est.append(f.state)
            plain.append(ref.x[n])
    est, plain = np.array(est), np.array(plain)
    scale = np.abs(plain).max(axis=0)
    # Achieved 2e-14 (the blocks' gains agree with the plain recursion to 3e-14);
    # a replay a tick short or a gain from the wrong block errs by 1e-4 or more.
    assert np.abs((est - plain) / scale).max() < 1e-11
    assert (f.rejected, f.accepted, f.reopened) == (ref.rejected, ref.accepted, ref.reopened)
    assert f.reopened >= 1 and f.rejected > MAX_REJECTED and f.accepted > 20
    assert len(f._changes) > 40  # the design changed under every lane, many times


def test_a_second_sample_of_one_tick_is_fused_on_top_of_the_first():
    """fuse_angle for a tick now and, from a second sensor, for the same
    tick 20 ticks later (while hoisting): the second lands on the estimate
    with the first fused, as in the plain filter's replay."""
    ticks = 400
    u, z, _, _, rope = _inputs(ticks, seed=3)
    angle = 0.03 * np.sin(np.arange(ticks) * DT + 0.3)  # no outliers: both samples are taken
    f = KalmanFilter(_model, DT, force_noise=2e4, position_variance=R_POS, angle_variance=R_ANG, history=LATENCY + 1)
    f.reset(z[0])
    ref = Replay(f, z[0], 10.0)
    worst, scale = 0.0, 1.0 + np.zeros(4)
    scale[2:] = 0.03
    for n in range(1, ticks):
        f.step(u[n], z[n], rope[n] - 1e-3 * n)
        ref.step(u[n], z[n], rope[n] - 1e-3 * n)
        for taken, delta in ((n, 0.001), (n - 20, -0.001)):
            if taken > 0 and taken % 50 == 0:
                assert f.fuse_angle(angle[taken] + delta, n - taken)
                ref.fuse(angle[taken] + delta, taken)
        worst = max(worst, np.abs((f.state - ref.x[n]) / scale).max())
    assert worst < 1e-11  # achieved ~1e-14; the second fused on the estimate without the first errs by 0.25


def test_a_block_gives_the_gains_of_the_recursion_in_80_bits():
    """A block's gains and posterior covariances against the tick-by-tick
    recursion in numpy's long double (19 digits), over a whole block, for
    the four-state filter and the five-state one (a force's 1e6 N^2 beside
    the encoder's 1e-8 m^2: what the blocks' scaling is for)."""
    if np.finfo(np.longdouble).eps > 1e-18:
        pytest.skip("this platform's long double is a double")
    for drift in (None, 50.0):
        f = KalmanFilter(_model, DT, force_noise=2e4, payload_force_noise=2e3, position_variance=R_POS,
                         angle_variance=R_ANG, disturbance_drift=drift)
        lane = f._lane
        P0 = lane.blocks[0].P0.copy()
        P0[ANGLE, ANGLE] += 1e-4  # as after a reopening
        b = f._block(0, P0, f.design)
        ld = np.longdouble
        Phi, Q, P, r = f.Phi.astype(ld), f.Qd.astype(ld), P0.astype(ld), ld(f.r_pos)
        gains, post = [], []
        for _ in range(BLOCK_TICKS):
            P = Phi @ P @ Phi.T + Q
            K = P[:, 0] / (P[0, 0] + r)
            P = P - np.outer(K, P[0])
            gains.append(K)
            post.append(P)
        gains = np.array(gains, dtype=float)
        assert np.abs((b.gains - gains) / np.abs(gains).max(axis=0)).max() < 1e-12  # achieved 3e-14
        for i in (1, 40, BLOCK_TICKS - 1):
            exact = np.array(post[i], dtype=float)
            assert np.abs(b.posterior(i + 1) - exact).max() < 1e-10 * np.abs(exact).max()  # achieved 2e-12


def test_the_stacked_solve_is_numpys():
    rng = np.random.default_rng(0)
    for n in (4, 5):
        M = rng.standard_normal((50, n, n))
        S = M @ M.transpose(0, 2, 1) + 0.1 * np.eye(n)
        b = rng.standard_normal((50, n))
        upper = np.triu_indices(n)
        packed = S[:, upper[0], upper[1]].T
        np.testing.assert_allclose(spd_solve(packed, b.T).T, np.linalg.solve(S, b[:, :, None])[:, :, 0],
                                   rtol=1e-10, atol=1e-12)


def test_maps_are_the_one_tick_recursion_applied_i_times():
    """T_i of a design maps a covariance to the prior i ticks on: its first
    and its 100th against the recursion applied once and 100 times."""
    f = KalmanFilter(_model, DT, force_noise=2e4, position_variance=R_POS)
    m = Maps(f.Phi, f.Qd, f.r_pos, f.scale)
    P0 = f._lane.blocks[0].P0
    P = P0
    for i in range(100):
        P = f.Phi @ P @ f.Phi.T + f.Qd
        prior = P
        K = P[:, 0] / (P[0, 0] + f.r_pos)
        P = P - np.outer(K, P[0])
        if i in (0, 99):
            Ps = P0 / m.dd
            got = (m.A[i] @ Ps @ np.linalg.inv(np.eye(4) + m.G[i] @ Ps) @ m.AT[i] + m.Q[i]) * m.dd
            np.testing.assert_allclose(got, prior, rtol=1e-9, atol=1e-12 * np.abs(prior).max())


class _Recorded(KalmanFilter):
    """The observer's filter, its calls and estimates kept (for a replay by the plain filter)."""

    def reset(self, position=0.0):
        super().reset(position)
        self.calls = [("reset", position)]
        self.seen = [self.state]

    def advance(self, u, position, rope_length=None):
        x = super().advance(u, position, rope_length)
        self.calls.append(("step", u, position, rope_length))
        self.seen.append(self.state)
        return x

    def sample_angle(self, angle, delay):
        taken = super().sample_angle(angle, delay)
        self.calls.append(("sample", angle, delay))
        return taken


def test_in_the_loop_the_observer_sees_the_plain_filter(monkeypatch):
    """An LQR run on the Kalman estimate while hoisting, the camera 60 ms
    late with 10 % lost samples and 5 % outliers: each axis's estimate at
    every tick is the plain filter's fed the same forces, encoder samples,
    rope lengths and sway samples."""
    made = []

    def record(*args, **kwargs):
        made.append(_Recorded(*args, **kwargs))
        return made[-1]
    monkeypatch.setattr(sensing, "KalmanFilter", record)
    sc = scn.resolve(({"sensing": {"estimator": "kalman", "dropout": 0.1, "outlier": 0.05},
                       "hoist": {"target_length": 7.0, "start": 0.0, "speed_limit": 0.5, "accel_limit": 0.5},
                       "reference": {"x": 2.0, "y": 1.0}, "sim": {"duration": 3.0}}, "t"))
    simulate(sc)
    assert len(made) == 2
    for f in made:
        ref, due, est = None, {}, []
        for call in f.calls:
            if call[0] == "reset":
                ref = Replay(f, call[1], f.start_length)
                n = 0
            elif call[0] == "step":
                n += 1
                ref.step(*call[1:])
                for taken, angle in due.pop(n, []):
                    ref.fuse(angle, taken)
            else:
                due.setdefault(n + call[2], []).append((n, call[1]))
            if call[0] != "sample":
                est.append(ref.x[n])
        seen, est = np.array(f.seen), np.array(est)
        scale = np.abs(est).max(axis=0)
        assert np.abs((seen - est) / scale).max() < 1e-11  # achieved ~1e-14
        assert f.accepted > 50 and f.rejected > 0 and len(f._changes) > 5
