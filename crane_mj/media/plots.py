"""Static figures in the thesis's form (matplotlib, headless): PNG at
:data:`crane_mj.media.figures.DPI`, SVG or PDF by the path's suffix."""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..labels import COLORS, LABELS, LINESTYLES  # noqa: E402
from .figures import DPI, KILO, save  # noqa: E402


def axis_signals(traj, axis: str) -> dict[str, np.ndarray]:
    """The signals of one axis that :func:`case_figure` draws.

    A worker process can send these back instead of the whole trajectory.

    Parameters
    ----------
    traj : crane_mj.sim.Trajectory
        The run.
    axis : {"x", "y"}
        The axis.

    Returns
    -------
    dict
        (n,) arrays by name: t s, position m, velocity m/s, angle rad, rate
        rad/s, reference m, and "force_command", the force the drive delivered
        for the controller, N (what MuJoCo applied less the matched
        disturbance: the command itself for the thesis's ideal drive).
    """
    s = traj.axis(axis)
    out = {k: s[k] for k in ("position", "velocity", "angle", "rate", "reference")}
    out["force_command"] = traj.drive_force(axis)
    out["t"] = traj.t
    return out


def _runs(runs, axis: str) -> dict[str, dict]:
    items = runs.items() if isinstance(runs, Mapping) else runs
    return {name: dict(run) if isinstance(run, Mapping) else axis_signals(run, axis) for name, run in items}


def m4_indices(column: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The samples a line chart shows, by M4 aggregation (Jugel et al., VLDB 2014).

    For each run of equal ``column``, its first and last sample and the first
    of its minima and of its maxima: a polyline through them covers, column by
    column, the same vertical extent as through every sample.

    Parameters
    ----------
    column : numpy.ndarray of int, shape (n,)
        Each sample's pixel column (non-decreasing).
    y : numpy.ndarray, shape (n,)
        The values; finite (a NaN is nobody's extreme: :func:`_decimate`
        draws a line with a break as it is).

    Returns
    -------
    numpy.ndarray of int
        Indices into ``y``, in increasing (time) order.
    """
    n = len(y)
    if n == 0:
        return np.arange(0)
    starts = np.flatnonzero(np.r_[True, column[1:] != column[:-1]])
    lengths = np.diff(np.r_[starts, n])
    run = np.repeat(np.arange(len(starts)), lengths)
    keep = [starts, starts + lengths - 1]
    for extreme in (np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)):
        hits = np.flatnonzero(y == extreme[run])
        keep.append(hits[np.r_[True, run[hits][1:] != run[hits][:-1]]])  # the first hit of each run
    return np.unique(np.concatenate(keep))


def pixel_differences(every: np.ndarray, decimated: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How a decimated figure differs from the one drawn from every sample.

    Parameters
    ----------
    every, decimated : numpy.ndarray, shape (h, w, 3)
        RGB images in [0, 1], the same shape.

    Returns
    -------
    diff : numpy.ndarray, shape (h, w)
        The largest channel difference per pixel, in [0, 1].
    ink_changed : numpy.ndarray of bool, shape (h, w)
        The pixels that change side of half coverage (ink: more than half
        covered by some line or text).
    near : numpy.ndarray of bool, shape (h, w)
        The pixels within one of an ink edge of the undecimated figure (where
        antialiasing may move them).
    """
    from scipy import ndimage

    diff = np.abs(every - decimated).max(axis=2)
    ink = (1 - every).max(axis=2) > 0.5
    edge = ndimage.binary_dilation(ink) & ~ndimage.binary_erosion(ink)  # the ink's boundary, a pixel wide each side
    near = ndimage.binary_dilation(edge)
    return diff, ink ^ ((1 - decimated).max(axis=2) > 0.5), near


def _decimate(ax, line, bins_per_pixel: int) -> None:
    """Replace ``line``'s samples with their M4 aggregate on ``ax``'s pixel
    columns (each split in ``bins_per_pixel``), at the figure's current layout
    and dpi. Keeps the endpoints and extremes, so the data limits stay put."""
    x, y = (np.asarray(v, dtype=float) for v in line.get_data())
    if len(x) < 2 or not (np.isfinite(x).all() and np.isfinite(y).all()) or np.any(np.diff(x) < 0):
        return  # a break (NaN) or a line that turns back is drawn as it is
    device_x = ax.transData.transform(np.column_stack([x, np.zeros_like(x)]))[:, 0]
    keep = m4_indices(np.floor(device_x * bins_per_pixel).astype(np.int64), y)
    line.set_data(x[keep], y[keep])


# Quarter-pixel bins: on whole pixel columns M4 keeps each column's extent but
# moves the antialiased corners of the 1.25 px stroke where the envelope steps
# (a few hundred pixels across half coverage, by up to 200/255); a quarter
# pixel leaves 36 on the test's signal (tests/test_reproduce_speed.py) and
# 24-174 on the thesis's six case figures (scripts/check_decimation.py).
BINS_PER_PIXEL = 4


def _difference_inset(ax, runs, base: str = "lqr-smc") -> None:
    """An inset of ``ax`` (the position panel): each other sliding-mode law's
    position less ``base``'s, mm, where the lines lie on one another."""
    others = [n for n in ("smc-boundary", "smc-twisting") if n in runs]
    if base not in runs or not others:
        return
    inset = ax.inset_axes([0.42, 0.1, 0.55, 0.42])
    b = runs[base]
    for name in others:
        s = runs[name]
        n = min(len(s["t"]), len(b["t"]))
        inset.plot(s["t"][:n:10], (s["position"][:n:10] - b["position"][:n:10]) * 1e3, color=COLORS.get(name),
                   ls=LINESTYLES.get(name, "-"), lw=1.0)
    inset.axhline(0, color="k", lw=0.5)
    inset.set_title(f"minus {LABELS.get(base, base)} [mm]", fontsize=7, pad=2)
    inset.tick_params(labelsize=6, pad=1)
    inset.grid(alpha=0.3)


def _magnified_force(ax, runs, window) -> None:
    """Every sample of each force (kN) over ``window`` (s) on ``ax``; a window
    past the run's end moves to the run's middle."""
    end = float(next(iter(runs.values()))["t"][-1])
    if window[1] > end:
        window = (end / 2, end / 2 + window[1] - window[0])
    for name, s in runs.items():
        sel = (s["t"] >= window[0]) & (s["t"] <= window[1])
        ax.plot(s["t"][sel], s["force_command"][sel] / KILO, color=COLORS.get(name), lw=1.0, marker=".", ms=2)
    ax.set_title(f"control force, magnified {window[0]:g}-{window[1]:g} s", fontsize=9)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("force [kN]")
    ax.grid(alpha=0.3)


def case_figure(path, runs, axis: str, title: str, window=(15.0, 15.05), *, decimate: bool = True) -> None:
    """Position, velocity, angle, angular velocity and force of ``axis``, all
    controllers overlaid, plus a magnified force window.

    Parameters
    ----------
    path : str or os.PathLike
        The figure's file; its suffix picks the format (.png at
        :data:`crane_mj.media.figures.DPI`, .svg, .pdf).
    runs : mapping or sequence of pairs
        Controller name -> Trajectory (or the dict :func:`axis_signals`
        returns). Names pick the legend label, colour and line style
        (crane_mj.labels): the sliding-mode laws, which lie on one another,
        are dashed and dotted over the classic law's solid line, and the
        position panel has an inset of their difference from it (mm).
    axis : str
        "x" or "y".
    title : str
        The figure's title.
    window : (float, float)
        The magnified force window, s; one past the run's end moves to its
        middle.
    decimate : bool
        Draw each force line (every sample, 1 kHz) through its M4 aggregate
        on the panel's pixel columns (:func:`m4_indices`), the same picture at
        a fraction of the drawing time; False draws every sample.

    Notes
    -----
    Angles and rates are drawn in degrees, forces in kN.
    """
    runs = _runs(runs, axis)
    fig, axes = plt.subplots(3, 2, figsize=(10, 7.5), constrained_layout=True)
    dense = []
    panels = [("position", "position [m]"), ("velocity", "velocity [m/s]"), ("angle", f"theta_{axis} [deg]"),
              ("rate", f"theta_{axis} rate [deg/s]"), ("force_command", "control force [kN]")]
    for ax, (key, label) in zip(axes.flat, panels):
        for name, s in runs.items():
            y = np.degrees(s[key]) if key in ("angle", "rate") else s[key] / KILO if key == "force_command" else s[key]
            step = 10 if key != "force_command" else 1
            # Classic SMC's chattering force would hide the others: draw it underneath. Force lines stay
            # solid: a dash pattern follows the path's length, which decimation changes.
            ls = LINESTYLES.get(name, "-") if key != "force_command" else "-"
            (line,) = ax.plot(s["t"][::step], y[::step], color=COLORS.get(name), label=LABELS.get(name, name), lw=1.0,
                              ls=ls, zorder=1 if name == "lqr-smc" else 2)
            if key == "force_command":
                dense.append((ax, line))
        if key == "position":
            any_run = next(iter(runs.values()))
            ax.plot(any_run["t"], any_run["reference"], "k--", lw=0.8, label="reference")
            _difference_inset(ax, runs)
        ax.set_ylabel(label)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes.flat[2].legend(fontsize=7)
    _magnified_force(axes.flat[5], runs, window)
    fig.suptitle(title)
    if decimate:
        # The layout once, at the saving dpi (what savefig would do), for the
        # pixel columns; then fixed, so that savefig draws on the same columns
        # (and skips the extra draw pass it makes for a layout engine, a
        # quarter of its time). Decimation keeps every line's extremes: the
        # limits, ticks and so the layout are the undecimated figure's.
        fig.set_dpi(DPI)
        fig.get_layout_engine().execute(fig)
        with matplotlib.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
            fig.set_layout_engine(None)  # None: no engine at all ("none" leaves a placeholder)
        for ax, line in dense:
            _decimate(ax, line, BINS_PER_PIXEL)
    save(fig, path)
    plt.close(fig)


#: A sway angle whose largest magnitude is below this (deg) is numerical
#: noise: the figure says "zero within" its bound instead of drawing it.
NOISE_DEG = 1e-9


def kinematic_figure(path, t, linear, nonlinear, label: str) -> None:
    """One sway angle against time: the linear model beside MuJoCo's
    nonlinear plant, on the thesis's kinematic check trajectory.

    Parameters
    ----------
    path : str or os.PathLike
        The figure's file (.png, .svg or .pdf).
    t : numpy.ndarray
        Times, s.
    linear, nonlinear : numpy.ndarray
        The angle on the linear model and on MuJoCo, rad.
    label : str
        The angle's name ("theta_x").

    Notes
    -----
    Where both angles stay below :data:`NOISE_DEG` (theta_x: the x slide
    moves at a constant speed, nothing excites it), the curves would be
    rounding noise magnified to fill the axes; the figure draws zero and
    says "zero within" the power of ten that bounds them.
    """
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    lin, non = np.degrees(linear), np.degrees(nonlinear)
    peak = float(max(np.abs(lin).max(), np.abs(non).max()))
    if peak < NOISE_DEG:
        bound = 10.0 ** np.ceil(np.log10(peak)) if peak > 0 else 0.0
        ax.plot(t, np.zeros_like(t), lw=1.2, label="linear model and MuJoCo (nonlinear)")
        within = f"zero within {bound:.0e} deg" if bound else "exactly zero"
        ax.text(0.5, 0.62, f"{label}: {within} on both\n(largest {peak:.1e} deg: rounding)", transform=ax.transAxes,
                ha="center", va="center", fontsize=11)
        ax.set_ylim(-1.0, 1.0)
    else:
        ax.plot(t, lin, label="linear model", lw=1.2)
        ax.plot(t, non, "--", label="MuJoCo (nonlinear)", lw=1.2)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{label} [deg]")
    ax.set_title(f"Kinematic check: trolley on x_t = t, y_t = t (1 + sin t); {label}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend()
    save(fig, path)
    plt.close(fig)
