"""Make the figures of docs/: every image there is listed in FIGURES, with what makes it.

    python scripts/docs_figures.py                 # all of them
    python scripts/docs_figures.py --only crane    # the picture (seconds)
    python scripts/docs_figures.py --only atlas    # the atlas heat maps: the sweep of docs/sweeps.md

``crane``: docs/crane.png, the thesis's crane rendered offscreen (the
overview camera, 960x540) with the payload swinging 8 deg, the rope drawn
as the videos draw it (crane_mj.media.video). ``atlas``: the robustness
atlas, ``crane-mj sweep scripts/scenarios/atlas.toml --vary
crane.payload_mass=2000:40000:8 --vary crane.rope_length=3:20:8 --controllers
lqr,lqr-smc,smc-boundary,smc-twisting`` (256 runs, a few minutes on 2 cores;
the finished cases are kept in results/atlas/cases, so a second run only
redraws), its four heat maps copied to docs/atlas_*.png. ``envelope``: the
planner's envelope, ``python scripts/bench_planning.py --out
results/envelope`` (200 cases, hours on 2 cores, resumed from
results/envelope/cases.jsonl), its heat map copied to docs/planning_envelope.png.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"

#: Every figure in docs/ -> what makes it (tests/test_docs.py checks the list against the folder).
FIGURES = {
    "crane.png": "crane",
    "atlas_time_to_50mm.png": "atlas",
    "atlas_residual_sway.png": "atlas",
    "atlas_peak_force.png": "atlas",
    "atlas_chattering.png": "atlas",
    "planning_envelope.png": "envelope",
}
ATLAS = ["scripts/scenarios/atlas.toml", "--vary", "crane.payload_mass=2000:40000:8", "--vary", "crane.rope_length=3:20:8",
         "--controllers", "lqr,lqr-smc,smc-boundary,smc-twisting"]
HEATMAPS = {"atlas_time_to_50mm.png": "heatmap_time_to_50mm.png", "atlas_residual_sway.png": "heatmap_residual_sway.png",
            "atlas_peak_force.png": "heatmap_peak_force.png", "atlas_chattering.png": "heatmap_chattering.png"}


def crane() -> None:
    """docs/crane.png: one frame of a free swing, offscreen."""
    from crane_mj.io import atomic_path
    from crane_mj.media.video import render_frames
    from crane_mj.scenario import load_scenario
    from crane_mj.sim import run_scenario

    sc = load_scenario(None, ["controller.name=none", "sim.duration=1", "initial.sway_x_deg=8", "initial.sway_y_deg=4",
                              "reference.x=0"])
    frame = render_frames(run_scenario(sc), [0.0], size=(960, 540), camera="overview")[0]
    import imageio.v2 as iio

    with atomic_path(DOCS / "crane.png") as tmp:
        iio.imwrite(tmp, frame, format="png")
    print("wrote docs/crane.png")


def atlas(jobs: int | None) -> None:
    """The atlas sweep into results/atlas (resumed), its heat maps into docs/."""
    from crane_mj.cli import main

    out = ROOT / "results" / "atlas"
    argv = ["sweep", *ATLAS, "--out", str(out)] + (["--jobs", str(jobs)] if jobs else [])
    if main(argv) != 0:
        raise SystemExit("the atlas sweep failed")
    for name, made in HEATMAPS.items():
        shutil.copyfile(out / made, DOCS / name)
        print(f"wrote docs/{name}")


def envelope(jobs: int | None) -> None:
    """The planner's envelope into results/envelope (resumed), its heat map into docs/."""
    import subprocess

    out = ROOT / "results" / "envelope"
    cmd = [sys.executable, str(ROOT / "scripts" / "bench_planning.py"), "--out", str(out), "--jobs", str(jobs or 1)]
    if subprocess.run(cmd).returncode != 0:
        raise SystemExit("the envelope bench failed")
    shutil.copyfile(out / "heatmap.png", DOCS / "planning_envelope.png")
    print("wrote docs/planning_envelope.png")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=sorted(set(FIGURES.values())), help="make only these figures")
    parser.add_argument("--jobs", type=int, default=None, help="atlas: processes (default: all cores)")
    args = parser.parse_args(argv)
    import os

    os.chdir(ROOT)  # the atlas's scenario path is relative to the repository
    if args.only in (None, "crane"):
        crane()
    if args.only in (None, "atlas"):
        atlas(args.jobs)
    if args.only in (None, "envelope"):
        envelope(args.jobs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
