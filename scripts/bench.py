"""Closed-loop overhead: a bare mj_step loop against full closed loops.

Measured side by side in one process on the same compiled model, repeated and
interleaved (this machine is shared and noisy); the best of each is compared.
Run: python scripts/bench.py [--seconds 10] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import mujoco

from crane_mj.design import design_controllers
from crane_mj.model import build_model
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

    def closed(name):
        ctrls = design_controllers(name, params)
        return lambda: run_closed_loop(model, ctrls, duration=args.seconds, references={"x": 1.0, "y": 1.0}, data=data)

    loops = {"bare mj_step": bare, "closed loop LQR": closed("lqr"), "closed loop LQR-SMC": closed("lqr-smc")}
    best = {k: float("inf") for k in loops}
    for _ in range(args.repeats):
        for name, fn in loops.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    base = best["bare mj_step"]
    print(f"{n} steps per trial, best of {args.repeats}; RK4 at {model.opt.timestep * 1e3:g} ms, both axes controlled and recorded")
    for name, sec in best.items():
        print(f"  {name:22s} {n / sec:10.0f} steps/s  {sec / n * 1e6:6.2f} us/step  ratio {sec / base:5.2f}")


if __name__ == "__main__":
    main()
