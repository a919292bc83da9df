"""Text tables of metrics (terminal and Markdown)."""

from __future__ import annotations

from .metrics import METRIC_NAMES, METRIC_UNITS, PAYLOAD_METRIC_UNITS

_UNITS = METRIC_UNITS


def fmt(value, digits=4) -> str:
    """A number in a table cell.

    Parameters
    ----------
    value : float or None
        The value.
    digits : int
        Significant digits.

    Returns
    -------
    str
        "-" for None, "0" for zero, scientific below 1e-3 or from 1e5, fixed
        otherwise.
    """
    if value is None:
        return "-"
    if value == 0:
        return "0"
    if abs(value) >= 1e5 or abs(value) < 1e-3:
        return f"{value:.{digits - 1}e}"
    return f"{value:.{digits}f}" if abs(value) < 100 else f"{value:.1f}"


def metrics_table(metrics: dict) -> str:
    """A run's metrics as an aligned plain-text table (what ``crane-mj run`` prints).

    Parameters
    ----------
    metrics : dict
        As :func:`crane_mj.analysis.metrics.run_metrics` returns them.

    Returns
    -------
    str
        One line per metric with its unit (s, m, m^2, deg, N, N/s, J, mm), x
        and y side by side, then the payload's.
    """
    lines = [f"{'metric':20s} {'unit':5s} {'x':>12s} {'y':>12s}"]
    for name in METRIC_NAMES:
        lines.append(f"{name:20s} {_UNITS[name]:5s} {fmt(metrics['x'][name]):>12s} {fmt(metrics['y'][name]):>12s}")
    units = PAYLOAD_METRIC_UNITS
    for name, value in metrics.get("payload", {}).items():
        lines.append(f"{'payload ' + name:20s} {units.get(name, ''):5s} {fmt(value):>12s}")
    for name, value in metrics.get("estimation", {}).get("x", {}).items():
        unit = "deg" if name.endswith("_deg") else "mm"
        lines.append(f"{'est. ' + name:20s} {unit:5s} {fmt(value):>12s} {fmt(metrics['estimation']['y'][name]):>12s}")
    return "\n".join(lines)
