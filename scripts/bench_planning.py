"""The planner's envelope (issue 23): a Sobol sample of cranes and moves,
each planned and run to the end with the planned tracker (objective "rest"
and "band") and the MPC.

Each case is scripts/scenarios/realistic.toml (drive lags, the hoist's
limits, the gust's timing) with, drawn from a scrambled Sobol sequence:
x travel 2-40 m, y travel 0-15 m, rope 4-20 m, hoist none (30 % of the
cases) or to 0.4-1.5x the start length (kept within the hanging rope's
limits, 1.5-23.2 m), payload 2-40 t, each drive's speed limit 0.5-2.5 m/s
and acceleration limit 0.1-0.6 m/s^2, the gust (10 m/s across y from 10 s
for 8 s) on or off, the slide friction on or off.

Per case and controller: whether it could be designed, the time to +/- 50 mm
at the payload over the planner's optimum T_opt (the binding axis's
rest-to-rest optimum for "rest" and the MPC; the band objective's own for
"band"), the residual sway (mm, after the travel stops). Printed: success
rate, time / T_opt (median, 95th percentile, worst), residual sway (median,
worst), how many cases miss the issue's targets (1.02x without gust, 1.05x
with, 20 mm). The planner's time per axis (process time, s: cold, a
problem structure met for the first time, and warm) is printed side by side
with the MuJoCo closed loop's time on the same cases, in one process.

Each finished case is appended to OUT/cases.jsonl (a rerun with the same
--out, --cases and --seed skips those done); OUT/summary.md and
OUT/heatmap.png are written at the end (temporary names, then renamed).

    python scripts/bench_planning.py --out bench-planning [--cases 200] [--seed 0] [--jobs 1] [--report-only]
    python scripts/bench_planning.py --out bench-planning --planner-timing   # the planner alone, cold and warm
    python scripts/bench_planning.py --out bench-gust --cases 32 --gust-only   # the gust cases of the first 32 only
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

CONTROLLERS = ("planned", "planned-band", "mpc")
GUST_OFF, FRICTION_OFF = ["wind.gust_speed=0"], ["friction.viscous_x=0", "friction.viscous_y=0", "friction.coulomb_x=0",
                                                 "friction.coulomb_y=0"]
TARGET_NO_GUST, TARGET_GUST, TARGET_SWAY_MM = 1.02, 1.05, 20.0


def sample_cases(n: int, seed: int) -> list[dict]:
    """``n`` cases from a scrambled Sobol sequence (scipy.stats.qmc) in 12 dimensions."""
    from scipy.stats import qmc

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # n not a power of two: the balance of the sequence is slightly off
        u = qmc.Sobol(12, scramble=True, seed=seed).random(n)
    cases = []
    for k, r in enumerate(u):
        rope = 4.0 + 16.0 * r[2]
        target = None if r[3] < 0.3 else float(np.clip((0.4 + 1.1 * r[4]) * rope, 1.6, 23.2))
        cases.append({"case": k, "x": round(2.0 + 38.0 * r[0], 3), "y": round(15.0 * r[1], 3), "rope": round(rope, 3),
                      "hoist_to": None if target is None else round(target, 3), "payload_t": round(2.0 + 38.0 * r[5], 3),
                      "speed_x": round(0.5 + 2.0 * r[6], 3), "speed_y": round(0.5 + 2.0 * r[7], 3),
                      "accel_x": round(0.1 + 0.5 * r[8], 3), "accel_y": round(0.1 + 0.5 * r[9], 3),
                      "gust": bool(r[10] >= 0.5), "friction": bool(r[11] >= 0.5)})
    return cases


def _trapezoid(d, v, a):
    return 0.0 if d == 0 else (2 * math.sqrt(d / a) if d <= v * v / a else d / v + v / a)


def overrides(case: dict) -> list[str]:
    """The case as --set overrides of realistic.toml; the duration covers the
    slower trapezoid and the hoist, two of the longest periods and 15 s."""
    sets = [f"reference.x={case['x']}", f"reference.y={case['y']}", f"crane.rope_length={case['rope']}",
            f"crane.payload_mass={1e3 * case['payload_t']}"]
    for axis in ("x", "y"):
        sets += [f"drive_{axis}.speed_limit={case['speed_' + axis]}", f"drive_{axis}.accel_limit={case['accel_' + axis]}"]
    hoist_end = 0.0
    if case["hoist_to"] is not None:  # else realistic.toml's hoist is taken out (scenario())
        sets.append(f"hoist.target_length={case['hoist_to']}")
        hoist_end = 4.0 + _trapezoid(abs(case["hoist_to"] - case["rope"]), 0.5, 0.2)
    sets += [] if case["gust"] else GUST_OFF
    sets += [] if case["friction"] else FRICTION_OFF
    longest = max(case["rope"], case["hoist_to"] or 0.0)
    move = max(_trapezoid(case["x"], case["speed_x"], case["accel_x"]), _trapezoid(case["y"], case["speed_y"], case["accel_y"]))
    duration = max(move, hoist_end) + 2 * 2 * math.pi * math.sqrt(longest / 9.81) + 15.0
    return sets + [f"sim.duration={math.ceil(duration)}"]


def scenario(case: dict, controller: str):
    """The case's validated Scenario for ``controller`` (CONTROLLERS)."""
    from crane_mj.scenario import load_scenario

    name, extra = ("planned", ["controller.plan_objective=band"]) if controller == "planned-band" else (controller, [])
    sc = load_scenario("realistic", overrides(case) + [f"controller.name={name}"] + extra)
    if case["hoist_to"] is None:
        sc = sc.replace(hoist=sc.hoist.replace(target_length=None))
    return sc


def run_case(case: dict) -> dict:
    """Plan and run the case with every controller: {controller: figures}."""
    from crane_mj.analysis.metrics import run_metrics
    from crane_mj.errors import DesignError
    from crane_mj.plant import build_model, plant_from_scenario
    from crane_mj.plant.model import travel_limits
    from crane_mj.sim.run import controllers_for, run_scenario

    out = dict(case)
    for name in CONTROLLERS:
        sc = scenario(case, name)
        model = build_model(plant_from_scenario(sc))
        t0 = time.process_time()
        try:
            laws = controllers_for(sc, travel_limits(model))
        except DesignError as exc:
            out[name] = {"design_failed": str(exc).removeprefix("controller design failed: ")}
            continue
        plan_cpu = time.process_time() - t0
        t1 = time.process_time()
        traj = run_scenario(sc, model=model, controller=laws)
        p = run_metrics(traj)["payload"]
        sim_cpu = time.process_time() - t1
        plans = {axis: law.plan for axis, law in laws.items()}
        moving = [a for a in ("x", "y") if case[a] != 0]
        out[name] = {"t_opt": max(plans[a].optimum for a in moving), "time_to_50mm": p["time_to_50mm"],
                     "residual_sway_mm": p["residual_sway_mm"], "plan_cpu_s": plan_cpu,
                     "plan_wall_per_axis_s": {a: plans[a].solve_seconds for a in moving}, "sim_cpu_s": sim_cpu,
                     "sim_duration_s": sc.sim.duration}
    return out


def _rest_t_opt(row: dict):
    """The rest-to-rest T_opt of the case (the planned rest row's; else the MPC's)."""
    for name in ("planned", "mpc"):
        r = row.get(name, {})
        if "t_opt" in r:
            return r["t_opt"]
    return None


def ratio(row: dict, name: str):
    """time to 50 mm / T_opt, None where not designed or never within 50 mm."""
    r = row.get(name, {})
    if "t_opt" not in r or r["time_to_50mm"] is None:
        return None
    t_opt = r["t_opt"] if name == "planned-band" else _rest_t_opt(row)
    return r["time_to_50mm"] / t_opt if t_opt else None


def _pct(values, q):
    return float(np.percentile(values, q)) if values else float("nan")


def summary(rows: list[dict]) -> str:
    """The envelope's table (markdown) and the planner's timing."""
    lines = [f"{len(rows)} cases (Sobol), realistic.toml with one crane and move each.", "",
             "| controller | designed | within 50 mm | time / T_opt median | p95 | worst | residual sway mm median | worst | "
             "misses 1.02x (no gust) | misses 1.05x (gust) | sway > 20 mm |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in CONTROLLERS:
        done = [r for r in rows if "t_opt" in r.get(name, {})]
        arrived = [r for r in done if r[name]["time_to_50mm"] is not None]
        ratios = [ratio(r, name) for r in arrived]
        sway = [r[name]["residual_sway_mm"] for r in arrived if r[name]["residual_sway_mm"] is not None]
        miss_calm = sum(1 for r in arrived if not r["gust"] and ratio(r, name) > TARGET_NO_GUST)
        miss_gust = sum(1 for r in arrived if r["gust"] and ratio(r, name) > TARGET_GUST)
        lines.append(f"| {name} | {len(done)}/{len(rows)} | {len(arrived)}/{len(done)} | {_pct(ratios, 50):.3f} | "
                     f"{_pct(ratios, 95):.3f} | {max(ratios, default=float('nan')):.3f} | {_pct(sway, 50):.1f} | "
                     f"{max(sway, default=float('nan')):.1f} | {miss_calm} | {miss_gust} | "
                     f"{sum(1 for s in sway if s > TARGET_SWAY_MM)} |")
    failed = [(r["case"], n, r[n]["design_failed"]) for r in rows for n in CONTROLLERS if "design_failed" in r.get(n, {})]
    if failed:
        lines += ["", "Design failures:", ""] + [f"- case {c} {n}: {why}" for c, n, why in failed]
    lines += ["", _timing(rows)]
    return "\n".join(lines)


def _timing(rows) -> str:
    """The planner's time per axis beside the closed loop's, both process time in this process."""
    per_axis, loops = [], []
    for r in rows:
        for name in CONTROLLERS:
            one = r.get(name, {})
            if "plan_cpu_s" in one:
                axes = len(one["plan_wall_per_axis_s"])
                per_axis.append(one["plan_cpu_s"] / max(axes, 1))
                loops.append(one["sim_cpu_s"] / one["sim_duration_s"])
    if not per_axis:
        return "No case was planned."
    return (f"Planner (controller design, both axes and the non-binding axis's re-plan) per moving axis, process time: "
            f"median {_pct(per_axis, 50):.2f} s, p95 {_pct(per_axis, 95):.2f} s, worst {max(per_axis):.2f} s "
            f"(target 0.5 s); side by side, the closed loop costs median {_pct(loops, 50):.3f} s per simulated second.")


def planner_timing(rounds: int = 4) -> str:
    """realistic.toml's x move planned ``rounds`` times in this process
    with no remembered plans (CRANE_MJ_CACHE=off), process time each,
    beside the closed loop of the same scenario (LQR, the MuJoCo run
    alone): the first solve of a structure (CasADi's MX graph), the second
    (expanded to SX once and kept), then warm ones; then the same move read
    back from a fresh plan cache (crane_mj.sim.ocp_cache)."""
    import tempfile

    from crane_mj.plant import build_model, plant_from_scenario
    from crane_mj.plant.model import travel_limits
    from crane_mj.scenario import load_scenario
    from crane_mj.sim.planner import plan_axis
    from crane_mj.sim.run import run_scenario

    sc = load_scenario("realistic", ["sim.duration=30"])
    model = build_model(plant_from_scenario(sc))
    rails = travel_limits(model)
    saved = os.environ.get("CRANE_MJ_CACHE")

    def timed():
        t0 = time.process_time()
        plan_axis(sc, "x", rails, 0.85, 0.97)
        return time.process_time() - t0

    try:
        os.environ["CRANE_MJ_CACHE"] = "off"
        times = [timed() for _ in range(rounds)]
        with tempfile.TemporaryDirectory() as folder:
            os.environ["CRANE_MJ_CACHE"] = folder
            timed()  # solved and kept
            hit = timed()
    finally:
        if saved is None:
            os.environ.pop("CRANE_MJ_CACHE", None)
        else:
            os.environ["CRANE_MJ_CACHE"] = saved
    t0 = time.process_time()
    run_scenario(sc, model=model)
    loop = time.process_time() - t0
    return (f"Planner, realistic.toml's x axis, process time per solve: first {times[0]:.2f} s (MX), second "
            f"{times[1]:.2f} s (SX built), then {', '.join(f'{t:.2f}' for t in times[2:])} s (target 0.5 s); "
            f"read back from the plan cache {hit:.2f} s; the 30 s LQR closed loop on the same scenario "
            f"{loop:.2f} s (warm planner / closed loop {times[-1] / loop:.2f}).")


def heatmap(rows: list[dict], path: Path) -> None:
    """time / T_opt over x travel and rope length, one panel per controller
    (median per cell; a cross where a case was not designed or never arrived)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xe, le = np.linspace(2, 40, 6), np.linspace(4, 20, 5)
    fig, axes = plt.subplots(1, len(CONTROLLERS), figsize=(4.2 * len(CONTROLLERS), 3.6), constrained_layout=True)
    for ax, name in zip(axes, CONTROLLERS):
        grid = np.full((len(le) - 1, len(xe) - 1), np.nan)
        for i in range(len(le) - 1):
            for j in range(len(xe) - 1):
                cell = [ratio(r, name) for r in rows if le[i] <= r["rope"] < le[i + 1] + 1e-9 and xe[j] <= r["x"] < xe[j + 1] + 1e-9]
                ok = [v for v in cell if v is not None]
                grid[i, j] = np.median(ok) if ok else np.nan
        im = ax.pcolormesh(xe, le, grid, vmin=0.8, vmax=1.2, cmap="RdYlGn_r")
        bad = [r for r in rows if ratio(r, name) is None]
        ax.plot([r["x"] for r in bad], [r["rope"] for r in bad], "kx", ms=6)
        ax.set(title=f"{name}: time to 50 mm / T_opt", xlabel="x travel m", ylabel="rope length m")
    fig.colorbar(im, ax=list(axes), shrink=0.9)
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def _done(path: Path) -> dict:
    if not path.exists():
        return {}
    rows = {}
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line cut short by a killed run: that case runs again
        rows[row["case"]] = row
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="folder for cases.jsonl, summary.md, heatmap.png")
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--report-only", action="store_true", help="summarise the cases already in OUT, run none")
    ap.add_argument("--planner-timing", action="store_true", help="only time the planner on realistic.toml")
    ap.add_argument("--gust-only", action="store_true",
                    help="run and summarise only the cases with the gust on (the disturbance rejection's check)")
    args = ap.parse_args(argv)
    # The cases' planner times are solves, not moves read back from an earlier
    # run's plan cache (crane_mj.sim.ocp_cache); CRANE_MJ_CACHE=DIR to reuse one.
    os.environ.setdefault("CRANE_MJ_CACHE", "off")
    if args.planner_timing:
        print(planner_timing())
        return 0
    if args.cases < 1 or args.jobs < 1:
        print("bench_planning: --cases and --jobs must be at least 1", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    store = out / "cases.jsonl"
    cases = sample_cases(args.cases, args.seed)
    if args.gust_only:
        cases = [c for c in cases if c["gust"]]
    done = _done(store)
    todo = [] if args.report_only else [c for c in cases if c["case"] not in done
                                        or {k: done[c["case"]].get(k) for k in c} != c]
    print(f"{len(cases)} cases, {len(cases) - len(todo)} already in {store}", file=sys.stderr)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the runs' CraneMJWarnings (an MPC solve over its period): the table has the figures
        for k, row in enumerate(_results(todo, args.jobs), 1):
            done[row["case"]] = row
            with open(store, "a") as f:
                f.write(json.dumps(row) + "\n")
            figures = "  ".join(f"{n} {ratio(row, n):.3f}" if ratio(row, n) else f"{n} -" for n in CONTROLLERS)
            print(f"[{k}/{len(todo)}] case {row['case']}: {figures}", file=sys.stderr, flush=True)
    rows = [done[c["case"]] for c in cases if c["case"] in done]
    if not rows:
        print(f"bench_planning: no case in {store} yet", file=sys.stderr)
        return 2
    text = summary(rows)
    tmp = out / "summary.md.tmp"
    tmp.write_text(text + "\n")
    os.replace(tmp, out / "summary.md")
    heatmap(rows, out / "heatmap.png")
    print(text)
    return 0


def _results(todo, jobs):
    if jobs == 1:
        for case in todo:
            yield run_case(case)
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(jobs) as pool:
        for fut in as_completed([pool.submit(run_case, c) for c in todo]):
            yield fut.result()


if __name__ == "__main__":
    sys.exit(main())
