"""Pins on the Kalman filter and the observer (controllers/estimators.py,
crane_mj/sim/sensing.py) against an independent textbook filter written
here: its process noise from numerical quadrature of the continuous model
(not Van Loan's exponentials), its steady state from python-control's
``dlqe``, its late samples fused at the tick they were taken by re-running
the plain recursion from there. Any correct implementation of the filter
(however it batches the replay) gives the same estimates to rounding.

Each test fails for a deliberate change the older tests let through
(scripts/mutants.py lists them): the process noise halved, no initial sway
uncertainty, the outlier gate without the sensor's variance, a sample fused
a tick early, the disturbance state at half gain."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm

import crane_mj.scenario as scn
from crane_mj.analysis.simulate import simulate
from crane_mj.controllers.estimators import KalmanFilter
from crane_mj.plant.analytic import axis_matrices

DT = 1e-3
PARAMS = scn.CraneParams()
FORCE_NOISE, PAYLOAD_NOISE = 2.0e4, 2.0e3  # N/sqrt(Hz)
R_POS, R_ANG = 1e-6 / 12, math.radians(0.1) ** 2


def _model(l, axis="x"):
    A, B = axis_matrices(PARAMS.replace(rope_length=l), axis)
    return A, B, np.array([0.0, 0.0, 0.0, 1.0 / (PARAMS.payload_mass * l)])


class Reference:
    """The textbook discrete Kalman filter of one axis, written independently."""

    def __init__(self, axis="x", *, r_ang=None, sway_std=0.0):
        import control

        A, B, E = _model(10.0, axis)
        B = B.reshape(-1)
        d = control.c2d(control.ss(A, B.reshape(-1, 1), np.eye(4), 0), DT, method="zoh")
        self.Phi, self.Gamma = np.asarray(d.A), np.asarray(d.B)[:, 0]
        G = np.column_stack([B, E])
        W = G @ np.diag([FORCE_NOISE**2, PAYLOAD_NOISE**2]) @ G.T
        # Qd = int_0^T e^{A s} G Qc G' e^{A' s} ds by adaptive quadrature.
        self.Qd, _ = quad_vec(lambda s: expm(A * s) @ W @ expm(A * s).T, 0.0, DT, epsabs=0.0, epsrel=1e-12)
        H = np.array([[1.0, 0, 0, 0]] + ([[0, 0, 1.0, 0]] if r_ang is not None else []))
        R = np.diag([R_POS] + ([r_ang] if r_ang is not None else []))
        _, self.P_steady, _ = control.dlqe(self.Phi, np.eye(4), H, self.Qd, R)
        self.r_ang, self.sway_std = r_ang, sway_std

    @staticmethod
    def update(x, P, i, z, r):
        S = P[i, i] + r
        K = P[:, i] / S
        return x + K * (z - x[i]), P - np.outer(K, P[i])

    def start(self, z0):
        P = np.array(self.P_steady, dtype=float)
        P[2, 2] += self.sway_std**2
        P[3, 3] += self.sway_std**2
        return self.update(np.array([z0, 0.0, 0.0, 0.0]), P, 0, z0, R_POS)

    def tick(self, x, P, u, z):
        x, P = self.Phi @ x + self.Gamma * u, self.Phi @ P @ self.Phi.T + self.Qd
        return self.update(x, P, 0, z, R_POS)


def _plant_run(ticks, seed, x0=(0.0, 0.0, 0.02, 0.0)):
    """The linear plant driven by a known force and an unknown noisy one: (u, positions, states)."""
    ref = Reference()
    rng = np.random.default_rng(seed)
    x = np.array(x0, dtype=float)
    u = 2e3 * np.sin(np.arange(ticks) * DT * 0.7)
    noise = rng.multivariate_normal(np.zeros(4), ref.Qd, size=ticks)
    states, z = [x.copy()], [x[0]]
    for k in range(1, ticks):
        x = ref.Phi @ x + ref.Gamma * u[k] + noise[k]
        states.append(x.copy())
        z.append(x[0] + math.sqrt(R_POS) * rng.standard_normal())
    return u, np.array(z), np.array(states)


def test_the_steady_state_is_dlqe_with_the_specified_process_noise():
    """The filter's starting covariance is python-control's dlqe on a process
    noise computed here from the force-noise densities (not the filter's own)."""
    for r_ang in (None, R_ANG):
        ref = Reference(r_ang=r_ang)
        f = KalmanFilter(_model, DT, force_noise=FORCE_NOISE, payload_force_noise=PAYLOAD_NOISE,
                         position_variance=R_POS, angle_variance=r_ang)
        # Both solve the same DARE; scipy's solver and dlqe agree to 1e-6 on this badly
        # scaled problem (1e-8 m^2 beside 1e-6 rad^2); half the noise moves P by tens of %.
        np.testing.assert_allclose(f.steady_state(), ref.P_steady, rtol=1e-6, atol=1e-18)


def test_estimates_on_the_encoder_equal_the_textbook_filter():
    """The sensorless observer on a noisy plant, from a sway it does not know
    of: tick by tick the estimate is the textbook filter's, with the
    process noise, the initial sway uncertainty and the encoder update it
    documents."""
    std = math.radians(2.0)
    ref = Reference(sway_std=std)
    f = KalmanFilter(_model, DT, force_noise=FORCE_NOISE, payload_force_noise=PAYLOAD_NOISE, position_variance=R_POS,
                     initial_sway_std=std)
    u, z, states = _plant_run(3000, seed=1)
    f.reset(z[0])
    x, P = ref.start(z[0])
    err = [np.abs(f.state - x)]
    for k in range(1, len(z)):
        f.step(u[k], z[k])
        x, P = ref.tick(x, P, u[k], z[k])
        err.append(np.abs(f.state - x))
    scale = np.abs(states).max(axis=0)
    # Round-off only (achieved ~1e-9 of each state's range); the covariance the
    # filter starts from differs from dlqe's by 1e-6 (see above), which its gain
    # forgets within a few hundred ticks.
    assert (np.array(err) / scale).max() < 1e-4


@pytest.mark.parametrize("ahead", [False, True], ids=["fused on arrival", "handed over when taken"])
def test_late_sway_samples_give_the_textbook_estimate_at_every_tick(ahead):
    """A camera 60 ticks late, every 40th tick, 10 % of samples lost: at
    every tick the estimate equals the textbook filter that fused every
    sample arrived so far at the tick it was taken (and re-ran from there),
    whether the filter replays on arrival (fuse_angle) or is handed the
    sample when taken and fuses it on its way (sample_angle, the observer's)."""
    latency, every = 60, 40
    ref = Reference(r_ang=R_ANG, sway_std=math.radians(3.0))
    f = KalmanFilter(_model, DT, force_noise=FORCE_NOISE, payload_force_noise=PAYLOAD_NOISE, position_variance=R_POS,
                     angle_variance=R_ANG, history=latency + 1, gate=1e9, initial_sway_std=math.radians(3.0))
    ticks = 1500
    u, z, states = _plant_run(ticks, seed=2)
    rng = np.random.default_rng(3)
    angle = states[:, 2] + math.sqrt(R_ANG) * rng.standard_normal(ticks)
    lost = rng.random(ticks) < 0.1
    xs, Ps = [None] * ticks, [None] * ticks
    xs[0], Ps[0] = ref.start(z[0])
    f.reset(z[0])
    worst = 0.0
    for n in range(ticks):
        if n:
            f.step(u[n], z[n])
            xs[n], Ps[n] = ref.tick(xs[n - 1], Ps[n - 1], u[n], z[n])
        if ahead and n % every == 0 and not lost[n]:
            assert f.sample_angle(angle[n], latency)
        k = n - latency
        if k >= 0 and k % every == 0 and not lost[k]:
            if not ahead:
                assert f.fuse_angle(angle[k], n - k)
            xs[k], Ps[k] = ref.update(xs[k], Ps[k], 2, angle[k], R_ANG)
            for j in range(k + 1, n + 1):
                xs[j], Ps[j] = ref.tick(xs[j - 1], Ps[j - 1], u[j], z[j])
        worst = max(worst, np.abs((f.state - xs[n]) / np.abs(states).max(axis=0)).max())
    assert worst < 1e-4  # achieved ~1e-9: rounding; a sample fused one tick off errs by 1e-3


def test_the_gate_measures_the_innovation_against_prediction_and_sensor():
    """A sway sample is gated out beyond ``gate`` standard deviations of its
    innovation, whose variance is the prediction's plus the sensor's: with a
    noisy sensor (1 deg) beside a confident prediction, a sample 3.8 sigma
    off is taken and one 4.2 sigma off is not."""
    r_ang = math.radians(1.0) ** 2
    ref = Reference(r_ang=r_ang)
    u, z, states = _plant_run(400, seed=4)
    x, P = ref.start(z[0])
    for k in range(1, 400):
        x, P = ref.tick(x, P, u[k], z[k])
    sigma = math.sqrt(P[2, 2] + r_ang)
    assert P[2, 2] < 0.2 * r_ang  # the sensor's variance dominates the innovation's
    for c, taken in ((3.8, True), (-3.8, True), (4.2, False), (-4.2, False)):
        f = KalmanFilter(_model, DT, force_noise=FORCE_NOISE, payload_force_noise=PAYLOAD_NOISE,
                         position_variance=R_POS, angle_variance=r_ang, gate=4.0, initial_sway_std=0.0)
        f.reset(z[0])
        for k in range(1, 400):
            f.step(u[k], z[k])
        assert f.fuse_angle(x[2] + c * sigma, 0) is taken, c


def test_an_unknown_constant_drive_force_is_estimated_as_that_force():
    """With the disturbance state, a force on the drive the filter is not
    told of (friction, a push) is estimated as its value in N, and the
    velocity estimate does not carry its bias."""
    ref = Reference()
    d = 3.0e3
    f = KalmanFilter(_model, DT, force_noise=5e3, position_variance=R_POS, disturbance_drift=2e3)
    x = np.zeros(4)
    f.reset(0.0)
    ticks = 40_000
    for k in range(1, ticks):
        u = 1e4 * math.sin(0.5 * k * DT)
        x = ref.Phi @ x + ref.Gamma * (u + d)
        f.step(u, x[0])
    # 40 s after the push: within 2 % (the random walk it allows for, 2 kN/sqrt(s), is
    # slow beside the encoder's information; half the coupling reads twice the force).
    assert f.state[4] == pytest.approx(d, rel=0.02)
    assert abs(f.state[1] - x[1]) < 1e-3  # m/s


def test_a_disturbance_state_in_the_loop_takes_out_the_friction_bias():
    """sensing.disturbance_state in a run: the sensorless observer of an LQR
    step under an unknown 20 kN Coulomb friction. Without the fifth state
    the filter explains the friction's drag as sway; with it the velocity
    estimate loses most of its bias and the sway estimate much of its error."""
    bias, sway = {}, {}
    for on in (False, True):
        sc = scn.resolve(({"sensing": {"estimator": "sensorless", "disturbance_state": on},
                           "friction": {"coulomb_x": 2e4}, "reference": {"x": 2.0}, "sim": {"duration": 12.0}}, "t"))
        tr = simulate(sc).trajectory
        late = tr.t > 4.0
        bias[on] = abs(np.mean((tr["est_x_dot"] - tr["x_dot"])[late]))
        sway[on] = np.sqrt(np.mean((tr["est_theta_x"] - tr["theta_x"])[late] ** 2))
    # Achieved: bias 0.34 against 1.30 mm/s (0.26x), sway RMS 1.2 against 2.2 deg (0.56x).
    assert bias[True] < 0.4 * bias[False], bias
    assert sway[True] < 0.75 * sway[False], sway


# ---- the observer in the loop: the first sample, its latency ----------------------------

@pytest.mark.parametrize("latency", [0.06, 0.0596, 0.0604])
def test_the_first_sway_sample_arrives_exactly_its_latency_late_and_is_taken(latency):
    """A crane that starts swinging by 8 deg, seen by a noise-free camera
    60 ms late with encoders too coarse to see the sway: the estimate stays
    at zero for 60 ticks and then holds the true sway (the filter's initial
    sway uncertainty lets the first sample in). A latency between ticks is
    rounded to the nearest tick (Scenario.warnings says so)."""
    tr = simulate(scn.resolve(({"controller": {"name": "none"}, "initial": {"sway_x_deg": 8.0},
                                "sensing": {"estimator": "kalman", "sway_noise_deg": 0.0, "dropout": 0.0,
                                            "encoder_resolution": 0.5, "sway_latency": latency},
                                "sim": {"duration": 0.3}}, "t"))).trajectory
    est, true = np.degrees(tr["est_theta_x"]), np.degrees(tr["theta_x"])
    moved = np.nonzero(est != 0.0)[0]
    assert moved[0] == 60  # 60 ticks of 1 ms: not a tick earlier, not later
    assert abs(est[60] - true[60]) < 0.5  # the sample of tick 0 carried forward by the model


def test_a_sample_fused_on_its_way_is_the_replay_on_arrival():
    """sample_angle (the sample handed over when taken, fused in a branch
    stepped with the estimate) against fuse_angle (replayed on arrival) on
    one input sequence where everything the branches must follow happens:
    the rope length rescheduled every few ticks (the hoist), outliers gated
    out and, after MAX_REJECTED in a row, the sway reopened, a lost sample,
    two samples on their way at once (every 40 ticks, 60 late). At every
    tick the two estimates agree to rounding, and so do the gate's counts
    as each sample arrives."""
    from crane_mj.controllers.estimators import MAX_REJECTED

    latency, every, ticks = 60, 40, 1200
    make = lambda: KalmanFilter(_model, DT, force_noise=FORCE_NOISE, payload_force_noise=PAYLOAD_NOISE,  # noqa: E731
                                position_variance=R_POS, angle_variance=R_ANG, history=latency + 1, gate=3.0,
                                disturbance_drift=50.0)
    replay, ahead = make(), make()
    u, z, states = _plant_run(ticks, seed=5)
    rng = np.random.default_rng(6)
    angle = states[:, 2] + math.sqrt(R_ANG) * rng.standard_normal(ticks)
    wrong = set(range(200, 200 + every * (MAX_REJECTED + 2), every)) | {600}  # a run of outliers: the reopening
    rope = 10.0 - 4.0 * np.clip((np.arange(ticks) - 300) / 600, 0.0, 1.0)  # hoisted 10 m -> 6 m
    replay.reset(z[0])
    ahead.reset(z[0])
    worst, scale, counts = 0.0, np.abs(states).max(axis=0), {}
    for n in range(ticks):
        if n:
            replay.step(u[n], z[n], rope[n])
            ahead.step(u[n], z[n], rope[n])
        taken = n % every == 0 and n != 440  # one sample lost
        a = angle[n] + (0.2 if n in wrong else 0.0)
        if taken:
            ahead.sample_angle(a, latency)
            counts[n] = ahead.rejected, ahead.accepted, ahead.reopened
        k = n - latency
        if k >= 0 and k % every == 0 and k != 440:
            replay.fuse_angle(angle[k] + (0.2 if k in wrong else 0.0), n - k)
            # The gate's counts on arrival are those the sample made when taken.
            assert (replay.rejected, replay.accepted, replay.reopened) == counts[k], k
        worst = max(worst, np.abs((ahead.state[:4] - replay.state[:4]) / scale).max())
    assert worst < 1e-10, worst  # achieved ~1e-16; a branch a tick late or gated on the wrong one errs by 1e-3
    assert replay.reopened >= 1 and replay.rejected > MAX_REJECTED  # the gate and the reopening were exercised


def test_fuse_angle_refuses_while_a_sample_is_on_its_way():
    f = KalmanFilter(_model, DT, force_noise=FORCE_NOISE, position_variance=R_POS, angle_variance=R_ANG, history=10)
    f.reset(0.0)
    assert f.sample_angle(0.0, 5)
    with pytest.raises(ValueError, match="on its way"):
        f.fuse_angle(0.0, 0)
    for _ in range(5):
        f.step(0.0, 0.0)
    assert f.fuse_angle(0.0, 1)  # arrived: the estimate is the filter's again
    assert f.sample_angle(0.0, 4)
    with pytest.raises(ValueError, match="before one taken earlier"):
        f.sample_angle(0.0, 2)  # the branches follow the order samples were taken in
