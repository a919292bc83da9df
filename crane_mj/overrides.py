"""``SECTION.KEY=VALUE`` command-line overrides, values parsed as TOML."""

from __future__ import annotations

import tomllib

from .errors import UsageError


def parse_value(text: str):
    """A TOML value (number, bool, string, array); a bare word stays a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_overrides(items, allowed_sections=None) -> dict[str, dict]:
    """Turn ``["crane.payload_mass=30000", ...]`` into ``{"crane": {...}}``."""
    out: dict[str, dict] = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or not section or not name:
            raise UsageError(f"--set {item!r}: expected SECTION.KEY=VALUE, e.g. crane.payload_mass=30000")
        if allowed_sections is not None and section not in allowed_sections:
            raise UsageError(
                f"--set {item!r}: unknown section {section!r}; allowed: {', '.join(allowed_sections)}"
            )
        out.setdefault(section, {})[name] = parse_value(value.strip())
    return out
