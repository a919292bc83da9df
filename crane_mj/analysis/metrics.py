"""Step-response and effort metrics per axis (definitions as the thesis's).

All take plain arrays sampled at the physics step, so they work on any
trajectory (and on hand-made signals in the tests).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..sim.trajectory import Trajectory

#: Settling band, a fraction of the step (thesis: 2 %).
SETTLING_BAND = 0.02

METRIC_NAMES = (
    "rise_time", "settling_time", "overshoot", "undershoot", "mse", "peak", "max_sway_deg", "residual_sway_deg",
    "u_peak", "u_rms", "u_total_variation", "energy",
)


#: The unit of each per-axis metric (the text tables', the sweep's and
#: :func:`metrics_table`'s).
METRIC_UNITS = {
    "rise_time": "s", "settling_time": "s", "overshoot": "m", "undershoot": "m", "mse": "m^2", "peak": "m",
    "max_sway_deg": "deg", "residual_sway_deg": "deg", "u_peak": "N", "u_rms": "N", "u_total_variation": "N/s",
    "energy": "J",
}


def _none_or_float(v):
    return None if v is None else float(v)


def rise_time(t: np.ndarray, position: np.ndarray, reference: np.ndarray) -> float | None:
    """First time the position reaches the final reference (0-100 % rise).

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s.
    position : numpy.ndarray, shape (n,)
        The axis's position, m.
    reference : numpy.ndarray, shape (n,)
        Its set point, m; the last value is the step's target.

    Returns
    -------
    float or None
        The time, s; None if it never reaches it or there is no step.
    """
    r, x0 = reference[-1], position[0]
    step = r - x0
    if step == 0:
        return None
    reached = np.nonzero((position - x0) / step >= 1.0)[0]
    return _none_or_float(t[reached[0]]) if len(reached) else None


def settling_time(t: np.ndarray, position: np.ndarray, reference: np.ndarray,
                  band: float = SETTLING_BAND) -> float | None:
    """Time of the last entry into the tube +/- ``band`` * |step| around the final reference.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s.
    position : numpy.ndarray, shape (n,)
        The axis's position, m.
    reference : numpy.ndarray, shape (n,)
        Its set point, m; the last value is the target.
    band : float
        The tube's half width as a fraction of the step (thesis: 2 %); of 1 m
        where there is no step.

    Returns
    -------
    float or None
        The time, s: 0 if the position never leaves the tube, None if it is
        outside at the end.
    """
    r = reference[-1]
    step = abs(r - position[0]) or 1.0
    outside = np.nonzero(np.abs(position - r) > band * step)[0]
    if not len(outside):
        return 0.0
    last = outside[-1]
    return None if last + 1 >= len(t) else float(t[last + 1])


def overshoot(position: np.ndarray, reference: np.ndarray) -> float:
    """Largest excursion beyond the final reference in the direction of the step.

    Parameters
    ----------
    position : numpy.ndarray, shape (n,)
        The axis's position, m.
    reference : numpy.ndarray, shape (n,)
        Its set point, m.

    Returns
    -------
    float
        The overshoot, m (0 if none).
    """
    r, x0 = reference[-1], position[0]
    direction = 1.0 if r >= x0 else -1.0
    return float(max(0.0, np.max((position - r) * direction)))


def undershoot(position: np.ndarray, reference: np.ndarray) -> float:
    """Largest fall back short of the final reference after first reaching it.

    Parameters
    ----------
    position : numpy.ndarray, shape (n,)
        The axis's position, m.
    reference : numpy.ndarray, shape (n,)
        Its set point, m.

    Returns
    -------
    float
        The undershoot, m: 0 if the position never reaches the reference (a
        creeping approach has no undershoot, only a long rise).
    """
    r, x0 = reference[-1], position[0]
    direction = 1.0 if r >= x0 else -1.0
    short = (r - position) * direction
    reached = np.nonzero(short <= 0.0)[0]
    if r == x0 or not len(reached):
        return 0.0
    return float(max(0.0, short[reached[0]:].max()))


def mse(position: np.ndarray, reference: np.ndarray) -> float:
    """Mean squared tracking error over all samples.

    Parameters
    ----------
    position : array_like, shape (n,)
        The axis's position, m.
    reference : array_like, shape (n,)
        Its set point, m.

    Returns
    -------
    float
        mean((r - x)^2), m^2.
    """
    return float(np.mean((np.asarray(reference) - np.asarray(position)) ** 2))


def peak(position: np.ndarray) -> float:
    """The furthest excursion from the start.

    Parameters
    ----------
    position : numpy.ndarray, shape (n,)
        The axis's position, m.

    Returns
    -------
    float
        max |x - x(0)|, m.
    """
    return float(np.max(np.abs(position - position[0])))


def total_variation_rate(t: np.ndarray, u: np.ndarray) -> float:
    """The chattering index: the command's total variation per second.

    Parameters
    ----------
    t : numpy.ndarray, shape (n,)
        Sample times, s.
    u : numpy.ndarray, shape (n,)
        The force, N.

    Returns
    -------
    float
        sum |u[k+1] - u[k]| / duration, N/s (0 for a run of no duration).
    """
    duration = t[-1] - t[0]
    return float(np.abs(np.diff(u)).sum() / duration) if duration > 0 else 0.0


def drive_energy(t: np.ndarray, u: np.ndarray, velocity: np.ndarray) -> float:
    """The drive's mechanical energy, trapezoidal.

    Parameters
    ----------
    t : numpy.ndarray, shape (n,)
        Sample times, s.
    u : numpy.ndarray, shape (n,)
        The force, N.
    velocity : numpy.ndarray, shape (n,)
        The slide's speed, m/s.

    Returns
    -------
    float
        Integral of |u v| dt, J.
    """
    return float(np.trapezoid(np.abs(u * velocity), t))


def axis_metrics(t: np.ndarray, position: np.ndarray, reference: np.ndarray | float, angle: np.ndarray,
                 force: np.ndarray, velocity: np.ndarray) -> dict:
    """Every metric of :data:`METRIC_NAMES` for one axis.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s.
    position : array_like, shape (n,)
        The slide's position, m.
    reference : array_like, shape (n,) or scalar
        Its set point, m.
    angle : array_like, shape (n,)
        The sway angle, rad (reported in deg).
    force : array_like, shape (n,)
        The controller's force, N.
    velocity : array_like, shape (n,)
        The slide's speed, m/s.

    Returns
    -------
    dict
        rise_time s, settling_time s, overshoot m, undershoot m, mse m^2,
        peak m, max_sway_deg, residual_sway_deg (after settling; None if it
        never settles), u_peak N, u_rms N, u_total_variation N/s, energy J.
    """
    t = np.asarray(t, dtype=float)
    position = np.asarray(position, dtype=float)
    reference = np.broadcast_to(np.asarray(reference, dtype=float), position.shape)
    angle = np.asarray(angle, dtype=float)
    force = np.asarray(force, dtype=float)
    ts = settling_time(t, position, reference)
    sway = np.degrees(np.abs(angle))
    residual = None if ts is None else float(sway[t >= ts].max())
    return {
        "rise_time": rise_time(t, position, reference),
        "settling_time": ts,
        "overshoot": overshoot(position, reference),
        "undershoot": undershoot(position, reference),
        "mse": mse(position, reference),
        "peak": peak(position),
        "max_sway_deg": float(sway.max()),
        "residual_sway_deg": residual,
        "u_peak": float(np.abs(force).max()),
        "u_rms": float(math.sqrt(np.mean(force**2))),
        "u_total_variation": total_variation_rate(t, force),
        "energy": drive_energy(t, force, np.asarray(velocity, dtype=float)),
    }


def trajectory_metrics(traj: Trajectory) -> dict[str, dict]:
    """Each axis's :func:`axis_metrics` of a trajectory.

    Parameters
    ----------
    traj : crane_mj.sim.Trajectory
        The run.

    Returns
    -------
    dict
        ``{"x": {...}, "y": {...}}``. Effort is the force the drive delivered
        for the controller (the command itself for the thesis's ideal drive).
    """
    out = {}
    for axis in ("x", "y"):
        s = traj.axis(axis)
        out[axis] = axis_metrics(traj.t, s["position"], s["reference"], s["angle"], traj.drive_force(axis), s["velocity"])
    return out


#: The buyer's figures of :func:`payload_metrics`, in its order.
PAYLOAD_METRIC_NAMES = ("time_to_50mm", "stop_time", "residual_sway_mm", "max_sway_mm")

#: The unit of each payload metric.
PAYLOAD_METRIC_UNITS = {"time_to_50mm": "s", "stop_time": "s", "residual_sway_mm": "mm", "max_sway_mm": "mm"}
#: The estimation metrics (:func:`estimation_metrics`) and their units.
ESTIMATION_METRIC_UNITS = {"angle_rms_deg": "deg", "angle_peak_deg": "deg", "offset_rms_mm": "mm", "offset_peak_mm": "mm",
                           "position_rms_mm": "mm"}

#: The tolerance crane buyers specify for positioning the payload (m).
PAYLOAD_BAND = 0.05
#: Below this trolley/bridge speed (m/s) the travel counts as stopped: the
#: one "stopped" speed of the project (payload_metrics' stop_time, the
#: Gymnasium environment's arrival).
STOP_SPEED = 0.02


def _last_entry(t, outside) -> float | None:
    """Time after which ``outside`` stays False: 0 if never True, None if True at the end."""
    idx = np.nonzero(outside)[0]
    if not len(idx):
        return 0.0
    return None if idx[-1] + 1 >= len(t) else float(t[idx[-1] + 1])


def payload_metrics(traj: Trajectory) -> dict:
    """What a crane buyer specifies, at the payload itself (MuJoCo's payload site).

    Parameters
    ----------
    traj : crane_mj.sim.Trajectory
        The run.

    Returns
    -------
    dict
        time_to_50mm: s after which the payload's horizontal position stays
        within 50 mm (:data:`PAYLOAD_BAND`) of the final set point, both axes
        together; stop_time: s after which the bridge and trolley stay slower
        than :data:`STOP_SPEED` (2 cm/s); residual_sway_mm: the payload's
        largest horizontal offset from the trolley after stop_time, mm;
        max_sway_mm: over the whole run, mm. None where it never happens.
    """
    t, c = traj.t, traj.columns
    target_x, target_y = c["ref_x"][-1], c["ref_y"][-1]
    px, py = c["payload_x"] - traj.pivot[0], c["payload_y"] - traj.pivot[1]
    t50 = _last_entry(t, np.hypot(px - target_x, py - target_y) > PAYLOAD_BAND)
    stop = _last_entry(t, np.hypot(c["x_dot"], c["y_dot"]) > STOP_SPEED)
    sway = np.hypot(c["payload_dx"], c["payload_dy"]) * 1e3
    return {
        "time_to_50mm": t50,
        "stop_time": stop,
        "residual_sway_mm": None if stop is None else float(sway[t >= stop].max()),
        "max_sway_mm": float(sway.max()),
    }


def estimation_metrics(traj: Trajectory) -> dict | None:
    """How far the estimate the controllers acted on was from MuJoCo's state.

    Parameters
    ----------
    traj : crane_mj.sim.Trajectory
        The run.

    Returns
    -------
    dict or None
        Per axis: the sway angle's error (``angle_rms_deg``,
        ``angle_peak_deg``), the payload's offset from the trolley as estimated
        (the measured rope length times the sine of the estimated angle)
        against MuJoCo's (``offset_rms_mm``, ``offset_peak_mm``) and the
        position's (``position_rms_mm``). None for a run on the exact state.
    """
    c = traj.columns
    if "est_theta_x" not in c:
        return None
    out = {}
    for axis in ("x", "y"):
        angle = np.degrees(c[f"est_theta_{axis}"] - c[f"theta_{axis}"])
        offset = 1e3 * (c["meas_rope_length"] * np.sin(c[f"est_theta_{axis}"]) - c[f"payload_d{axis}"])
        position = 1e3 * (c[f"est_{axis}"] - c[axis])
        out[axis] = {"angle_rms_deg": float(np.sqrt(np.mean(angle**2))), "angle_peak_deg": float(np.abs(angle).max()),
                     "offset_rms_mm": float(np.sqrt(np.mean(offset**2))), "offset_peak_mm": float(np.abs(offset).max()),
                     "position_rms_mm": float(np.sqrt(np.mean(position**2)))}
    return out


def run_metrics(traj: Trajectory) -> dict:
    """Every metric of a run: what :func:`crane_mj.simulate` reports.

    Parameters
    ----------
    traj : crane_mj.sim.Trajectory
        The run.

    Returns
    -------
    dict
        ``"x"``, ``"y"``: :func:`trajectory_metrics`; ``"payload"``:
        :func:`payload_metrics`; ``"estimation"``: :func:`estimation_metrics`
        for a run on sensors.
    """
    out = trajectory_metrics(traj)
    out["payload"] = payload_metrics(traj)
    estimation = estimation_metrics(traj)
    if estimation is not None:
        out["estimation"] = estimation
    return out


#: The columns of :func:`metrics_table`, after ``part``: the per-axis
#: metrics, the payload's, then the estimate's errors (prefixed ``est_``).
TABLE_COLUMNS = (*METRIC_NAMES, *PAYLOAD_METRIC_NAMES, *(f"est_{n}" for n in ESTIMATION_METRIC_UNITS))


def metrics_rows(metrics: dict) -> list[dict]:
    """The nested metrics of :func:`run_metrics` as flat rows, one per axis
    and one for the payload.

    Parameters
    ----------
    metrics : dict
        ``{"x": {...}, "y": {...}, "payload": {...}}`` and, for a run on
        sensors, ``"estimation"`` ({"x": {...}, "y": {...}}).

    Returns
    -------
    list of dict
        ``[{"part": "x", "rise_time": s, ..., "time_to_50mm": None, ...},
        {"part": "y", ...}, {"part": "payload", "rise_time": None, ...,
        "time_to_50mm": s, ...}]``: every row has every column of
        :data:`TABLE_COLUMNS`; a metric that does not belong to the row's
        part, or never happened (a step never settled), is None. Units:
        :data:`METRIC_UNITS`, :data:`PAYLOAD_METRIC_UNITS`,
        :data:`ESTIMATION_METRIC_UNITS` (``est_`` columns).
    """
    rows = []
    estimation = metrics.get("estimation") or {}
    for part in ("x", "y", "payload"):
        row = dict.fromkeys(("part", *TABLE_COLUMNS))
        row["part"] = part
        source = metrics.get(part, {})
        names = PAYLOAD_METRIC_NAMES if part == "payload" else METRIC_NAMES
        row.update({n: _none_or_float(source.get(n)) for n in names})
        for n in ESTIMATION_METRIC_UNITS:
            if part in estimation:
                row[f"est_{n}"] = _none_or_float(estimation[part].get(n))
        rows.append(row)
    return rows


def column_unit(name: str) -> str:
    """The unit of a :func:`metrics_table` column ("" for none)."""
    if name.startswith("est_"):
        return ESTIMATION_METRIC_UNITS.get(name[4:], "")
    return METRIC_UNITS.get(name) or PAYLOAD_METRIC_UNITS.get(name, "")


def metrics_table(metrics: dict):
    """:func:`metrics_rows` as a pyarrow Table: ``part`` (string: x, y,
    payload) and one float64 column per metric (:data:`TABLE_COLUMNS`,
    nulls where the row's part has no such metric), each field's unit in its
    metadata (``field.metadata[b"unit"]``), the same schema for every run.

    ``table.to_pandas()`` gives a DataFrame (pandas installed);
    ``pyarrow.concat_tables`` joins the tables of several runs.
    """
    import pyarrow as pa

    rows = metrics_rows(metrics)
    schema = pa.schema([pa.field("part", pa.string(), nullable=False),
                        *(pa.field(n, pa.float64(), metadata={"unit": column_unit(n)}) for n in TABLE_COLUMNS)])
    return pa.Table.from_pylist(rows, schema=schema)
