"""Memory and speed of a streamed run against the in-memory one.

Peak RSS: each run in a fresh interpreter of its own (``crane-mj run``,
every physics step recorded), its peak resident set read from the kernel
when it ends (``os.wait4``'s rusage of that child: ru_maxrss, KiB on
Linux), so that no run's peak hides another's:

- in memory, ``--seconds`` (30 s) with ``--json`` only (today's run);
- streamed to Parquet (``--parquet``), 30 s and ``--long`` s (3600: one hour).

Throughput: in one process, the same ``--speed-seconds`` run (60 s) in
memory (``simulate``) and streamed to Parquet (``simulate_streamed``),
and in memory with its Parquet written afterwards, alternated, best of
``--repeats``; the ratios of the steps per second, streamed / in memory,
are printed beside them (above 1: streaming is faster).

The machine may be shared: the load average is printed; compare figures
taken at a low one. Run: python scripts/bench_memory.py [--long 3600]
[--seconds 30] [--speed-seconds 60] [--repeats 3] [--scenario FILE] [--no-rss]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _peak_rss(args: list[str]) -> tuple[float, float, float]:
    """(peak RSS MiB, wall s, CPU s) of ``crane-mj ARGS`` in a fresh interpreter."""
    t0 = time.perf_counter()
    p = subprocess.Popen([sys.executable, "-m", "crane_mj", *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    err = p.stderr.read().decode(errors="replace")
    p.stderr.close()
    if p.returncode != 0:
        raise SystemExit(f"crane-mj {' '.join(args)} failed ({p.returncode}): {err.strip()[-400:]}")
    return usage.ru_maxrss / 1024.0, wall, usage.ru_utime + usage.ru_stime


def _throughput(sets: list[str], source, repeats: int) -> tuple[float, float, float, int]:
    """(in-memory s, in-memory and its Parquet written s, streamed s, steps):
    best of ``repeats``, alternated in this process."""
    import pyarrow.parquet as pq

    import crane_mj as cm
    from crane_mj.analysis.simulate import simulate_streamed

    sc = cm.load_scenario(source, sets)
    best = [float("inf")] * 3
    with tempfile.TemporaryDirectory() as tmp:
        warm = cm.load_scenario(source, [*sets, "sim.duration=1"])
        cm.simulate(warm)  # imports, designs and the Parquet writer's first use, once
        simulate_streamed(warm, parquet=Path(tmp) / "run.parquet")
        for _ in range(repeats):
            t0 = time.perf_counter()
            result = cm.simulate(sc)
            t1 = time.perf_counter()
            pq.write_table(result.trajectory.to_arrow(), Path(tmp) / "mem.parquet", use_dictionary=False)
            t2 = time.perf_counter()
            del result
            t3 = time.perf_counter()
            simulate_streamed(sc, parquet=Path(tmp) / "run.parquet")
            t4 = time.perf_counter()
            best = [min(best[0], t1 - t0), min(best[1], t2 - t0), min(best[2], t4 - t3)]
    return (*best, sc.sim.steps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="the short run's sim.duration (s)")
    ap.add_argument("--long", type=float, default=3600.0, help="the long run's sim.duration (s)")
    ap.add_argument("--speed-seconds", type=float, default=60.0, help="the throughput run's sim.duration (s)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenario", default=None, help="a scenario file (default: the thesis's crane)")
    ap.add_argument("--no-rss", dest="rss", action="store_false", help="the throughput alone")
    args = ap.parse_args()
    scenario = [args.scenario] if args.scenario else []
    print(f"load average {os.getloadavg()[0]:.2f} (cores {os.cpu_count()})")
    if args.rss:
        _peaks(args, scenario)
    mem, written, streamed, steps = _throughput([f"sim.duration={args.speed_seconds:g}"], args.scenario, args.repeats)
    print(f"throughput ({args.speed_seconds:g} s, {steps} steps, best of {args.repeats}, steps/s): in memory "
          f"{steps / mem:,.0f}, in memory then written to Parquet {steps / written:,.0f}, streamed to Parquet "
          f"{steps / streamed:,.0f}")
    print(f"ratio streamed / in memory {mem / streamed:.3f}, streamed / in memory then written {written / streamed:.3f}")
    print(f"load average {os.getloadavg()[0]:.2f}")


def _peaks(args, scenario) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        rows = []
        for label, seconds, out in (("in memory (--json)", args.seconds, ["--json", f"{tmp}/m.json"]),
                                    ("streamed to Parquet", args.seconds, ["--parquet", f"{tmp}/s.parquet"]),
                                    ("streamed to Parquet", args.long, ["--parquet", f"{tmp}/l.parquet"])):
            run = ["run", *scenario, "--set", f"sim.duration={seconds:g}", "--quiet", *out]
            mib, wall, cpu = _peak_rss(run)
            size = Path(out[1]).stat().st_size / 2**20
            rows.append((label, seconds, mib, wall, size))
            print(f"  {label:22s} {seconds:8g} s   peak RSS {mib:7.1f} MiB   wall {wall:7.1f} s   CPU {cpu:7.1f} s   file {size:8.1f} MiB",
                  flush=True)
    short, long = rows[1][2], rows[2][2]
    print(f"peak RSS, {args.long:g} s streamed / {args.seconds:g} s streamed: {long / short:.3f}")
    print(f"peak RSS, {args.long:g} s streamed / {args.seconds:g} s in memory: {long / rows[0][2]:.3f}")


if __name__ == "__main__":
    main()
