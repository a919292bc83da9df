"""The top-level API's documentation (issue #24): every name in
``crane_mj.__all__`` has a numpydoc docstring (``help(cm.simulate)`` is a
user's first page) that documents each of its parameters, and type hints."""

from __future__ import annotations

import inspect
import re

import pytest

import crane_mj as cm

#: Names in __all__ that are data, not something to call: their documentation
#: is the module's (``DESIGNS``: the designs' names; ``__version__``).
DATA = {"DESIGNS", "__version__"}
HEADING = re.compile(r"^(\w[\w ]*)\n-{3,}\n", re.M)


def sections(doc: str) -> dict[str, str]:
    """A numpydoc docstring's sections, heading -> body."""
    marks = list(HEADING.finditer(doc))
    return {m.group(1): doc[m.end():(marks[k + 1].start() if k + 1 < len(marks) else len(doc))]
            for k, m in enumerate(marks)}


def documented_names(body: str) -> set[str]:
    """The parameter names a Parameters or Attributes section lists ("a, b : type" lines)."""
    names = set()
    for line in body.splitlines():
        if line and not line[0].isspace():
            head = line.split(" : ")[0]
            names.update(n.strip().lstrip("*") for n in head.split(","))
    return names


def problems(obj) -> list[str]:
    """What the numpydoc docstring of a function or class lacks; [] if nothing."""
    doc = inspect.getdoc(obj) or ""
    found = sections(doc)
    out = []
    if inspect.isclass(obj):
        if not ({"Attributes", "Parameters"} & set(found)):
            out.append("no Attributes or Parameters section")
        return out
    params = [p for p in inspect.signature(obj).parameters.values() if p.name != "self"]
    if params:
        if "Parameters" not in found:
            out.append("no Parameters section")
        else:
            listed = documented_names(found["Parameters"])
            out += [f"parameter {p.name} not documented" for p in params if p.name not in listed]
    if "Returns" not in found:
        out.append("no Returns section")
    return out


def hints_missing(obj) -> list[str]:
    """The parameters (and return) of a function, or of a class's own __init__, without a type hint."""
    func = obj.__init__ if inspect.isclass(obj) else obj
    if inspect.isclass(obj) and "__init__" not in vars(obj):
        return []  # a dataclass's fields are annotated, or an inherited __init__
    sig = inspect.signature(func)
    out = [p.name for p in sig.parameters.values()
           if p.name != "self" and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL) and p.annotation is p.empty]
    if not inspect.isclass(obj) and sig.return_annotation is sig.empty:
        out.append("return")
    return out


PUBLIC = sorted(set(cm.__all__) - DATA)


def test_the_data_names_are_the_only_ones_not_called():
    assert {n for n in cm.__all__ if not callable(getattr(cm, n))} == DATA


@pytest.mark.parametrize("name", PUBLIC)
def test_every_public_name_has_numpydoc_sections(name):
    assert problems(getattr(cm, name)) == [], name


@pytest.mark.parametrize("name", PUBLIC)
def test_every_public_name_has_type_hints(name):
    assert hints_missing(getattr(cm, name)) == [], name


def test_simulate_documents_its_units():
    # help(cm.simulate): the units a user needs to write a controller and read the result.
    doc = inspect.getdoc(cm.simulate)
    for unit in ("[m, m/s, rad, rad/s]", "in N", "in m", "in s"):
        assert unit in doc, unit


def test_the_check_sees_what_is_missing():
    # The checks themselves: they would catch a name without sections, an
    # undocumented parameter, a class without attributes, and a missing hint.
    def bare(a, b=1):
        """One line only."""

    def half(a: int, b: int = 1) -> int:
        """Half documented.

        Parameters
        ----------
        a : int
            A number.

        Returns
        -------
        int
        """

    class Plain:
        """No sections."""

    assert problems(bare) == ["no Parameters section", "no Returns section"]
    assert problems(half) == ["parameter b not documented"]
    assert problems(Plain) == ["no Attributes or Parameters section"]
    assert hints_missing(bare) == ["a", "b", "return"] and hints_missing(half) == []


def test_every_scenario_section_lists_its_keys_with_units():
    # help(CraneParams) etc.: an Attributes section made from the fields (the one place
    # each key's unit is written), every field in it, with its unit where it has one.
    import dataclasses

    from crane_mj.scenario.schema import SECTIONS

    for name, cls in SECTIONS.items():
        body = sections(inspect.getdoc(cls)).get("Attributes", "")
        fields = [f for f in dataclasses.fields(cls) if f.metadata]
        assert documented_names(body) == {f.name for f in fields}, name
        for f in fields:
            entry = body.split(f"\n{f.name} : ", 1)[-1] if not body.startswith(f"{f.name} : ") else body
            if f.metadata["unit"]:
                assert f.metadata["unit"] in entry.split("\n", 2)[1], (name, f.name)
