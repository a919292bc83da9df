"""Disturbances, sampled once per physics step before the run (so the loop
only indexes arrays).

Matched (added to the drive command, the thesis's input path): band-limited
Gaussian white noise, sinusoid, step. Unmatched: a horizontal force on the
payload, and the wind whose drag MuJoCo's fluid model computes.
"""

from __future__ import annotations

import math

import numpy as np

from ..scenario import AXES, Disturbance, Wind


def white_noise(n: int, dt: float, *, std: float, bandwidth: float, seed: int, stream: int = 0) -> np.ndarray:
    """Gaussian noise with standard deviation ``std`` (N), band-limited to
    ``bandwidth`` (Hz) by a 4th-order Butterworth low-pass.

    The same (seed, stream) gives bit-identical samples; each axis uses its
    own stream, so axes are independent. The filter's output is rescaled to
    exactly ``std`` in expectation (by its impulse response's energy).
    """
    import scipy.signal

    rng = np.random.default_rng(np.random.SeedSequence([seed, stream]))
    raw = rng.standard_normal(n)
    sos = scipy.signal.butter(4, bandwidth, btype="low", fs=1.0 / dt, output="sos")
    # The filter's impulse response has died out after ~20 periods of the corner.
    impulse = np.zeros(max(16, int(20.0 / (bandwidth * dt))))
    impulse[0] = 1.0
    gain = np.sqrt(np.sum(scipy.signal.sosfilt(sos, impulse) ** 2))
    return std / gain * scipy.signal.sosfilt(sos, raw)


def sinusoid(t: np.ndarray, *, amplitude: float, frequency: float, phase: float = 0.0, start: float = 0.0) -> np.ndarray:
    """amplitude sin(2 pi f t + phase) from ``start`` s (N; phase in rad)."""
    return np.where(t >= start, amplitude * np.sin(2 * np.pi * frequency * t + phase), 0.0)


def step(t: np.ndarray, *, amplitude: float, start: float = 0.0) -> np.ndarray:
    return np.where(t >= start, amplitude, 0.0)


def matched_disturbance(spec: Disturbance, t: np.ndarray) -> dict[str, np.ndarray]:
    """{axis: force per sample, N} for the axes the disturbance acts on."""
    if spec.kind == "none":
        return {}
    dt = t[1] - t[0] if len(t) > 1 else 1.0
    out = {}
    for stream, axis in enumerate(AXES):
        if axis not in spec.axes:
            continue
        if spec.kind == "white":
            w = white_noise(len(t), dt, std=spec.std, bandwidth=spec.bandwidth, seed=spec.seed, stream=stream)
            w = np.where(t >= spec.start, w, 0.0)
        elif spec.kind == "sine":
            w = sinusoid(t, amplitude=spec.amplitude, frequency=spec.frequency, phase=spec.phase, start=spec.start)
        else:
            w = step(t, amplitude=spec.amplitude, start=spec.start)
        out[axis] = w
    return out


def payload_force(spec: Disturbance, t: np.ndarray) -> np.ndarray | None:
    """(samples, 3) horizontal force on the payload from ``start`` s (N), or None."""
    if spec.payload_force_x == 0 and spec.payload_force_y == 0:
        return None
    on = (t >= spec.start).astype(float)
    return np.column_stack([spec.payload_force_x * on, spec.payload_force_y * on, np.zeros_like(t)])


def wind_velocity(wind: Wind, t: np.ndarray) -> np.ndarray:
    """(samples, 2) horizontal wind velocity, m/s: steady plus a (1 - cos) gust."""
    s = (np.asarray(t, dtype=float) - wind.gust_start) / wind.gust_duration
    gust = np.where((s >= 0) & (s <= 1), 0.5 * wind.gust_speed * (1 - np.cos(2 * np.pi * s)), 0.0)
    speed = wind.speed + gust
    return np.column_stack([speed * math.cos(wind.direction), speed * math.sin(wind.direction)])
