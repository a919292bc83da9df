"""The installed crane-mj version, read from the package metadata (the base
layer: the CLI, ``crane_mj.__version__`` and the sweep's case keys read it here)."""

from __future__ import annotations

#: The version of an uninstalled source tree (no package metadata to read).
UNKNOWN_VERSION = "0+unknown"


def release() -> str:
    """The installed distribution's version.

    Returns
    -------
    str
        Its metadata's (pyproject.toml's ``version``, the one source), or
        :data:`UNKNOWN_VERSION`.
    """
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("crane-mj")
    except PackageNotFoundError:
        return UNKNOWN_VERSION
