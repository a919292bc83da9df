"""The band-limited white noise (Simulink's block) against its definition,
and the thesis's white-noise ranking with it on the MuJoCo crane."""

import math

import numpy as np
import pytest

from crane_mj import scenario as scn
from crane_mj.analysis.simulate import simulate
from crane_mj.errors import UsageError
from crane_mj.sim.disturbance import bandlimited_noise, matched_disturbance
from crane_mj.sim.inputs import run_memory

DT = 1e-3


def test_each_sample_is_held_for_the_sample_time_with_variance_power_over_ts():
    P, ts = 2.0e10, 0.05
    hold = 50  # 0.05 s at 1 ms
    draws = 20_000
    w = bandlimited_noise(draws * hold, DT, power=P, sample_time=ts, seed=3)
    blocks = w.reshape(draws, hold)
    assert np.all(blocks == blocks[:, :1])  # held: constant within each sample time, from sample 0
    assert np.all(blocks[1:, 0] != blocks[:-1, 0])  # and a new draw at each multiple of Ts
    levels = blocks[:, 0]
    # The sample variance of M Gaussian draws has a relative standard deviation
    # sqrt(2 / M) (1 % here), the mean sqrt(var / M): 5 of those each.
    assert np.var(levels) == pytest.approx(P / ts, rel=5 * math.sqrt(2 / draws))
    assert abs(levels.mean()) < 5 * math.sqrt(P / ts / draws)


def test_power_is_the_intensity_whatever_the_sample_time():
    # What makes P the block's "noise power": the integral of the force over T
    # seconds has variance P T for any Ts (Ts^2 P/Ts per held sample, T/Ts of
    # them), as for white noise of two-sided spectral density P.
    P, T, runs = 1.0e8, 10.0, 4000
    for ts, hold in ((0.01, 10), (0.5, 500)):
        n = int(round(T / DT))
        impulses = [bandlimited_noise(n, DT, power=P, sample_time=ts, seed=s).sum() * DT for s in range(runs)]
        # Relative standard deviation of a variance from 4000 samples: sqrt(2 / 4000) = 2.2 %; 5 of those.
        assert np.var(impulses) == pytest.approx(P * T, rel=5 * math.sqrt(2 / runs)), ts


def test_the_same_seed_gives_the_same_samples_and_another_seed_others():
    a = bandlimited_noise(30_001, DT, power=3e10, sample_time=5.0, seed=11)
    b = bandlimited_noise(30_001, DT, power=3e10, sample_time=5.0, seed=11)
    c = bandlimited_noise(30_001, DT, power=3e10, sample_time=5.0, seed=12)
    d = bandlimited_noise(30_001, DT, power=3e10, sample_time=5.0, seed=11, stream=1)
    assert np.array_equal(a, b)
    assert not np.any(a == c) and not np.any(a == d)
    assert len(np.unique(a)) == 7  # 30.001 s in 5 s holds: 6 whole ones and the last sample's


def _scenario(**disturbance):
    return scn.resolve(({"disturbance": {"kind": "bandlimited", "power": 3e10, "sample_time": 0.5, "seed": 4,
                                         **disturbance}}, "test"))


def test_shared_axes_puts_one_sequence_on_both_axes():
    t = np.arange(20_001) * DT
    shared = matched_disturbance(_scenario(shared_axes=True).disturbance, t)
    own = matched_disturbance(_scenario().disturbance, t)
    assert np.array_equal(shared["x"], shared["y"])
    assert np.array_equal(own["x"], shared["x"])  # x keeps stream 0 either way
    # Independent streams: 40 draws each, correlation within 5 / sqrt(40) of zero.
    levels = own["x"][::500], own["y"][::500]
    assert abs(np.corrcoef(*levels)[0, 1]) < 5 / math.sqrt(40)
    # The y-axis run of the thesis matrix sees the x run's noise when shared.
    y_only = matched_disturbance(_scenario(shared_axes=True, axes=["y"]).disturbance, t)
    assert set(y_only) == {"y"} and np.array_equal(y_only["y"], shared["x"])


def test_the_noise_starts_its_first_hold_at_start():
    t = np.arange(5001) * DT
    w = matched_disturbance(_scenario(start=1.2).disturbance, t)["x"]
    assert np.all(w[:1200] == 0.0) and w[1200] != 0.0
    assert np.all(w[1200:1700] == w[1200]) and w[1700] != w[1200]  # held for 0.5 s from there
    ref = bandlimited_noise(len(t) - 1200, DT, power=3e10, sample_time=0.5, seed=4)
    assert np.array_equal(w[1200:], ref)


def test_a_sample_time_off_the_step_grid_is_refused_in_one_line():
    sc = _scenario(sample_time=0.0015)
    with pytest.raises(UsageError, match=r"disturbance\.sample_time must be a whole number of sim\.timestep"):
        matched_disturbance(sc.disturbance, np.arange(100) * DT)
    with pytest.raises(UsageError, match="whole number"):
        bandlimited_noise(10, DT, power=1.0, sample_time=0.0004, seed=0)


def test_memory_estimate_counts_the_draws():
    none = run_memory(scn.resolve(({}, "t")))
    noisy = run_memory(_scenario(sample_time=0.001))
    samples = scn.resolve(({}, "t")).sim.steps + 1
    assert noisy - none == 8 * (2 * samples + 1)  # one draw per sample at Ts = dt, and np.repeat's copy


#: SMC rejects a matched force while |S B w| stays below its reaching rate:
#: the staircase's jumps cost it only brief reaching phases. On the linear
#: model its white-noise MSE is within 0.003 of the undisturbed 0.0871 in 90 %
#: of the seeds (scripts/noise_fit.py); 0.01 (about 10 %) leaves room for the
#: seeds here and the nonlinear plant.
SMC_NEAR = 0.01


def test_white_noise_ranks_lqr_worst_then_lqr_pid_with_smc_near_its_undisturbed_value():
    def mse(controller, case, seed=0):
        layer = scn.thesis_preset(controller, "x", case, seed=seed)
        return simulate(scn.resolve((layer, "test"))).metrics["x"]["mse"]

    smc_none = mse("lqr-smc", "none")
    for seed in (0, 1, 2):
        lqr, pid, smc = (mse(c, "white", seed) for c in ("lqr", "lqr-pid", "lqr-smc"))
        assert lqr > pid > smc, (seed, lqr, pid, smc)
        assert abs(smc - smc_none) < SMC_NEAR, (seed, smc, smc_none)
