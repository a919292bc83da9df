"""The trained policy beside LQR-SMC and the planned tracker on held-out CraneMJRandom-v0 episodes.

    python scripts/eval_policy.py --episodes 100                  # all three, the table of docs/gym.md
    python scripts/eval_policy.py --controllers policy            # one of them; merged into the saved rows
    python scripts/eval_policy.py --table                         # the saved rows' table
    python scripts/eval_policy.py --jobs 2                        # episodes in 2 worker processes

Episode i is the scenario CraneMJRandom-v0 draws at ``reset(seed=1_000_000 + i)``
(training seeds its environments from 0 on, so these are held out): start,
goal, rope, hoist, payload mass, friction, gust and sensors drawn from
crane_mj.gym.RANDOM_RANGES. Each controller runs that same scenario through
``crane-mj run``'s loop (crane_mj.sim.run.run_scenario), recorded every
10 ms, scored by crane_mj.analysis.metrics.payload_metrics:

- the policy (scripts/policy_controller.py:factory, its numpy actor) at the
  environments' 0.1 s tick, as it was trained;
- LQR-SMC and the planned tracker at their own rate, the shipped
  scenario's (realistic.toml sets no sim.control_period: every 1 ms step),
  as ``crane-mj run`` runs them.

Arrival: the payload ends within 50 mm of the goal and stays there (time to
+/- 50 mm exists) and the slides stop (slower than 2 cm/s); a run that
diverges (leaves the rails, MuJoCo warns, ...) has not arrived. Time to
+/- 50 mm and the residual sway (mm) are over the arrived episodes. Rows are
saved per episode (--out, JSON; written to a temporary name, then renamed),
so a controller evaluated later joins the same table.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
HELD_OUT = 1_000_000
RESULTS = HERE / "policy_eval.json"
#: Label -> (controller name for Scenario.with_controller, control period s or None for the scenario's own).
CONTROLLERS = {
    "policy": (f"{HERE / 'policy_controller.py'}:factory", 0.1),
    "lqr-smc": ("lqr-smc", None),
    "planned": ("planned", None),
}


def episode_scenario(i: int):
    """The scenario of held-out episode ``i`` (CraneMJRandom-v0 reset with seed HELD_OUT + i), recorded every 10 ms."""
    import gymnasium

    import crane_mj.gym  # noqa: F401 - registers the ids
    from crane_mj.scenario import load_scenario

    env = gymnasium.make("CraneMJRandom-v0").unwrapped
    env.reset(seed=HELD_OUT + i)
    return load_scenario(env.episode_scenario.to_mapping(), {"sim": {"record_every": 10}})


def run_one(sc, name: str, period) -> dict:
    """Arrival, time to +/- 50 mm (s), residual sway (mm) and the wall time (s) of ``sc`` under ``name``."""
    from crane_mj.analysis.metrics import payload_metrics
    from crane_mj.errors import DivergenceError, UsageError
    from crane_mj.sim.run import run_scenario

    sc = sc.with_controller(name)
    sc = sc.replace(sim=dataclasses.replace(sc.sim, control_period=period))
    t0 = time.perf_counter()
    try:
        traj = run_scenario(sc)
    except (DivergenceError, UsageError) as exc:
        return {"arrived": False, "why": str(exc).splitlines()[0], "wall_s": time.perf_counter() - t0}
    wall = time.perf_counter() - t0
    m = payload_metrics(traj)
    arrived = m["time_to_50mm"] is not None and m["stop_time"] is not None
    c = traj.columns
    final = float(np.hypot(c["payload_x"][-1] - traj.pivot[0] - c["ref_x"][-1],
                           c["payload_y"][-1] - traj.pivot[1] - c["ref_y"][-1]) * 1e3)
    return {"arrived": arrived, "time_to_50mm": m["time_to_50mm"], "residual_sway_mm": m["residual_sway_mm"],
            "final_error_mm": final, "wall_s": wall}


def run_episode(job) -> tuple:
    """(i, {label: row}) of held-out episode ``i`` under each of ``labels`` (a worker's task)."""
    from crane_mj.errors import CraneMJWarning

    i, labels = job
    warnings.filterwarnings("ignore", category=CraneMJWarning)  # the drawn scenarios' notes (a gust after the end, ...)
    sc = episode_scenario(i)
    return i, {label: {"episode": i, **run_one(sc, *CONTROLLERS[label])} for label in labels}


def summarise(rows: list) -> dict:
    """Arrival rate, the median and 90th percentile of the time to +/- 50 mm
    (s) and the median residual sway (mm) over the arrived episodes; how many diverged."""
    ok = [r for r in rows if r["arrived"]]
    t50 = [r["time_to_50mm"] for r in ok]
    sway = [r["residual_sway_mm"] for r in ok if r["residual_sway_mm"] is not None]
    return {"episodes": len(rows), "arrival": len(ok) / len(rows) if rows else 0.0,
            "t50_median": float(np.median(t50)) if t50 else None,
            "t50_p90": float(np.percentile(t50, 90)) if t50 else None,
            "sway_median_mm": float(np.median(sway)) if sway else None,
            "diverged": sum(1 for r in rows if "why" in r),
            "wall_median_s": float(np.median([r["wall_s"] for r in rows])) if rows else None}


def common_episodes(saved: dict) -> set:
    """The episodes every saved controller has run."""
    sets = [{r["episode"] for r in rows} for rows in saved.get("rows", {}).values()]
    return set.intersection(*sets) if sets else set()


def table_lines(saved: dict, episodes: set | None = None) -> list[str]:
    """The Markdown table of the saved rows (the controllers in CONTROLLERS'
    order), over ``episodes`` only where given (e.g. :func:`common_episodes`)."""
    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    out = ["| controller | episodes | arrival | time to +/- 50 mm, median (p90) s | residual sway, median mm "
           "| diverged | wall per run, median s |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for label in CONTROLLERS:
        rows = [r for r in saved.get("rows", {}).get(label, []) if episodes is None or r["episode"] in episodes]
        if rows:
            s = summarise(rows)
            out.append(f"| {label} | {s['episodes']} | {s['arrival']:.0%} | {f(s['t50_median'], '.1f')} "
                       f"({f(s['t50_p90'], '.1f')}) | {f(s['sway_median_mm'], '.0f')} | {s['diverged']} "
                       f"| {f(s['wall_median_s'], '.2f')} |")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100, help="held-out episodes (default 100)")
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), choices=list(CONTROLLERS))
    ap.add_argument("--start", type=int, default=0, help="first episode to run (to go on with a saved run)")
    ap.add_argument("--weights", default=str(HERE / "policy_weights.npz"), help="the policy's .npz")
    ap.add_argument("--out", default=str(RESULTS), help="the rows, JSON (merged with what is there)")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes, one episode each at a time (default 1)")
    ap.add_argument("--table", action="store_true", help="print the table of the saved rows (--out) and stop")
    args = ap.parse_args(argv)
    if args.table:
        if not Path(args.out).is_file():
            print(f"error: {args.out}: no saved rows (run the evaluation first)", file=sys.stderr)
            return 2
        saved = json.loads(Path(args.out).read_text())
        both = common_episodes(saved)
        print(f"the {len(both)} episodes every controller ran:")
        print("\n".join(table_lines(saved, both)))
        print("every saved row:")
        print("\n".join(table_lines(saved)))
        return 0
    if args.jobs < 1:
        print(f"error: --jobs must be at least 1, got {args.jobs}", file=sys.stderr)
        return 2
    if args.episodes < 1 or not 0 <= args.start < args.episodes:
        print(f"error: --episodes must be at least 1 and --start in [0, episodes), got {args.episodes} and "
              f"{args.start}", file=sys.stderr)
        return 2
    if "policy" in args.controllers and not Path(args.weights).is_file():
        print(f"error: {args.weights}: no trained policy (run scripts/train_policy.py train first)", file=sys.stderr)
        return 2
    os.environ["CRANE_MJ_POLICY"] = str(Path(args.weights).resolve())
    out = Path(args.out)
    saved = json.loads(out.read_text()) if out.is_file() else {}
    saved["held_out_seeds"] = f"{HELD_OUT} + episode"
    kept = saved.setdefault("rows", {})
    jobs = [(i, args.controllers) for i in range(args.start, args.episodes)]
    pool = multiprocessing.get_context("spawn").Pool(args.jobs) if args.jobs > 1 else None
    try:
        done = pool.imap_unordered(run_episode, jobs) if pool else map(run_episode, jobs)
        for n, (i, rows) in enumerate(done, 1):
            for label, row in rows.items():
                kept[label] = [r for r in kept.get(label, []) if r["episode"] != i] + [row]
            print(f"episode {i + 1} ({n}/{len(jobs)}): " + ", ".join(
                f"{k} {'arrived' if rows[k]['arrived'] else 'missed'}" for k in args.controllers), flush=True)
            tmp = out.with_name(out.name + ".tmp")  # saved per episode: a run cut short keeps what it did
            tmp.write_text(json.dumps(saved, indent=1))
            os.replace(tmp, out)
    finally:
        if pool:
            pool.close()
    for label in kept:
        kept[label] = sorted((r for r in kept[label] if r["episode"] < args.episodes), key=lambda r: r["episode"])
    print(f"\nheld-out CraneMJRandom-v0 episodes (seeds {HELD_OUT} + i)")
    print("\n".join(table_lines(saved)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
