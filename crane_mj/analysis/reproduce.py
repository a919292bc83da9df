"""`crane-mj reproduce`: the thesis's whole matrix on the MuJoCo model, with
the chattering-free SMC variants as extra rows; tables, plots, metrics."""

from __future__ import annotations

import concurrent.futures as cf
import os
import sys
import time
from pathlib import Path

import numpy as np

from .. import scenario as scn
from ..errors import DivergenceError
from ..io import write_json, write_text
from ..plant import Plant
from .kinematic import linear_angles, mujoco_angles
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


def kinematic_check(out_dir: Path) -> dict:
    """The thesis's kinematic check (figures 3.2/3.3): its figures into ``out_dir`` and its figures of merit."""
    plant = Plant()
    t, ax, ay, track = mujoco_angles(plant, KINEMATIC_SECONDS)
    lx, ly = linear_angles(plant.crane, t)
    from ..media.plots import kinematic_figure

    kinematic_figure(out_dir / "kinematic_theta_x.png", t, lx, ax, "theta_x")
    kinematic_figure(out_dir / "kinematic_theta_y.png", t, ly, ay, "theta_y")
    part = np.nonzero(np.abs(np.degrees(ay - ly)) > 1.0)[0]
    return {"seconds": KINEMATIC_SECONDS, "max_abs_diff_theta_x_deg": float(np.degrees(np.abs(ax - lx).max())),
            "max_abs_diff_theta_y_deg": float(np.degrees(np.abs(ay - ly).max())),
            "theta_y_parts_1deg_at_s": float(t[part[0]]) if len(part) else None,
            "theta_y_at_parting_deg": float(np.degrees(ay[part[0]])) if len(part) else None,
            "slide_tracking_error_m": track}


def _figure(args):
    from ..media.plots import case_figure

    path, runs, axis, title = args
    case_figure(path, runs, axis, title)
    return path


def reproduce(out_dir, *, jobs=None, white_std=scn.WHITE_STD, white_bandwidth=scn.WHITE_BANDWIDTH, seed=0,
              duration=30.0, controllers=None, progress=True, keep_trajectories=False) -> dict:
    """Run the matrix and write report.md, metrics.json and PNGs into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    jobs = jobs or os.cpu_count() or 1
    names = controllers or (*scn.THESIS_CONTROLLERS, *scn.EXTRA_CONTROLLERS)
    opts = {"white_std": white_std, "white_bandwidth": white_bandwidth, "seed": seed, "duration": duration}
    tasks = [(c, a, case, opts, keep_trajectories) for case in scn.THESIS_CASES for a in ("x", "y") for c in names]
    metrics, signals, trajectories = {}, {}, {}
    t0 = time.perf_counter()
    with cf.ProcessPoolExecutor(max_workers=jobs) as pool:
        kin = pool.submit(kinematic_check, out_dir)
        futures = [pool.submit(run_matrix_entry, t) for t in tasks]
        for done, fut in enumerate(cf.as_completed(futures), 1):
            key, m, sig, traj, sec = fut.result()
            metrics[key], signals[key] = m, sig
            if traj is not None:
                trajectories[key] = traj
            if progress:
                end = "" if sys.stderr.isatty() else "\n"
                print(f"\r[{done:2d}/{len(tasks)}] {'/'.join(key):28s} {sec:5.2f} s", end=end, file=sys.stderr, flush=True)
        if progress:
            print(f"\rran {len(tasks)} runs in {time.perf_counter() - t0:.1f} s with {jobs} processes; plotting", file=sys.stderr)
        figs = []
        for case in scn.THESIS_CASES:
            for axis in ("x", "y"):
                runs = {c: signals[(c, axis, case)] for c in names}
                title = f"{CASE_TITLES[case]}: {axis} axis (controllers designed on the x-axis model)"
                figs.append(pool.submit(_figure, (out_dir / f"{case}_{axis}.png", runs, axis, title)))
        for f in figs:
            f.result()
        kinematic = kin.result()
    flat = {f"{c}/{a}/{case}": m for (c, a, case), m in metrics.items()}
    write_json(out_dir / "metrics.json", {"runs": flat, "kinematic_check": kinematic, "settings": opts})
    from .reproduce_report import render_report

    write_text(out_dir / "report.md", render_report(metrics, names, kinematic, opts))
    if progress:
        print(f"wrote {out_dir}/report.md, metrics.json and {len(figs) + 2} plots in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return {"metrics": flat, "kinematic": kinematic, "trajectories": trajectories}
