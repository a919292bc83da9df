"""Disturbances, sampled once per physics step before the run (so the loop
only indexes arrays).

Matched (added to the drive command, the thesis's input path): Gaussian
white noise through a Butterworth filter (``white``), Simulink's Band-Limited
White Noise block (``bandlimited``), sinusoid, step. Unmatched: a horizontal force on the
payload, and the wind whose drag MuJoCo's fluid model computes.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import UsageError
from ..scenario import AXES, Disturbance, Wind


def white_noise(n: int, dt: float, *, std: float, bandwidth: float, seed: int, stream: int = 0) -> np.ndarray:
    """Gaussian noise band-limited by a 4th-order Butterworth low-pass.

    The filter's output is rescaled to exactly ``std`` in expectation (by its
    impulse response's energy). The same (seed, stream) gives bit-identical
    samples.

    Parameters
    ----------
    n : int
        Samples.
    dt : float
        Their spacing, s.
    std : float
        The standard deviation, N.
    bandwidth : float
        The low-pass's corner, Hz.
    seed : int
        The generator's seed.
    stream : int
        Which independent sequence of that seed (each axis its own).

    Returns
    -------
    numpy.ndarray, shape (n,)
        N.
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


def hold_steps(sample_time: float, dt: float) -> int:
    """Physics steps per held sample of the band-limited noise.

    Simulink's block runs at its own sample time, which a fixed-step solver
    requires to be a multiple of its step: the same rule here.

    Parameters
    ----------
    sample_time : float
        Ts, s.
    dt : float
        The physics step, s.

    Returns
    -------
    int
        Ts / dt, at least one.

    Raises
    ------
    crane_mj.errors.UsageError
        Unless Ts is a whole number of steps.
    """
    ratio = round(sample_time / dt)
    if ratio < 1 or abs(ratio * dt - sample_time) > 1e-9 * sample_time:
        raise UsageError(f"disturbance.sample_time must be a whole number of sim.timestep ({dt:g} s), "
                         f"got {sample_time:g} s")
    return int(ratio)


def bandlimited_noise(n: int, dt: float, *, power: float, sample_time: float, seed: int, stream: int = 0) -> np.ndarray:
    """Simulink's Band-Limited White Noise block.

    A Gaussian sequence, each value held for ``sample_time`` Ts and of
    variance ``power`` / Ts: the block's definition, which makes its spectral
    density P (two-sided, N^2 s, i.e. N^2/Hz) at frequencies well below 1/Ts
    whatever Ts. Sample i holds the value of draw floor(i dt / Ts), so the
    first hold starts at sample 0. The same (seed, stream) gives bit-identical
    samples.

    Parameters
    ----------
    n : int
        Samples.
    dt : float
        Their spacing, s.
    power : float
        P, N^2 s.
    sample_time : float
        Ts, s (a whole number of steps, :func:`hold_steps`).
    seed : int
        The generator's seed.
    stream : int
        Which independent sequence of that seed (each axis its own).

    Returns
    -------
    numpy.ndarray, shape (n,)
        N.
    """
    hold = hold_steps(sample_time, dt)
    rng = np.random.default_rng(np.random.SeedSequence([seed, stream]))
    draws = rng.standard_normal((n - 1) // hold + 1 if n else 0)
    return math.sqrt(power / sample_time) * np.repeat(draws, hold)[:n]


def sinusoid(t: np.ndarray, *, amplitude: float, frequency: float, phase: float = 0.0, start: float = 0.0) -> np.ndarray:
    """A sinusoidal force from ``start``.

    Parameters
    ----------
    t : numpy.ndarray
        Times, s.
    amplitude : float
        N.
    frequency : float
        Hz.
    phase : float
        rad.
    start : float
        s; zero before it.

    Returns
    -------
    numpy.ndarray
        amplitude sin(2 pi f t + phase), N.
    """
    return np.where(t >= start, amplitude * np.sin(2 * np.pi * frequency * t + phase), 0.0)


def step(t: np.ndarray, *, amplitude: float, start: float = 0.0) -> np.ndarray:
    """A step of force from ``start``.

    Parameters
    ----------
    t : numpy.ndarray
        Times, s.
    amplitude : float
        N.
    start : float
        s; zero before it.

    Returns
    -------
    numpy.ndarray
        N.
    """
    return np.where(t >= start, amplitude, 0.0)


def matched_disturbance(spec: Disturbance, t: np.ndarray) -> dict[str, np.ndarray]:
    """The matched force on each drive the disturbance acts on.

    The noise kinds draw one stream per axis (x 0, y 1), or stream 0 on both
    with ``shared_axes``. A noise sequence begins at ``start``: the first held
    sample of the band-limited kind starts there.

    Parameters
    ----------
    spec : Disturbance
        The scenario's ``[disturbance]``.
    t : numpy.ndarray, shape (n,)
        Times, s.

    Returns
    -------
    dict
        ``{axis: (n,) force, N}``.
    """
    if spec.kind == "none":
        return {}
    dt = t[1] - t[0] if len(t) > 1 else 1.0
    on = t >= spec.start
    first = int(np.argmax(on)) if on.any() else len(t)
    out = {}
    for stream, axis in enumerate(AXES):
        if axis not in spec.axes:
            continue
        stream = 0 if spec.shared_axes else stream
        if spec.kind == "white":
            w = white_noise(len(t), dt, std=spec.std, bandwidth=spec.bandwidth, seed=spec.seed, stream=stream)
            w = np.where(on, w, 0.0)
        elif spec.kind == "bandlimited":
            w = np.zeros(len(t))
            w[first:] = bandlimited_noise(len(t) - first, dt, power=spec.power, sample_time=spec.sample_time,
                                          seed=spec.seed, stream=stream)
        elif spec.kind == "sine":
            w = sinusoid(t, amplitude=spec.amplitude, frequency=spec.frequency, phase=spec.phase, start=spec.start)
        else:
            w = step(t, amplitude=spec.amplitude, start=spec.start)
        out[axis] = w
    return out


def payload_force(spec: Disturbance, t: np.ndarray) -> np.ndarray | None:
    """The horizontal force on the payload, from ``spec.start``.

    Parameters
    ----------
    spec : Disturbance
        The scenario's ``[disturbance]`` (``payload_force_x``, ``_y``, N).
    t : numpy.ndarray, shape (n,)
        Times, s.

    Returns
    -------
    numpy.ndarray, shape (n, 3), or None
        N (world frame); None where there is none.
    """
    if spec.payload_force_x == 0 and spec.payload_force_y == 0:
        return None
    on = (t >= spec.start).astype(float)
    return np.column_stack([spec.payload_force_x * on, spec.payload_force_y * on, np.zeros_like(t)])


def wind_velocity(wind: Wind, t: np.ndarray) -> np.ndarray:
    """The horizontal wind velocity: steady plus a (1 - cos) gust.

    Parameters
    ----------
    wind : Wind
        The scenario's ``[wind]``.
    t : numpy.ndarray, shape (n,)
        Times, s.

    Returns
    -------
    numpy.ndarray, shape (n, 2)
        m/s.
    """
    s = (np.asarray(t, dtype=float) - wind.gust_start) / wind.gust_duration
    gust = np.where((s >= 0) & (s <= 1), 0.5 * wind.gust_speed * (1 - np.cos(2 * np.pi * s)), 0.0)
    speed = wind.speed + gust
    return np.column_stack([speed * math.cos(wind.direction), speed * math.sin(wind.direction)])
