"""Pin on the band-limited force noise's spectrum: the order of its
Butterworth low-pass (scripts/mutants.py's noise-filter-order; the other
noise tests see only its variance, which is normalised whatever the order)."""

from __future__ import annotations

import scipy.signal

from crane_mj.sim.disturbance import white_noise


def test_the_noise_rolls_off_at_the_fourth_order_above_its_bandwidth():
    # A 4th-order Butterworth at 5 Hz passes power 1 / (1 + (f / 5)^8): at
    # 20 Hz 1 / 65537 of the pass band's (a 2nd order's: 1 / 257). Welch's
    # estimate over 131 s of 1 ms samples: measured 6.46e4 (2.75e2 at the
    # 2nd order); the bounds leave a factor 2 for the estimate's scatter.
    x = white_noise(2**17, 1e-3, std=100.0, bandwidth=5.0, seed=3)
    f, p = scipy.signal.welch(x, fs=1000.0, nperseg=4096)
    ratio = p[(f > 0.5) & (f < 2.0)].mean() / p[(f > 18.0) & (f < 22.0)].mean()
    assert 3e4 < ratio < 1.5e5
