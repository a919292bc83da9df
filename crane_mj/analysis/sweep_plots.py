"""Heat maps of a sweep: one panel per controller over two varied keys."""

from __future__ import annotations

import math


def _grid_cells(rows, axes, value, failure_letters):
    """{(controller, a, b): (worst value, letters of the failures)} over the
    rows, the worst (largest) over any other varied key."""
    cells: dict = {}
    for r in rows:
        key = (r["controller"], r[axes[0]], r[axes[1]])
        worst, letters = cells.get(key, (None, ""))
        v = value(r) if r["failure"] is None else None
        if v is not None and (worst is None or v > worst):
            worst = v
        if r["failure"] is not None and failure_letters[r["failure"]] not in letters:
            letters += failure_letters[r["failure"]]
        cells[key] = (worst, letters)
    return cells


def _tick(value) -> str:
    """A grid value in at most about five characters (7428.57 kg reads 7.43k)."""
    if isinstance(value, str):
        return value
    whole = value == int(value)
    if abs(value) >= 10_000 or (abs(value) >= 1000 and not whole):
        return f"{value / 1000:.3g}k"
    return f"{int(value)}" if whole else f"{value:.3g}"


#: Values that agree to this relative tolerance are one value told apart by
#: rounding alone (an LQR's first-tick force, K e, over payloads it ignores):
#: a colour scale of its own would paint the rounding noise.
SAME_REL = 1e-9


def _norm(values):
    """The colour scale of ``values``: log where they span decades, linear
    otherwise, a narrow band about the value where they agree within
    :data:`SAME_REL`."""
    from matplotlib.colors import LogNorm, Normalize

    finite = [v for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return Normalize(0.0, 1.0)
    lo, hi = min(finite), max(finite)
    if math.isclose(lo, hi, rel_tol=SAME_REL):
        pad = 0.01 * abs(hi) or 0.5  # the one value mid-bar
        return Normalize(hi - pad, hi + pad)
    if lo > 0 and hi / lo > 50:  # forces and chattering span decades
        return LogNorm(lo, hi)
    return Normalize(lo, hi)


#: A panel whose own values span less than this share of a shared colour
#: scale is flattened by it (a quarter of viridis is hard to read apart):
#: then every panel gets its own scale and colour bar.
FLAT_SHARE = 0.25


def panel_norms(per_panel: dict) -> tuple[dict, bool]:
    """The colour scale of each panel: one shared by all, unless that would
    flatten a panel whose values differ (their span under the shared scale
    less than :data:`FLAT_SHARE` of the bar), then each panel's own.

    Parameters
    ----------
    per_panel : dict
        Panel name -> its values (None or non-finite for failed cells).

    Returns
    -------
    norms : dict
        Panel name -> matplotlib norm.
    own : bool
        Whether the scales are per panel.
    """
    shared = _norm([v for vs in per_panel.values() for v in vs])
    for values in per_panel.values():
        finite = [v for v in values if v is not None and math.isfinite(v)]
        if len(finite) > 1 and not math.isclose(min(finite), max(finite), rel_tol=SAME_REL):
            span = float(shared(max(finite))) - float(shared(min(finite)))
            if span < FLAT_SHARE:
                return {name: _norm(values) for name, values in per_panel.items()}, True
    return {name: shared for name in per_panel}, False


def axis_label(key: str) -> str:
    """A varied key with its unit, for an axis.

    Parameters
    ----------
    key : str
        ``SECTION.KEY``.

    Returns
    -------
    str
        ``crane.payload_mass [kg]``; the key alone where it has no unit.
    """
    from ..scenario.docs import key_unit

    unit = key_unit(key)
    return f"{key} [{unit}]" if unit else key


def _grid_panel(ax, name, cells, xs, ys, cmap, norm):
    """One controller's cells on ``ax``; failed ones hatched and lettered. The image."""
    import numpy as np
    from matplotlib.patches import Rectangle

    z = np.full((len(ys), len(xs)), np.nan)
    for i, yv in enumerate(ys):
        for j, xv in enumerate(xs):
            v, letters = cells.get((name, xv, yv), (None, ""))
            if v is not None and not letters:
                z[i, j] = v
            if letters:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor="0.85", edgecolor="0.4",
                                       hatch="///", lw=0.0, zorder=2))
                if len(xs) <= 16 and len(ys) <= 16:
                    ax.text(j, i, letters, ha="center", va="center", fontsize=7, zorder=3)
    image = ax.imshow(np.ma.masked_invalid(z), origin="lower", aspect="auto", cmap=cmap, norm=norm,
                      extent=(-0.5, len(xs) - 0.5, -0.5, len(ys) - 0.5), zorder=1)
    step_x = max(1, math.ceil(len(xs) / 6))
    step_y = max(1, math.ceil(len(ys) / 8))
    ax.set_xticks(range(0, len(xs), step_x), [_tick(v) for v in xs[::step_x]], fontsize=8)
    ax.set_yticks(range(0, len(ys), step_y), [_tick(v) for v in ys[::step_y]], fontsize=8)
    return image


def _sampled_panel(ax, name, rows, axes, value, cmap, norm):
    """One controller's sampled points on ``ax`` as dots, failed ones as crosses. The dots."""
    mine = [r for r in rows if r["controller"] == name]
    ok = [r for r in mine if r["failure"] is None and value(r) is not None]
    bad = [r for r in mine if r["failure"] is not None]
    dots = ax.scatter([r[axes[0]] for r in ok], [r[axes[1]] for r in ok], c=[value(r) for r in ok], cmap=cmap,
                      norm=norm, s=18)
    ax.scatter([r[axes[0]] for r in bad], [r[axes[1]] for r in bad], marker="x", color="k", s=18, lw=0.8)
    return dots


def heatmap(path, plan, rows, axes, value, label: str, failure_letters) -> None:
    """Draw one figure of a sweep: per controller, ``value(row)`` over two varied keys.

    Parameters
    ----------
    path : str or os.PathLike
        The figure (.png at crane_mj.media.figures.DPI, .svg or .pdf).
    plan : crane_mj.analysis.sweep.Plan
        The sweep (its method and controllers).
    rows : list of dict
        The sweep's table.
    axes : (str, str)
        The varied keys across and up; labelled with their units.
    value : callable
        A row -> the value drawn (None where there is none).
    label : str
        What the value is, with its unit.
    failure_letters : dict
        Failure cause -> the letter a failed cell shows.

    Notes
    -----
    A grid is drawn as cells (the worst over any other varied key), sampled
    points as dots; failed cells hatched and lettered. The colour scale is
    shared by the panels unless it would flatten one (:func:`panel_norms`);
    then each panel has its own colour bar.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..labels import LABELS
    from ..media.figures import save

    names = list(plan.controllers) if plan.controllers else sorted({r["controller"] for r in rows})
    ncols = min(4, len(names))
    nrows = math.ceil(len(names) / ncols)
    grid = plan.method == "grid"
    if grid:
        cells = _grid_cells(rows, axes, value, failure_letters)
        per_panel = {n: [v for (c, _, _), (v, letters) in cells.items() if c == n and not letters] for n in names}
        xs, ys = sorted({r[axes[0]] for r in rows}), sorted({r[axes[1]] for r in rows})
    else:
        per_panel = {n: [value(r) for r in rows if r["controller"] == n and r["failure"] is None] for n in names}
    norms, own = panel_norms(per_panel)
    extra = 1.1 if own else 0.0  # room for a colour bar per panel
    fig, axs = plt.subplots(nrows, ncols, figsize=((3.2 + extra) * ncols + 1.0, 3.0 * nrows + 0.9), squeeze=False,
                            constrained_layout=True)
    cmap = plt.get_cmap("viridis").with_extremes(bad="white")
    mappable = None
    for k, name in enumerate(names):
        ax = axs[k // ncols, k % ncols]
        ax.set_title(LABELS.get(name, name), fontsize=10)
        if grid:
            mappable = _grid_panel(ax, name, cells, xs, ys, cmap, norms[name])
        else:
            mappable = _sampled_panel(ax, name, rows, axes, value, cmap, norms[name])
        ax.set_xlabel(axis_label(axes[0]), fontsize=8)
        ax.set_ylabel(axis_label(axes[1]), fontsize=8)
        if own:
            bar = fig.colorbar(mappable, ax=ax, shrink=0.9)
            bar.set_label(label, fontsize=7)
            bar.ax.tick_params(labelsize=7)
    for k in range(len(names), nrows * ncols):
        axs[k // ncols, k % ncols].set_visible(False)
    if mappable is not None and not own:
        fig.colorbar(mappable, ax=axs, label=label, shrink=0.9)
    codes = ", ".join(f"{letter} {what}" for what, letter in failure_letters.items())
    failed = f"hatched: failed ({codes})" if grid else "x: failed"
    fig.suptitle(f"{label}{'; colour scale per panel' if own else ''}\n{failed}", fontsize=9)
    save(fig, path)
    plt.close(fig)
