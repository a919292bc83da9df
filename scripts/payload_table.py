"""docs/payload.md's table: every controller designed on the single pendulum
against its double-pendulum-aware counterpart, on a hook crane.

    python scripts/payload_table.py            # run the cases, rewrite the table in docs/payload.md
    python scripts/payload_table.py --print    # print the table only

The cases are ``scripts/scenarios/hook_heavy.toml`` (5 t hook block on the
10 m rope, 3 m slings, 8 t payload) and the same crane with the thesis's
16 t payload under a 1 t hook on 2 m slings; the base move is that file's
20 m trapezoidal bridge move. Each row is one MuJoCo run; every number in
the table is measured by :func:`measure` from the run's trajectory.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "payload.md"
START, END = "<!-- payload-table: start -->", "<!-- payload-table: end -->"

#: The cases: name -> overrides of hook_heavy.toml.
CASES = {
    "hook-heavy (5 t hook, 3 m slings, 8 t payload)": [],
    "thesis's 16 t payload (1 t hook, 2 m slings)": ["crane.payload_mass=16000", "crane.hook_mass=1000",
                                                    "crane.sling_length=2"],
}
#: The rows: label -> (controller, shaper[, controller options]); single-pendulum designs first, each beside
#: its counterpart.
ROWS = {
    "servo, unshaped": ("servo", "none"),
    "servo + ZV (single mode)": ("servo", "zv"),
    "servo + ZVD (single mode)": ("servo", "zvd"),
    "servo + ZV*ZV (two-mode)": ("servo", "zv-zv"),
    "servo + ZVD*ZVD (two-mode, robust)": ("servo", "zvd-zvd"),
    "servo + EI*EI (two-mode, robust)": ("servo", "ei-ei"),
    "LQR on the single pendulum": ("lqr", "none"),
    "LQR on the double pendulum (lqr-double)": ("lqr-double", "none"),
    "planned, single pendulum": ("planned", "none"),
    "planned, single pendulum, payload observer off": ("planned", "none", {"payload_observer": 0.0}),
    "planned, double pendulum (plan_model = double)": ("planned-double", "none"),
    "MPC, single pendulum": ("mpc", "none"),
    "MPC, single pendulum, payload observer off": ("mpc", "none", {"payload_observer": 0.0}),
    "MPC, double pendulum (plan_model = double)": ("mpc-double", "none"),
}


def scenario(case_sets, controller: str, shaper: str, duration: float | None = None, options=None):
    """The scenario of one row: hook_heavy.toml, the case's overrides, the row's controller and shaper.

    The single-pendulum LQR, planned tracker and MPC are designed on all the rope carries (hook and
    payload) at the rope's end (controller.design_payload_mass), as a crane without a load model would
    be; "planned-double" and "mpc-double" are planned and mpc with controller.plan_model = "double"
    (designed on the true hook and payload); the servo keeps the file's 10 rad/s.
    """
    from crane_mj.scenario import load_scenario

    sets = [*case_sets, f"shaping.shaper={shaper}"] + ([f"sim.duration={duration}"] if duration else [])
    sc = load_scenario("hook_heavy", sets)
    name, _, double = controller.partition("-double") if controller != "lqr-double" else (controller, "", "")
    if name != "servo":
        sc = sc.with_controller(name)
    if name in ("lqr", "planned", "mpc") and controller == name:
        sc = sc.replace(controller=sc.controller.replace(design_payload_mass=sc.crane.hanging_mass))
    elif name != controller:
        sc = sc.replace(controller=sc.controller.replace(plan_model="double"))
    if options:
        sc = sc.replace(controller=sc.controller.replace(**options))
    return sc


def measure(sc) -> dict:
    """One run's figures, as the project's metrics define them (crane_mj.analysis.metrics.payload_metrics).

    Returns
    -------
    dict
        payload_mm, hook_mm: the largest horizontal offset from the trolley after stop_time (the bridge
        and trolley slower than 2 cm/s from then on), mm; time_to_50mm, s (None: never); mode_mm: the
        payload's swing left at each of the two pendulum frequencies after stop_time (the amplitude of
        its offset's Fourier component there), mm.
    """
    from crane_mj.analysis.simulate import simulate
    from crane_mj.plant.double import axis_mode_frequencies

    r = simulate(sc)
    m = r.metrics["payload"]
    t, c = r.trajectory.t, r.trajectory.columns
    stop = m["stop_time"]
    out = {"time_to_50mm": m["time_to_50mm"], "payload_mm": m["residual_sway_mm"], "hook_mm": None, "mode_mm": None}
    if stop is None:
        return out
    late = t >= stop
    out["hook_mm"] = float(1e3 * np.hypot(c["hook_dx"], c["hook_dy"])[late].max())
    dx, tt = c["payload_dx"][late], t[late]
    modes = axis_mode_frequencies(sc.crane, "x")
    out["mode_mm"] = [float(2e3 * abs(np.mean((dx - dx.mean()) * np.exp(-1j * w * tt)))) for w in modes]
    return out


def headline(case_sets=(), duration: float | None = None) -> tuple[float, float, float]:
    """The goal's ratio: (ZV's payload residual mm, ZV*ZV's mm, ZV / ZV*ZV) on a case."""
    zv = measure(scenario(case_sets, "servo", "zv", duration))["payload_mm"]
    two = measure(scenario(case_sets, "servo", "zv-zv", duration))["payload_mm"]
    return zv, two, zv / two


def _fmt(v, digits=1) -> str:
    return "never" if v is None else f"{v:.{digits}f}"


def table(skip=()) -> str:
    """The markdown: one table per case, and the headline ratio of each (the rows whose label starts with
    one of ``skip`` left out)."""
    from crane_mj.plant.double import axis_mode_frequencies

    lines = []
    for case, sets in CASES.items():
        sc = scenario(sets, "servo", "none")
        w1, w2 = axis_mode_frequencies(sc.crane, "x")
        lines += [f"**{case}**: modes {w1:.3f} and {w2:.3f} rad/s (pivot held); the single-mode shapers' "
                  f"sqrt(g / l) = {math.sqrt(sc.crane.gravity / sc.crane.rope_length):.3f} rad/s.", "",
                  "| controller | payload residual sway mm | hook residual sway mm | payload swing at mode 1 / 2 mm "
                  "| time to +/- 50 mm s |", "|---|---|---|---|---|"]
        rows = {}
        for label, (controller, shaper, *options) in ROWS.items():
            if label.startswith(tuple(skip)):
                continue
            rows[label] = f = measure(scenario(sets, controller, shaper, options=options[0] if options else None))
            modes = "-" if f["mode_mm"] is None else f"{f['mode_mm'][0]:.2f} / {f['mode_mm'][1]:.2f}"
            lines.append(f"| {label} | {_fmt(f['payload_mm'])} | {_fmt(f['hook_mm'])} | {modes} | "
                         f"{_fmt(f['time_to_50mm'], 2)} |")
        zv, two = rows["servo + ZV (single mode)"]["payload_mm"], rows["servo + ZV*ZV (two-mode)"]["payload_mm"]
        lines += ["", f"ZV / ZV*ZV payload residual sway: {zv / two:.1f}x.", ""]
    return "\n".join(lines).rstrip() + "\n"


def write(text: str, page: Path = PAGE) -> None:
    """Put ``text`` between the page's markers (a temporary file renamed into place)."""
    doc = page.read_text()
    if START not in doc or END not in doc:
        raise SystemExit(f"{page} has no {START} ... {END} markers")
    head, rest = doc.split(START, 1)
    _, tail = rest.split(END, 1)
    tmp = page.with_name(page.name + ".tmp")
    tmp.write_text(f"{head}{START}\n{text}{END}{tail}")
    os.replace(tmp, page)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--print", action="store_true", help="print the table, do not write docs/payload.md")
    args = p.parse_args(argv)
    text = table()
    if args.print:
        print(text)
    else:
        write(text)
        print(f"wrote the table in {PAGE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
