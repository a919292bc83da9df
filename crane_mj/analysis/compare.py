"""`crane-mj compare`: every controller on one scenario, with and without
input shaping, reported as a crane buyer reads it."""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from ..errors import DesignError, DivergenceError, UsageError
from ..io import staged_folder, write_json, write_text
from ..labels import COLORS, LABELS
from .metrics import STOP_SPEED
from .pool import WorkerPool, capped_jobs, sigterm_as_interrupt
from .simulate import simulate
from .tables import fmt

COMPARED = ("servo", "lqr", "lqr-pid", "lqr-smc", "smc-boundary", "smc-twisting", "planned", "mpc")
FEEDBACK = ("lqr", "lqr-pid", "lqr-smc", "smc-boundary", "smc-twisting")
#: Controllers that follow their own plan: the set point's shaping does not
#: reach them, so they run unshaped only.
PLANNING = ("planned", "mpc", "nmpc")


def chosen(controllers=None) -> tuple[str, ...]:
    """The controllers compare runs: ``controllers`` (built-in names of
    crane_mj.scenario.CONTROLLERS or factories, ``file.py:factory``) checked
    and without repeats, or COMPARED when None."""
    from ..scenario import CONTROLLERS
    from ..sim.design import is_factory_name

    if controllers is None:
        return COMPARED
    names = tuple(dict.fromkeys(c.strip() for c in controllers if c.strip()))
    if not names:
        raise UsageError("--controllers: give at least one controller name")
    for name in names:
        if name not in CONTROLLERS and not is_factory_name(name):
            raise UsageError(f"--controllers: unknown controller {name!r}; allowed: {', '.join(CONTROLLERS)} "
                             "or a factory, file.py:factory")
    return names


def _plannable(sc) -> bool:
    """Whether the planners can run: every moving axis's drive in force mode
    with speed and acceleration limits (what they plan within)."""
    for axis in ("x", "y"):
        d = sc.drive(axis)
        moves = getattr(sc.reference, axis) != getattr(sc.initial, axis)
        if moves and (d.mode != "force" or d.speed_limit is None or d.accel_limit is None):
            return False
    return not sc.reference.waypoints


def _runs(sc, shaped, chosen_names=COMPARED):
    """(controller, shaper) of every run of the main table, in order."""
    names = [n for n in chosen_names if n not in PLANNING or _plannable(sc)]
    return [(n, s) for n in names for s in (("none",) if n in PLANNING else ("none", shaped))]


def solve_stats(tr, period: float) -> dict | None:
    """The MPC's solve times over both axes (ms, wall clock): median, 99th
    percentile, max, how many took longer than ``period`` (s; the first,
    cold one of each axis has no deadline) and how many were dropped (the
    last plan held). None for a run without an MPC."""
    cols = [a for a in ("x", "y") if f"solve_ms_{a}" in tr.columns]
    if not cols:
        return None
    per_axis = [tr[f"solve_ms_{a}"][np.isfinite(tr[f"solve_ms_{a}"])] for a in cols]
    ms = np.concatenate(per_axis)
    return {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)), "max": float(ms.max()),
            "solves": int(len(ms)), "over_period": int(sum((m[1:] > 1e3 * period).sum() for m in per_axis)),
            "held": int(sum(tr[f"solve_held_{a}"].sum() for a in cols))}


def _estimators(sc, sensing) -> list[str]:
    """The estimators of ``--sensing`` to run beside the scenario's own, and
    the exact state if the scenario's is not it (the reference of the cost)."""
    from ..scenario import ESTIMATORS

    unknown = [e for e in sensing if e not in ESTIMATORS]
    if unknown:
        raise UsageError(f"unknown estimator {unknown[0]!r} in --sensing; allowed: {', '.join(ESTIMATORS)}")
    own = sc.sensing.estimator
    wanted = list(dict.fromkeys(sensing))
    if wanted and own != "perfect":
        wanted = ["perfect", *wanted]
    return [e for e in wanted if e != own]


def _sensing_report(sc, metrics, estimators, feedback=FEEDBACK) -> str:
    """The sensing table: each feedback controller on each estimate, its
    time to 50 mm against the exact state's, and the estimate's errors."""
    own = sc.sensing.estimator
    s = sc.sensing
    lines = ["## Sensing", "",
             f"Every feedback controller unshaped on each estimate (sensing as the scenario sets it: {s.sway_sensor} at "
             f"{s.sway_rate:g} Hz, {1e3 * s.sway_latency:g} ms late, {math.degrees(s.sway_noise):g} deg noise, "
             f"{100 * s.dropout:g} % lost, {100 * s.outlier:g} % outliers, {1e3 * s.encoder_resolution:g} mm encoders; "
             "the sensorless observer uses the encoders and the drive's force only). **vs exact** is the time to 50 mm "
             "over the exact state's. Errors are the estimate's against MuJoCo's state over the whole run: the sway "
             "angle (deg) and the payload's offset from the trolley (mm), RMS / peak, x and y.", "",
             "| controller | estimate | time to 50 mm s | vs exact | residual sway mm | angle error x / y deg | "
             "offset error x / y mm |", "|---|---|---|---|---|---|---|"]
    for name in feedback:
        exact = _sensed(metrics, name, "perfect", own)["payload"]["time_to_50mm"]
        for e in dict.fromkeys([own, *estimators]):
            m = _sensed(metrics, name, e, own)
            p, est = m["payload"], m.get("estimation")
            ratio = "-" if exact is None or p["time_to_50mm"] is None else f"{p['time_to_50mm'] / exact:.3f}"
            if est is None:
                errors = "- | -"
            else:
                errors = (" / ".join(f"{fmt(est[a]['angle_rms_deg'], 3)} rms {fmt(est[a]['angle_peak_deg'], 3)} peak" for a in "xy")
                          + " | " + " / ".join(f"{fmt(est[a]['offset_rms_mm'], 3)} rms {fmt(est[a]['offset_peak_mm'], 3)} peak"
                                                for a in "xy"))
            lines.append(f"| {LABELS.get(name, name)} | {e} | {fmt(p['time_to_50mm'])} | {ratio} | "
                         f"{fmt(p['residual_sway_mm'])} | {errors} |")
    return "\n".join(lines)


def _sensed(metrics, name, estimator, own):
    return metrics[(name, "none")] if estimator == own else metrics[(name, "none", estimator)]


def _run(args):
    from ..sim.design import with_factory

    sc, name, shaper, estimator = args
    one = with_factory(sc, name) if ":" in name else sc.with_controller(name)
    one = one.replace(shaping=one.shaping.replace(shaper=shaper))
    if estimator is not None:
        one = one.replace(sensing=one.sensing.replace(estimator=estimator))
    t0 = time.perf_counter()
    key = (name, shaper) if estimator is None else (name, shaper, estimator)
    try:
        result = simulate(one)
    except DesignError as exc:  # a row of its own; the other controllers run
        why = str(exc).removeprefix("controller design failed: ")
        return key, {"design_failed": why}, None, time.perf_counter() - t0
    except DivergenceError as exc:
        on = "" if estimator is None else f" on the {estimator} estimate"
        raise DivergenceError(f"{name} with shaper {shaper}{on} {exc}", exc.time) from None
    tr = result.trajectory
    metrics = result.metrics
    # Wall-clock solve times stay out of metrics.json (the same scenario gives the same bytes): the report has them.
    stats = solve_stats(tr, 1.0 / (one.controller.mpc_rate or 20.0))
    keep = slice(None, None, 10)
    c = tr.columns
    signals = {"t": tr.t[keep], "x": c["x"][keep], "y": c["y"][keep],
               "sway_mm": 1e3 * np.hypot(c["payload_dx"][keep], c["payload_dy"][keep]),
               "fx": tr.drive_force("x")[keep], "fy": tr.drive_force("y")[keep],
               "rope": c["rope_length"][keep], "ref_x": c["ref_x"][keep], "ref_y": c["ref_y"][keep]}
    if "est_theta_x" in c:  # a run on sensors: the sway, its estimate, and every sample the sensor took
        for axis in ("x", "y"):
            taken = np.isfinite(c[f"meas_theta_{axis}"])
            signals.update({f"theta_{axis}": c[f"theta_{axis}"][keep], f"est_theta_{axis}": c[f"est_theta_{axis}"][keep],
                            f"sample_t_{axis}": tr.t[taken], f"sample_{axis}": c[f"meas_theta_{axis}"][taken]})
    signals["solve_ms"] = stats
    return key, metrics, signals, time.perf_counter() - t0


def _optimum(sc):
    """The planner's own optimum T_opt (s) of the planned and MPC rows (their
    plan at the default fractions, objective "rest"): {"x": s, "y": s,
    "move": the slower}, or {"design_failed": why}."""
    from ..sim.run import controllers_for

    t0 = time.perf_counter()
    try:
        laws = controllers_for(sc.with_controller("planned"))
    except DesignError as exc:
        return ("T_opt",), {"design_failed": str(exc).removeprefix("controller design failed: ")}, None, 0.0
    per_axis = {axis: law.plan.optimum for axis, law in laws.items()}
    return ("T_opt",), {**per_axis, "move": max(per_axis.values())}, None, time.perf_counter() - t0


OUTPUTS = ("report.md", "metrics.json", "compare.png", "sensing.png")


def compare(sc, out_dir, *, jobs=None, shaper=None, progress=True, sensing=(), fig_format="png",
            controllers=None) -> dict:
    """Write report.md, metrics.json and the figures (compare, sensing) into ``out_dir``, as a
    set: they replace the folder's old ones only once all are written.

    ``sensing``: estimators (crane_mj.scenario.ESTIMATORS) to run every
    feedback controller on as well, unshaped, beside the exact state; the
    report adds their estimation errors and each one's cost against the
    exact state.

    Parameters
    ----------
    sc : Scenario
        The scenario; every controller runs on it.
    out_dir : str or os.PathLike
        The results folder.
    jobs : int or None
        Worker processes (None: every core).
    shaper : {"zv", "zvd", "ei"} or None
        The input shaper of the shaped column (None: the scenario's, else zvd).
    progress : bool
        Progress on stderr.
    sensing : sequence of str
        The estimators to add.
    fig_format : {"png", "svg", "pdf"}
        The figures' format (compare and sensing; PNG at 200 dpi), linked by
        report.md.
    controllers : sequence of str or None
        The controllers to compare (built-in names or factories,
        ``file.py:factory``; None: COMPARED). The planners ("planned",
        "mpc", "nmpc") run unshaped only, the others with and without the
        shaper.

    Returns
    -------
    dict
        {"controller/shaper[/estimator]": metrics} (SI units).
    """
    from ..media.figures import check_format
    from ..sim.design import load_factory

    fig_format = check_format(fig_format)  # png, svg or pdf: the figures' format, linked by the report
    shaped = shaper or (sc.shaping.shaper if sc.shaping.shaper != "none" else "zvd")
    sc.replace(shaping=sc.shaping.replace(shaper=shaped))  # a shaper the crane cannot take: one line before any run
    names = chosen(controllers)
    for name in names:  # a factory that does not load: one line before any run
        if ":" in name:
            load_factory(name)
    tasks = [(sc, name, s, None) for name, s in _runs(sc, shaped, names)]
    estimators = _estimators(sc, sensing)
    feedback = [n for n in FEEDBACK if n in names]
    if estimators and not feedback:
        raise UsageError(f"--sensing runs the feedback controllers on each estimate: --controllers has none of "
                         f"{', '.join(FEEDBACK)}")
    tasks += [(sc, name, "none", e) for e in estimators for name in feedback]
    keys = [(name, s) if e is None else (name, s, e) for _, name, s, e in tasks]
    calls = [(_run, t) for t in tasks]
    if _plannable(sc) and any(n in PLANNING for n in names):
        calls.append((_optimum, sc))
    calls.append((_margins_task, (sc, names)))  # designs again (IPOPT, the MPC's models): beside the runs, not after them
    jobs, note = capped_jobs(jobs, len(calls))
    if progress and note:
        print(f"crane-mj: {note}", file=sys.stderr)
    metrics, signals = {}, {}
    t0 = time.perf_counter()
    with sigterm_as_interrupt(), staged_folder(out_dir, names=[n.replace(".png", f".{fig_format}") for n in OUTPUTS]) as stage:
        with WorkerPool(jobs) as pool:
            for done, (_, (key, m, sig, sec)) in enumerate(pool.run(calls), 1):
                metrics[key] = m
                if sig is not None:
                    signals[key] = sig
                if progress:
                    on = f" on {key[2]}" if len(key) > 2 else ""
                    what = {("T_opt",): "the planner's optimum", ("margins",): "the margins table"}.get(
                        key, f"{key[0]} shaper {key[1]}{on}" if len(key) > 1 else "")
                    failed = " (design failed)" if "design_failed" in m else ""
                    print(f"[{done:2d}/{len(calls)}] {what}: {sec:.1f} s{failed}", file=sys.stderr, flush=True)
        optimum = metrics.pop(("T_opt",), None)
        margins = metrics.pop(("margins",))["text"]
        metrics = {key: metrics[key] for key in keys}  # task order: the same scenario gives the same bytes
        _plot(stage / f"compare.{fig_format}", signals, shaped, names)
        if estimators:
            _plot_sensing(stage / f"sensing.{fig_format}", signals, sc.sensing.estimator, estimators, feedback[0])
        flat = {"/".join(key): m for key, m in metrics.items()}
        extra = {} if optimum is None else {"plan_optimum_s": optimum}
        write_json(stage / "metrics.json", {"scenario": sc.to_json(), "runs": flat, **extra})
        text = _report(sc, metrics, shaped, _solve_signals(signals), optimum, names)
        text = text.replace("Scenario (resolved):", margins + "\n\nScenario (resolved):")
        if estimators:
            text = text.replace("Scenario (resolved):", _sensing_report(sc, metrics, estimators, feedback)
                                + f"\n\n![sensing](sensing.{fig_format})\n\nScenario (resolved):")
        write_text(stage / "report.md", text.replace("![comparison](compare.png)", f"![comparison](compare.{fig_format})"))
    if progress:
        print(f"wrote {out_dir}/report.md, metrics.json, compare.{fig_format} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return flat


def _solve_signals(signals):
    """The solve-time statistics of the MPC's row, else the NMPC's (None without either)."""
    for name in ("mpc", "nmpc"):
        stats = signals.get((name, "none"), {}).get("solve_ms")
        if stats:
            return stats
    return None


def _margins_task(args):
    """The margins table as a pool task: (("margins",), {"text": markdown}, None, s)."""
    t0 = time.perf_counter()
    return ("margins",), {"text": _margins_report(*args)}, None, time.perf_counter() - t0


def _margins_report(sc, chosen_names=COMPARED) -> str:
    """Each built-in design's margins on this scenario's linear model (crane_mj.analysis.analyze)."""
    from .analyze import margins_markdown

    names = list(dict.fromkeys(name for name, _ in _runs(sc, "none", chosen_names)))
    own = [n for n in names if ":" in n]
    text = margins_markdown(sc, [n for n in names if ":" not in n]) if len(own) < len(names) else ""
    text += "".join(f"\nNot analysed, {n}: a user's factory has no linear design to analyse." for n in own)
    return "Margins of each design on this scenario's linear model (`crane-mj analyze`, docs/analysis.md):\n\n" + text


def _report(sc, metrics, shaped, solve_ms=None, optimum=None, names=COMPARED) -> str:
    lines = ["# Controller comparison", "",
             "Every controller on the same scenario, without and with input shaping "
             f"(`{shaped}`, tuned on the pendulum frequency of the planned rope length). "
             "Figures at the payload: **time to 50 mm** is when the payload's horizontal position stays within "
             "+/- 50 mm of the final set point; **residual sway** is the payload's largest offset from the trolley "
             f"after the travel stops (bridge and trolley below {100 * STOP_SPEED:g} cm/s). Forces are what the drives deliver. "
             "The chattering index is the total variation of the force per second.", "",
             "| controller | shaper | time to 50 mm s | vs minimum | vs T_opt | stop s | residual sway mm | max sway mm | "
             "peak force x / y N | energy x + y J | chattering x / y N/s |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    t_min = _minimum_time(sc)
    t_opt = None if optimum is None else optimum.get("move")
    for name, s in _runs(sc, shaped, names):
        lines.append(_row(name, s, metrics[(name, s)], t_min, t_opt))
    failed = [f"{LABELS.get(k[0], k[0])}{'' if k[1] == 'none' else f' ({k[1]})'}" for k, m in metrics.items()
              if len(k) == 2 and "design_failed" in m]
    if failed:
        lines += ["", f"Could not be designed (the other controllers ran): {', '.join(failed)}."]
    lines += ["", _planning_note(sc, t_min, solve_ms, optimum, any(n in PLANNING for n in names))]
    lines += _notes(metrics, shaped)
    lines += ["", "Scenario (resolved):", "", "```", _toml_like(sc), "```", "", "![comparison](compare.png)", ""]
    return "\n".join(lines)


def _row(name, s, m, t_min, t_opt) -> str:
    """One run's row of the main table ("design failed: why" for a design that failed)."""
    label = LABELS.get(name, name)
    if "design_failed" in m:
        why = m["design_failed"].replace("|", "/")
        return f"| {label} | {s} | design failed: {why} | - | - | - | - | - | - | - | - |"
    p = m["payload"]
    t = p["time_to_50mm"]
    ratio = "-" if not t_min or t is None else f"{t / t_min:.3f}"
    vs_opt = "-" if not t_opt or t is None or name not in PLANNING else f"{t / t_opt:.3f}"
    return (f"| {label} | {s} | {fmt(t)} | {ratio} | {vs_opt} | {fmt(p['stop_time'])} | "
            f"{fmt(p['residual_sway_mm'])} | {fmt(p['max_sway_mm'])} | {fmt(m['x']['u_peak'])} / {fmt(m['y']['u_peak'])} | "
            f"{fmt(m['x']['energy'] + m['y']['energy'])} | {fmt(m['x']['u_total_variation'])} / {fmt(m['y']['u_total_variation'])} |")


def _notes(metrics, shaped) -> list[str]:
    """The open-loop, shaping and chattering notes, from the runs that were designed."""
    ok = {k: m for k, m in metrics.items() if "design_failed" not in m}
    out = []
    if ("servo", "none") in ok and ("servo", shaped) in ok:
        sv, svs = ok[("servo", "none")]["payload"], ok[("servo", shaped)]["payload"]
        out += ["", f"Open loop (the servo, no sway feedback) the residual sway is {fmt(sv['residual_sway_mm'])} mm unshaped "
                f"and {fmt(svs['residual_sway_mm'])} mm shaped: a shaper cancels the sway its own reference would excite, at "
                "the frequency it was tuned for, and nothing else (a gust, the friction it does not know, a servo that lags)."]
    fb = [n for n in FEEDBACK if (n, "none") in ok and (n, shaped) in ok]
    if fb:
        plain = [ok[(n, "none")]["payload"]["max_sway_mm"] for n in fb]
        with_shaper = [ok[(n, shaped)]["payload"]["max_sway_mm"] for n in fb]
        out += ["", f"With feedback, shaping lowers the largest sway during travel from {fmt(min(plain))}-{fmt(max(plain))} mm "
                f"to {fmt(min(with_shaper))}-{fmt(max(with_shaper))} mm at the cost of a later arrival."]
    if ("lqr-smc", "none") in ok and ("smc-boundary", "none") in ok:
        smc, bl = ok[("lqr-smc", "none")], ok[("smc-boundary", "none")]
        out += ["", f"Classic SMC chatters on the saturated drive: {fmt(smc['x']['u_total_variation'])} N/s on x against "
                f"{fmt(bl['x']['u_total_variation'])} N/s for the boundary-layer law on the same surface."]
    return out


def _minimum_time(sc) -> float | None:
    """The drive-limited minimum travel time (s), None where a moving axis has no limits."""
    from ..errors import UsageError
    from ..sim.planner import minimum_travel_time

    try:
        return minimum_travel_time(sc)
    except UsageError:
        return None


def _planning_note(sc, t_min, stats, optimum=None, planners=True) -> str:
    if t_min is None:
        return ("The drive-limited minimum travel time needs every moving axis's speed and acceleration limits; "
                "**vs minimum** is left out.")
    text = (f"**vs minimum** is the time to 50 mm over the drive-limited minimum travel time, {t_min:.2f} s: the longest "
            "of each moving axis's trapezoid at its drive's speed and acceleration limits (sway ignored; the hoist may "
            "still move when the payload arrives).")
    if not planners:
        return text
    if not _plannable(sc):
        return text + " The planner and the MPC need force-mode drives with speed and acceleration limits and one move: not run."
    if optimum and "move" in optimum:
        per_axis = ", ".join(f"{a} {optimum[a]:.2f} s" for a in ("x", "y") if optimum.get(a))
        text += (f" **vs T_opt** is the planned and MPC rows' time over the planner's own optimum, T_opt = "
                 f"{optimum['move']:.2f} s (per axis {per_axis}): the shortest rest-to-rest move of the optimal-control "
                 "problem with the drive's lag, the friction and the plan's shares of the limits.")
    elif optimum:
        text += f" The planner found no move ({optimum['design_failed']}): **vs T_opt** is left out."
    if stats:
        text += (f" MPC solve time per tick (both axes, {stats['solves']} solves, this machine, wall clock): median "
                 f"{stats['median']:.2f} ms, 99th percentile {stats['p99']:.2f} ms, max {stats['max']:.2f} ms; "
                 f"{stats['over_period']} took longer than the control period, {stats['held']} were dropped "
                 "(the last plan held).")
    return text


def _toml_like(sc) -> str:
    out = []
    for section, table in sc.to_mapping().items():
        out.append(f"[{section}]")
        out += [f"{k} = {v!r}" for k, v in table.items()]
    return "\n".join(out)


def _plot(path, signals, shaped, names=COMPARED):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..labels import LINESTYLES, MARKERS
    from ..media.figures import KILO, save

    fig, axes = plt.subplots(4, 2, figsize=(11, 10), constrained_layout=True, sharex=True)
    for col, s in enumerate(("none", shaped)):
        for name in names:
            if (name, s) not in signals:  # the planners run unshaped only, where they can run
                continue
            sig = signals[(name, s)]
            # Classic SMC's chattering force would hide the others: draw it underneath.
            kw = {"color": COLORS.get(name, "tab:gray"), "lw": 1.0, "label": LABELS.get(name, name),
                  "zorder": 1 if name == "lqr-smc" else 2}
            if name in MARKERS:  # the sliding-mode laws lie on one another: hollow markers tell them apart
                kw.update(marker=MARKERS[name], markevery=(0.05 * list(MARKERS).index(name), 0.1), ms=4, mfc="none")
            axes[0, col].plot(sig["t"], sig["x"], **kw)
            axes[0, col].plot(sig["t"], sig["y"], ls="--", **{**kw, "label": None})
            styled = {**kw, "ls": LINESTYLES.get(name, "-")}  # and dashes or dots where a dash means nothing
            axes[1, col].plot(sig["t"], sig["sway_mm"], **styled)
            axes[2, col].plot(sig["t"], sig["fx"] / KILO, **styled)
            axes[3, col].plot(sig["t"], sig["fy"] / KILO, **styled)
        axes[0, col].set_title(f"shaper: {s}")
        axes[1, col].axhline(50, color="k", lw=0.6, ls=":")
    for row, label in enumerate(("x (solid), y (dashed) [m]", "payload offset from trolley [mm]", "drive force x [kN]", "drive force y [kN]")):
        axes[row, 0].set_ylabel(label)
        for col in range(2):
            axes[row, col].grid(alpha=0.3)
    axes[1, 0].set_yscale("symlog", linthresh=50)
    axes[1, 1].set_yscale("symlog", linthresh=50)
    axes[1, 0].legend(fontsize=8)  # the sway panel's: it shows each law's line style and marker
    for col in range(2):
        axes[3, col].set_xlabel("t [s]")
    save(fig, path)
    plt.close(fig)


def _plot_sensing(path, signals, own, estimators, name="lqr"):
    """One feedback controller's (LQR's by default) sway on each estimate: MuJoCo's, the estimate it acted on, and the
    sway sensor's samples, on the same axes (deg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..media.figures import save

    runs = [(e, signals[(name, "none")] if e == own else signals[(name, "none", e)])
            for e in dict.fromkeys([own, *estimators])]
    runs = [(e, sig) for e, sig in runs if "est_theta_x" in sig]
    fig, axes = plt.subplots(2, len(runs), figsize=(5.5 * len(runs), 6), constrained_layout=True, sharex=True,
                             squeeze=False)
    for col, (e, sig) in enumerate(runs):
        for row, axis in enumerate(("x", "y")):
            ax = axes[row, col]
            ax.plot(sig["t"], np.degrees(sig[f"theta_{axis}"]), color="k", lw=1.2, label="MuJoCo")
            ax.plot(sig["t"], np.degrees(sig[f"est_theta_{axis}"]), color="tab:red", lw=1.0, ls="--", label=f"{e} estimate")
            if len(sig[f"sample_{axis}"]):
                ax.plot(sig[f"sample_t_{axis}"], np.degrees(sig[f"sample_{axis}"]), ".", color="tab:blue", ms=2,
                        label="sensor samples")
            ax.set_title(f"{LABELS.get(name, name)} on the {e} estimate: theta_{axis}")
            ax.set_ylabel("sway [deg]")
            ax.grid(alpha=0.3)
        axes[0, col].legend(fontsize=8)
        axes[1, col].set_xlabel("t [s]")
    save(fig, path)
    plt.close(fig)

