"""A sweep's table (Parquet and CSV), its heat maps and the report a buyer reads.

A case fails where it diverged (or raised), where the payload never stays
within +/- 50 mm of the set point (``payload.time_to_50mm`` is None), or
where the drive was asked for more force than its limit (the controller's
command plus the matched disturbance above the effective force limit: the
drive saturated). Heat maps show, per controller and metric, the value over
two varied keys, the worst over any other varied key, with failed cells
hatched and lettered.
"""

from __future__ import annotations

import csv
import json
import numbers
import statistics

from ..errors import UsageError
from ..io import atomic_path, staged_folder, write_text
from ..labels import LABELS
from ..scenario.fields import show
from .sweep_engines import METRIC_COLUMNS
from .tables import fmt

#: (column or derived name, title, unit, file) of each heat map.
HEATMAPS = (
    ("payload.time_to_50mm", "time to +/- 50 mm", "s", "heatmap_time_to_50mm.png"),
    ("payload.residual_sway_mm", "residual sway", "mm", "heatmap_residual_sway.png"),
    ("force_peak", "peak drive force (larger axis)", "N", "heatmap_peak_force.png"),
    ("chattering", "chattering index (larger axis)", "N/s", "heatmap_chattering.png"),
)
OUTPUTS = ("results.parquet", "results.csv", "report.md", *(h[3] for h in HEATMAPS))
#: Failure causes in the order they are judged, and their letter on a heat map.
FAILURES = {"design failed": "F", "diverged": "D", "error": "E", "never within 50 mm": "N", "drive limit": "L"}
#: Columns that differ between two runs of the same sweep (leave them out of any comparison).
UNREPEATABLE = ("wall_s",)
_OUTCOME_FIELDS = ("status", "diverged_time", "cause", "wall_s")


def failure_of(outcome: dict) -> str | None:
    """The first failure of a case, in the order they are judged (:data:`FAILURES`).

    Parameters
    ----------
    outcome : dict
        A case's outcome (status and metrics).

    Returns
    -------
    str or None
        "design failed", "diverged", "error", "never within 50 mm" or "drive
        limit"; None if it has none.
    """
    if outcome["status"] != "ok":
        return outcome["status"]
    if outcome.get("payload.time_to_50mm") is None:
        return "never within 50 mm"
    for axis in ("x", "y"):
        limit = outcome.get(f"{axis}.force_limit")
        if limit is not None and outcome[f"{axis}.force_demand_peak"] > limit:
            return "drive limit"
    return None


def row(case, outcome: dict) -> dict:
    """The table's row of a case.

    Parameters
    ----------
    case : crane_mj.analysis.sweep.Case
        The case.
    outcome : dict
        Its outcome.

    Returns
    -------
    dict
        Position, varied values, controller, outcome, metrics (SI units,
        their names say which), meets_50mm, failure, then the wall time (s).
    """
    out = {"case": case.index, **case.values, "controller": case.controller,
           "status": outcome["status"], "diverged_time": outcome["diverged_time"], "cause": outcome["cause"]}
    out.update({k: outcome.get(k) for k in METRIC_COLUMNS})
    out.update({k: v for k, v in outcome.items() if k not in _OUTCOME_FIELDS and k not in out})
    failure = failure_of(outcome)
    out["meets_50mm"] = outcome["status"] == "ok" and outcome.get("payload.time_to_50mm") is not None
    out["failure"] = failure
    out["wall_s"] = outcome["wall_s"]
    return out


def columns(rows) -> list[str]:
    """Every column of the table.

    Parameters
    ----------
    rows : list of dict
        The table, one row per case (:func:`row`).

    Returns
    -------
    list of str
        In first-seen order over the rows (in case order), the wall time last.
    """
    seen = {}
    for r in rows:
        seen.update(dict.fromkeys(r))
    names = [n for n in seen if n not in UNREPEATABLE]
    for late in ("meets_50mm", "failure"):
        names.remove(late)
        names.append(late)
    return names + list(UNREPEATABLE)


def _numeric(values) -> bool:
    return all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in values)


def heatmap_axes(plan, axes=None) -> tuple[str, str] | None:
    """The two varied keys the heat maps are drawn over.

    Parameters
    ----------
    plan : crane_mj.analysis.sweep.Plan
        The sweep.
    axes : str, (str, str) or None
        ``"KEY,KEY"``; None picks the first two numeric keys with more than
        one value.

    Returns
    -------
    (str, str) or None
        None where there are not two.

    Raises
    ------
    crane_mj.errors.UsageError
        For keys that are not two different varied numeric keys.
    """
    usable = [v.key for v in plan.varies if v.bounds is not None or (len(set(v.values)) > 1 and _numeric(v.values))]
    if axes is None:
        return tuple(usable[:2]) if len(usable) >= 2 else None
    keys = tuple(k.strip() for k in axes.split(",")) if isinstance(axes, str) else tuple(axes)
    if len(keys) != 2 or keys[0] == keys[1]:
        raise UsageError(f"--axes takes two different varied keys, KEY,KEY, got {show(axes)}")
    for k in keys:
        if k not in usable:
            raise UsageError(f"--axes {k}: not a varied key with several numeric values; those are: {', '.join(usable) or 'none'}")
    return keys


def _derived(r: dict, name: str):
    """A heat map's value of a row: a column, or the larger axis's peak force or chattering."""
    pair = {"force_peak": "u_peak", "chattering": "u_total_variation"}.get(name)
    if pair is None:
        return r.get(name)
    values = [r.get(f"{axis}.{pair}") for axis in ("x", "y")]
    return None if None in values else max(values)


def _scaled(value, factor: float):
    return None if value is None else value * factor


# -- files -------------------------------------------------------------------------

def _arrow_value(value, kind):
    """A row's value as its column's type takes it (an int in a float64 column a float)."""
    import pyarrow as pa

    if value is None:
        return None
    if pa.types.is_floating(kind) and isinstance(value, numbers.Real) and not isinstance(value, bool):
        return float(value)
    return value


def _cell(value):
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return json.dumps(list(value))
    return str(value).lower() if isinstance(value, bool) else str(value)


#: The table's columns of fixed type and unit (the metric columns are float64
#: with their metric's unit; a varied key's column has its scenario field's).
_FIXED = {"case": ("int64", ""), "controller": ("string", ""), "status": ("string", ""),
          "diverged_time": ("float64", "s"), "cause": ("string", ""), "meets_50mm": ("bool_", ""),
          "failure": ("string", ""), "wall_s": ("float64", "s")}


def _column_type(name: str, values):
    """(pyarrow type, unit) of a column: fixed for the outcome's columns and
    the metrics, the scenario field's kind for a varied key, else from the
    values; never Arrow's ``null`` type (a column of Nones is float64, or
    its known type), so that two sweeps' tables concatenate."""
    import pyarrow as pa

    from ..scenario.docs import key_unit
    from .metrics import METRIC_UNITS, PAYLOAD_METRIC_UNITS, column_unit

    if name in _FIXED:
        kind, unit = _FIXED[name]
        return getattr(pa, kind)(), unit
    group, _, metric = name.partition(".")
    if group in ("x", "y", "payload"):
        if metric in ("force_demand_peak", "force_limit"):
            return pa.float64(), "N"
        if metric in METRIC_UNITS or metric in PAYLOAD_METRIC_UNITS:
            return pa.float64(), column_unit(metric)
    present = [v for v in values if v is not None]
    if group == "estimation":  # {"angle_rms_deg": .., ..} per axis
        from .metrics import ESTIMATION_METRIC_UNITS

        return pa.struct([pa.field(k, pa.float64(), metadata={"unit": u}) for k, u in ESTIMATION_METRIC_UNITS.items()]), ""
    kind = _field_kind(name)
    unit = key_unit(name)
    if kind in ("num", "int"):
        return (pa.float64() if kind == "num" else pa.int64()), unit
    if kind == "bool" or (present and all(isinstance(v, bool) for v in present)):
        return pa.bool_(), unit
    if kind == "str" or (present and all(isinstance(v, str) for v in present)):
        return pa.string(), unit
    if present and all(isinstance(v, (list, tuple)) for v in present):
        inner = pa.string() if all(isinstance(x, str) for v in present for x in v) else pa.float64()
        return pa.list_(inner), unit
    return pa.float64(), unit


def _field_kind(key: str) -> str | None:
    """The scenario field's kind ("num", "int", "bool", "str", ...) of ``SECTION.KEY``, None if it is not one."""
    import dataclasses

    from ..scenario.fields import edge_key
    from ..scenario.schema import SECTIONS

    section, _, name = key.partition(".")
    cls = SECTIONS.get(section)
    for f in dataclasses.fields(cls) if cls is not None else ():
        if edge_key(f) == name:
            return f.metadata["kind"]
    return None


def table_schema(rows):
    """The explicit pyarrow schema of a sweep's table (:func:`columns`'
    order): each field's type fixed by what the column is, its unit in the
    field metadata (``b"unit"``)."""
    import pyarrow as pa

    fields = []
    for n in columns(rows):
        kind, unit = _column_type(n, [r.get(n) for r in rows])
        fields.append(pa.field(n, kind, nullable=n not in ("case", "controller", "status", "meets_50mm", "wall_s"),
                               metadata={"unit": unit}))
    return pa.schema(fields)


def write_table(parquet_path, csv_path, rows) -> None:
    """The table as Parquet (pyarrow, :func:`table_schema`, nulls where a value is None) and CSV (empty cells).

    Parameters
    ----------
    parquet_path, csv_path : str or os.PathLike
        The files.
    rows : list of dict
        The table, one row per case (:func:`row`).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = columns(rows)
    schema = table_schema(rows)
    data = {n: [_arrow_value(r.get(n), schema.field(n).type) for r in rows] for n in names}
    with atomic_path(parquet_path) as tmp:
        pq.write_table(pa.Table.from_pydict(data, schema=schema), tmp)
    with atomic_path(csv_path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(names)
        for r in rows:
            w.writerow([_cell(r.get(n)) for n in names])


def write_outputs(out_dir, plan, rows, *, axes, ran: int, run_s: float, fig_format: str = "png") -> None:
    """results.parquet, results.csv, report.md and the heat maps, into ``out_dir`` as one set.

    Parameters
    ----------
    out_dir : str or os.PathLike
        The results folder (written into a hidden sibling, swapped in whole).
    plan : crane_mj.analysis.sweep.Plan
        The sweep.
    rows : list of dict
        The table, one row per case (:func:`row`).
    axes : (str, str) or None
        The heat maps' keys (None: no heat maps).
    ran : int
        Cases run now (the others read back).
    run_s : float
        Their wall time, s.
    fig_format : {"png", "svg", "pdf"}
        The heat maps' format (forces in kN, the table keeps N).
    """
    names = [n.replace(".png", f".{fig_format}") for n in OUTPUTS]
    with staged_folder(out_dir, names=names) as stage:
        write_table(stage / "results.parquet", stage / "results.csv", rows)
        drawn = []
        if axes is not None:
            from .sweep_plots import heatmap

            for name, title, unit, file in HEATMAPS:
                file = file.replace(".png", f".{fig_format}")
                # Forces drawn in kN (the table keeps N).
                scale, unit = (1e-3, "k" + unit) if unit.startswith("N") else (1.0, unit)
                heatmap(stage / file, plan, rows, axes, lambda r, n=name, s=scale: _scaled(_derived(r, n), s),
                        f"{title} [{unit}]", FAILURES)
                drawn.append((title, file))
        write_text(stage / "report.md", report(plan, rows, axes=axes, drawn=drawn, ran=ran, run_s=run_s))


# -- report ------------------------------------------------------------------------

def _value(x) -> str:
    return f"{x:.6g}" if isinstance(x, float) else show(x, 20)


def _share(k: int, n: int) -> str:
    return f"{100 * k / n:.0f} % ({k}/{n})" if n else "-"


def summary(plan, rows) -> list[dict]:
    """Per controller, how the sweep went.

    Parameters
    ----------
    plan : crane_mj.analysis.sweep.Plan
        The sweep.
    rows : list of dict
        The table, one row per case (:func:`row`).

    Returns
    -------
    list of dict
        Cases, how many meet +/- 50 mm, how many have no failure, the count
        of each failure, and the median and worst time to 50 mm of the cases
        that meet it (s).
    """
    out = []
    for name in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == name]
        times = [r["payload.time_to_50mm"] for r in mine if r["meets_50mm"]]
        out.append({"controller": name, "cases": len(mine), "meets_50mm": len(times),
                    "no_failure": sum(r["failure"] is None for r in mine),
                    **{f: sum(r["failure"] == f for r in mine) for f in FAILURES},
                    "median_time_to_50mm": statistics.median(times) if times else None,
                    "worst_time_to_50mm": max(times) if times else None})
    return out


def _distinct(rows, plan, get) -> str:
    return ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in dict.fromkeys(get(c.scenario) for c in plan.cases))


def report(plan, rows, *, axes, drawn, ran: int, run_s: float) -> str:
    """The sweep's report.md.

    Parameters
    ----------
    plan : crane_mj.analysis.sweep.Plan
        The sweep.
    rows : list of dict
        The table, one row per case (:func:`row`).
    axes : (str, str) or None
        The heat maps' keys.
    drawn : list of (str, str)
        The heat maps' titles and files.
    ran : int
        Cases run now.
    run_s : float
        Their wall time, s.

    Returns
    -------
    str
        Markdown.
    """
    n = len(rows)
    status = {s: sum(r["status"] == s for r in rows) for s in ("ok", "design failed", "diverged", "error")}
    lines = ["# Sweep", "",
             f"Scenario: {f'`{plan.source}`' if plan.source else 'the defaults (the thesis x-axis run)'}"
             + (f", with {', '.join(f'`--set {s}`' for s in plan.sets)}" if plan.sets else "") + ".", "",
             "Varied: " + "; ".join(f"`{v.key}` " + (f"over [{v.bounds[0]:g}, {v.bounds[1]:g}]" if v.bounds else
                                                     f"= {', '.join(_value(x) for x in v.values)}") for v in plan.varies)
             + f" ({plan.method}" + (f", {plan.samples} samples, seed {plan.seed}" if plan.method != "grid" else "") + ").",
             f"Controllers: {', '.join(LABELS.get(c, c) for c in plan.controllers)}.",
             f"Integrator: {_distinct(rows, plan, lambda s: s.sim.integrator)} at "
             f"{_distinct(rows, plan, lambda s: s.sim.timestep)} s steps; duration {_distinct(rows, plan, lambda s: s.sim.duration)} s.",
             f"{n} cases: {status['ok']} ran to the end, {status['diverged']} diverged, {status['error']} raised"
             + (f", {status['design failed']} could not design their controller" if status["design failed"] else "") + "; "
             f"{ran} run now in {run_s:.1f} s, {n - ran} kept from an earlier run (crane-mj {plan.version}).", "",
             "## What a buyer reads", "",
             "The share of the envelope (the cases of each controller) in which the payload ends within +/- 50 mm of the "
             "set point and stays there (**meets +/- 50 mm**), and in which it also ran to the end without asking its "
             "drive for more than the drive's force limit (**no failure**). Times are of the cases that meet +/- 50 mm.", "",
             "| controller | cases | meets +/- 50 mm | no failure | design failed | diverged | never within 50 mm | drive limit | "
             "raised | time to 50 mm median / worst s |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for s in summary(plan, rows):
        lines.append(f"| {LABELS.get(s['controller'], s['controller'])} | {s['cases']} | {_share(s['meets_50mm'], s['cases'])} | "
                     f"{_share(s['no_failure'], s['cases'])} | {s['design failed']} | {s['diverged']} | {s['never within 50 mm']} | "
                     f"{s['drive limit']} | {s['error']} | {fmt(s['median_time_to_50mm'])} / {fmt(s['worst_time_to_50mm'])} |")
    lines += ["", "## Heat maps", ""]
    if axes is None:
        lines.append("Heat maps need two varied keys with several numeric values; this sweep has fewer.")
    else:
        others = [k for k in plan.varied_keys if k not in axes]
        lines.append(f"Over `{axes[0]}` (across) and `{axes[1]}` (up), one panel per controller. "
                     + (f"Each cell is the worst case over {', '.join(f'`{k}`' for k in others)}; a cell fails if any of its "
                        "cases fails. " if others else "")
                     + "Hatched cells failed: " + ", ".join(f"{letter} {name}" for name, letter in FAILURES.items()) + ".")
        lines.append("")
        lines += [f"![{title}]({file})" for title, file in drawn]
    failed = [r for r in rows if r["failure"] in ("design failed", "diverged", "error")]
    if failed:
        lines += ["", "## Cases that diverged, raised or could not be designed", "", "| case | values | controller | at s | cause |", "|---|---|---|---|---|"]
        for r in failed[:20]:
            values = ", ".join(f"{k} = {show(r[k], 20)}" for k in plan.varied_keys)
            cause = (r["cause"] or "").replace("|", "/")
            lines.append(f"| {r['case']} | {values} | {r['controller']} | {fmt(r['diverged_time'])} | {show(cause, 160)} |")
        if len(failed) > 20:
            lines.append(f"| ... | {len(failed) - 20} more in results.csv | | | |")
    lines += ["", "The table: `results.parquet` and `results.csv`, one row per case in case order; `wall_s` is the only "
              "column that differs between two runs of the same sweep.", ""]
    return "\n".join(lines)

