"""Scenario layers: defaults, then presets, a TOML file and ``--set``
overrides, each checked for unknown sections and keys as it is laid on, and
the result validated as a whole by :meth:`Scenario.from_mapping`."""

from __future__ import annotations

import copy
import os
import tomllib
from pathlib import Path

from ..errors import UsageError
from .fields import key_text, show
from .schema import SECTIONS, Scenario


def load_toml(path) -> dict:
    """A scenario file's tables; one-line errors for a missing, unreadable,
    non-UTF-8 or invalid file."""
    if not isinstance(path, (str, os.PathLike)):
        raise UsageError(f"a scenario file is a path, got {show(path)}")
    path = Path(path)
    # A name with a newline must not break the message's line, nor a long one fill the screen.
    name = key_text(str(path)) if len(str(path)) <= 200 else show(str(path), 200)
    try:
        exists, is_file = path.exists(), path.is_file()
    except OSError as exc:  # a name too long for the file system
        raise UsageError(f"scenario file {name} cannot be read: {exc.strerror}") from None
    if not exists:
        raise UsageError(f"scenario file {name} does not exist")
    if not is_file:
        raise UsageError(f"scenario file {name} is not a file")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UsageError(f"scenario file {name} is not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise UsageError(f"scenario file {name} cannot be read: {exc.strerror}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"scenario file {name} is not valid TOML: {exc}") from None
    except ValueError:
        # Python refuses to read an integer of more than 4300 digits
        # (sys.get_int_max_str_digits); tomllib lets that ValueError through.
        raise UsageError(f"scenario file {name} holds an integer too long to read (at most 4300 digits)") from None


def parse_value(text: str):
    """A TOML value (number, bool, string, array); a bare word stays a string,
    and so does text that holds more than the value (a value, a newline and
    more keys is not that value)."""
    try:
        table = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        return text
    except ValueError:  # an integer of more than 4300 digits, which Python refuses to read
        raise UsageError(f"{show(text, 30)} is an integer too long to read (at most 4300 digits)") from None
    return table["v"] if list(table) == ["v"] else text


def parse_overrides(items, allowed_sections=None) -> dict[str, dict]:
    """``["crane.payload_mass=30000", ...]`` as ``{"crane": {...}}``."""
    out: dict[str, dict] = {}
    for item in items or ():
        if not isinstance(item, str):
            raise UsageError(f"--set {show(item)}: expected a SECTION.KEY=VALUE string")
        key, sep, value = item.partition("=")
        section, dot, name = key.strip().partition(".")
        section, name = section.strip(), name.strip()
        if not sep or not dot or not section or not name:
            raise UsageError(f"--set {show(item)}: expected SECTION.KEY=VALUE, e.g. crane.payload_mass=30000")
        allowed = SECTIONS if allowed_sections is None else allowed_sections
        if section not in allowed:
            raise UsageError(f"--set {show(item)}: unknown section {show(section)}; allowed: {', '.join(allowed)}")
        try:
            out.setdefault(section, {})[name] = parse_value(value.strip())
        except UsageError as exc:
            raise UsageError(f"--set {section}.{key_text(name)}: {exc}") from None
    return out


def merge(*layers: tuple[dict, str]) -> dict:
    """Lay ``(mapping, origin)`` layers on each other, later ones winning.

    Unknown sections and keys are refused naming their origin."""
    merged: dict[str, dict] = {}
    for layer, origin in layers:
        origin = key_text(str(origin))
        if not isinstance(layer, dict):
            raise UsageError(f"{origin}: expected tables of keys")
        for section, table in layer.items():
            if section not in SECTIONS:
                raise UsageError(f"unknown section {show(section)} in {origin}; allowed: {', '.join(SECTIONS)}")
            if not isinstance(table, dict):
                raise UsageError(f"[{section}] in {origin} must be a table of keys, got {show(table)}")
            keys = SECTIONS[section].keys()
            for key, value in table.items():
                if key not in keys:
                    hint = (f" (angles are given in degrees: {key}_deg)" if isinstance(key, str) and f"{key}_deg" in keys
                            else "")
                    raise UsageError(f"unknown key {section}.{key_text(key)} in {origin}{hint}; allowed: {', '.join(keys)}")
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
