"""The table of scenario keys, generated from the schema.

``python -m crane_mj.scenario.docs`` prints it; ``scripts/scenario_docs.py``
writes it into docs/scenarios.md, and tests/test_docs.py keeps that page in
step with the code."""

from __future__ import annotations

import dataclasses
import math

from .fields import edge_key
from .schema import SECTIONS


def _default(f) -> str:
    value = f.default
    if value is None:
        return "off"
    if f.metadata["degrees"]:
        value = math.degrees(value)
    if isinstance(value, tuple):
        return "[" + ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value) + "]" if value else "[]"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _rule(f) -> str:
    m = f.metadata
    if m["choices"]:
        return ", ".join(m["choices"])
    return {"pos": "> 0", "nonneg": ">= 0", "any": ""}[m["rule"]] if m["kind"] in ("num", "int") else m["kind"]


def _unit(f) -> str:
    return "deg" + f.metadata["unit"][3:] if f.metadata["degrees"] else f.metadata["unit"]


def key_unit(key: str) -> str:
    """The unit of a scenario key as it is written (``"crane.payload_mass"``
    -> ``"kg"``, ``"initial.sway_x_deg"`` -> ``"deg"``).

    Parameters
    ----------
    key : str
        ``SECTION.KEY`` as in TOML and ``--set``.

    Returns
    -------
    str
        The unit, ``""`` for a dimensionless key or one that is not a scenario key.
    """
    section, _, name = key.partition(".")
    cls = SECTIONS.get(section)
    for f in dataclasses.fields(cls) if cls is not None else ():
        if edge_key(f) == name:
            return _unit(f)
    return ""


def key_table() -> str:
    """The scenario's keys as a Markdown table.

    Returns
    -------
    str
        One row per key of every section (``crane_mj.scenario.schema.SECTIONS``,
        in order): section, key as written in TOML (``_deg`` for angles),
        unit, default (``off`` for None; degrees for angles), allowed values
        and meaning, each read from the field's metadata.
    """
    lines = ["| section | key | unit | default | allowed | meaning |", "|---|---|---|---|---|---|"]
    for name, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            unit = _unit(f)
            lines.append(f"| `{name}` | `{edge_key(f)}` | {unit} | {_default(f)} | {_rule(f)} | {f.metadata['doc']} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(key_table())
