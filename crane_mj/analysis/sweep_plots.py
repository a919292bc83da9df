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


def _norm(values):
    from matplotlib.colors import LogNorm, Normalize

    finite = [v for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return Normalize(0.0, 1.0)
    lo, hi = min(finite), max(finite)
    if lo > 0 and hi / lo > 50:  # forces and chattering span decades
        return LogNorm(lo, hi)
    return Normalize(lo, hi if hi > lo else lo + 1.0)


def heatmap(path, plan, rows, axes, value, label: str, failure_letters) -> None:
    """One PNG at ``path``: per controller, ``value(row)`` over ``axes``
    (a grid as cells, sampled points as dots); failed cells hatched and lettered."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.patches import Rectangle

    from ..io import atomic_path
    from ..labels import LABELS

    names = list(plan.controllers) if plan.controllers else sorted({r["controller"] for r in rows})
    ncols = min(4, len(names))
    nrows = math.ceil(len(names) / ncols)
    fig, axs = plt.subplots(nrows, ncols, figsize=(3.6 * ncols + 1.2, 3.3 * nrows + 0.6), squeeze=False,
                            constrained_layout=True)
    grid = plan.method == "grid"
    if grid:
        cells = _grid_cells(rows, axes, value, failure_letters)
        norm = _norm([v for v, _ in cells.values()])
        xs = sorted({r[axes[0]] for r in rows})
        ys = sorted({r[axes[1]] for r in rows})
    else:
        norm = _norm([value(r) for r in rows if r["failure"] is None])
    cmap = plt.get_cmap("viridis").with_extremes(bad="white")
    mappable = None
    for k, name in enumerate(names):
        ax = axs[k // ncols, k % ncols]
        ax.set_title(LABELS.get(name, name), fontsize=10)
        if grid:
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
            mappable = ax.imshow(np.ma.masked_invalid(z), origin="lower", aspect="auto", cmap=cmap, norm=norm,
                                 extent=(-0.5, len(xs) - 0.5, -0.5, len(ys) - 0.5), zorder=1)
            step_x = max(1, math.ceil(len(xs) / 6))
            step_y = max(1, math.ceil(len(ys) / 8))
            ax.set_xticks(range(0, len(xs), step_x), [_tick(v) for v in xs[::step_x]], fontsize=8)
            ax.set_yticks(range(0, len(ys), step_y), [_tick(v) for v in ys[::step_y]], fontsize=8)
        else:
            mine = [r for r in rows if r["controller"] == name]
            ok = [r for r in mine if r["failure"] is None and value(r) is not None]
            bad = [r for r in mine if r["failure"] is not None]
            mappable = ax.scatter([r[axes[0]] for r in ok], [r[axes[1]] for r in ok], c=[value(r) for r in ok], cmap=cmap,
                                  norm=norm, s=18)
            ax.scatter([r[axes[0]] for r in bad], [r[axes[1]] for r in bad], marker="x", color="k", s=18, lw=0.8)
        ax.set_xlabel(axes[0], fontsize=8)
        ax.set_ylabel(axes[1], fontsize=8)
    for k in range(len(names), nrows * ncols):
        axs[k // ncols, k % ncols].set_visible(False)
    if mappable is not None:
        fig.colorbar(mappable, ax=axs, label=label, shrink=0.9)
    codes = ", ".join(f"{letter} {what}" for what, letter in failure_letters.items())
    fig.suptitle(f"{label}; hatched: failed ({codes})" if grid else f"{label}; x: failed", fontsize=9)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
