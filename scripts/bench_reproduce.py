"""`crane-mj reproduce` against its floor: the bare C step cost of its runs.

In one process: first the bare MuJoCo step on the thesis's model (RK4 at
1 ms, the 30 s runs' own compiled model: a free swing from 2 deg of sway on
both axes, all 30 000 steps in one ``mj_step(..., nstep)`` call, no Python
per step; best of --repeats), then ``crane-mj reproduce`` itself as the user
runs it (a fresh interpreter: start-up included), for --noise-seeds 0 (the
30-run matrix) and the default (72 runs). The floor is what the simulations
alone would take on every core with no overhead at all:

    floor = runs x steps per run x bare step cost / cores

(the issue's definition: the kinematic check, the figures, the designs and
the report are all above it). The designs' Riccati memo is a fresh one,
filled beforehand: every timed run finds its designs there. This machine is shared: the load average is
printed beside each figure; compare figures taken at a low one.
Run: python scripts/bench_reproduce.py [--repeats 5] [--out DIR]
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time

import mujoco

from crane_mj import scenario as scn
from crane_mj.analysis.pool import cpu_count
from crane_mj.plant import CraneState, build_model, plant_from_scenario
from crane_mj.scenario import presets
from crane_mj.scenario import resolve

MATRIX_RUNS = len(scn.THESIS_CASES) * 2 * (len(scn.THESIS_CONTROLLERS) + len(scn.EXTRA_CONTROLLERS))


def bare_step_seconds(repeats: int) -> tuple[float, int]:
    """(best seconds per bare mj_step, steps per run) on the thesis run's model."""
    sc = resolve((presets.thesis_preset("lqr", "x", "none"), "bench"))
    model = build_model(plant_from_scenario(sc))
    data = mujoco.MjData(model)
    n = sc.sim.steps
    best = math.inf
    for _ in range(repeats):
        mujoco.mj_resetData(model, data)
        CraneState(model, data).set_generalized([0.0, 0.0, math.radians(2.0), math.radians(2.0), 0.0, 0.0, 0.0, 0.0])
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, nstep=n)
        best = min(best, time.perf_counter() - t0)
    return best / n, n


def noise_runs(seeds: int) -> int:
    """The distribution's extra runs: its seeds less the matrix's own, both axes, the thesis's controllers."""
    return max(0, seeds - 1) * 2 * len(scn.THESIS_CONTROLLERS)


def warm_memo(folder: str) -> dict:
    """An environment whose Riccati memo (controllers/riccati.py) is ``folder``,
    filled with every design the matrix makes: each timed reproduce finds its
    designs there, whatever the user's own cache holds."""
    from crane_mj.sim import controllers_for

    os.environ["CRANE_MJ_CACHE"] = folder
    for c in (*scn.THESIS_CONTROLLERS, *scn.EXTRA_CONTROLLERS):
        for axis in ("x", "y"):
            controllers_for(resolve((presets.thesis_preset(c, axis, "none"), "bench")))
    return dict(os.environ)


def reproduce_wall(out: str, seeds: int, env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "crane_mj", "reproduce", "--noise-seeds", str(seeds), "--out", out],
                   check=True, stderr=subprocess.DEVNULL, env=env)
    return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="bare loops, best taken (default 5)")
    ap.add_argument("--out", default=None, metavar="DIR", help="reproduce's output folder (default: a temporary one)")
    args = ap.parse_args(argv)
    step, n = bare_step_seconds(args.repeats)
    cores = cpu_count()
    print(f"bare mj_step on the thesis model: {step * 1e6:.2f} us ({n} steps per run), {cores} cores; "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'reproduce':24s} {'runs':>5s} {'floor s':>8s} {'wall s':>7s} {'ratio':>6s} {'load':>5s}")
    with tempfile.TemporaryDirectory() as tmp:
        env = warm_memo(os.path.join(tmp, "memo"))
        for seeds in (0, presets.NOISE_SEEDS):
            runs = MATRIX_RUNS + noise_runs(seeds)
            floor = runs * n * step / cores
            wall = reproduce_wall(args.out or os.path.join(tmp, "results"), seeds, env)
            name = f"--noise-seeds {seeds}" + (" (default)" if seeds == presets.NOISE_SEEDS else "")
            print(f"{name:24s} {runs:5d} {floor:8.2f} {wall:7.2f} {wall / floor:6.2f} {os.getloadavg()[0]:5.2f}")


if __name__ == "__main__":
    main()
