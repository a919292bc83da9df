"""Closed-loop overhead: bare mj_step loops against the one closed loop.

Measured side by side in one process, repeated and interleaved (this
machine is shared and noisy); the best of each is compared.

Two cranes: the thesis's (ideal motors) and the realistic one of
scripts/scenarios/realistic.toml (force limits, drive lag, friction, the
hoist servo, the wind through MuJoCo's fluid model, the speed governor as a
per-step hook). For each, the bare loop is a free swing from a 2 deg sway on
both axes with no Python per step (the arithmetic of a real run; the hoist
servo holds its ctrl), and the closed loop is crane_mj.sim.run_scenario on
the same compiled model, every sample recorded; on the realistic crane also
LQR acting on the Kalman filter's and the sensorless observer's estimates.
Last, the MPC's solve time per control tick (both axes, OSQP, 20 Hz,
re-linearised on the rope length while hoisting) over one run of
realistic.toml with controller.name = mpc: median, 99th percentile and max,
wall clock in this process, and how many solves missed their 50 ms period.
First, start-up: whole processes, interleaved, best of --startup-repeats:
Python doing nothing (the floor of `crane-mj --help`), `crane-mj --help`,
and `crane-mj run --quiet` (the thesis's x-axis LQR run, 30 s) with the
designs' Riccati memo warm and off (controllers/riccati.py), beside the
floor of `run`: the closed loop of that run alone, timed in this process.
With --reproduce, last, `crane-mj reproduce` against its floor (scripts/bench_reproduce.py).
With --gym, only the Gymnasium env (:func:`gym_bench`): env.step against the
bare physics of its tick, and AsyncVectorEnv's scaling over two workers.
Run: python scripts/bench.py [--seconds 10] [--repeats 5] [--mpc-seconds 30] [--startup-repeats 7] [--reproduce]
     python scripts/bench.py --gym [--repeats 5]
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco

from crane_mj.plant import CraneState, build_model, plant_from_scenario
from crane_mj.scenario import load_scenario
from crane_mj.sim import controllers_for
from crane_mj.sim.hooks import build_hook
from crane_mj.sim.inputs import inputs_from_scenario
from crane_mj.sim.loop import run_closed_loop
from crane_mj.sim.sensing import build_observer

REALISTIC = Path(__file__).resolve().parent / "scenarios" / "realistic.toml"


def _bare(model, data, n):
    def loop():
        mujoco.mj_resetData(model, data)
        CraneState(model, data).set_generalized([0.0, 0.0, math.radians(2.0), math.radians(2.0), 0.0, 0.0, 0.0, 0.0])
        for _ in range(n):
            mujoco.mj_step(model, data)
    return loop


def _closed(sc, model, data):
    """The closed loop with its designs and inputs made beforehand (their
    cost is a few ms per run, whatever its length: printed apart)."""
    plant = plant_from_scenario(sc)
    controllers = controllers_for(sc)
    inputs = inputs_from_scenario(sc, plant)

    def loop():
        hook = build_hook(sc, plant, inputs, model, data)  # fresh: a hook keeps filter state
        observer = build_observer(sc, model, data, CraneState(model, data), has_hoist=plant.hoist is not None)
        run_closed_loop(model, plant, controllers, inputs, hook=hook, data=data, observer=observer)
    return loop


def _setup_ms(sc, repeats=3) -> float:
    best = math.inf
    plant = plant_from_scenario(sc)
    for _ in range(repeats):
        t0 = time.perf_counter()
        controllers_for(sc)
        inputs_from_scenario(sc, plant)
        best = min(best, time.perf_counter() - t0)
    return best * 1e3


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per trial (default 10)")
    ap.add_argument("--repeats", type=int, default=5, help="interleaved trials of each loop (default 5)")
    ap.add_argument("--mpc-seconds", type=float, default=30.0,
                    help="simulated seconds of the MPC run (default 30: the whole move and the hoisting)")
    ap.add_argument("--startup-repeats", type=int, default=7, help="interleaved trials of each process (0: skip)")
    ap.add_argument("--reproduce", action="store_true",
                    help="last, crane-mj reproduce against its floor (scripts/bench_reproduce.py, about a minute)")
    ap.add_argument("--gym", action="store_true",
                    help="only the Gymnasium env: env.step against its tick's bare physics, AsyncVectorEnv's scaling")
    args = ap.parse_args(argv)
    if args.gym:
        gym_bench(args.repeats)
        return
    if args.startup_repeats > 0:
        _startup(args.startup_repeats)
    duration = [f"sim.duration={args.seconds}"]
    cases = {}
    thesis = {name: load_scenario(None, duration + [f"controller.name={name}", "reference.y=1"])
              for name in ("lqr", "lqr-pid", "lqr-smc")}
    model = build_model(plant_from_scenario(thesis["lqr"]))
    data = mujoco.MjData(model)
    n = thesis["lqr"].sim.steps
    cases["thesis"] = ("bare mj_step, moving", _bare(model, data, n),
                       {f"closed loop {k}": _closed(sc, model, data) for k, sc in thesis.items()})
    real = {name: load_scenario(REALISTIC, duration + [f"controller.name={name}"]) for name in ("lqr", "lqr-smc")}
    # On sensors: the Kalman filter (camera 25 Hz, 60 ms late) and the sensorless observer.
    real.update({f"lqr+{e}": load_scenario(REALISTIC, duration + ["controller.name=lqr", f"sensing.estimator={e}"])
                 for e in ("kalman", "sensorless")})
    rmodel = build_model(plant_from_scenario(real["lqr"]))
    rdata = mujoco.MjData(rmodel)
    cases["realistic"] = ("bare mj_step, moving", _bare(rmodel, rdata, n),
                          {f"closed loop {k}": _closed(sc, rmodel, rdata) for k, sc in real.items()})
    best = {(c, name): math.inf for c, (bare, _, loops) in cases.items() for name in (bare, *loops)}
    load = os.getloadavg()[0]
    for _ in range(args.repeats):
        for c, (bare_name, bare, loops) in cases.items():
            for name, fn in ((bare_name, bare), *loops.items()):
                t0 = time.perf_counter()
                fn()
                best[(c, name)] = min(best[(c, name)], time.perf_counter() - t0)
    print(f"{n} steps per trial, best of {args.repeats}; RK4 at 1 ms, both axes controlled, every sample recorded; "
          f"load average {load:.2f} before, {os.getloadavg()[0]:.2f} after, {os.cpu_count()} CPUs")
    scenarios = {"thesis": thesis, "realistic": real}
    for c, (bare_name, _, loops) in cases.items():
        base = best[(c, bare_name)]
        print(f"{c} crane:")
        print(f"  {'':28s} {'us/step':>8s}  {'ratio to bare moving':>20s}  {'design + inputs ms':>18s}")
        for name in (bare_name, *loops):
            sec = best[(c, name)]
            setup = "" if name == bare_name else f"{_setup_ms(scenarios[c][name.split()[-1]]):18.1f}"
            print(f"  {name:28s} {sec / n * 1e6:8.2f}  {sec / base:20.3f}  {setup}")
    _mpc_solve_times(args.mpc_seconds)
    if args.reproduce:
        import bench_reproduce  # beside this script

        bench_reproduce.main([])


def _startup(repeats):
    """Whole-process times of the command line against their floors (see the module)."""
    cli = [sys.executable, "-m", "crane_mj"]
    with tempfile.TemporaryDirectory() as memo:
        warm = dict(os.environ, CRANE_MJ_CACHE=memo)
        cold = dict(os.environ, CRANE_MJ_CACHE="off")
        subprocess.run([*cli, "run", "--quiet"], env=warm, check=True)  # fills the memo
        procs = {"python -c pass": ([sys.executable, "-c", "pass"], warm),
                 "crane-mj --help": ([*cli, "--help"], warm),
                 "crane-mj run, memo warm": ([*cli, "run", "--quiet"], warm),
                 "crane-mj run, memo off": ([*cli, "run", "--quiet"], cold)}
        sc = load_scenario(None, [])
        model = build_model(plant_from_scenario(sc))
        loop = _closed(sc, model, mujoco.MjData(model))
        best = dict.fromkeys([*procs, "loop"], math.inf)
        for _ in range(repeats):
            for name, (cmd, env) in procs.items():
                t0 = time.perf_counter()
                subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
                best[name] = min(best[name], time.perf_counter() - t0)
            t0 = time.perf_counter()
            loop()
            best["loop"] = min(best["loop"], time.perf_counter() - t0)
    floor = {"crane-mj --help": "python -c pass", "crane-mj run, memo warm": "loop", "crane-mj run, memo off": "loop"}
    print(f"start-up, whole processes, best of {repeats} (the run: thesis x-axis LQR, 30 s; "
          "its loop alone timed in this process):")
    print(f"  {'':28s} {'s':>8s}  {'floor':>22s}  {'ratio':>6s}")
    for name, sec in best.items():
        under = floor.get(name)
        line = f"  {name:28s} {sec:8.3f}"
        if under:
            line += f"  {under + f' {best[under]:.3f} s':>22s}  {sec / best[under]:6.2f}"
        print(line)


def _mpc_solve_times(seconds):
    """One MPC run of realistic.toml; its solve times from the trajectory's columns."""
    from crane_mj.analysis.compare import solve_stats
    from crane_mj.sim.run import run_scenario

    sc = load_scenario(REALISTIC, [f"sim.duration={seconds}", "controller.name=mpc"])
    t0 = time.perf_counter()
    tr = run_scenario(sc)
    wall = time.perf_counter() - t0
    rate = sc.controller.mpc_rate or 20.0
    s = solve_stats(tr, 1.0 / rate)
    print(f"mpc solve per tick (realistic, {seconds:g} s, {rate:g} Hz, {s['solves']} solves of both axes): "
          f"median {s['median']:.3f} ms, p99 {s['p99']:.3f} ms, max {s['max']:.3f} ms, {s['over_period']} over the "
          f"{1e3 / rate:g} ms period, {s['held']} dropped; whole run {wall:.2f} s")


def _gym_actions(n):
    """A fixed sequence of ``n`` actions that moves both drives back and
    forth within the rails (a policy's kind of input, no divergence)."""
    import numpy as np

    t = np.arange(n) * 0.1
    return np.column_stack([0.6 * np.sign(np.sin(t / 3.0)), -0.5 * np.sign(np.sin(t / 2.0))]).astype(np.float32)


def _gym_single(period, blocks, block_ticks, actions):
    """Best seconds per tick over ``blocks`` interleaved blocks of
    ``block_ticks`` ticks of CraneMJ-v0 at ``period`` (s): (env.step; the
    tick's bare mj_steps, on a copy of the env's state; those mj_steps with
    the scenario's step hook writing the commands first, as every run's
    physics does). Resets happen outside the timed blocks."""
    import gymnasium

    import crane_mj.gym  # noqa: F401 - registers the ids

    env = gymnasium.make("CraneMJ-v0", control_period=period).unwrapped
    env.reset(seed=0)
    ratio = env.scenario.sim.control_ratio
    m, d = env.model, env.data
    bare_data = mujoco.MjData(m)
    step = mujoco.mj_step
    best = [math.inf] * 3
    i = 0
    for _ in range(blocks):
        acts = [actions[(i + j) % len(actions)] for j in range(block_ticks)]
        i += block_ticks
        done = False
        t0 = time.perf_counter()
        for a in acts:
            if env.step(a)[2]:
                done = True
                break
        if not done:
            best[0] = min(best[0], (time.perf_counter() - t0) / block_ticks)
        mujoco.mj_copyData(bare_data, m, d)  # the moving state the env reached
        t0 = time.perf_counter()
        for _ in range(block_ticks * ratio):
            step(m, bare_data)
        best[1] = min(best[1], (time.perf_counter() - t0) / block_ticks)
        prep = env._episode.prep
        hook, ctrl, (ix, iy) = prep.hook, memoryview(d.ctrl), prep.actuators
        k0 = env._episode.k
        t0 = time.perf_counter()
        for k in range(k0, k0 + block_ticks * ratio):
            ctrl[ix], ctrl[iy] = (1000.0, 1000.0) if hook is None else hook(k, 1000.0, 1000.0, 0.0, 0.0)
            step(m, d)
        best[2] = min(best[2], (time.perf_counter() - t0) / block_ticks)
        env.reset()  # the hooked steps moved the env's data: a fresh episode
    env.close()
    return best


def _gym_vector(workers, ticks, actions):
    """Seconds of ``ticks`` steps of an AsyncVectorEnv of ``workers`` CraneMJ-v0 (subprocesses), after a warm-up."""
    import gymnasium
    import numpy as np

    import crane_mj.gym  # noqa: F401

    envs = gymnasium.vector.AsyncVectorEnv([lambda: gymnasium.make("CraneMJ-v0") for _ in range(workers)])
    envs.reset(seed=0)
    batch = [np.repeat(a[None], workers, axis=0) for a in actions[:ticks]]
    for a in batch[:5]:
        envs.step(a)
    t0 = time.perf_counter()
    for a in batch:
        envs.step(a)
    sec = time.perf_counter() - t0
    envs.close()
    return sec


def gym_bench(repeats: int = 5, ticks: int = 600) -> None:
    """The Gymnasium env's speed, side by side in one process (see the
    module): per tick, ``env.step`` of CraneMJ-v0 at its 0.1 s tick and at a
    1 ms tick against (a) the bare ``mj_step`` calls of the tick and (b)
    those with the scenario's step hook (its speed governor: Python per
    physics step, part of the drive's physics in every run), the best of
    interleaved blocks; then env steps per second of AsyncVectorEnv with 1
    and 2 workers against one env stepped in this process, best of
    ``repeats``. The load average is printed before and after: on a shared
    machine the scaling is bounded by the cores free."""
    actions = _gym_actions(ticks)
    load0 = os.getloadavg()
    cases = {"0.1 s tick (default)": _gym_single(0.1, 8 * repeats, 20, actions),
             "1 ms tick": _gym_single(0.001, 8 * repeats, 500, actions)}
    vec = {1: math.inf, 2: math.inf}
    for _ in range(repeats):
        for w in vec:
            vec[w] = min(vec[w], _gym_vector(w, ticks // 3, actions))
    load1 = os.getloadavg()
    print(f"gym: CraneMJ-v0 (realistic, speed governor hook); load average {load0[0]:.2f} before, "
          f"{load1[0]:.2f} after, {os.cpu_count()} CPUs")
    print(f"  {'per tick':22s} {'env.step us':>11s} {'bare mj_step us':>15s} {'ratio':>6s} {'with hook us':>12s} {'ratio':>6s}")
    for name, (stepped, bare, hooked) in cases.items():
        print(f"  {name:22s} {stepped * 1e6:11.1f} {bare * 1e6:15.1f} {stepped / bare:6.2f} {hooked * 1e6:12.1f} "
              f"{stepped / hooked:6.2f}")
    one = cases["0.1 s tick (default)"][0]
    rate = {w: w * (ticks // 3) / sec for w, sec in vec.items()}
    print(f"  AsyncVectorEnv, 0.1 s tick, env steps/s: 1 env in process {1 / one:7.0f}, 1 worker {rate[1]:7.0f}, "
          f"2 workers {rate[2]:7.0f}")
    print(f"  scaling of 2 workers: {rate[2] / rate[1]:.2f}x of 1 worker, {rate[2] * one:.2f}x of 1 env in process")


if __name__ == "__main__":
    main()
