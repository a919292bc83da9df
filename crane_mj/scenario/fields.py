"""The machinery of the scenario schema: a field with its unit and rule, and
a frozen-dataclass section that validates itself on construction.

Every value is checked in ``__post_init__``, so a section built in Python is
held to the same rules as one read from a file. Angles are radians inside; a
field declared with ``degrees=True`` is spelt ``<name>_deg`` in degrees at
the edge (scenario files, ``--set``, reports).
"""

from __future__ import annotations

import dataclasses
import math
import typing

from ..errors import UsageError

# Kinds of value: "num" (float), "int", "str" (one of ``choices``), "bool",
# "vec4" (4 numbers), "numlist" (increasing numbers), "axes", "waypoints".
KINDS = ("num", "int", "str", "bool", "vec4", "numlist", "axes", "waypoints")
# Rules for numbers: "pos" (> 0), "nonneg" (>= 0), "any" (finite).
RULES = ("pos", "nonneg", "any")


def field(default, kind="num", *, unit="", rule="any", doc="", choices=None, degrees=False, optional=None,
          limit=None):
    """A schema field.

    ``default``: the one default of this value. ``unit``: SI unit inside
    (``rad`` for angles). ``limit``: largest allowed |value| (inside units).
    ``optional``: None is allowed (default: when the default is None).
    """
    if kind not in KINDS or rule not in RULES:
        raise ValueError(f"bad schema field: kind {kind!r}, rule {rule!r}")
    meta = {"kind": kind, "unit": unit, "rule": rule, "doc": doc, "choices": tuple(choices or ()), "degrees": degrees,
            "optional": default is None if optional is None else optional, "limit": limit}
    if isinstance(default, (list, tuple)):
        return dataclasses.field(default=tuple(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def edge_key(f: dataclasses.Field) -> str:
    """The key a field has in scenario files (``sway_x_deg`` for an angle)."""
    return f"{f.name}_deg" if f.metadata.get("degrees") else f.name


def _number(name, value, rule, kind, limit=None):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UsageError(f"{name} must be a number, got {value!r}")
    if kind == "int":
        if not isinstance(value, int) and not (isinstance(value, float) and value.is_integer()):
            raise UsageError(f"{name} must be a whole number, got {value!r}")
        value = int(value)
        if abs(value) > 2**63 - 1:
            raise UsageError(f"{name} must be below 2^63, got {value:.3g}")
    else:
        try:
            value = float(value)
        except OverflowError:
            raise UsageError(f"{name} is too large to be a number (at most about 1.8e308)") from None
        if not math.isfinite(value):
            raise UsageError(f"{name} must be finite, got {value!r}")
    if rule == "pos" and value <= 0:
        raise UsageError(f"{name} must be positive, got {value!r}")
    if rule == "nonneg" and value < 0:
        raise UsageError(f"{name} must be non-negative, got {value!r}")
    if limit is not None and abs(value) > limit:
        raise UsageError(f"{name} must be at most {limit:g} in size, got {value!r}")
    return value


def check_value(name: str, f: dataclasses.Field, value):
    """``value`` checked and normalised (floats, tuples) for field ``f``."""
    m = f.metadata
    kind, rule = m["kind"], m["rule"]
    if value is None:
        if m["optional"]:
            return None
        raise UsageError(f"{name} must be set")
    if kind in ("num", "int"):
        return _number(name, value, rule, kind, m["limit"])
    if kind == "bool":
        if not isinstance(value, bool):
            raise UsageError(f"{name} must be true or false, got {value!r}")
        return value
    if kind == "str":
        if not isinstance(value, str) or value not in m["choices"]:
            raise UsageError(f"{name} must be one of {', '.join(m['choices'])}, got {value!r}")
        return value
    if kind == "axes":
        if isinstance(value, str):
            value = {"both": ("x", "y")}.get(value, (value,))
        if (not isinstance(value, (list, tuple)) or not value or any(a not in ("x", "y") for a in value)
                or len(set(value)) != len(value)):
            raise UsageError(f"{name} must be a list of distinct axes from x, y (or 'both'), got {value!r}")
        return tuple(value)
    if kind == "vec4":
        if not isinstance(value, (list, tuple)) or len(value) != 4:
            raise UsageError(f"{name} must be a list of 4 numbers (the diagonal), got {value!r}")
        return tuple(_number(name, v, rule, "num") for v in value)
    if kind == "numlist":
        if not isinstance(value, (list, tuple)) or len(value) < 2:
            raise UsageError(f"{name} must be a list of at least 2 numbers, got {value!r}")
        values = tuple(_number(name, v, rule, "num") for v in value)
        if any(b <= a for a, b in zip(values, values[1:])):
            raise UsageError(f"{name} must increase, got {list(values)}")
        return values
    if kind == "waypoints":
        if not isinstance(value, (list, tuple)) or not all(isinstance(w, (list, tuple)) and len(w) == 3 for w in value):
            raise UsageError(f"{name} must be a list of [t, x, y] triples, got {value!r}")
        points = tuple(tuple(_number(name, v, "any", "num") for v in w) for w in value)
        times = [p[0] for p in points]
        if any(t <= 0 for t in times) or any(b <= a for a, b in zip(times, times[1:])):
            raise UsageError(f"{name} times must be positive and increasing, got {times}")
        return points
    raise AssertionError(kind)  # pragma: no cover - KINDS is checked in field()


class Section:
    """Base of the scenario's sections: frozen dataclasses that validate."""

    #: The section's name in scenario files.
    section: typing.ClassVar[str] = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            name = f"{self.section}.{f.name}"
            object.__setattr__(self, f.name, check_value(name, f, getattr(self, f.name)))
        self._check()

    def _check(self) -> None:
        """Rules between the section's own fields (overridden where needed)."""

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The section's keys as scenario files spell them."""
        return tuple(edge_key(f) for f in dataclasses.fields(cls))

    @classmethod
    def from_mapping(cls, table: dict, *, base=None):
        """The section from a table of edge keys (degrees where the key says
        so) over ``base`` (default: the defaults). Unknown keys are refused."""
        if not isinstance(table, dict):
            raise UsageError(f"[{cls.section}] must be a table of keys")
        by_edge = {edge_key(f): f for f in dataclasses.fields(cls)}
        changes = {}
        for key, value in table.items():
            f = by_edge.get(key)
            if f is None:
                hint = f" (angles are given in degrees: {key}_deg)" if f"{key}_deg" in by_edge else ""
                raise UsageError(f"unknown key {cls.section}.{key}{hint}; allowed: {', '.join(by_edge)}")
            if f.metadata["degrees"]:
                value = _number(f"{cls.section}.{key}", value, "any", "num")
                limit = f.metadata["limit"]
                if limit is not None and abs(value) >= math.degrees(limit):
                    raise UsageError(f"{cls.section}.{key} must be between -{math.degrees(limit):.6g} and "
                                     f"{math.degrees(limit):.6g} degrees (exclusive), got {value!r}")
                value = math.radians(value)
            changes[f.name] = value
        return dataclasses.replace(base if base is not None else cls(), **changes)

    def to_mapping(self) -> dict:
        """Edge keys and values (degrees where the key says so), None left out."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            if f.metadata["degrees"]:
                value = math.degrees(value)
            elif isinstance(value, tuple):
                value = [list(v) if isinstance(v, tuple) else v for v in value]
            out[edge_key(f)] = value
        return out

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)
