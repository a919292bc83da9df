"""The README's table of scenario keys, generated from the schema
(``python -m crane_mj.scenario.docs`` prints it; a test keeps the README in step)."""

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


def key_table() -> str:
    """Markdown: section, key, unit, default, allowed values, meaning."""
    lines = ["| section | key | unit | default | allowed | meaning |", "|---|---|---|---|---|---|"]
    for name, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            unit = "deg" + f.metadata["unit"][3:] if f.metadata["degrees"] else f.metadata["unit"]
            lines.append(f"| `{name}` | `{edge_key(f)}` | {unit} | {_default(f)} | {_rule(f)} | {f.metadata['doc']} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(key_table())
