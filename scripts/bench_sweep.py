"""Throughput of `crane-mj sweep`, measured side by side in one process.

The sweep: the thesis's x-axis run (a 1 m step, 30 s, RK4 at 1 ms) over
payloads 2-40 t (cases / 4 values) for LQR, LQR-SMC, boundary-layer and
super-twisting SMC: 200 cases, 50 plants. Measured, in this order:

* plain in-process ``simulate(sc)`` calls, one after another (each compiles
  its model: what a user's own loop does);
* the same with the model compiled once per plant (``simulate(sc, model=m)``:
  the physics and the metrics alone, the floor of any engine);
* ``crane-mj sweep`` on the local engine with ``--jobs 1`` and ``--jobs 2``
  (run_sweep into a fresh folder: the pool, the transfer of scenarios and
  outcomes, one stored JSON per case; the table, report and heat maps are
  timed apart).

The four are interleaved in ``--rounds`` rounds of a slice of the payloads
each (all four on the first slice, then on the next, ...) and summed, so
that a change in the machine's load meets all four alike.

Printed: cases/s of each, the sweep's per-case overhead against both
baselines, and the scaling efficiency, the --jobs 2 rate over twice the
--jobs 1 rate (the issue's goal: >= 0.9). The machine's load average is
printed before and after: other work on the cores lowers every rate, the
two-worker one most.

    python scripts/bench_sweep.py [--cases 200] [--duration 30]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from crane_mj.analysis.simulate import simulate
from crane_mj.analysis.sweep import plan_sweep, run_sweep
from crane_mj.analysis.sweep_report import UNREPEATABLE
from crane_mj.plant import build_model, plant_from_scenario

CONTROLLERS = ("lqr", "lqr-smc", "smc-boundary", "smc-twisting")


def _in_process(cases, *, reuse: bool) -> float:
    models = {}
    t0 = time.perf_counter()
    for case in cases:
        sc = case.scenario
        if reuse:
            plant = plant_from_scenario(sc)
            if plant not in models:
                models[plant] = build_model(plant)
            simulate(sc, model=models[plant])
        else:
            simulate(sc)
    return time.perf_counter() - t0


def _sweep(plan, jobs: int):
    with tempfile.TemporaryDirectory(prefix="bench-sweep.") as tmp:
        out = run_sweep(plan, os.path.join(tmp, "out"), jobs=jobs, quiet=True)
    rows = [{k: v for k, v in r.items() if k not in UNREPEATABLE} for r in out["rows"]]
    return out["run_s"], out["write_s"], rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=200, help="cases, a multiple of 4 (default 200)")
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds per case (default 30)")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    args = ap.parse_args()
    per = max(1, args.cases // len(CONTROLLERS))
    masses = [2000.0 + k * (38000.0 / max(per - 1, 1)) for k in range(per)]
    rounds = max(1, min(args.rounds, per))
    slices = [masses[i::rounds] for i in range(rounds)]
    n = per * len(CONTROLLERS)
    print(f"{n} cases ({per} payloads x {len(CONTROLLERS)} controllers), {args.duration:g} s each, in {rounds} rounds; "
          f"load average before {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores")
    plain = floor = one = two = one_write = 0.0
    identical = True
    for part in slices:
        plan = plan_sweep(None, [f"sim.duration={args.duration:g}"], [f"crane.payload_mass={','.join(map(repr, part))}"],
                          controllers=CONTROLLERS)
        plain += _in_process(plan.cases, reuse=False)
        floor += _in_process(plan.cases, reuse=True)
        sec1, write1, rows1 = _sweep(plan, 1)
        sec2, _, rows2 = _sweep(plan, 2)
        one, two, one_write = one + sec1, two + sec2, one_write + write1
        identical = identical and rows1 == rows2
    print(f"load average after {os.getloadavg()[0]:.2f}")
    print()
    print("| how | s | cases/s | ratio to plain simulate() |")
    print("|---|---|---|---|")
    for label, sec in (("in-process simulate(sc), one model compiled per case", plain),
                       ("in-process simulate(sc, model=m), one model per plant", floor),
                       ("sweep --jobs 1", one), ("sweep --jobs 2", two)):
        print(f"| {label} | {sec:.1f} | {n / sec:.2f} | {plain / sec:.2f} |")
    print()
    print(f"per-case overhead of sweep --jobs 1: {100 * (one / plain - 1):+.1f} % against plain simulate(sc), "
          f"{100 * (one / floor - 1):+.1f} % against simulate(sc, model=m)")
    print(f"scaling efficiency (--jobs 2 rate / 2 x --jobs 1 rate): {one / (2 * two):.2f}; "
          f"--jobs 2 rate / 2 x plain simulate(sc) rate: {plain / (2 * two):.2f}")
    print(f"tables and reports written in {one_write:.1f} s in all (not in the rates)")
    print(f"--jobs 1 and --jobs 2 tables identical (wall_s left out): {identical}")


if __name__ == "__main__":
    main()
