"""The nonlinear MPC against the linear one, side by side in one process.

Each case is run (crane_mj.simulate, in process) by the linear MPC
(controller.name = mpc, its default 20 Hz) and the nonlinear MPC (nmpc, its
default 10 Hz, the real-time iteration) on the same scenario, and printed
beside each other: the time after which the payload stays within +/- 50 mm
of the goal, the residual sway after the drives stop, the largest sway, and
each solve's time (median and 99th percentile over both axes): wall clock
as the controller records it, and the solving thread's CPU time
(time.thread_time around each solve; on a shared machine the wall clock
also counts the time other processes had the core, the CPU time does not).
Every run is on one BLAS thread (crane_mj.sim.run_scenario's limit);
CasADi and OSQP use one thread each.

Cases:
  realistic   scripts/scenarios/realistic.toml: 20 m x 8 m, hoist 10 -> 5 m, the 1 kN gust at 10-18 s
  held-out    issue 23's held-out crane: a 14 m rope hoisted to 8 m, 25 t, 11 m x 6 m,
              1.2 m/s and 0.25 m/s^2 on both drives, realistic's gust, lag and friction
  large-angle a 30 m travel at 2.5 m/s on a 5 m rope (no hoist, no gust, realistic's lag and
              friction), at 0.6 m/s^2 (the envelope's largest) and at 1.5 m/s^2 with the sway
              bound raised to 20 deg (the plan then swings the payload to 15 deg), and at 0.6 m/s^2
              from a 20 deg sway at rest (where the model's error is largest from the start)

With --loop, last, the closed loop's cost per step against a bare mj_step
loop on realistic.toml's compiled model (scripts/bench.py's two loops,
interleaved, best of --repeats): realistic.toml's own scheduled LQR (the
loop's floor without a solver), the linear and the nonlinear MPC.
Run: python scripts/bench_nmpc.py [--cases realistic,held-out,large-angle] [--duration 30] [--loop] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REALISTIC = HERE / "scenarios" / "realistic.toml"
CASES = ("realistic", "held-out", "large-angle")


def _realistic() -> dict:
    with open(REALISTIC, "rb") as f:
        return tomllib.load(f)


def _scenarios(case: str, duration: float) -> list[tuple[str, dict, list[str]]]:
    """(label, scenario table, overrides) of ``case``."""
    d = _realistic()
    d["sim"]["duration"] = duration
    if case == "realistic":
        return [("realistic (gust)", d, [])]
    if case == "held-out":
        d["crane"] = {"rope_length": 14.0, "payload_mass": 25000.0}
        d["hoist"]["target_length"] = 8.0
        d["reference"].update(x=11.0, y=6.0)
        for axis in ("drive_x", "drive_y"):
            d[axis].update(speed_limit=1.2, accel_limit=0.25)
        return [("held-out (hoist, gust)", d, [])]
    del d["hoist"]
    d["wind"]["gust_speed"] = 0.0
    d["crane"] = {"rope_length": 5.0}
    d["reference"].update(x=30.0, y=0.0)
    d["drive_x"]["speed_limit"] = 2.5
    hard = {**d, "drive_x": {**d["drive_x"], "accel_limit": 1.5}}
    d["drive_x"]["accel_limit"] = 0.6
    return [("large-angle 0.6 m/s^2", d, []), ("large-angle 1.5 m/s^2", hard, ["controller.mpc_max_sway_deg=20"]),
            ("large-angle, 20 deg start", d, ["initial.sway_x_deg=20"])]


def _timed(controllers) -> dict:
    """Wrap each controller's solve to record its thread CPU time (s)."""
    cpu = {}
    for axis, c in controllers.items():
        cpu[axis] = []
        solve = c._solve

        def timed(*args, _solve=solve, _out=cpu[axis]):
            t0 = time.thread_time()
            try:
                return _solve(*args)
            finally:
                _out.append(time.thread_time() - t0)

        c._solve = timed
    return cpu


def _one(table: dict, overrides: list[str], name: str) -> dict:
    """One run of ``name`` on the scenario: the payload's figures and the solve times."""
    import crane_mj
    from crane_mj.analysis.metrics import payload_metrics
    from crane_mj.scenario import load_scenario
    from crane_mj.sim.run import controllers_for

    sc = load_scenario(table, [f"controller.name={name}", *overrides])
    controllers = controllers_for(sc)
    cpu = _timed(controllers)
    t0 = time.perf_counter()
    r = crane_mj.simulate(sc, controller=controllers)
    wall = time.perf_counter() - t0
    out = dict(payload_metrics(r.trajectory), run_s=wall)
    walls = np.concatenate([[s[1] for s in c.solve_times[1:]] for c in controllers.values()]) * 1e3
    cpus = np.concatenate([v[1:] for v in cpu.values()]) * 1e3  # the first, cold solve apart (no deadline)
    period = 1e3 / (sc.controller.mpc_rate or {"mpc": 20.0, "nmpc": 10.0}[name])
    out.update(wall_ms=np.median(walls), wall_p99=np.percentile(walls, 99), cpu_ms=np.median(cpus),
               cpu_p99=np.percentile(cpus, 99), over=int((walls > period).sum()), period=period,
               misses=sum(c.misses for c in controllers.values()))
    return out


def _fmt(v, spec):
    """``v`` formatted, or "-" as wide (None: it never happened)."""
    return format("-", ">" + spec.split(".")[0]) if v is None else format(v, spec)


def compare(cases, duration: float) -> None:
    """The table of the module's docstring."""
    print(f"{'case':26s} {'ctl':5s} {'t50 s':>7s} {'resid mm':>8s} {'max mm':>7s}  {'solve ms: wall med':>18s} "
          f"{'p99':>6s} {'cpu med':>7s} {'p99':>6s} {'>period':>7s} {'run s':>6s}")
    for case in cases:
        for label, table, overrides in _scenarios(case, duration):
            for name in ("mpc", "nmpc"):
                r = _one(table, overrides, name)
                print(f"{label:26s} {name:5s} {_fmt(r['time_to_50mm'], '7.2f')} {_fmt(r['residual_sway_mm'], '8.1f')} "
                      f"{r['max_sway_mm']:7.0f}  {r['wall_ms']:18.2f} {r['wall_p99']:6.1f} {r['cpu_ms']:7.2f} "
                      f"{r['cpu_p99']:6.1f} {r['over']:7d} {r['run_s']:6.1f}", flush=True)


def loop_cost(seconds: float, repeats: int) -> None:
    """Closed loop per step against bare mj_step on realistic.toml (scripts/bench.py's loops)."""
    import mujoco
    from threadpoolctl import threadpool_limits

    sys.path.insert(0, str(HERE))
    import bench  # beside this script: its bare and closed loops

    from crane_mj.plant import build_model, plant_from_scenario
    from crane_mj.scenario import load_scenario

    scs = {name: load_scenario(REALISTIC, [f"sim.duration={seconds}", f"controller.name={name}"])
           for name in ("lqr", "mpc", "nmpc")}
    model = build_model(plant_from_scenario(scs["mpc"]))
    data = mujoco.MjData(model)
    n = scs["mpc"].sim.steps
    with threadpool_limits(1, user_api="blas"):
        loops = {"bare mj_step": bench._bare(model, data, n),
                 **{f"closed loop {k}": bench._closed(sc, model, data) for k, sc in scs.items()}}
        best = dict.fromkeys(loops, math.inf)
        for _ in range(repeats):
            for name, fn in loops.items():
                t0 = time.perf_counter()
                fn()
                best[name] = min(best[name], time.perf_counter() - t0)
    base = best["bare mj_step"]
    print(f"realistic.toml, {n} steps, best of {repeats}, one BLAS thread:")
    for name, sec in best.items():
        print(f"  {name:24s} {sec / n * 1e6:8.2f} us/step  {sec / base:6.2f}x bare")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES), help=f"comma-separated, of {', '.join(CASES)} (default all)")
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds per run (default 30)")
    ap.add_argument("--loop", action="store_true", help="also the closed loop's cost against bare mj_step")
    ap.add_argument("--loop-seconds", type=float, default=30.0, help="simulated seconds per loop trial (default 30)")
    ap.add_argument("--repeats", type=int, default=3, help="interleaved trials of each loop (default 3)")
    args = ap.parse_args(argv)
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    bad = [c for c in cases if c not in CASES]
    if bad:
        ap.error(f"--cases: unknown {', '.join(bad)}; the cases are {', '.join(CASES)}")
    if args.duration <= 0 or args.loop_seconds <= 0 or args.repeats < 1:
        ap.error("--duration and --loop-seconds must be positive and --repeats at least 1")
    if cases:
        compare(cases, args.duration)
    if args.loop:
        loop_cost(args.loop_seconds, args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
