"""Scenario layers: defaults, then presets, a TOML file and ``--set``
overrides, each checked for unknown sections and keys as it is laid on, and
the result validated as a whole by :meth:`Scenario.from_mapping`."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

from ..errors import UsageError
from .schema import SECTIONS, Scenario


def load_toml(path) -> dict:
    """A scenario file's tables; one-line errors for a missing, unreadable,
    non-UTF-8 or invalid file."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"scenario file {path} does not exist")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UsageError(f"scenario file {path} is not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise UsageError(f"scenario file {path} cannot be read: {exc.strerror}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"scenario file {path} is not valid TOML: {exc}") from None


def parse_value(text: str):
    """A TOML value (number, bool, string, array); a bare word stays a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_overrides(items, allowed_sections=None) -> dict[str, dict]:
    """``["crane.payload_mass=30000", ...]`` as ``{"crane": {...}}``."""
    out: dict[str, dict] = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or not section or not name:
            raise UsageError(f"--set {item!r}: expected SECTION.KEY=VALUE, e.g. crane.payload_mass=30000")
        allowed = SECTIONS if allowed_sections is None else allowed_sections
        if section not in allowed:
            raise UsageError(f"--set {item!r}: unknown section {section!r}; allowed: {', '.join(allowed)}")
        out.setdefault(section, {})[name.strip()] = parse_value(value.strip())
    return out


def merge(*layers: tuple[dict, str]) -> dict:
    """Lay ``(mapping, origin)`` layers on each other, later ones winning.

    Unknown sections and keys are refused naming their origin."""
    merged: dict[str, dict] = {}
    for layer, origin in layers:
        if not isinstance(layer, dict):
            raise UsageError(f"{origin}: expected tables of keys")
        for section, table in layer.items():
            if section not in SECTIONS:
                raise UsageError(f"unknown section {section!r} in {origin}; allowed: {', '.join(SECTIONS)}")
            if not isinstance(table, dict):
                raise UsageError(f"[{section}] in {origin} must be a table of keys")
            keys = SECTIONS[section].keys()
            for key, value in table.items():
                if key not in keys:
                    hint = f" (angles are given in degrees: {key}_deg)" if f"{key}_deg" in keys else ""
                    raise UsageError(f"unknown key {section}.{key} in {origin}{hint}; allowed: {', '.join(keys)}")
                merged.setdefault(section, {})[key] = copy.deepcopy(value)
    return merged


def resolve(*layers: tuple[dict, str]) -> Scenario:
    """Defaults, then each (mapping, origin) layer, as a validated Scenario."""
    return Scenario.from_mapping(merge(*layers))


def load_scenario(source=None, overrides=(), *, preset: str | None = None) -> Scenario:
    """A scenario from a TOML path or a mapping (or the defaults), then
    ``overrides`` (``SECTION.KEY=VALUE`` strings or a mapping)."""
    from .presets import parse_preset, thesis_preset

    layers = []
    if preset:
        layers.append((thesis_preset(*parse_preset(preset)), f"preset {preset}"))
    if isinstance(source, dict):
        layers.append((source, "the mapping"))
    elif source is not None:
        layers.append((load_toml(source), str(source)))
    if isinstance(overrides, dict):
        layers.append((overrides, "the overrides"))
    else:
        layers.append((parse_overrides(overrides), "--set"))
    return resolve(*layers)
