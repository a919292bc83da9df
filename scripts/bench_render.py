"""Offscreen video speed: render a 30 s run at 1280x720, 30 fps (901 frames).

Prints frames rendered per second (encoding included) and the ratio of
rendering time to the run's simulated duration (the target is <= 1).
Run: python scripts/bench_render.py [--seconds 30] [--size 1280x720] [--camera follow]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from crane_mj.media.video import default_gl_backend, parse_size, render_video


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--camera", default="follow")
    args = ap.parse_args(argv)
    default_gl_backend()  # before MuJoCo is imported: render in this process
    from crane_mj.scenario import load_scenario
    from crane_mj.sim import run_scenario

    traj = run_scenario(load_scenario(None, [f"sim.duration={args.seconds}", "controller.name=lqr-smc"]))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        frames = render_video(Path(tmp) / "bench.mp4", [("LQR-SMC", traj)], size=parse_size(args.size), fps=args.fps,
                              camera=args.camera)
        sec = time.perf_counter() - t0
    print(f"{frames} frames at {args.size}, camera {args.camera}: {sec:.1f} s, {frames / sec:.1f} frames/s, "
          f"render time / run duration = {sec / args.seconds:.2f} (shadows, reflections and MSAA off)")


if __name__ == "__main__":
    main()
