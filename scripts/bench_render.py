"""Offscreen video speed: a run rendered at 1280x720, 30 fps, with and without the strip charts.

Renders the same runs (one tile, or five side by side with the legend in
the sixth) in one process, interleaved: plain 3D tiles, tiles with their
strip charts, and with the charts and the top view of the payload's path.
Prints frames rendered per second (encoding included) and the ratio of
rendering time to the run's simulated duration (real time or better: <= 1).
Run: python scripts/bench_render.py [--seconds 10] [--size 1280x720] [--runs 1] [--repeats 1]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from crane_mj.media.video import default_gl_backend, parse_size, render_video

CONTROLLERS = ("lqr-smc", "lqr", "lqr-pid", "smc-boundary", "smc-twisting")
MODES = {"plain": {"charts": False}, "charts": {"charts": True}, "charts+trace": {"charts": True, "trace": True}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--camera", default="follow")
    ap.add_argument("--runs", type=int, default=1, choices=range(1, 6), help="tiles: controllers side by side (1 to 5)")
    ap.add_argument("--repeats", type=int, default=1, help="interleaved trials of each mode; the best is kept")
    args = ap.parse_args(argv)
    default_gl_backend()  # before MuJoCo is imported: render in this process
    from crane_mj.scenario import load_scenario
    from crane_mj.sim import run_scenario

    base = load_scenario(None, [f"sim.duration={args.seconds}", "reference.x=10", "reference.y=4"])
    runs = [(name, run_scenario(base.with_controller(name))) for name in CONTROLLERS[:args.runs]]
    best = {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            for mode, options in MODES.items():
                t0 = time.perf_counter()
                frames = render_video(Path(tmp) / "bench.mp4", runs, size=parse_size(args.size), fps=args.fps,
                                      camera=args.camera, **options)
                sec = time.perf_counter() - t0
                best[mode] = min(best.get(mode, sec), sec)
    print(f"{frames} frames at {args.size}, {args.runs} tile(s), camera {args.camera}, best of {args.repeats} "
          "(shadows, reflections and MSAA off)")
    print(f"  {'mode':14} {'s':>7} {'frames/s':>9} {'render/run':>11} {'ratio to plain':>15}")
    for mode, sec in best.items():
        print(f"  {mode:14} {sec:7.2f} {frames / sec:9.1f} {sec / args.seconds:11.2f} {sec / best['plain']:15.2f}")


if __name__ == "__main__":
    main()
