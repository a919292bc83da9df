"""Offscreen video speed: render_video beside its floors, measured in the same run.

Renders the same runs (one tile, or five side by side with the legend in
the sixth) in one process, interleaved round by round, so that a shared,
noisy machine slows every figure of a round alike:

- bare: the floor, a plain ``mujoco.Renderer`` loop over the same frames
  with the same scene options (shadows and reflections off,
  ``offsamples = 0``, ``numquads = 1``), the same tile size and camera:
  ``update_scene``, ``render`` and the pixels read back, nothing else (the
  frame's kinematics are done outside its clock; no captions, charts or
  encoding); "bare cold" is the same loop on a fresh renderer, timed from
  its construction (what every render_video call pays once);
- encode: the encoder alone, as many frames of one fixed image (a rendered
  frame) through render_video's encoder settings;
- plain, charts, charts+trace: crane_mj's render_video, encoding included.

Prints frames per second of each, the ratio of rendering time to the run's
simulated duration (real time or better: <= 1) and each figure's ratio to
the bare renderer's frames per second in the same round (goal for plain:
>= 0.9); with --repeats N, the best time of N rounds, and the median and
range of the per-round ratios.
Run: python scripts/bench_render.py [--seconds 10] [--size 1280x720] [--runs 1] [--repeats N]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from crane_mj.media.video import default_gl_backend, frame_indices, open_writer, parse_size, render_video, tile_grid

CONTROLLERS = ("lqr-smc", "lqr", "lqr-pid", "smc-boundary", "smc-twisting")
MODES = {"plain": {"charts": False}, "charts": {"charts": True}, "charts+trace": {"charts": True, "trace": True}}


class _Bare:
    """The floor: one plain mujoco.Renderer per run, with render_video's scene options."""

    def __init__(self, runs, size, fps, camera):
        import mujoco

        from crane_mj.plant import CraneState, build_model

        _, _, tw, th = tile_grid(len(runs), *size)
        self.camera, self.tiles = camera, []
        for _, traj in runs:
            model = build_model(traj.plant)
            model.vis.quality.offsamples = 0
            model.vis.quality.numquads = 1
            model.vis.global_.offwidth = max(model.vis.global_.offwidth, tw)
            model.vis.global_.offheight = max(model.vis.global_.offheight, th)
            data = mujoco.MjData(model)
            joints = np.column_stack([traj[c] for c in ("x", "y", "theta_x", "theta_y")])
            hoist = traj["hoist"] if traj.hoisting else None
            self.tiles.append((model, data, CraneState(model, data), joints, hoist, mujoco.Renderer(model, th, tw),
                               np.empty((th, tw, 3), np.uint8), frame_indices(traj.t, fps)))
        self.frames = min(len(tile[-1]) for tile in self.tiles)

    def run(self) -> float:
        """Seconds spent in update_scene + render (pixels read back) for every frame of every tile."""
        import mujoco

        busy = 0.0
        for i in range(self.frames):
            for model, data, crane, joints, hoist, renderer, buffer, idx in self.tiles:
                k = idx[i]
                s = np.zeros(8)
                s[:4] = joints[k]
                crane.set_generalized(s, hoist=None if hoist is None else float(hoist[k]))
                for f in (mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_tendon, mujoco.mj_camlight):
                    f(model, data)
                t0 = time.perf_counter()
                renderer.update_scene(data, camera=self.camera)
                renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
                renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
                renderer.render(out=buffer)
                busy += time.perf_counter() - t0
        return busy

    def image(self) -> np.ndarray:
        return self.tiles[0][6]

    def close(self):
        for tile in self.tiles:
            tile[5].close()


def _encode(path, image: np.ndarray, frames: int, size, fps: float) -> float:
    """Seconds to encode ``frames`` copies of ``image`` (tiled to ``size``) with render_video's settings."""
    width, height = size
    canvas = np.zeros((height, width, 3), np.uint8)
    reps = (height // image.shape[0] + 1, width // image.shape[1] + 1, 1)
    canvas[:] = np.tile(image, reps)[:height, :width]
    t0 = time.perf_counter()
    writer = open_writer(path, fps)
    try:
        for _ in range(frames):
            writer.append_data(canvas)
    finally:
        writer.close()
    return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--camera", default="follow")
    ap.add_argument("--runs", type=int, default=1, choices=range(1, 6), help="tiles: controllers side by side (1 to 5)")
    ap.add_argument("--repeats", type=int, default=1, help="interleaved rounds of every figure; the best is kept")
    args = ap.parse_args(argv)
    default_gl_backend()  # before MuJoCo is imported: render in this process
    from crane_mj.scenario import load_scenario
    from crane_mj.sim import run_scenario

    size = parse_size(args.size)
    base = load_scenario(None, [f"sim.duration={args.seconds}", "reference.x=10", "reference.y=4"])
    runs = [(name, run_scenario(base.with_controller(name))) for name in CONTROLLERS[:args.runs]]
    load0 = os.getloadavg()
    rounds = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            # A fresh renderer each round: "bare cold" is its end-to-end cost (the
            # GL context, the model's textures and llvmpipe's shaders compiled in
            # the first frames), as each render_video call pays it; "bare" its
            # second pass, the floor.
            t0 = time.perf_counter()
            bare = _Bare(runs, size, args.fps, args.camera)
            try:
                bare.run()
                sec = {"bare cold": time.perf_counter() - t0, "bare": bare.run()}
                image = bare.image().copy()
            finally:
                bare.close()
            sec["encode"] = _encode(Path(tmp) / "encode.mp4", image, bare.frames, size, args.fps)
            for mode, options in MODES.items():
                t0 = time.perf_counter()
                frames = render_video(Path(tmp) / "bench.mp4", runs, size=size, fps=args.fps,
                                      camera=args.camera, **options)
                sec[mode] = time.perf_counter() - t0
            assert frames == bare.frames
            rounds.append(sec)
    load1 = os.getloadavg()
    best = {name: min(r[name] for r in rounds) for name in rounds[0]}
    ratios = {name: sorted(r["bare"] / r[name] for r in rounds) for name in rounds[0]}
    print(f"{frames} frames at {args.size}, {args.runs} tile(s), camera {args.camera}, best of {args.repeats} "
          f"round(s) (shadows, reflections and MSAA off); load average {load0[0]:.2f} before, {load1[0]:.2f} after")
    print(f"  {'':14} {'s':>7} {'frames/s':>9} {'render/run':>11} {'x bare':>7} {'range':>11}")
    for name, sec in best.items():
        spread = f"{ratios[name][0]:.2f}-{ratios[name][-1]:.2f}" if args.repeats > 1 else ""
        print(f"  {name:14} {sec:7.2f} {frames / sec:9.1f} {sec / args.seconds:11.2f} "
              f"{float(np.median(ratios[name])):7.2f} {spread:>11}")
    print("  x bare: frames/s over the bare renderer's in the same round, median of the rounds "
          "(render_video's goal: >= 0.9 plain)")


if __name__ == "__main__":
    main()
