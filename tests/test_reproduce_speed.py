"""reproduce's speed work: the M4 decimation of the case figures' force lines
(the same picture, pixel for pixel up to antialiasing) and the pool's
priority calls that let a case's figure run while the other runs wait."""

import matplotlib.image as mimg
import numpy as np
import pytest

from crane_mj.media import plots
from crane_mj.media.plots import case_figure, m4_indices, pixel_differences

CONTROLLERS = ("lqr", "lqr-pid", "lqr-smc", "smc-boundary", "smc-twisting")


def test_m4_keeps_each_columns_first_last_min_and_max_in_time_order():
    col = np.array([0, 0, 0, 0, 0, 1, 1, 3, 3, 3, 3])
    y = np.array([2.0, 5, -1, 5, 0, 7, 7, 1, -3, 4, -3])
    # Column 0: first 0, max 1 (the first of two), min 2, last 4; column 1: two samples, both kept;
    # column 3: first 7, min 8 (the first of two), max 9, last 10.
    assert m4_indices(col, y).tolist() == [0, 1, 2, 4, 5, 6, 7, 8, 9, 10]
    assert m4_indices(np.zeros(1, int), np.ones(1)).tolist() == [0]
    assert m4_indices(np.zeros(0, int), np.zeros(0)).tolist() == []


def _runs(n=30001):
    """Five controllers' signals shaped like the thesis's: smooth moves, and for LQR-SMC
    a force chattering at 1 kHz around its smooth part (a random sign and size each step)."""
    t = np.arange(n) * 1e-3
    rng = np.random.default_rng(7)
    out = {}
    for k, name in enumerate(CONTROLLERS):
        move = 1 - np.exp(-t / (2 + k)) * np.cos(0.4 * t)
        force = 2e4 * np.exp(-t / (3 + k)) * np.sin(0.9 * t + k)
        if name == "lqr-smc":
            force = force + 6e3 * (1 + 0.5 * np.sin(0.3 * t)) * rng.choice([-1.0, 1.0], n) * rng.uniform(0.3, 1.0, n)
        out[name] = {"t": t, "position": move, "velocity": np.gradient(move, t), "angle": 0.02 * np.sin(t) * np.exp(-t / 9),
                     "rate": 0.02 * np.cos(t) * np.exp(-t / 9), "reference": np.ones(n), "force_command": force}
    return out


def _pixels(tmp_path, name, **kw):
    path = tmp_path / f"{name}.png"
    case_figure(path, _runs(), "x", "M4 check", **kw)
    return mimg.imread(path)[..., :3]


def _compare(every, decimated):
    diff, ink_changed, near = pixel_differences(every, decimated)
    rows, cols = np.nonzero(diff)
    return diff, ink_changed, near, rows, cols


def test_decimated_case_figure_is_the_undecimated_one_up_to_antialiasing(tmp_path):
    every = _pixels(tmp_path, "every", decimate=False)
    decimated = _pixels(tmp_path, "m4")
    assert every.shape == decimated.shape == (1500, 2000, 3)  # 10 x 7.5 in at 200 dpi
    diff, ink_changed, near, rows, cols = _compare(every, decimated)
    assert len(rows)  # decimated: not the same picture to the bit
    h, w = diff.shape
    # Only the force panel (bottom left) changes: the other panels are drawn as before.
    assert rows.min() > 2 * h // 3 and cols.max() < w // 2
    # The differences are the antialiased edges of the 1.25 px strokes: M4 keeps each
    # quarter-pixel column's extent, not the sub-pixel places of every vertex near it.
    # Achieved on these signals at 200 dpi: 43 of 3e6 pixels change side of the half-coverage
    # mark (at 90 dpi 36 of 1.05e6), the largest difference is 113/255, and every pixel off
    # by more than 64/255 lies within a pixel of an ink edge of the undecimated figure.
    assert ink_changed.sum() <= 50
    assert not (diff > 64 / 255)[~near].any()
    assert diff.max() < 150 / 255


def test_the_pixel_check_sees_a_decimation_that_drops_extremes(tmp_path, monkeypatch):
    # The same check against a plain stride that keeps as many samples as M4 does here
    # (every 5th): the chattering band loses its extremes, 3731 pixels change side of the
    # mark, so the tolerances above tell a right decimation from a wrong one.
    every = _pixels(tmp_path, "every", decimate=False)
    monkeypatch.setattr(plots, "m4_indices", lambda column, y: np.arange(0, len(y), 5))
    strided = _pixels(tmp_path, "stride")
    ink_changed = _compare(every, strided)[1]
    assert ink_changed.sum() > 20 * 50


class _InlinePool:
    """WorkerPool's submit/results in this process, one call at a time, nothing ahead:
    the order reproduce asks for, recorded as (function name, first argument)."""

    log: list = []

    def __init__(self, jobs):
        self.waiting, self.urgent, self.count = [], [], 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def submit(self, fn, *args, priority=False):
        (self.urgent if priority else self.waiting).append((self.count, fn, args))
        self.count += 1
        return self.count - 1

    def pending(self):
        return len(self.waiting) + len(self.urgent)

    def results(self):
        while self.urgent or self.waiting:
            i, fn, args = (self.urgent or self.waiting).pop(0)
            first = args[0]
            self.log.append((fn.__name__, first[0].name if fn.__name__ == "_figure" else
                             "/".join(map(str, first[:3])) if isinstance(first, tuple) else ""))
            yield i, fn(*args)


def test_each_case_is_drawn_as_soon_as_its_runs_are_in(tmp_path, monkeypatch, stub_figures):
    from crane_mj.analysis import reproduce as rep

    monkeypatch.setattr(rep, "WorkerPool", _InlinePool)
    _InlinePool.log = []
    rep.reproduce(tmp_path / "r", duration=1, controllers=("lqr", "lqr-smc"), noise_seeds=2, progress=False)
    runs = lambda case, axis: [("run_matrix_entry", f"{c}/{axis}/{case}") for c in ("lqr", "lqr-smc")]  # noqa: E731
    figure = lambda case, axis: [("_figure", f"{case}_{axis}.png")]  # noqa: E731
    expected = [*runs("none", "x"), *figure("none", "x"), *runs("none", "y"), *figure("none", "y"),
                *runs("white", "x"), *figure("white", "x"), *runs("white", "y"), *figure("white", "y"),
                ("kinematic_check", ""), *runs("sine", "x"), *figure("sine", "x"), *runs("sine", "y"),
                *figure("sine", "y"), *(("run_noise_entry", f"{c}/{a}/1") for a in ("x", "y") for c in ("lqr", "lqr-smc"))]
    assert _InlinePool.log == expected
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == sorted(rep.output_names())


def _failing_figure(*args, **kwargs):
    raise RuntimeError("no figure today")


def test_a_failing_figure_stops_reproduce_and_leaves_the_old_results(tmp_path, monkeypatch):
    import multiprocessing as mp

    from crane_mj.analysis.reproduce import reproduce

    out = tmp_path / "res"
    out.mkdir()
    (out / "report.md").write_text("old report\n")
    (out / "notes.txt").write_text("mine\n")
    # The workers are forked from this process: they draw with the failing function too.
    monkeypatch.setattr(plots, "case_figure", _failing_figure)
    with pytest.raises(RuntimeError, match="no figure today"):
        reproduce(out, jobs=2, duration=1, controllers=("lqr",), noise_seeds=0, progress=False)
    assert {p.name: p.read_text() for p in out.iterdir()} == {"report.md": "old report\n", "notes.txt": "mine\n"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]  # no staging folder left
    assert mp.active_children() == []
