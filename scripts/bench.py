"""Closed-loop overhead: a bare mj_step loop against full closed loops.

Measured side by side in one process on the same compiled model, repeated and
interleaved (this machine is shared and noisy); the best of each is compared.

Two bare loops are timed. "at rest" steps the crane from rest with no force,
so every joint stays exactly at zero and MuJoCo's trigonometry and dynamics
run on zeros, which is 5-8 % cheaper than on a moving crane. "moving" is a
free swing from a 2 deg sway on both axes (no force), so MuJoCo does the
arithmetic of a real run without any Python per step: the like-for-like
baseline for the closed loops' overhead. Of the moving baselines we timed it
is the cheapest (holding a force as well, or starting from a state of the
LQR run, costs 1-3 % more), so its ratios are the conservative ones. Ratios
against both bare loops are printed.
Run: python scripts/bench.py [--seconds 10] [--repeats 5]
"""

from __future__ import annotations

import argparse
import math
import time

import mujoco

from crane_mj.design import design_controllers
from crane_mj.model import CraneState, build_model
from crane_mj.params import CraneParams
from crane_mj.runner import run_closed_loop


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per trial (default 10)")
    ap.add_argument("--repeats", type=int, default=5, help="interleaved trials of each loop (default 5)")
    args = ap.parse_args(argv)
    params = CraneParams()
    model = build_model(params)
    data = mujoco.MjData(model)
    n = int(round(args.seconds / model.opt.timestep))

    def bare():
        mujoco.mj_resetData(model, data)
        for _ in range(n):
            mujoco.mj_step(model, data)

    def bare_moving():
        mujoco.mj_resetData(model, data)
        CraneState(model, data).set_generalized([0.0, 0.0, math.radians(2.0), math.radians(2.0), 0.0, 0.0, 0.0, 0.0])
        for _ in range(n):
            mujoco.mj_step(model, data)

    def closed(name):
        ctrls = design_controllers(name, params)
        return lambda: run_closed_loop(model, ctrls, duration=args.seconds, references={"x": 1.0, "y": 1.0}, data=data)

    loops = {"bare mj_step, at rest": bare, "bare mj_step, moving": bare_moving,
             "closed loop LQR": closed("lqr"), "closed loop LQR-SMC": closed("lqr-smc")}
    best = {k: float("inf") for k in loops}
    for _ in range(args.repeats):
        for name, fn in loops.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    rest, moving = best["bare mj_step, at rest"], best["bare mj_step, moving"]
    print(f"{n} steps per trial, best of {args.repeats}; RK4 at {model.opt.timestep * 1e3:g} ms, both axes controlled and recorded")
    print(f"  {'':24s} {'steps/s':>10s} {'us/step':>8s}  {'ratio to bare at rest':>21s}  {'to bare moving':>14s}")
    for name, sec in best.items():
        print(f"  {name:24s} {n / sec:10.0f} {sec / n * 1e6:8.2f}  {sec / rest:21.3f}  {sec / moving:14.3f}")


if __name__ == "__main__":
    main()
