"""How every static figure is saved: the format, the resolution, the units.

``reproduce``, ``compare`` and ``sweep`` take ``--format png|svg|pdf``; each
figure goes through :func:`save`, which writes it whole or not at all (a
temporary name, renamed) at :data:`DPI` for PNG, and with no creation date in
SVG and PDF, so that the same run gives the same bytes.
"""

from __future__ import annotations

import os

from ..errors import UsageError

#: The figure formats the commands write.
FORMATS = ("png", "svg", "pdf")
#: Resolution of PNG figures (dots per inch): print quality.
DPI = 200
#: Forces are plotted in kN: N / KILO.
KILO = 1e3


def check_format(fmt: str) -> str:
    """The figure format ``fmt``, lower-cased.

    Parameters
    ----------
    fmt : str
        ``"png"``, ``"svg"`` or ``"pdf"`` (any case).

    Returns
    -------
    str
        The format, lower-case.

    Raises
    ------
    UsageError
        For anything else, in one line naming the allowed formats.
    """
    low = str(fmt).lower()
    if low not in FORMATS:
        raise UsageError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    return low


def save(fig, path: str | os.PathLike) -> None:
    """Write the matplotlib figure ``fig`` to ``path``, in the format of its suffix.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure; it is not closed here.
    path : str or os.PathLike
        Where to write, ending in .png, .svg or .pdf. PNG at :data:`DPI` dots
        per inch; SVG and PDF without a creation date (and SVG with fixed
        element ids), so that two runs give the same bytes.
    """
    import matplotlib

    from ..io import atomic_path

    fmt = check_format(os.fspath(path).rsplit(".", 1)[-1])
    metadata = {"png": None, "svg": {"Date": None}, "pdf": {"CreationDate": None, "ModDate": None}}[fmt]
    with matplotlib.rc_context({"svg.hashsalt": "crane-mj"}), atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format=fmt, metadata=metadata)
