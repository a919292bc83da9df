"""The case figures' M4 decimation against the figures drawn from every sample.

Runs the thesis's 30-run matrix in this process (about 15 s), draws each of
the six case figures twice, decimated (as `crane-mj reproduce` does) and
from every sample (``case_figure(..., decimate=False)``), decodes both PNGs
and prints, per figure: the pixels that differ at all, the largest
difference (of 255), the pixels that change side of half coverage, how many
pixels off by more than 64/255 lie farther than a pixel from an ink edge of
the undecimated figure (0 means: antialiasing only), and how many differ
outside the force panel (0: the other panels are untouched).
Run: python scripts/check_decimation.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import matplotlib.image as mimg
import numpy as np

from crane_mj import scenario as scn
from crane_mj.analysis.reproduce import CASE_TITLES, run_matrix_entry
from crane_mj.media.plots import case_figure, pixel_differences
from crane_mj.scenario import presets


def main() -> None:
    opts = {"white_model": "bandlimited", "white_power": presets.WHITE_POWER,
            "white_sample_time": presets.WHITE_SAMPLE_TIME, "white_std": scn.WHITE_STD,
            "white_bandwidth": scn.WHITE_BANDWIDTH, "seed": 0, "duration": 30.0, "noise_seeds": 0}
    names = (*scn.THESIS_CONTROLLERS, *scn.EXTRA_CONTROLLERS)
    print(f"{'figure':10s} {'pixels':>9s} {'differ':>7s} {'largest':>8s} {'cross 50 %':>10s} "
          f"{'>64 off edge':>12s} {'outside force':>13s}")
    with tempfile.TemporaryDirectory() as tmp:
        for case in scn.THESIS_CASES:
            for axis in ("x", "y"):
                runs = {c: run_matrix_entry((c, axis, case, opts, False))[2] for c in names}
                images = {}
                for decimate in (False, True):
                    path = Path(tmp) / f"{case}_{axis}_{decimate}.png"
                    case_figure(path, runs, axis, f"{CASE_TITLES[case]}: {axis} axis", decimate=decimate)
                    images[decimate] = mimg.imread(path)[..., :3]
                diff, crossed, near = pixel_differences(images[False], images[True])
                h, w = diff.shape
                outside = diff.copy()
                outside[2 * h // 3:, : w // 2] = 0.0  # the force panel: bottom left of the 3 x 2 grid
                print(f"{case + '_' + axis:10s} {h * w:9d} {int((diff > 0).sum()):7d} {round(255 * diff.max()):8d} "
                      f"{int(crossed.sum()):10d} {int(((diff > 64 / 255) & ~near).sum()):12d} "
                      f"{int((outside > 0).sum()):13d}")


if __name__ == "__main__":
    main()
