"""The scenarios shipped with the package: ``scripts/scenarios/*.toml`` in
the repository, installed as the package data of ``crane_mj.scenarios``.

A shipped scenario is found by its name, the file's stem (``"realistic"``)
or the file's name (``"realistic.toml"``)::

    import importlib.resources
    text = importlib.resources.files("crane_mj.scenarios").joinpath("realistic.toml").read_text()
    sc = crane_mj.load_scenario("realistic")          # the same file, validated
"""

from __future__ import annotations

import importlib.resources
from importlib.resources.abc import Traversable

PACKAGE = "crane_mj.scenarios"


def shipped_scenarios() -> dict[str, Traversable]:
    """The shipped scenarios by name (the file's stem), sorted.

    Returns
    -------
    dict[str, importlib.resources.abc.Traversable]
        ``{"atlas": <atlas.toml>, ...}``; each has ``read_text()``. Empty if
        the package data is missing (a broken install).
    """
    try:
        root = importlib.resources.files(PACKAGE)
    except ModuleNotFoundError:  # an editable install made before the package was mapped
        return {}
    found = {item.name[: -len(".toml")]: item for item in root.iterdir()
             if item.name.endswith(".toml") and item.is_file()}
    return dict(sorted(found.items()))


def find_shipped(name: str) -> Traversable | None:
    """The shipped scenario of a name.

    Parameters
    ----------
    name : str
        ``"realistic"`` or ``"realistic.toml"``.

    Returns
    -------
    importlib.resources.abc.Traversable or None
        The file; None where ``name`` is not one (a path with a folder never
        is).
    """
    if not isinstance(name, str) or "/" in name or "\\" in name:
        return None
    stem = name[: -len(".toml")] if name.endswith(".toml") else name
    return shipped_scenarios().get(stem)


def describe(item: Traversable) -> str:
    """A shipped scenario's one-line description.

    Parameters
    ----------
    item : importlib.resources.abc.Traversable
        The file (each shipped file opens with a comment).

    Returns
    -------
    str
        The first line of its leading comment, at most 100 characters; "" if
        none.
    """
    for line in item.read_text(encoding="utf-8").lstrip("\ufeff").splitlines():
        line = line.strip()
        if not line.startswith("#"):
            break
        text = line.lstrip("#").strip()
        if text:
            return text if len(text) <= 100 else text[:97] + "..."
    return ""
