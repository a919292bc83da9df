"""Offscreen video speed: render a 30 s run at 1280x720, 30 fps (900 frames).

Prints frames rendered per second (encoding included) and the ratio of
rendering time to the run's simulated duration (the target is <= 1).
Run: python scripts/bench_render.py [--seconds 30] [--size 1280x720] [--camera follow]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from crane_mj import scenario as scn
from crane_mj.simulate import simulate
from crane_mj.video import parse_size, render_video


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--camera", default="follow")
    args = ap.parse_args(argv)
    sc = scn.resolve(({"sim": {"duration": args.seconds}, "controller": {"name": "lqr-smc"}}, "bench"))
    result = simulate(sc)
    traj = result.trajectory
    runs = [("LQR-SMC", scn.crane_params(sc), traj)]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        frames = render_video(Path(tmp) / "bench.mp4", runs, size=parse_size(args.size), fps=args.fps, camera=args.camera)
        sec = time.perf_counter() - t0
    print(f"{frames} frames at {args.size}, camera {args.camera}: {sec:.1f} s, {frames / sec:.1f} frames/s, "
          f"render time / run duration = {sec / args.seconds:.2f} (shadows, reflections and MSAA off)")


if __name__ == "__main__":
    main()
