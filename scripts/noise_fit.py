"""Which band-limited noise explains the thesis's white-noise table?

On the linear model (exact 1 kHz zero-order hold, crane_mj.analysis.linear),
for each sample time Ts: fit the power P so that the median LQR x MSE over
the seeds is the thesis's 0.6172 (the one fitted figure), then predict the
other eleven figures (LQR y, LQR-SMC x/y MSE; all six peaks; LQR-PID with
the shipped lqr-pid) as medians with their 10-90 % ranges, and the percentile
at which each thesis figure falls. The noise is the same sequence on both
axes (shared_axes), as crane_mj.scenario.presets uses it.

LQR is linear, so its error is e_step + sqrt(P) e_unit per seed: one run per
seed at P = 1 serves every P of the fit. SMC and LQR-PID are not (SMC's
sign term, the EnI weights): they are run at the fitted P.

    python scripts/noise_fit.py [--seeds 200] [--ts 1,2,3,5,10] [--out docs/noise_fit.md]
"""

from __future__ import annotations

import argparse
import builtins
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from crane_mj import controllers as ctl  # noqa: E402
from crane_mj import thesis  # noqa: E402
from crane_mj.analysis.reproduce import percentile_of  # noqa: E402
from crane_mj.analysis.linear import run_linear  # noqa: E402
from crane_mj.analysis.metrics import mse, peak  # noqa: E402
from crane_mj.plant.analytic import axis_matrices  # noqa: E402
from crane_mj.scenario import CraneParams  # noqa: E402
from crane_mj.sim.disturbance import bandlimited_noise  # noqa: E402

DURATION, DT = 30.0, 1e-3
N = int(round(DURATION / DT)) + 1


def models():
    p = CraneParams()
    return {a: axis_matrices(p, a) for a in ("x", "y")}


def fit_power(ts: float, seeds, mdl, K) -> tuple[float, dict]:
    """P (N^2 s) whose median LQR x MSE is the thesis's, and the LQR runs' unit responses."""
    lqr = ctl.LQR(K)
    base = {a: run_linear(lqr, *mdl[a], duration=DURATION, dt=DT)["position"] for a in mdl}
    unit = {a: [] for a in mdl}
    for s in seeds:
        w = bandlimited_noise(N, DT, power=1.0, sample_time=ts, seed=s)
        for a in mdl:
            unit[a].append(run_linear(lqr, *mdl[a], reference=0.0, duration=DURATION, dt=DT, disturbance=w)["position"])
    unit = {a: np.asarray(v) for a, v in unit.items()}

    def lqr_mse(a, P):
        return np.mean((1.0 - base[a] - math.sqrt(P) * unit[a]) ** 2, axis=1)

    target = thesis.WHITE_NOISE[("lqr", "x")]["mse"]
    lo, hi = 1e6, 1e14  # the median MSE grows monotonically with P over this range
    for _ in range(80):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if np.median(lqr_mse("x", mid)) < target else (lo, mid)
    P = math.sqrt(lo * hi)
    out = {}
    for a in mdl:
        x = base[a] + math.sqrt(P) * unit[a]
        out[("lqr", a)] = {"mse": lqr_mse(a, P), "peak": np.abs(x).max(axis=1)}
    return P, out


def nonlinear_rows(ts, P, seeds, mdl, names=("lqr-smc", "lqr-pid")) -> dict:
    Ax, Bx = mdl["x"]
    out = {}
    for name in names:
        c = ctl.design(name, Ax, Bx)
        for a in mdl:
            ms, pk = [], []
            for s in seeds:
                w = bandlimited_noise(N, DT, power=P, sample_time=ts, seed=s)
                r = run_linear(c, *mdl[a], duration=DURATION, dt=DT, disturbance=w)
                ms.append(mse(r["position"], 1.0))
                pk.append(peak(r["position"]))
            out[(name, a)] = {"mse": np.asarray(ms), "peak": np.asarray(pk)}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--ts", default="1,2,3,5,10")
    ap.add_argument("--out", default=None, help="also write the lines as a Markdown page here")
    args = ap.parse_args(argv)
    lines = []

    def print(text=""):  # noqa: A001 - every line to the terminal and to the page
        lines.append(text)
        builtins.print(text, flush=True)

    mdl = models()
    K, _ = ctl.lqr_gain(*mdl["x"])
    seeds = range(args.seeds)
    print(f"{args.seeds} seeds, 30 s, linear model at 1 kHz (ZOH), the same noise on both axes; "
          "cells: median [10-90 %] | percentile of the thesis's figure")
    for ts in (float(v) for v in args.ts.split(",")):
        P, rows = fit_power(ts, seeds, mdl, K)
        rows.update(nonlinear_rows(ts, P, seeds, mdl))
        miss = []
        print(f"\nTs = {ts:g} s: P = {P:.3g} N^2 s (std {math.sqrt(P / ts):.3g} N), fitted to LQR x MSE")
        for (c, a), v in rows.items():
            cells = []
            for metric in ("mse", "peak"):
                ref = thesis.WHITE_NOISE[(c, a)][metric]
                q = np.percentile(v[metric], [10, 50, 90])
                pct = percentile_of(v[metric], ref)
                # Not the fitted figure, not our LQR-PID (a reading of a lost diagram, searched
                # in scripts/pid_search.py), not LQR-SMC y (the thesis prints its x figures again).
                if c != "lqr-pid" and (c, a) != ("lqr-smc", "y") and (c, a, metric) != ("lqr", "x", "mse"):
                    miss.append(abs(pct - 50.0))
                cells.append(f"{metric} {q[1]:.4f} [{q[0]:.4f}-{q[2]:.4f}] | thesis {ref:.4f} at {pct:3.0f} %")
            print(f"  {c:8s} {a}: " + "; ".join(cells))
        print(f"  fit measure (mean |percentile - 50| over the LQR and LQR-SMC x predictions): {np.mean(miss):.1f}")
    if args.out:
        from crane_mj.io import write_text

        head = ["# The thesis's white-noise table: which band-limited noise explains it", "",
                f"Generated by `python scripts/noise_fit.py --seeds {args.seeds} --ts {args.ts}` (see its docstring: "
                "for each sample time Ts, P fitted to the thesis's LQR x MSE, the rest predictions).", "", "```"]
        write_text(Path(args.out), "\n".join(head + lines + ["```", ""]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
