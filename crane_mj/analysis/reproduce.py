"""`crane-mj reproduce`: the thesis's whole matrix on the MuJoCo model, with
the chattering-free SMC variants as extra rows; tables, plots, metrics."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from .. import scenario as scn
from ..errors import DivergenceError
from ..io import staged_folder, write_json, write_text
from ..plant import Plant
from .kinematic import linear_angles, mujoco_angles
from .pool import WorkerPool, capped_jobs, sigterm_as_interrupt
from .simulate import simulate

CASE_TITLES = {"none": "No disturbance", "white": "White noise in the input path", "sine": "Sinusoid 1e4 N, 0.05 Hz in the input path"}
KINEMATIC_SECONDS = 10.0


def run_matrix_entry(args):
    controller, axis, case, opts, keep = args
    t0 = time.perf_counter()
    layer = scn.thesis_preset(controller, axis, case, white_std=opts["white_std"], white_bandwidth=opts["white_bandwidth"],
                              seed=opts["seed"], duration=opts["duration"])
    try:
        result = simulate(scn.resolve((layer, f"preset {controller}/{axis}/{case}")))
    except DivergenceError as exc:
        raise DivergenceError(f"{controller}/{axis}/{case} {exc}", exc.time) from None
    tr = result.trajectory
    s = tr.axis(axis)
    signals = {k: s[k] for k in ("position", "velocity", "angle", "rate", "reference")}
    signals["force_command"] = tr.drive_force(axis)
    signals["t"] = tr.t
    return (controller, axis, case), result.metrics[axis], signals, result.trajectory if keep else None, time.perf_counter() - t0


def kinematic_check(out_dir: Path, seconds: float = KINEMATIC_SECONDS) -> dict:
    """The thesis's kinematic check (figures 3.2/3.3): its figures into ``out_dir`` and its figures of merit."""
    plant = Plant()
    t, ax, ay, track = mujoco_angles(plant, seconds)
    lx, ly = linear_angles(plant.crane, t)
    from ..media.plots import kinematic_figure

    kinematic_figure(out_dir / "kinematic_theta_x.png", t, lx, ax, "theta_x")
    kinematic_figure(out_dir / "kinematic_theta_y.png", t, ly, ay, "theta_y")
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


def output_names() -> list[str]:
    """The files a reproduce run writes into its folder."""
    return ["report.md", "metrics.json", "kinematic_theta_x.png", "kinematic_theta_y.png",
            *(f"{case}_{axis}.png" for case in scn.THESIS_CASES for axis in ("x", "y"))]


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


def reproduce(out_dir, *, jobs=None, white_std=scn.WHITE_STD, white_bandwidth=scn.WHITE_BANDWIDTH, seed=0,
              duration=30.0, controllers=None, progress=True, keep_trajectories=False) -> dict:
    """Run the matrix and write report.md, metrics.json and PNGs into ``out_dir``.

    The files are written into a hidden sibling folder that replaces
    ``out_dir`` only once all of them are there: a run that fails or is
    interrupted leaves the previous results as they were.
    """
    names = controllers or (*scn.THESIS_CONTROLLERS, *scn.EXTRA_CONTROLLERS)
    opts = {"white_std": white_std, "white_bandwidth": white_bandwidth, "seed": seed, "duration": duration}
    tasks = [(c, a, case, opts, keep_trajectories) for case in scn.THESIS_CASES for a in ("x", "y") for c in names]
    keys = [(c, a, case) for c, a, case, _, _ in tasks]
    jobs, note = capped_jobs(jobs, len(tasks))
    show = _Progress(progress)
    if note:
        show(f"crane-mj: {note}", final=True)
    results = {}
    t0 = time.perf_counter()
    with sigterm_as_interrupt(), staged_folder(out_dir, names=output_names()) as stage:
        try:
            with WorkerPool(jobs) as pool:
                # The kinematic check last: a run that diverges is found before it.
                calls = [(run_matrix_entry, t) for t in tasks] + [(kinematic_check, stage, min(KINEMATIC_SECONDS, duration))]
                done = 0
                for i, res in pool.run(calls):
                    if i == len(tasks):
                        kinematic = res
                        continue
                    key, m, sig, traj, sec = res
                    results[key] = res
                    done += 1
                    show(f"[{done:2d}/{len(tasks)}] {'/'.join(key):28s} {sec:5.2f} s")
                show(f"ran {len(tasks)} runs in {time.perf_counter() - t0:.1f} s with {jobs} process{'es' * (jobs != 1)}; "
                     "plotting", final=True)
                figs = []
                for case in scn.THESIS_CASES:
                    for axis in ("x", "y"):
                        runs = {c: results[(c, axis, case)][2] for c in names}
                        title = f"{CASE_TITLES[case]}: {axis} axis (controllers designed on the x-axis model)"
                        figs.append((_figure, (stage / f"{case}_{axis}.png", runs, axis, title)))
                pool.map(figs)
        finally:
            show.close()
        # Task order, not completion order: the same settings give the same bytes.
        metrics = {key: results[key][1] for key in keys}
        flat = {"/".join(key): m for key, m in metrics.items()}
        write_json(stage / "metrics.json", {"runs": flat, "kinematic_check": kinematic, "settings": opts})
        from .reproduce_report import render_report

        write_text(stage / "report.md", render_report(metrics, names, kinematic, opts))
    trajectories = {key: results[key][3] for key in keys if results[key][3] is not None}
    if progress:
        print(f"wrote {out_dir}/report.md, metrics.json and {len(figs) + 2} plots in {time.perf_counter() - t0:.1f} s",
              file=sys.stderr)
    return {"metrics": flat, "kinematic": kinematic, "trajectories": trajectories}
