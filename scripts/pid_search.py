"""Search the LQR-PID structures for the thesis's lost block diagram.

Every structure x EnI rule of controllers/pid_structures.py (and the
derivative on the measurement instead of the error, c = 0, for the best) is
run against all fourteen of the thesis's LQR-PID figures: no disturbance x/y
(rise, settling, overshoot, MSE), sinusoid x/y (MSE), band-limited white
noise x/y (median MSE and peak over the seeds, the noise of
crane_mj.scenario.presets). The search runs on the exact linear model with a
1 kHz zero-order hold (crane_mj.analysis.linear: the thesis's own
experiment, about 0.1 s a run); the best few are then run again on MuJoCo.

Fit measure: the root mean square of the fourteen relative differences
(ours - thesis) / thesis, a figure that does not exist (a run that never
settles) counting as 1. It weighs the figures equally whatever their unit.

    python scripts/pid_search.py [--seeds 40] [--confirm 3] [--mujoco-seeds 20] [--out docs/pid_search.md]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from crane_mj import controllers as ctl  # noqa: E402
from crane_mj import thesis  # noqa: E402
from crane_mj.analysis.reproduce import percentile_of  # noqa: E402
from crane_mj.analysis.linear import linear_metrics, run_linear  # noqa: E402
from crane_mj.controllers.pid_structures import ENI_RULES, STRUCTURES  # noqa: E402
from crane_mj.io import write_text  # noqa: E402
from crane_mj.plant.analytic import axis_matrices  # noqa: E402
from crane_mj.scenario import CraneParams  # noqa: E402
from crane_mj.scenario import presets  # noqa: E402
from crane_mj.sim.disturbance import bandlimited_noise, sinusoid  # noqa: E402

DURATION, DT = 30.0, 1e-3
N = int(round(DURATION / DT)) + 1
#: The fourteen figures: (case, axis, metric).
FIGURES = ([("none", a, m) for a in "xy" for m in ("rise_time", "settling_time", "overshoot", "mse")]
           + [("sine", a, "mse") for a in "xy"] + [("white", a, m) for a in "xy" for m in ("mse", "peak")])
SHORT = {"rise_time": "rise", "settling_time": "settle", "overshoot": "os", "mse": "MSE", "peak": "peak"}


def thesis_figure(case, axis, metric) -> float:
    return thesis.RESULTS[case][("lqr-pid", axis)][metric]


def fit_measure(figures: dict) -> float:
    """RMS of the relative differences to the thesis (a missing figure counts 1)."""
    rel = [1.0 if figures[f] is None else (figures[f] - thesis_figure(*f)) / thesis_figure(*f) for f in FIGURES]
    return float(math.sqrt(np.mean(np.square(rel))))


def linear_figures(design, seeds) -> dict:
    """The fourteen figures of ``design`` (a Controller) on the linear model, and the noise runs' samples."""
    p = CraneParams()
    t = np.arange(N) * DT
    sine = sinusoid(t, amplitude=thesis.SINE_AMPLITUDE, frequency=thesis.SINE_FREQUENCY)
    out, samples = {}, {}
    for axis in "xy":
        A, B = axis_matrices(p, axis)
        m = linear_metrics(run_linear(design, A, B, duration=DURATION, dt=DT))
        for metric in ("rise_time", "settling_time", "overshoot", "mse"):
            out[("none", axis, metric)] = m[metric]
        out[("sine", axis, "mse")] = linear_metrics(run_linear(design, A, B, duration=DURATION, dt=DT,
                                                               disturbance=sine))["mse"]
        runs = [linear_metrics(run_linear(design, A, B, duration=DURATION, dt=DT, disturbance=noise(s))) for s in seeds]
        for metric in ("mse", "peak"):
            samples[(axis, metric)] = np.array([r[metric] for r in runs])
            out[("white", axis, metric)] = float(np.median(samples[(axis, metric)]))
    return out, samples


def noise(seed):
    return bandlimited_noise(N, DT, power=presets.WHITE_POWER, sample_time=presets.WHITE_SAMPLE_TIME, seed=seed)


def candidates():
    """(label, options) of every structure and EnI rule."""
    return [(f"{s} / {e}", {"structure": s, "eni": e}) for s in STRUCTURES for e in ENI_RULES]


def on_measurement(loops):
    """Table 3.2 with every derivative on the measurement (c = 0)."""
    return tuple(dataclasses.replace(g, c=0.0) for g in loops)


def mujoco_figures(options, seeds, jobs) -> dict:
    """The same figures on MuJoCo (RK4, 1 ms) through the reproduction's presets and worker pool."""
    from crane_mj.analysis.pool import WorkerPool, capped_jobs

    tasks = [(axis, case, seed, options) for axis in "xy" for case, seed in [("none", 0), ("sine", 0)]
             + [("white", s) for s in seeds]]
    jobs, _ = capped_jobs(jobs, len(tasks))
    res = {}
    with WorkerPool(jobs) as pool:
        for i, m in pool.run([(_mujoco_run, *t) for t in tasks]):
            res[i] = m
    out = {}
    for axis in "xy":
        for i, (a, case, seed, _) in enumerate(tasks):
            if a != axis or case == "white":
                continue
            keys = ("rise_time", "settling_time", "overshoot", "mse") if case == "none" else ("mse",)
            for metric in keys:
                out[(case, axis, metric)] = res[i][metric]
        for metric in ("mse", "peak"):
            out[("white", axis, metric)] = float(np.median([res[i][metric] for i, t in enumerate(tasks)
                                                            if t[0] == axis and t[1] == "white"]))
    return out


def _mujoco_run(axis, case, seed, options):
    from crane_mj import scenario as scn
    from crane_mj.analysis.simulate import simulate

    layer = scn.thesis_preset("lqr-pid", axis, case, seed=seed, options=options)
    return simulate(scn.resolve((layer, "pid search"))).metrics[axis]


def _row(rank, label, figures, samples=None) -> str:
    cells = []
    for f in FIGURES:
        v = figures[f]
        cell = "-" if v is None else f"{v:.4f}"
        if samples is not None and f[0] == "white":
            cell += f" ({percentile_of(samples[(f[1], f[2])], thesis_figure(*f)):.0f} %)"
        cells.append(cell)
    return f"| {rank} | {label} | " + " | ".join(cells) + f" | {fit_measure(figures):.3f} |"


def _header() -> list[str]:
    names = [f"{c} {a} {SHORT[m]}" for c, a, m in FIGURES]
    return ["| rank | structure / EnI | " + " | ".join(names) + " | distance |", "|---|---|" + "---|" * (len(FIGURES) + 1),
            "| | thesis | " + " | ".join(f"{thesis_figure(*f):.4f}" for f in FIGURES) + " | 0 |"]


def _shipped(ranked, confirmed) -> str:
    """What ``lqr-pid`` ships (its design's defaults) against the ranking, in a sentence."""
    import inspect

    sig = inspect.signature(ctl.lqr_pid).parameters
    default = {"structure": sig["structure"].default, "eni": sig["eni"].default}
    label = f"{default['structure']} / {default['eni']}"
    lin = [r[1] for r in ranked]
    muj = [r[1] for r in sorted(confirmed, key=lambda r: r[0])]
    where = f"{lin.index(label) + 1} of {len(lin)} on the linear model"
    if label in muj:
        where += f", {muj.index(label) + 1} of the {len(muj)} run on MuJoCo"
    return (f"`lqr-pid` ships **{label}** (the defaults of `crane_mj.controllers.lqr_pid`): ranked {where}; "
            "the others are its `structure` and `eni` options.")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=40, help="noise seeds per axis on the linear model (default 40)")
    ap.add_argument("--confirm", type=int, default=3, help="the best this many again on MuJoCo (default 3)")
    ap.add_argument("--mujoco-seeds", type=int, default=20, help="noise seeds per axis on MuJoCo (default 20)")
    ap.add_argument("--jobs", type=int, default=1, help="processes for the MuJoCo runs (default 1)")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "docs" / "pid_search.md"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    Ax, Bx = axis_matrices(CraneParams(), "x")
    K, _ = ctl.lqr_gain(Ax, Bx)
    seeds = range(args.seeds)
    ranked = []
    for label, opts in candidates():
        figs, samples = linear_figures(ctl.LQRPID(K, ctl.THESIS_PID, **opts), seeds)
        ranked.append((fit_measure(figs), label, opts, figs, samples))
        print(f"{label:28s} distance {ranked[-1][0]:.3f}  ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    ranked.sort(key=lambda r: r[0])
    best = ranked[0]
    figs, samples = linear_figures(ctl.LQRPID(K, on_measurement(ctl.THESIS_PID), **best[2]), seeds)
    c0 = (fit_measure(figs), best[1] + ", D on measurement (c = 0)", best[2], figs, samples)
    lqr_figs, lqr_samples = linear_figures(ctl.LQR(K), seeds)

    confirmed = []
    for dist, label, opts, _, _ in ranked[:args.confirm]:
        figs = mujoco_figures(opts, range(args.mujoco_seeds), args.jobs)
        confirmed.append((fit_measure(figs), label, figs))
        print(f"MuJoCo {label:21s} distance {confirmed[-1][0]:.3f}  ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)

    today = next(r for r in ranked if r[2] == {"structure": "cascade", "eni": "force"})
    lines = ["# LQR-PID: which structure fits the thesis's figures", "",
             "Generated by `python scripts/pid_search.py` "
             f"(--seeds {args.seeds} --confirm {args.confirm} --mujoco-seeds {args.mujoco_seeds}); "
             "the structures and EnI rules are those of `controllers/pid_structures.py`, each with Table 3.2's gains "
             "and the LQR gains of eq. 3.14, designed on the x-axis model and used unchanged on y.", "",
             "Runs: a 1 m step from rest, 30 s, on the exact linear model with a 1 kHz zero-order hold (the thesis's "
             "Simulink experiment); no disturbance, the 1e4 N 0.05 Hz sinusoid, and band-limited white noise "
             f"(power {presets.WHITE_POWER:.3g} N^2 s, sample time {presets.WHITE_SAMPLE_TIME:g} s, seeds 0-{args.seeds - 1}; "
             "the white-noise cells are medians over the seeds, with the percentile at which the thesis's figure "
             "falls among them).", "",
             "Distance: the root mean square of the fourteen relative differences (ours - thesis) / thesis, a figure "
             "that does not exist (a run that never settles) counting as 1. Smaller is better; every figure weighs "
             "the same whatever its unit.", "",
             "## Linear model", "", *_header()]
    for i, (dist, label, opts, figs, samples) in enumerate(ranked, 1):
        lines.append(_row(i, label, figs, samples))
    lines.append(_row("-", c0[1], c0[3], c0[4]))
    lines.append(_row("-", "LQR alone (for scale)", lqr_figs, lqr_samples))
    lines += ["", f"The derivative on the measurement (c = 0) changes nothing "
              f"({'the same distance' if abs(c0[0] - best[0]) < 1e-12 else f'distance {c0[0]:.3f} against {best[0]:.3f}'}): "
              "Table 3.2 puts a derivative only on the angle loop, whose reference is zero, so c r - y = -y either way; "
              "the set-point weights b and c are 1 in Table 3.2 and enter nowhere else.", "",
              "## The best on MuJoCo", "",
              f"The best {args.confirm} again on the MuJoCo crane (RK4, 1 ms; the reproduction's presets; "
              f"noise seeds 0-{args.mujoco_seeds - 1}):", "", *_header()]
    for i, (dist, label, figs) in enumerate(sorted(confirmed, key=lambda r: r[0]), 1):
        lines.append(_row(i, label, figs))
    miss = max(((abs((best[3][f] or 0) - thesis_figure(*f)) / thesis_figure(*f), f) for f in FIGURES))
    lines += ["", "## Verdict", "",
              f"Best: **{best[1]}** at distance {best[0]:.3f} on the linear model; the structure shipped before the "
              f"search (cascade / force) is at {today[0]:.3f}. "
              + ("No structure reaches the thesis's numbers (within 5 % on every figure): the best "
                 if miss[0] > 0.05 else "The best is within 5 % of every figure; it ")
              + f"misses most on {miss[1][0]} {miss[1][1]} {SHORT[miss[1][2]]} ({best[3][miss[1]]:.4f} against "
              f"{thesis_figure(*miss[1]):.4f}, {100 * miss[0]:.0f} %).", "", _shipped(ranked, confirmed), "",
              f"Took {time.perf_counter() - t0:.0f} s.", ""]
    write_text(Path(args.out), "\n".join(lines))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
