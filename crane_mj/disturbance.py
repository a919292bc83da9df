"""Disturbances, sampled once per physics step before the run (so the loop
only indexes arrays).

Matched (added to the motor force): band-limited Gaussian white noise,
sinusoid, step. Unmatched: a horizontal force on the payload.
"""

from __future__ import annotations

import numpy as np
import scipy.signal


def white_noise(n: int, dt: float, *, std: float, bandwidth: float, seed: int, stream: int = 0) -> np.ndarray:
    """Gaussian noise with standard deviation ``std`` (N), band-limited to
    ``bandwidth`` (Hz) by a 4th-order Butterworth low-pass.

    The same (seed, stream) gives bit-identical samples; each axis uses its
    own stream, so axes are independent. The filter's output is rescaled to
    exactly ``std`` in expectation (by its impulse response's energy).
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, stream]))
    raw = rng.standard_normal(n)
    sos = scipy.signal.butter(4, bandwidth, btype="low", fs=1.0 / dt, output="sos")
    # The filter's impulse response has died out after ~20 periods of the corner.
    impulse = np.zeros(max(16, int(20.0 / (bandwidth * dt))))
    impulse[0] = 1.0
    gain = np.sqrt(np.sum(scipy.signal.sosfilt(sos, impulse) ** 2))
    return std / gain * scipy.signal.sosfilt(sos, raw)


def sinusoid(t: np.ndarray, *, amplitude: float, frequency: float, phase_deg: float = 0.0, start: float = 0.0) -> np.ndarray:
    """amplitude sin(2 pi f t + phase) from ``start`` s (N)."""
    w = amplitude * np.sin(2 * np.pi * frequency * t + np.radians(phase_deg))
    return np.where(t >= start, w, 0.0)


def step(t: np.ndarray, *, amplitude: float, start: float = 0.0) -> np.ndarray:
    return np.where(t >= start, amplitude, 0.0)


def matched_disturbance(spec: dict, t: np.ndarray, dt: float) -> dict[str, np.ndarray]:
    """{axis: force per sample} from a scenario's ``disturbance`` table."""
    kind = spec["kind"]
    if kind == "none":
        return {}
    out = {}
    for stream, axis in enumerate(("x", "y")):
        if axis not in spec["axes"]:
            continue
        if kind == "white":
            w = white_noise(len(t), dt, std=spec["std"], bandwidth=spec["bandwidth"], seed=spec["seed"], stream=stream)
            w = np.where(t >= spec["start"], w, 0.0)
        elif kind == "sine":
            w = sinusoid(t, amplitude=spec["amplitude"], frequency=spec["frequency"], phase_deg=spec["phase"], start=spec["start"])
        elif kind == "step":
            w = step(t, amplitude=spec["amplitude"], start=spec["start"])
        else:  # pragma: no cover - the scenario schema rejects other kinds
            raise ValueError(f"unknown disturbance kind {kind!r}")
        out[axis] = w
    return out


def payload_force(spec: dict, t: np.ndarray) -> np.ndarray | None:
    """(samples, 3) horizontal force on the payload from ``start`` s, or None."""
    fx, fy = spec["payload_force_x"], spec["payload_force_y"]
    if fx == 0 and fy == 0:
        return None
    on = (t >= spec["start"]).astype(float)
    return np.column_stack([fx * on, fy * on, np.zeros_like(t)])
