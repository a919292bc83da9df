"""The metrics of :func:`crane_mj.analysis.metrics.run_metrics`, computed on
the fly from a run's blocks of samples (a sink of
:class:`crane_mj.sim.loop.Recorder`), in memory bounded by a block.

Each metric follows its definition in :mod:`crane_mj.analysis.metrics`:
extremes, first and last crossings and the maxima after them are the same
numbers; the means, sums and integrals (mse, u_rms, u_total_variation,
energy, the estimate's RMS) add the blocks' sums, so they agree with the
in-memory run's to rounding (a few units in the 15th digit), not bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from .metrics import PAYLOAD_BAND, SETTLING_BAND, STOP_SPEED


class _After:
    """The last sample where a condition held, the time of the sample after
    it, and the largest of a value over the samples after it (from the
    start if it never held): a metric's "last entry" and what follows it."""

    def __init__(self):
        self.held = False  # the condition held at some sample
        self.at_end = False  # ... at the last sample seen
        self.t_after = None  # time of the sample after the last one it held at
        self.peak = -math.inf  # largest value since

    def update(self, t, condition, value) -> None:
        if not len(t):
            return
        if self.at_end:  # it held at the last sample before this block: the sample after it is this block's first
            self.t_after, self.at_end = float(t[0]), False
        idx = np.nonzero(condition)[0]
        if len(idx):
            last = int(idx[-1])
            self.held, self.at_end = True, last + 1 >= len(t)
            self.t_after = None if self.at_end else float(t[last + 1])
            self.peak = float(value[last + 1:].max(initial=-math.inf))
        else:
            self.peak = max(self.peak, float(value.max()))

    def time(self):
        """0 if it never held, None if it holds at the end, else the time after."""
        if not self.held:
            return 0.0
        return None if self.at_end else self.t_after

    def after(self):
        """The largest value after :meth:`time` (None where that is None)."""
        return None if self.time() is None else self.peak


class _Effort:
    """u_peak, u_rms, u_total_variation and the drive energy of one force series."""

    def __init__(self):
        self.peak, self.squares, self.variation, self.energy = 0.0, 0.0, 0.0, 0.0
        self.last = None  # (t, u, |u v|) of the last sample

    def update(self, t, u, v) -> None:
        power = np.abs(u * v)
        self.peak = max(self.peak, float(np.abs(u).max()))
        self.squares += float(np.dot(u, u))
        self.variation += float(np.abs(np.diff(u)).sum())
        self.energy += float((np.diff(t) * (power[1:] + power[:-1])).sum()) / 2.0
        if self.last is not None:  # the interval from the last block's last sample to this one's first
            t0, u0, p0 = self.last
            self.variation += abs(float(u[0]) - u0)
            self.energy += (float(t[0]) - t0) * (float(power[0]) + p0) / 2.0
        self.last = (float(t[-1]), float(u[-1]), float(power[-1]))


class _Axis:
    """One axis's step-response and effort metrics, on the fly."""

    def __init__(self, axis: str, target: float):
        self.axis, self.r = axis, target
        self.x0 = self.t0 = None
        self.rise = None
        self.settle = _After()
        self.over, self.under_from, self.under = -math.inf, False, -math.inf
        self.squares, self.peak, self.sway = 0.0, 0.0, 0.0
        self.command, self.applied = _Effort(), _Effort()
        self.ideal = True  # MuJoCo applied the command plus the disturbance at every sample

    def update(self, t, c) -> None:
        a = self.axis
        pos, ref, angle = c[a], c[f"ref_{a}"], c[f"theta_{a}"]
        if self.x0 is None:
            self.x0, self.t0 = float(pos[0]), float(t[0])
        r, x0 = self.r, self.x0
        step = r - x0
        if step != 0 and self.rise is None:
            reached = np.nonzero((pos - x0) / step >= 1.0)[0]
            if len(reached):
                self.rise = float(t[reached[0]])
        sway = np.degrees(np.abs(angle))
        self.settle.update(t, np.abs(pos - r) > SETTLING_BAND * (abs(r - x0) or 1.0), sway)
        direction = 1.0 if r >= x0 else -1.0
        self.over = max(self.over, float(np.max((pos - r) * direction)))
        short = (r - pos) * direction
        if not self.under_from:
            reached = np.nonzero(short <= 0.0)[0]
            if len(reached):
                self.under_from = True
                short = short[reached[0]:]
        if self.under_from:
            self.under = max(self.under, float(short.max()))
        self.squares += float(np.sum((ref - pos) ** 2))
        self.peak = max(self.peak, float(np.max(np.abs(pos - x0))))
        self.sway = max(self.sway, float(sway.max()))
        command, applied, vel = c[f"u_cmd_{a}"], c[f"u_{a}"], c[f"{a}_dot"]
        self.ideal = self.ideal and bool(np.array_equal(applied, command + c[f"w_{a}"]))
        self.command.update(t, command, vel)
        self.applied.update(t, applied, vel)
        self.t_end = float(t[-1])

    def result(self, n: int) -> dict:
        effort = self.command if self.ideal else self.applied
        duration = self.t_end - self.t0
        moved = self.r != self.x0
        return {
            "rise_time": self.rise if moved else None,
            "settling_time": self.settle.time(),
            "overshoot": float(max(0.0, self.over)),
            "undershoot": float(max(0.0, self.under)) if moved and self.under_from else 0.0,
            "mse": self.squares / n,
            "peak": self.peak,
            "max_sway_deg": self.sway,
            "residual_sway_deg": self.settle.after(),
            "u_peak": effort.peak,
            "u_rms": math.sqrt(effort.squares / n),
            "u_total_variation": effort.variation / duration if duration > 0 else 0.0,
            "energy": effort.energy,
        }


class StreamingMetrics:
    """A sink (crane_mj.sim.stream) that measures the run as its blocks
    pass: :meth:`result` is :func:`crane_mj.analysis.metrics.run_metrics`'s
    dict. ``target``: the set points (m) at the run's last sample, which the
    step metrics are measured against (known before the run)."""

    def __init__(self, target: tuple[float, float]):
        self.target = target
        self.axes = {a: _Axis(a, r) for a, r in zip(("x", "y"), target)}
        self.n = 0
        self.pivot = (0.0, 0.0, 0.0)
        self.t50, self.stop = _After(), _After()
        self.max_sway_mm = 0.0
        self.estimation = None

    def begin(self, names, plant, pivot) -> None:
        self.pivot = pivot
        if "est_theta_x" in names:
            self.estimation = {a: {"angle2": 0.0, "angle_peak": 0.0, "offset2": 0.0, "offset_peak": 0.0,
                                   "position2": 0.0} for a in ("x", "y")}

    def write(self, t, c: dict) -> None:
        self.n += len(t)
        for axis in self.axes.values():
            axis.update(t, c)
        tx, ty = self.target
        px, py = c["payload_x"] - self.pivot[0], c["payload_y"] - self.pivot[1]
        sway = np.hypot(c["payload_dx"], c["payload_dy"]) * 1e3
        self.t50.update(t, np.hypot(px - tx, py - ty) > PAYLOAD_BAND, sway)
        self.stop.update(t, np.hypot(c["x_dot"], c["y_dot"]) > STOP_SPEED, sway)
        self.max_sway_mm = max(self.max_sway_mm, float(sway.max()))
        if self.estimation is not None:
            for a, e in self.estimation.items():
                angle = np.degrees(c[f"est_theta_{a}"] - c[f"theta_{a}"])
                offset = 1e3 * (c["meas_rope_length"] * np.sin(c[f"est_theta_{a}"]) - c[f"payload_d{a}"])
                position = 1e3 * (c[f"est_{a}"] - c[a])
                e["angle2"] += float(np.sum(angle**2))
                e["offset2"] += float(np.sum(offset**2))
                e["position2"] += float(np.sum(position**2))
                e["angle_peak"] = max(e["angle_peak"], float(np.abs(angle).max()))
                e["offset_peak"] = max(e["offset_peak"], float(np.abs(offset).max()))

    def close(self) -> None:
        pass

    def result(self) -> dict:
        """{"x": {...}, "y": {...}, "payload": {...}} and, for a run on
        sensors, "estimation": as :func:`crane_mj.analysis.metrics.run_metrics`."""
        out = {a: axis.result(self.n) for a, axis in self.axes.items()}
        out["payload"] = {"time_to_50mm": self.t50.time(), "stop_time": self.stop.time(),
                          "residual_sway_mm": self.stop.after(), "max_sway_mm": self.max_sway_mm}
        if self.estimation is not None:
            n = self.n
            out["estimation"] = {a: {"angle_rms_deg": math.sqrt(e["angle2"] / n), "angle_peak_deg": e["angle_peak"],
                                     "offset_rms_mm": math.sqrt(e["offset2"] / n), "offset_peak_mm": e["offset_peak"],
                                     "position_rms_mm": math.sqrt(e["position2"] / n)}
                                 for a, e in self.estimation.items()}
        return out


__all__ = ["StreamingMetrics"]
