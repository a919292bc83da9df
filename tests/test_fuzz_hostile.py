"""Property-based tests of issue #26's hostile inputs, where they fit a
strategy: whatever a whole-crane controller returns, the loop takes two
numbers (three where it commands the hoist) or stops with one line naming
the controller; whatever form the overrides take, load_scenario builds or
raises UsageError in one line; whatever a cached sweep case holds, it is
taken only when it is a valid stored outcome. Derandomized: CI tries the same
cases.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crane_mj.errors import UsageError
from crane_mj.scenario import load_scenario
from crane_mj.sim.tick import _commands

FAST = settings(deadline=None, derandomize=True, database=None, max_examples=300,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# ---- what a controller may return ---------------------------------------------

plain_numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6),
                          st.builds(np.float64, st.floats()), st.builds(np.int32, st.integers(-1000, 1000)))
not_numbers = st.one_of(st.text(max_size=4), st.booleans(), st.none(), st.binary(max_size=3),
                        st.builds(lambda n: np.zeros(n), st.integers(0, 3)), st.just([1.0]), st.just({}))
items = st.one_of(plain_numbers, not_numbers)
outputs = st.one_of(
    st.lists(items, max_size=4),
    st.lists(items, max_size=4).map(tuple),
    st.builds(lambda shape: np.zeros(shape), st.sampled_from([(2,), (3,), (2, 1), (1, 2), (0,), (), (4,)])),
    st.text(max_size=3), st.none(), plain_numbers, st.dictionaries(st.text(max_size=2), plain_numbers, max_size=2),
)


class _Ctl:
    name = "mine"

    def __init__(self, hoists: bool):
        self.commands_hoist = hoists


def _real(v) -> bool:
    """A real number as the issue allows one (written here, not the loop's
    own predicate): an int or float of Python or numpy, or a 0-d numeric
    array; not a bool, a string, None or an array of numbers."""
    if isinstance(v, bool) or isinstance(v, np.bool_):
        return False
    if isinstance(v, (int, float, np.integer, np.floating)):
        return True
    return isinstance(v, np.ndarray) and v.ndim == 0 and v.dtype.kind in "fiu"


def _numbers(u) -> list | None:
    """The items of ``u`` if it is a sequence of real numbers, else None."""
    if isinstance(u, (str, bytes, dict)) or getattr(u, "ndim", 1) != 1:
        return None
    try:
        values = list(u)
    except TypeError:
        return None
    return values if all(_real(v) for v in values) else None


@FAST
@given(outputs, st.booleans())
def test_any_controller_output_is_two_or_three_numbers_or_one_line(u, hoists):
    values = _numbers(u)
    allowed = values is not None and (len(values) == 2 or (len(values) == 3 and hoists))
    try:
        ux, uy, hoist = _commands(_Ctl(hoists), u, -7.0, 1.25)
    except UsageError as exc:
        assert not allowed, (u, exc)
        text = str(exc)
        assert "\n" not in text and "'mine'" in text and "t = 1.250 s" in text
        return
    assert allowed, u
    assert [ux, uy] == [float(v) for v in values[:2]] or any(math.isnan(float(v)) for v in values[:2])
    assert hoist == (float(values[2]) if len(values) == 3 else -7.0) or (len(values) == 3 and math.isnan(hoist))


def test_the_named_hostile_outputs():
    # Issue #26 item 4, each as named: strings, a dropped third, a (2, 1) array.
    for u in (["1", "2"], [1.0, 2.0, 3.0], np.zeros((2, 1))):
        with pytest.raises(UsageError) as err:
            _commands(_Ctl(False), u, 0.0, 0.5)
        assert "\n" not in str(err.value)
    assert _commands(_Ctl(True), [1.0, 2.0, 3.0], 0.0, 0.5) == (1.0, 2.0, 3.0)


# ---- the forms of overrides ------------------------------------------------------

keys = st.sampled_from(["crane.payload_mass", "sim.duration", "controller.name", "reference.x", "nosuch.key", "crane",
                        "", "crane.payload_mass.x"])
values = st.one_of(st.sampled_from(["16000", "2", "lqr", "-1", "nan", "", "1e400", "x"]), st.text(max_size=5))
lines = st.builds(lambda k, v, eq: f"{k}{eq}{v}", keys, values, st.sampled_from(["=", "==", ":", ""]))
override_forms = st.one_of(lines, st.lists(lines, max_size=3), st.lists(lines, max_size=3).map(tuple),
                           st.none(), st.integers(), st.lists(st.integers(), max_size=2), st.binary(max_size=4))


@FAST
@given(override_forms)
def test_any_override_form_builds_or_is_one_line(form):
    try:
        load_scenario(None, form)
    except UsageError as exc:
        assert "\n" not in str(exc) and "--set" not in str(exc)
    except TypeError as exc:  # pragma: no cover - reported below
        raise AssertionError(f"{form!r}: {exc}") from None


def test_a_string_is_one_override():
    # Issue #26 item 9: read as one override, not one character at a time.
    assert load_scenario(None, "crane.payload_mass=20000").crane.payload_mass == 20000.0


# ---- cached sweep cases ------------------------------------------------------------

json_values = st.recursive(st.one_of(st.none(), st.booleans(), st.floats(allow_nan=False), st.integers(), st.text(max_size=5)),
                           lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                   st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                           max_leaves=10)


@pytest.fixture(scope="module")
def stored_case(tmp_path_factory):
    """A sweep folder with one real case stored, its key and version."""
    from crane_mj.analysis import sweep as sw
    from crane_mj.analysis.sweep_engines import run_case

    folder = tmp_path_factory.mktemp("sweep")
    plan = sw.plan_sweep(None, ["sim.duration=0.2"], ["crane.payload_mass=16000"])
    case = plan.cases[0]
    version = sw.project_version()
    sw.store(folder, case, run_case(case.scenario), version)
    path = folder / f"{case.key}.json"
    assert sw.load_stored(folder, case, version) is not None  # the untouched case is believed
    return sw, folder, case, version, path, json.loads(path.read_text())


@pytest.mark.filterwarnings("ignore::crane_mj.errors.CraneMJWarning")
@settings(deadline=None, derandomize=True, database=None, max_examples=60,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.sampled_from(["outcome", "status", "key", "metrics", "version", None]), json_values)
def test_a_tampered_cached_case_is_run_again_not_believed(stored_case, field, value):
    sw, folder, case, version, path, good = stored_case
    data = json.loads(json.dumps(good))
    if field is None:
        data = value  # the whole file replaced
    elif field == "status" and isinstance(data.get("outcome"), dict):
        data["outcome"]["status"] = value
    else:
        data[field] = value
    original = path.read_text()
    try:
        path.write_text(json.dumps(data))
        loaded = sw.load_stored(folder, case, version)
    finally:
        path.write_text(original)
    if loaded is not None:  # believed only when it is still a valid stored outcome
        assert sw.outcome_problem(loaded) is None and loaded["status"] in ("ok", "diverged")
