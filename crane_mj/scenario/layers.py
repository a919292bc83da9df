"""Scenario layers: defaults, then presets, a TOML file and ``--set``
overrides, each checked for unknown sections and keys as it is laid on, and
the result validated as a whole by :meth:`Scenario.from_mapping`."""

from __future__ import annotations

import copy
import os
import tomllib
from collections.abc import Iterable
from pathlib import Path

from ..errors import UsageError, warn
from .fields import key_text, show
from .schema import SECTIONS, Scenario
from .shipped import find_shipped, shipped_scenarios


def load_toml(path: str | os.PathLike) -> dict:
    """A scenario file's tables.

    Parameters
    ----------
    path : str or os.PathLike
        A TOML file, or the name of a shipped scenario (``"realistic"``, see
        :func:`crane_mj.scenario.shipped.shipped_scenarios`) where no such
        file exists.

    Returns
    -------
    dict
        ``{section: {key: value}}`` as the file gives them (edge keys,
        degrees where the key's name says so).

    Raises
    ------
    crane_mj.errors.UsageError
        In one line, for a missing, unreadable, non-UTF-8 or invalid file.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise UsageError(f"a scenario file is a path, got {show(path)}")
    raw, path = path, Path(path)
    # A name with a newline must not break the message's line, nor a long one fill the screen.
    name = key_text(str(path)) if len(str(path)) <= 200 else show(str(path), 200)
    try:
        exists, is_file = path.exists(), path.is_file()
    except OSError as exc:  # a name too long for the file system
        raise UsageError(f"scenario file {name} cannot be read: {exc.strerror}") from None
    if not exists:
        found = find_shipped(raw)
        if found is None:
            names = ", ".join(shipped_scenarios()) or "none (the install lacks crane_mj.scenarios)"
            raise UsageError(f"scenario file {name} does not exist; shipped scenarios, by name: {names}")
        return _parse_toml(found.read_bytes(), f"shipped scenario {name}")
    if not is_file:
        raise UsageError(f"scenario file {name} is not a file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise UsageError(f"scenario file {name} cannot be read: {exc.strerror}") from None
    return _parse_toml(data, f"scenario file {name}")


def _parse_toml(data: bytes, what: str) -> dict:
    if data.startswith(b"\xef\xbb\xbf"):
        raise UsageError(f"{what} starts with a UTF-8 byte-order mark (BOM), which TOML does not allow; "
                         "save it as UTF-8 without BOM")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        if data.startswith((b"\xff\xfe", b"\xfe\xff")):
            raise UsageError(f"{what} is UTF-16 text (it starts with a UTF-16 byte-order mark); save it as UTF-8") from None
        raise UsageError(f"{what} is not UTF-8 text (byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{what} is not valid TOML: {exc}") from None
    except ValueError:
        # Python refuses to read an integer of more than 4300 digits
        # (sys.get_int_max_str_digits); tomllib lets that ValueError through.
        raise UsageError(f"{what} holds an integer too long to read (at most 4300 digits)") from None


def parse_value(text: str):
    """One override's value, read as TOML.

    Parameters
    ----------
    text : str
        The text after ``=``.

    Returns
    -------
    int, float, bool, str or list
        The number, bool, string or array; a bare word stays a string, and so
        does text that holds more than the value (a value, a newline and more
        keys is not that value).

    Raises
    ------
    crane_mj.errors.UsageError
        For an integer too long to read (over 4300 digits).
    """
    try:
        table = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        return text
    except ValueError:  # an integer of more than 4300 digits, which Python refuses to read
        raise UsageError(f"{show(text, 30)} is an integer too long to read (at most 4300 digits)") from None
    return table["v"] if list(table) == ["v"] else text


def parse_overrides(items: Iterable[str] | str | None, allowed_sections=None, *,
                    label: str = "--set") -> dict[str, dict]:
    """``["crane.payload_mass=30000", ...]`` as ``{"crane": {"payload_mass": 30000}}``.

    Parameters
    ----------
    items : iterable of str, or str
        ``SECTION.KEY=VALUE`` lines, the value in TOML (a bare word is a
        string); one string is one override.
    allowed_sections : collection of str or None
        The sections an override may name (None: all).
    label : str
        How messages name an override (``--set`` on the command line).

    Returns
    -------
    dict
        ``{section: {key: value}}``.

    Raises
    ------
    crane_mj.errors.UsageError
        For a line that is not SECTION.KEY=VALUE or names an unknown section.
    """
    out: dict[str, dict] = {}
    if isinstance(items, str):
        items = [items]  # one override, not one a character
    elif items is not None and not isinstance(items, Iterable):
        raise UsageError(f"overrides are SECTION.KEY=VALUE strings, a list of them or a mapping, got {show(items)}")
    for item in items or ():
        if not isinstance(item, str):
            raise UsageError(f"{label} {show(item)}: expected a SECTION.KEY=VALUE string")
        key, sep, value = item.partition("=")
        section, dot, name = key.strip().partition(".")
        section, name = section.strip(), name.strip()
        if not sep or not dot or not section or not name:
            raise UsageError(f"{label} {show(item)}: expected SECTION.KEY=VALUE, e.g. crane.payload_mass=30000")
        allowed = SECTIONS if allowed_sections is None else allowed_sections
        if section not in allowed:
            raise UsageError(f"{label} {show(item)}: unknown section {show(section)}; allowed: {', '.join(allowed)}")
        try:
            out.setdefault(section, {})[name] = parse_value(value.strip())
        except UsageError as exc:
            raise UsageError(f"{label} {section}.{key_text(name)}: {exc}") from None
    return out


def merge(*layers: tuple[dict, str]) -> dict:
    """Lay ``(mapping, origin)`` layers on each other, later ones winning.

    Parameters
    ----------
    *layers : (dict, str)
        Each a mapping ``{section: {key: value}}`` and where it came from (a
        file's path, "--set").

    Returns
    -------
    dict
        The merged mapping (values copied).

    Raises
    ------
    crane_mj.errors.UsageError
        For an unknown section or key, naming its origin.
    """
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
    """Defaults, then each (mapping, origin) layer, as a validated scenario.

    Parameters
    ----------
    *layers : (dict, str)
        As :func:`merge` takes them.

    Returns
    -------
    Scenario
    """
    return Scenario.from_mapping(merge(*layers))


def load_scenario(source: str | os.PathLike | dict | None = None, overrides: Iterable[str] | str | dict = (), *,
                  preset: str | None = None, label: str = "override") -> Scenario:
    """A validated scenario: the defaults, then a thesis preset, a TOML file
    or a mapping, then overrides.

    Parameters
    ----------
    source : str, os.PathLike, dict or None
        A TOML file's path; the name of a shipped scenario (``"realistic"``,
        listed by ``crane-mj scenarios``) where no such file exists; a
        mapping ``{"crane": {"payload_mass": 30000.0}, ...}`` (SI units); or
        None for the defaults (the thesis's x-axis LQR run).
    overrides : iterable of str, str or dict
        ``["crane.payload_mass=30000", ...]``; one string is one override;
        or a mapping like ``source``'s.
    preset : str, optional
        A thesis run laid first, ``"lqr/x/none"`` (CTRL/AXIS/DIST).
    label : str
        How messages name an override (the command line: ``--set``).

    Returns
    -------
    Scenario

    Warns
    -----
    crane_mj.errors.CraneMJWarning
        For each setting that is valid but cannot act within the run
        (:meth:`Scenario.warnings`).
    """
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
        layers.append((parse_overrides(overrides, label=label), label if label.startswith("-") else "the overrides"))
    sc = resolve(*layers)
    for text in sc.warnings():
        warn(text)
    return sc
