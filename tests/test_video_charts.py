"""The strip charts drawn into video frames: where a value lands, what is
revealed at a frame's time, the top view's path, and the legend tile."""

from __future__ import annotations

import math

import imageio.v3 as iio
import numpy as np
import pytest

from crane_mj.cli import main
from crane_mj.media import charts
from crane_mj.media.video import chart_height
from crane_mj.plant import plant_from_scenario
from crane_mj.scenario import load_scenario
from crane_mj.sim.trajectory import Trajectory

PIVOT = (0.0, 0.0, 12.0)


def _traj(offset_mm=100.0, duration=10.0, n=1001):
    """A made-up run: a payload swinging +/-offset_mm on x (one period over the
    run), 40 mm steady on y; the trolley moving 0 -> 5 m (x) and 0 -> 2 m (y)."""
    t = np.linspace(0.0, duration, n)
    dx = offset_mm * 1e-3 * np.sin(2 * math.pi * t / duration)
    dy = np.full(n, 0.04)
    x, y = 5.0 * t / duration, 2.0 * t / duration
    cols = {"payload_dx": dx, "payload_dy": dy, "x": x, "y": y, "ref_x": np.full(n, 5.0), "ref_y": np.full(n, 2.0),
            "payload_x": x + dx + PIVOT[0], "payload_y": y + dy + PIVOT[1]}
    return Trajectory(t=t, columns=cols, plant=plant_from_scenario(load_scenario(None)), pivot=PIVOT)


def _rows_of(image, colour):
    return np.nonzero(np.all(image == colour, axis=-1))


def test_a_value_lands_on_its_row():
    tr = _traj()
    scales = charts.shared_scales([tr])
    # 5 % headroom over the largest |offset|: 105 mm at the panel's edges.
    assert scales.offset_mm == pytest.approx(105.0, rel=1e-6)
    chart = charts.TileChart(tr, 400, 120, scales, titles=False)  # the titles' x and y sit inside the panels
    out = np.zeros((120, 400, 3), np.uint8)
    chart.draw(len(tr.t) - 1, out)  # the whole run revealed
    (a0, a1), _ = chart.panels
    h = a1 - a0  # the upper panel's height, as TileChart lays it out
    # y holds 40 mm: the blue rows of the upper panel sit where 40 mm maps,
    # top + (m - v) / (2 m) (h - 1), within the trace's 2 px thickness.
    rows, cols = _rows_of(out[a0:a0 + h], charts.Y_COLOR)
    expected = (105.0 - 40.0) / 210.0 * (h - 1)
    assert len(rows) and np.all(np.abs(rows - expected) <= 2.0)
    # x's peak (+100 mm at a quarter of the run) is the panel's highest orange row, near the top.
    rows, cols = _rows_of(out[a0:a0 + h], charts.X_COLOR)
    top = rows.min()
    assert abs(top - (105.0 - 100.0) / 210.0 * (h - 1)) <= 2.0
    quarter = chart.left + 0.25 * (chart.right - chart.left)
    assert abs(cols[rows == top].mean() - quarter) <= 2.0


def test_a_frame_reveals_up_to_its_time_with_a_cursor():
    tr = _traj()
    chart = charts.TileChart(tr, 400, 120, charts.shared_scales([tr]))
    out = np.zeros((120, 400, 3), np.uint8)
    k = 300  # t = 3 s of 10: the cursor 30 % across the panels
    chart.draw(k, out)
    c = chart.columns[k]
    assert abs(c - (chart.left + 0.3 * (chart.right - chart.left))) <= 1
    r0, r1 = chart.panel_rows
    assert np.all(out[r0:r1, c] == charts.CURSOR)
    assert np.array_equal(out[:, c + 1:], chart.blank[:, c + 1:])  # the future: empty panels
    assert np.array_equal(out[:, :c], chart.full[:, :c])  # the past: the traces
    assert len(_rows_of(out[:, :c], charts.X_COLOR)[0]) > 0 and len(_rows_of(out[:, c + 1:], charts.X_COLOR)[0]) == 0


def test_tiles_share_their_scales_and_cursor():
    small, large = _traj(50.0), _traj(400.0)
    scales = charts.shared_scales([small, large])
    assert scales.offset_mm == pytest.approx(420.0, rel=1e-6)  # the larger swing, for both tiles
    a, b = (charts.TileChart(tr, 300, 100, scales) for tr in (small, large))
    assert np.array_equal(a.columns, b.columns)  # same times, same cursor columns: synchronised


def test_the_path_from_above():
    tr = _traj()
    scales = charts.shared_scales([tr])
    chart = charts.TileChart(tr, 500, 120, scales, trace=True)
    out = np.zeros((120, 500, 3), np.uint8)
    for k in range(0, 1001, 50):
        chart.draw(k, out)
    square = out[:, chart.chart_width:]
    x0, x1, y0, y1 = scales.plan
    assert x1 - x0 == pytest.approx(y1 - y0)  # equal aspect: a metre is as long across as up
    # The payload ends at (5 m + 0, 2 m + 40 mm): its marker sits where that maps, y up.
    n = 120 - 8
    px = (5.0 - x0) / (x1 - x0) * n + 4
    py = 120 - 5 - (2.04 - y0) / (y1 - y0) * n
    rows, cols = _rows_of(square, charts.X_COLOR)
    near = (np.abs(cols - px) <= 3) & (np.abs(rows - py) <= 3)
    assert near.sum() >= 9  # the 5x5 marker
    # and the path drawn so far runs from the start (lower left) to there
    assert cols.min() < px - 0.5 * n and rows.max() > py + 0.2 * n
    chart.draw(0, out)  # played back from the start: the path is cleared
    assert len(_rows_of(out[:, chart.chart_width:], charts.X_COLOR)[0]) <= 25


def test_five_controllers_put_the_legend_in_the_sixth_tile(tmp_path):
    path = tmp_path / "five.mp4"
    mine = tmp_path / "mine.py"  # a user's factory among the tiles: render --controllers takes file.py:factory
    mine.write_text("import crane_mj as cm\n\ndef make(sc):\n"
                    "    A, B = cm.linearize(sc, 'x')\n    return {'x': cm.design('lqr', A, B), 'y': cm.design('lqr', A, B)}\n")
    argv = ["render", "--set", "sim.duration=0.5", "--set", "reference.x=2",
            "--controllers", f"lqr,lqr-pid,lqr-smc,smc-boundary,{mine}:make", "--out", str(path),
            "--size", "640x352", "--fps", "10", "--trace"]
    assert main(argv) == 0
    frames = iio.imread(path, index=None, plugin="FFMPEG")
    assert frames.shape == (6, 352, 640, 3)
    # 3 x 2 tiles of 208 x 176: the sixth (lower right) holds the legend, in the legend's colours.
    legend = frames[-1][176:, 416:624].astype(int)
    orange = (legend[..., 0] > 200) & (np.abs(legend[..., 1] - 150) < 40) & (legend[..., 2] < 90)
    blue = (legend[..., 0] < 130) & (legend[..., 2] > 200)
    assert orange.sum() > 20 and blue.sum() > 20
    # Every other tile has its chart strip under the 3D view: dark, with orange traces.
    strip = frames[-1][176 - chart_height(176) + 12:176, :208].astype(int)  # below the strip's title
    assert strip.mean() < 80 and ((strip[..., 0] > 200) & (strip[..., 2] < 90)).sum() > 10


def _ink_rows(image, colour, tol=40):
    """Rows of ``image`` holding a pixel within ``tol`` of ``colour`` (text is antialiased)."""
    return np.nonzero((np.abs(image.astype(int) - colour).max(axis=2) < tol).any(axis=1))[0]


@pytest.mark.parametrize("tile_height", [240, 368])
def test_the_strip_has_a_time_axis_with_round_ticks(tile_height):
    tr = _traj(duration=10.0)
    h = chart_height(tile_height)
    chart = charts.TileChart(tr, 320, h, charts.shared_scales([tr]))
    out = np.zeros((h, 320, 3), np.uint8)
    chart.draw(len(tr.t) - 1, out)
    _, (b0, b1) = chart.panels
    w = chart.right - chart.left
    ticks = charts.time_ticks(0.0, 10.0, w, chart.font)
    assert ticks == [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]  # 2 s steps: as many round ticks as fit 312 px at 11 px text
    for tick in ticks:
        c = chart.left + int(round(tick / 10.0 * (w - 1)))
        assert np.all(out[b1:b1 + 3, c] == charts.TEXT), tick  # its mark under the lower panel
    # The labels under the marks: text at least 8 px high (digits and "s" of an 11 px face; 7 px before).
    rows = _ink_rows(out[b1 + 3:], charts.TEXT)
    assert rows.max() - rows.min() + 1 >= 8


def test_time_ticks_are_round_and_fit():
    assert charts.time_ticks(0.0, 60.0, 312, 11) == [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0]
    assert charts.time_ticks(0.0, 8.5, 312, 11) == [0.0, 2.0, 4.0, 6.0, 8.0]
    assert charts.time_ticks(0.0, 0.5, 312, 11) == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    for span in (0.3, 7.0, 30.0, 90.0, 600.0):
        ticks = charts.time_ticks(0.0, span, 150, 11)
        assert 2 <= len(ticks) <= 150 // (4.5 * 11) + 1, span  # each label has room for its width


def test_panel_titles_are_readable_at_tile_size():
    tr = _traj()
    h = chart_height(240)  # a 320 x 240 tile: a 72 px strip
    chart = charts.TileChart(tr, 320, h, charts.shared_scales([tr]))
    (a0, a1), _ = chart.panels
    rows = _ink_rows(chart.blank[a0:a1], charts.TEXT)
    # "payload - trolley, mm": cap height to the comma's tail, 10 px at the 11 px face (7 px before).
    assert chart.font >= 11 and rows.max() - rows.min() + 1 >= 9
    # Drawn over the traces, the title is the same text (outlined): the revealed strip keeps it legible.
    full_rows = _ink_rows(chart.full[a0:a1, : 160], charts.TEXT)
    assert full_rows.max() - full_rows.min() + 1 >= 9
