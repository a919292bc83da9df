"""Figures fit to publish (issue #24): --format png|svg|pdf on reproduce,
compare and sweep; PNG at 200 dpi; forces in kN; the sliding-mode laws told
apart; theta_x's rounding noise said, not drawn; heat maps with units and a
colour scale per panel where a shared one would flatten one."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

from crane_mj.analysis import compare as compare_mod
from crane_mj.analysis import sweep_plots
from crane_mj.analysis.reproduce import output_names
from crane_mj.cli import main
from crane_mj.errors import UsageError
from crane_mj.media import figures, plots

#: The first bytes of each format's files.
MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "pdf": b"%PDF-"}


def _is_format(path, fmt) -> bool:
    head = path.read_bytes()[:400]
    if fmt == "svg":
        return head.startswith(b"<?xml") and b"<svg" in head
    return head.startswith(MAGIC[fmt])


def _figures(out):
    return sorted(p for p in out.iterdir() if p.suffix in (".png", ".svg", ".pdf"))


# -- the commands --------------------------------------------------------------------

@pytest.mark.slow  # 25-30 s on 2 shared cores: every design and 8 figures; the default PNG run is in test_reproduce.py
def test_reproduce_format_svg_writes_svg_and_links_it(tmp_path):
    out = tmp_path / "r"
    assert main(["reproduce", "--out", str(out), "--duration", "1", "--noise-seeds", "0", "--jobs", "2",
                 "--format", "svg"]) == 0
    names = output_names("svg")
    assert sorted(p.name for p in out.iterdir()) == sorted(names)  # no PNG beside them
    drawn = _figures(out)
    assert len(drawn) == 8 and all(_is_format(p, "svg") for p in drawn)
    report = (out / "report.md").read_text()
    linked = [n for n in names if n.endswith(".svg")]
    assert all(f"]({n})" in report for n in linked) and ".png" not in report


def test_compare_format_pdf_writes_pdf_and_links_it(tmp_path):
    out = tmp_path / "c"
    assert main(["compare", "thesis_lqr_x", "--out", str(out), "--set", "sim.duration=1", "--jobs", "2",
                 "--format", "pdf"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["compare.pdf", "metrics.json", "report.md"]
    assert _is_format(out / "compare.pdf", "pdf")
    report = (out / "report.md").read_text()
    assert "](compare.pdf)" in report and ".png" not in report


def test_sweep_format_svg_and_the_default_png_at_200_dpi(tmp_path):
    args = ["sweep", "--vary", "crane.payload_mass=4000,36000", "--vary", "crane.rope_length=5,20",
            "--controllers", "lqr", "--set", "sim.duration=1", "--quiet", "--jobs", "1"]
    assert main([*args, "--out", str(tmp_path / "s"), "--format", "svg"]) == 0
    drawn = _figures(tmp_path / "s")
    assert len(drawn) == 4 and all(p.suffix == ".svg" and _is_format(p, "svg") for p in drawn)
    report = (tmp_path / "s" / "report.md").read_text()
    assert all(f"]({p.name})" in report for p in drawn) and ".png" not in report
    # The default: PNG, at 200 dpi (the file says so, and its size is the figure's inches x 200).
    assert main([*args, "--out", str(tmp_path / "p")]) == 0
    drawn = _figures(tmp_path / "p")
    assert len(drawn) == 4 and all(_is_format(p, "png") for p in drawn)
    with Image.open(drawn[0]) as im:
        assert im.info["dpi"] == pytest.approx((200, 200), abs=0.01)


@pytest.mark.parametrize("command", [["reproduce"], ["compare", "thesis_lqr_x"], ["sweep", "--vary", "crane.payload_mass=1,2"]])
def test_an_unknown_format_is_refused_before_anything_runs(tmp_path, capsys, command):
    out = tmp_path / "o"
    assert main([*command, "--out", str(out), "--format", "jpeg"]) == 2
    err = capsys.readouterr().err
    assert "--format" in err and "png" in err and "svg" in err and "pdf" in err and "Traceback" not in err
    assert not out.exists()


# -- saving ----------------------------------------------------------------------------

def _small_figure():
    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.plot([0, 1, 2], [0, 1, 0])
    return fig


@pytest.mark.parametrize("fmt", ["png", "svg", "pdf"])
def test_save_writes_the_suffixs_format_the_same_bytes_twice(tmp_path, fmt):
    fig = _small_figure()
    figures.save(fig, tmp_path / f"a.{fmt}")
    figures.save(fig, tmp_path / f"b.{fmt}")
    plt.close(fig)
    a, b = (tmp_path / f"a.{fmt}").read_bytes(), (tmp_path / f"b.{fmt}").read_bytes()
    assert _is_format(tmp_path / f"a.{fmt}", fmt)
    assert a == b  # no date, no random ids: the same run gives the same files
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"a.{fmt}", f"b.{fmt}"]  # no temporary left
    if fmt == "png":
        with Image.open(tmp_path / "a.png") as im:
            assert im.size == (400, 300)  # 2 x 1.5 in at 200 dpi


def test_save_and_check_format_refuse_other_formats(tmp_path):
    assert figures.check_format("SVG") == "svg"
    with pytest.raises(UsageError, match="png, svg, pdf"):
        figures.check_format("jpg")
    fig = _small_figure()
    with pytest.raises(UsageError):
        figures.save(fig, tmp_path / "a.jpg")
    plt.close(fig)
    assert list(tmp_path.iterdir()) == []


# -- what the figures show ----------------------------------------------------------------

@pytest.fixture
def captured(monkeypatch):
    """The figures the plotting functions save, instead of their files."""
    got = []
    monkeypatch.setattr(figures, "save", lambda fig, path: got.append(fig))
    monkeypatch.setattr(plots, "save", lambda fig, path: got.append(fig))
    return got


def _signals(n=2001, names=("lqr", "lqr-smc", "smc-boundary", "smc-twisting")):
    t = np.arange(n) * 1e-3
    out = {}
    for k, name in enumerate(names):
        move = (1 - np.exp(-t)) + 1e-3 * k * t  # the sliding-mode laws 1 mm/s apart
        out[name] = {"t": t, "position": move, "velocity": np.gradient(move, t), "angle": 0.01 * np.sin(t),
                     "rate": 0.01 * np.cos(t), "reference": np.ones(n), "force_command": 5e4 * np.exp(-t) + 1e3 * k}
    return out


def test_case_figure_forces_in_kn_and_the_sliding_mode_laws_told_apart(captured):
    runs = _signals()
    plots.case_figure("x.png", runs, "x", "title", window=(0.5, 0.55), decimate=False)
    (fig,) = captured
    position, _, angle, _, force, window = fig.axes[:6]
    assert force.get_ylabel() == "control force [kN]" and window.get_ylabel() == "force [kN]"
    lines = {ln.get_label(): ln for ln in force.get_lines()}
    np.testing.assert_allclose(lines["LQR"].get_ydata(), runs["lqr"]["force_command"] / 1e3)
    # Off the force panels the three sliding-mode laws have three different dash patterns.
    styles = {ln.get_label(): ln.get_linestyle() for ln in angle.get_lines()}
    assert len({styles["LQR-SMC"], styles["SMC boundary layer"], styles["SMC super-twisting"]}) == 3
    # And the position panel has an inset of each one's difference from LQR-SMC, in mm.
    (inset,) = position.child_axes
    diffs = [ln.get_ydata() for ln in inset.get_lines() if len(ln.get_ydata()) > 2]
    t = runs["lqr"]["t"][::10]
    np.testing.assert_allclose(diffs[0], 1e-3 * 1 * t * 1e3, atol=1e-9)  # boundary layer: 1 mm/s later
    np.testing.assert_allclose(diffs[1], 1e-3 * 2 * t * 1e3, atol=1e-9)


def test_case_figure_magnifies_inside_a_short_run(captured):
    plots.case_figure("x.png", _signals(n=3001), "x", "title", decimate=False)  # 3 s: the default window is at 15 s
    window = captured[0].axes[5]
    shown = np.concatenate([ln.get_xdata() for ln in window.get_lines()])
    assert len(shown) and 1.5 <= shown.min() and shown.max() <= 1.55 + 1e-9


def test_compare_figure_forces_in_kn_and_markers_for_the_sliding_mode_laws(captured):
    t = np.linspace(0, 2, 201)
    signals = {(name, s): {"t": t, "x": t + k, "y": 0 * t, "sway_mm": 10 + 0 * t, "fx": 2e4 + 0 * t, "fy": -3e4 + 0 * t}
               for k, name in enumerate(compare_mod.FEEDBACK) for s in ("none", "zvd")}
    compare_mod._plot("c.png", signals, "zvd")
    (fig,) = captured
    axes = np.array(fig.axes).reshape(4, 2)
    assert axes[2, 0].get_ylabel() == "drive force x [kN]" and axes[3, 0].get_ylabel() == "drive force y [kN]"
    assert all(np.allclose(ln.get_ydata(), 20.0) for ln in axes[2, 0].get_lines())
    assert all(np.allclose(ln.get_ydata(), -30.0) for ln in axes[3, 1].get_lines())
    markers = {ln.get_label(): ln.get_marker() for ln in axes[0, 0].get_lines() if not ln.get_label().startswith("_")}
    assert markers["SMC boundary layer"] != markers["SMC super-twisting"]
    assert markers["SMC boundary layer"] not in (None, "None", "") and markers["LQR-SMC"] in (None, "None", "")


def test_kinematic_figure_says_zero_within_the_bound_instead_of_drawing_noise(captured):
    t = np.linspace(0, 5, 501)
    noise = 1e-14 * np.sin(37 * t)  # rad: 5.7e-13 deg at most, what theta_x shows
    plots.kinematic_figure("k.png", t, noise, -noise, "theta_x")
    ax = captured[0].axes[0]
    (line,) = ax.get_lines()
    assert not np.any(line.get_ydata())
    text = " ".join(tx.get_text() for tx in ax.texts)
    assert "zero within 1e-12 deg" in text
    # A real angle is drawn, both curves.
    plots.kinematic_figure("k.png", t, 0.01 * np.sin(t), 0.011 * np.sin(t), "theta_y")
    ax = captured[1].axes[0]
    assert len(ax.get_lines()) == 2 and not ax.texts
    np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), np.degrees(0.01 * np.sin(t)))


# -- heat maps ------------------------------------------------------------------------------

def test_panel_norms_share_a_scale_unless_it_would_flatten_a_panel():
    norms, own = sweep_plots.panel_norms({"a": [1.0, 2.0, 3.0], "b": [1.5, 2.5]})
    assert not own and norms["a"] is norms["b"]
    # LQR-SMC's chattering at 466k beside LQR's 8: a shared log scale leaves LQR a sliver.
    norms, own = sweep_plots.panel_norms({"lqr": [7.98, 8.03], "lqr-smc": [4.66e5, 4.68e5]})
    assert own and float(norms["lqr"](7.98)) == 0.0 and float(norms["lqr"](8.03)) == 1.0
    # Values equal up to rounding flatten nothing: they are one value, and drawn mid-bar.
    norms, own = sweep_plots.panel_norms({"lqr": [70710.678118655, 70710.678118654], "smc": [2e5, 3e5]})
    assert not own
    alone = sweep_plots._norm([70710.678118655, 70710.678118654])
    assert float(alone(70710.678118655)) == pytest.approx(0.5, abs=1e-6)


class _Plan:
    method = "grid"
    controllers = ("lqr", "lqr-smc")


def _rows(offset_smc):
    """Both controllers over a 2 x 2 grid; LQR-SMC's values ``offset_smc`` above LQR's."""
    return [{"controller": c, "crane.payload_mass": m, "crane.rope_length": r, "failure": None,
             "v": m / 1e3 + r + (offset_smc if c == "lqr-smc" else 0.0)}
            for c in _Plan.controllers for m in (4000.0, 36000.0) for r in (5.0, 20.0)]


@pytest.mark.parametrize("flat", [False, True])
def test_heatmap_axes_carry_units_and_a_bar_per_panel_only_where_needed(captured, flat):
    # LQR's 9-56 beside LQR-SMC's 1e5 more: on one (log) scale LQR's panel is a fifth of the bar.
    rows = _rows(1e5 if flat else 1.0)
    sweep_plots.heatmap("h.png", _Plan, rows, ("crane.payload_mass", "crane.rope_length"),
                        lambda r: r["v"], "value [s]", {"diverged": "D"})
    fig = captured[0]
    panels = [ax for ax in fig.axes if ax.get_title()]
    assert [ax.get_xlabel() for ax in panels] == ["crane.payload_mass [kg]"] * 2
    assert [ax.get_ylabel() for ax in panels] == ["crane.rope_length [m]"] * 2
    bars = [ax for ax in fig.axes if not ax.get_title()]
    assert len(bars) == (2 if flat else 1)
    lows = [im.norm.vmin for ax in panels for im in ax.get_images()]
    assert (lows[0] != lows[1]) == flat
    assert ("colour scale per panel" in fig.get_suptitle()) == flat


def test_a_sweeps_force_heat_maps_are_in_kn(tmp_path, captured, monkeypatch):
    from crane_mj.analysis import sweep_report

    drawn = {}
    real = sweep_plots.heatmap

    def spy(path, plan, rows, axes, value, label, letters):
        drawn[path.name] = (label, [value(r) for r in rows])
        return real(path, plan, rows, axes, value, label, letters)

    monkeypatch.setattr(sweep_plots, "heatmap", spy)
    monkeypatch.setattr(sweep_report, "report", lambda *a, **k: "report")
    monkeypatch.setattr(sweep_report, "write_table", lambda *a, **k: None)
    rows = [{**r, "x.u_peak": 2.5e4, "y.u_peak": 1e4, "x.u_total_variation": 3e5, "y.u_total_variation": 1e3,
             "payload.time_to_50mm": 4.0, "payload.residual_sway_mm": 3.0} for r in _rows(1.0)]
    sweep_report.write_outputs(tmp_path / "o", _Plan, rows, axes=("crane.payload_mass", "crane.rope_length"),
                               ran=0, run_s=0.0, fig_format="svg")
    assert sorted(drawn) == ["heatmap_chattering.svg", "heatmap_peak_force.svg", "heatmap_residual_sway.svg",
                             "heatmap_time_to_50mm.svg"]
    assert drawn["heatmap_peak_force.svg"] == ("peak drive force (larger axis) [kN]", [25.0] * 8)
    assert drawn["heatmap_chattering.svg"] == ("chattering index (larger axis) [kN/s]", [300.0] * 8)
    assert drawn["heatmap_time_to_50mm.svg"][1] == [4.0] * 8  # seconds stay seconds
