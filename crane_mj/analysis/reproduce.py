"""`crane-mj reproduce`: the thesis's whole matrix on the MuJoCo model, with
the chattering-free SMC variants as extra rows; tables, plots, metrics."""

from __future__ import annotations

import collections
import sys
import time
from pathlib import Path

import numpy as np

from .. import scenario as scn
from .. import thesis
from ..scenario import presets
from ..errors import DivergenceError
from ..io import staged_folder, write_json, write_text
from ..plant import Plant, plant_from_scenario
from .kinematic import linear_angles, mujoco_angles
from .pool import WorkerPool, capped_jobs, sigterm_as_interrupt
from .simulate import simulate
from .sweep_engines import cached_model

CASE_TITLES = {"none": "No disturbance", "white": "White noise in the input path", "sine": "Sinusoid 1e4 N, 0.05 Hz in the input path"}
KINEMATIC_SECONDS = 10.0


NOISE_SEEDS = presets.NOISE_SEEDS


def _layer(controller, axis, case, opts, seed):
    return scn.thesis_preset(controller, axis, case, white_model=opts["white_model"], white_power=opts["white_power"],
                             white_sample_time=opts["white_sample_time"], white_std=opts["white_std"],
                             white_bandwidth=opts["white_bandwidth"], seed=seed, duration=opts["duration"])


def _simulate(sc):
    """A run on the worker's compiled model of its plant (the thesis's crane
    for all of them: compiling it is 20 ms, 6 % of a run; the sweep's cache,
    whose reuse gives the same figures as a fresh model, tests/test_sweep.py)."""
    return simulate(sc, model=cached_model(plant_from_scenario(sc)))


def run_matrix_entry(args):
    """One run of the thesis's matrix (a worker's task).

    Parameters
    ----------
    args : tuple
        (controller, axis, case, options, keep): the controller's name, "x" or
        "y", "none", "white" or "sine", :func:`reproduce`'s options, and whether
        to send the trajectory back.

    Returns
    -------
    tuple
        ((controller, axis, case), the axis's metrics, the signals a case
        figure draws (:func:`crane_mj.media.plots.axis_signals`), the
        Trajectory or None, the run's wall time s).

    Raises
    ------
    crane_mj.errors.DivergenceError
        Naming the run.
    """
    controller, axis, case, opts, keep = args
    t0 = time.perf_counter()
    layer = _layer(controller, axis, case, opts, opts["seed"])
    try:
        result = _simulate(scn.resolve((layer, f"preset {controller}/{axis}/{case}")))
    except DivergenceError as exc:
        raise DivergenceError(f"{controller}/{axis}/{case} {exc}", exc.time) from None
    tr = result.trajectory
    s = tr.axis(axis)
    signals = {k: s[k] for k in ("position", "velocity", "angle", "rate", "reference")}
    signals["force_command"] = tr.drive_force(axis)
    signals["t"] = tr.t
    return (controller, axis, case), result.metrics[axis], signals, result.trajectory if keep else None, time.perf_counter() - t0


def run_noise_entry(args):
    """One run of the white-noise distribution (a worker's task).

    Parameters
    ----------
    args : tuple
        (controller, axis, seed, options).

    Returns
    -------
    tuple
        ((controller, axis, seed), {"mse": m^2, "peak": m}, wall time s).
    """
    controller, axis, seed, opts = args
    t0 = time.perf_counter()
    layer = _layer(controller, axis, "white", opts, seed)
    try:
        m = _simulate(scn.resolve((layer, f"preset {controller}/{axis}/white seed {seed}"))).metrics[axis]
    except DivergenceError as exc:
        raise DivergenceError(f"{controller}/{axis}/white seed {seed} {exc}", exc.time) from None
    return (controller, axis, seed), {"mse": m["mse"], "peak": m["peak"]}, time.perf_counter() - t0


def noise_distribution(samples: dict, names) -> dict:
    """The white-noise distribution of each controller and axis.

    Parameters
    ----------
    samples : dict
        {(controller, axis, seed): {"mse": m^2, "peak": m}}.
    names : sequence of str
        The controllers, in the report's order.

    Returns
    -------
    dict
        {"controller/axis": {"seeds": [...], metric: {"median", "p10",
        "p90", "thesis", "thesis_percentile" (%), "samples"}}}, in the
        metric's unit.
    """
    out = {}
    for c in names:
        for a in ("x", "y"):
            seeds = sorted(seed for cc, aa, seed in samples if (cc, aa) == (c, a))
            if not seeds:
                continue
            entry = {"seeds": seeds}
            for metric in ("mse", "peak"):
                v = np.array([samples[(c, a, seed)][metric] for seed in seeds])
                ref = thesis.WHITE_NOISE.get((c, a), {}).get(metric)
                p10, med, p90 = (float(q) for q in np.percentile(v, [10, 50, 90]))
                entry[metric] = {"median": med, "p10": p10, "p90": p90, "thesis": ref,
                                 "thesis_percentile": None if ref is None else percentile_of(v, ref),
                                 "samples": [float(x) for x in v]}
            out[f"{c}/{a}"] = entry
    return out


def percentile_of(values, x) -> float:
    """Where ``x`` falls among ``values``.

    Parameters
    ----------
    values : array_like
        The sample.
    x : float
        The value (the thesis's figure).

    Returns
    -------
    float
        The percentage of ``values`` below ``x``, ties counting half, %.
    """
    v = np.asarray(values, dtype=float)
    return float(100.0 * (np.mean(v < x) + 0.5 * np.mean(v == x)))


def kinematic_check(out_dir: Path, seconds: float = KINEMATIC_SECONDS, fig_format: str = "png") -> dict:
    """The thesis's kinematic check (figures 3.2/3.3): its figures and figures of merit.

    Parameters
    ----------
    out_dir : pathlib.Path
        Where kinematic_theta_x and kinematic_theta_y go.
    seconds : float
        The check's length, s.
    fig_format : {"png", "svg", "pdf"}
        The figures' format.

    Returns
    -------
    dict
        seconds, max_abs_diff_theta_x_deg, max_abs_diff_theta_y_deg (the
        linear model against MuJoCo), theta_y_parts_1deg_at_s (s, or None),
        theta_y_at_parting_deg, slide_tracking_error_m.
    """
    plant = Plant()
    t, ax, ay, track = mujoco_angles(plant, seconds)
    lx, ly = linear_angles(plant.crane, t)
    from ..media.plots import kinematic_figure

    kinematic_figure(out_dir / f"kinematic_theta_x.{fig_format}", t, lx, ax, "theta_x")
    kinematic_figure(out_dir / f"kinematic_theta_y.{fig_format}", t, ly, ay, "theta_y")
    part = np.nonzero(np.abs(np.degrees(ay - ly)) > 1.0)[0]
    return {"seconds": seconds, "max_abs_diff_theta_x_deg": float(np.degrees(np.abs(ax - lx).max())),
            "max_abs_diff_theta_y_deg": float(np.degrees(np.abs(ay - ly).max())),
            "theta_y_parts_1deg_at_s": float(t[part[0]]) if len(part) else None,
            "theta_y_at_parting_deg": float(np.degrees(ay[part[0]])) if len(part) else None,
            "slide_tracking_error_m": track}


def _figure(args):
    from ..media.plots import case_figure

    path, runs, axis, title = args
    case_figure(path, runs, axis, title)
    return path


def _run_all(pool, tasks, noise_tasks, names, stage, duration, results, noise, show, ran, fig_format="png"):
    """Every run, each case's figure and the kinematic check on ``pool``;
    the check's figures of merit. Fills ``results`` {(controller, axis, case):
    (key, metrics, signals, trajectory, s)} and ``noise`` {(controller, axis,
    seed): {"mse", "peak"}}; calls ``ran()`` once the last run is in.

    A case's figure (about a second: its 1 kHz force lines) is submitted with
    priority as soon as the case's runs are in, so that it runs ahead of the
    runs still waiting instead of after all of them. The check (a 10 s run
    and two figures, the longest task) goes in before the last case's runs:
    those, short, even out the workers' ends, where last it left one worker
    idle for a second; the cases before it still find a diverging run first.
    """
    last = next(i for i, t in enumerate(tasks) if t[2] == tasks[-1][2])  # the last case's first run
    calls = {}
    for i, t in enumerate(tasks):
        if i == last:
            calls[pool.submit(kinematic_check, stage, min(KINEMATIC_SECONDS, duration), fig_format)] = "check"
        calls[pool.submit(run_matrix_entry, t)] = "matrix"
    calls.update({pool.submit(run_noise_entry, t): "noise" for t in noise_tasks})
    total = len(tasks) + len(noise_tasks)
    missing = collections.Counter((t[2], t[1]) for t in tasks)  # runs still out, per (case, axis)
    done, kinematic = 0, None
    for i, res in pool.results():
        kind = calls.get(i, "figure")
        if kind == "check":
            kinematic = res
        elif kind == "noise":
            done += 1
            key, m, sec = res
            noise[key] = m
            show(f"[{done:3d}/{total}] {'/'.join(key[:2])}/white seed {key[2]:<8d} {sec:5.2f} s")
        elif kind == "matrix":
            done += 1
            key, m, sig, traj, sec = res
            results[key] = res
            show(f"[{done:3d}/{total}] {'/'.join(key):28s} {sec:5.2f} s")
            controller, axis, case = key
            missing[(case, axis)] -= 1
            if not missing[(case, axis)]:
                runs = {c: results[(c, axis, case)][2] for c in names}
                title = f"{CASE_TITLES[case]}: {axis} axis (controllers designed on the x-axis model)"
                pool.submit(_figure, (stage / f"{case}_{axis}.{fig_format}", runs, axis, title), priority=True)
        if kind in ("matrix", "noise") and done == total:
            ran(pool.pending())
    return kinematic


def output_names(fig_format: str = "png") -> list[str]:
    """The files a reproduce run writes into its folder.

    Parameters
    ----------
    fig_format : {"png", "svg", "pdf"}
        The figures' format.

    Returns
    -------
    list of str
        report.md, metrics.json and the ten figures.
    """
    return ["report.md", "metrics.json", f"kinematic_theta_x.{fig_format}", f"kinematic_theta_y.{fig_format}",
            *(f"{case}_{axis}.{fig_format}" for case in scn.THESIS_CASES for axis in ("x", "y"))]


class _Progress:
    """One line per finished run on stderr; on a terminal, one line rewritten."""

    def __init__(self, on: bool):
        self.on, self.tty, self.open = on, on and sys.stderr.isatty(), False

    def __call__(self, text: str, *, final=False) -> None:
        if not self.on:
            return
        if self.tty and not final:
            print(f"\r{text}", end="", file=sys.stderr, flush=True)
            self.open = True
        else:
            print(f"\r{text}" if self.tty else text, file=sys.stderr, flush=True)
            self.open = False

    def close(self) -> None:
        """End a rewritten line, so that an error message starts on its own."""
        if self.open:
            print(file=sys.stderr, flush=True)
            self.open = False


def reproduce(out_dir, *, jobs=None, white_model="bandlimited", white_power=presets.WHITE_POWER,
              white_sample_time=presets.WHITE_SAMPLE_TIME, white_std=scn.WHITE_STD, white_bandwidth=scn.WHITE_BANDWIDTH,
              seed=0, noise_seeds=NOISE_SEEDS, duration=30.0, controllers=None, progress=True,
              keep_trajectories=False, fig_format="png") -> dict:
    """Run the thesis's matrix and write report.md, metrics.json and figures into ``out_dir``.

    The files are written into a hidden sibling folder that replaces
    ``out_dir`` only once all of them are there: a run that fails or is
    interrupted leaves the previous results as they were.

    Parameters
    ----------
    out_dir : str or os.PathLike
        The results folder.
    jobs : int or None
        Worker processes (None: every core).
    white_model : {"bandlimited", "filtered"}
        The white-noise case's noise (crane_mj.scenario.presets).
    white_power : float
        The band-limited noise's power, N^2 s.
    white_sample_time : float
        Its sample time, s.
    white_std : float
        The filtered noise's standard deviation, N.
    white_bandwidth : float
        Its bandwidth, Hz.
    seed : int
        The matrix's noise seed.
    noise_seeds : int
        The white-noise case runs again for seeds 0 to ``noise_seeds`` - 1 for
        the thesis's controllers, given as a distribution (0: none).
    duration : float
        Seconds per run (the thesis's 30).
    controllers : sequence of str or None
        The controllers (None: the thesis's and the extra ones).
    progress : bool
        Progress on stderr.
    keep_trajectories : bool
        Return every run's Trajectory.
    fig_format : {"png", "svg", "pdf"}
        The figures' format: png (at crane_mj.media.figures.DPI), svg or pdf;
        report.md links them. The report and metrics do not depend on it.

    Returns
    -------
    dict
        "metrics": {"controller/axis/case": the axis's metrics};
        "kinematic": :func:`kinematic_check`'s figures; "trajectories":
        {(controller, axis, case): Trajectory} where ``keep_trajectories``,
        else empty; "white_noise_distribution": :func:`noise_distribution`.
    """
    from ..media.figures import check_format

    fig_format = check_format(fig_format)
    names = controllers or (*scn.THESIS_CONTROLLERS, *scn.EXTRA_CONTROLLERS)
    opts = {"white_model": white_model, "white_power": white_power, "white_sample_time": white_sample_time,
            "white_std": white_std, "white_bandwidth": white_bandwidth, "seed": seed, "duration": duration,
            "noise_seeds": noise_seeds}
    tasks = [(c, a, case, opts, keep_trajectories) for case in scn.THESIS_CASES for a in ("x", "y") for c in names]
    keys = [(c, a, case) for c, a, case, _, _ in tasks]
    # The distribution's seeds, less the matrix's own (its white runs are reused).
    spread = [c for c in names if c in scn.THESIS_CONTROLLERS]
    noise_tasks = [(c, a, s, opts) for s in range(noise_seeds) if s != seed for a in ("x", "y") for c in spread]
    noise = {}
    jobs, note = capped_jobs(jobs, len(tasks) + len(noise_tasks))
    show = _Progress(progress)
    if note:
        show(f"crane-mj: {note}", final=True)
    results = {}
    t0 = time.perf_counter()

    def ran(left):
        show(f"ran {len(tasks) + len(noise_tasks)} runs in {time.perf_counter() - t0:.1f} s with {jobs} "
             f"process{'es' * (jobs != 1)}" + ("; plotting" if left else ""), final=True)

    with sigterm_as_interrupt(), staged_folder(out_dir, names=output_names(fig_format)) as stage:
        try:
            with WorkerPool(jobs) as pool:
                kinematic = _run_all(pool, tasks, noise_tasks, names, stage, duration, results, noise, show, ran,
                                     fig_format)
        finally:
            show.close()
        # Task order, not completion order: the same settings give the same bytes.
        metrics = {key: results[key][1] for key in keys}
        flat = {"/".join(key): m for key, m in metrics.items()}
        if noise_seeds and seed < noise_seeds:
            for c in spread:
                for a in ("x", "y"):
                    m = metrics[(c, a, "white")]
                    noise[(c, a, seed)] = {"mse": m["mse"], "peak": m["peak"]}
        spread_stats = noise_distribution(noise, spread)
        write_json(stage / "metrics.json", {"runs": flat, "white_noise_distribution": spread_stats,
                                            "kinematic_check": kinematic, "settings": opts})
        from .reproduce_report import render_report

        write_text(stage / "report.md", render_report(metrics, names, kinematic, opts, spread_stats,
                                                               fig_format=fig_format))
    trajectories = {key: results[key][3] for key in keys if results[key][3] is not None}
    if progress:
        print(f"wrote {out_dir}/report.md, metrics.json and {len(output_names()) - 2} plots in {time.perf_counter() - t0:.1f} s",
              file=sys.stderr)
    return {"metrics": flat, "kinematic": kinematic, "trajectories": trajectories, "white_noise_distribution": spread_stats}
