"""`crane-mj sweep`: one scenario over a grid or a sample of any of its keys,
for several controllers, on this machine's cores or a dask cluster.

A sweep is planned before anything runs (:func:`plan_sweep`): every
``--vary`` spec is parsed with the scenario's own value parser, every case
is built as a validated :class:`crane_mj.scenario.Scenario` (the base file
and ``--set``, the controller, then the case's values laid over it), so a
bad key or value is one UsageError before the first simulation. Cases run in
workers (crane_mj.analysis.sweep_engines); each finished case is stored in
``OUT/cases/`` under the sha256 of its resolved scenario and the project
version, so that the same command resumes where an interrupted one stopped.
The table, in case order whatever the engine and completion order, and the
report are written at the end as one set (crane_mj.io.staged_folder).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import numbers
import sys
import time
from pathlib import Path

from ..errors import UsageError, warn
from ..io import write_json
from ..scenario import SECTIONS, Scenario, load_toml, parse_overrides, parse_value, resolve
from ..scenario.fields import key_text, show

METHODS = ("grid", "random", "sobol", "lhs")
ENGINES = ("local", "dask")
CASES_DIR = "cases"
#: The most cases a sweep plans unless told otherwise (--max-cases): building
#: and validating one takes about 1 ms, running one seconds.
MAX_CASES = 100_000


def project_version() -> str:
    """The installed crane-mj version and a digest of its code and MJCF
    (part of every case's key: other code may compute other figures, so its
    cases are run afresh; the version alone stays 0.1.0 across edits)."""
    from importlib.resources import files

    from ..version import release

    digest = hashlib.sha256()
    for package in ("crane_mj", "crane_mj.controllers", "crane_mj.assets"):
        root = files(package)
        for path in sorted(_sources(root), key=str):
            digest.update(str(path.relative_to(root) if hasattr(path, "relative_to") else path.name).encode())
            digest.update(path.read_bytes())
    return f"{release()}+{digest.hexdigest()[:16]}"


def _sources(folder):
    """The .py and .xml files under ``folder`` (an importlib.resources Traversable)."""
    for entry in folder.iterdir():
        if entry.is_dir() and entry.name != "__pycache__":
            yield from _sources(entry)
        elif entry.name.endswith((".py", ".xml")):
            yield entry


@dataclasses.dataclass(frozen=True)
class Vary:
    """One ``--vary`` spec: ``key`` ("section.key" as scenario files spell
    it) and its values (a grid's, or a list's), or the bounds a sampling
    method draws from."""

    key: str
    values: tuple = ()
    bounds: tuple[float, float] | None = None


def _number(text: str, what: str, spec: str):
    value = parse_value(text.strip())
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise UsageError(f"--vary {spec}: {what} must be a number, got {show(text.strip())}")
    return value


def parse_vary(spec: str, method: str = "grid") -> Vary:
    """``section.key=LO:HI:COUNT`` (COUNT values from LO to HI, both
    included), ``section.key=A,B,...`` or a TOML array (a list), or, for a
    sampling method, ``section.key=LO:HI`` (bounds to draw from)."""
    if not isinstance(spec, str):
        raise UsageError(f"--vary {key_text(spec)}: expected SECTION.KEY=VALUES")
    key, sep, text = spec.partition("=")
    key, text = key.strip(), text.strip()
    section, dot, name = key.partition(".")
    example = "e.g. crane.payload_mass=2000:40000:12 or controller.name=lqr,lqr-smc"
    if not sep or not dot or not section or not name:
        raise UsageError(f"--vary {key_text(spec)}: expected SECTION.KEY=VALUES, {example}")
    if section not in SECTIONS:
        raise UsageError(f"--vary {key_text(spec)}: unknown section {show(section)}; allowed: {', '.join(SECTIONS)}")
    if name not in SECTIONS[section].keys():
        raise UsageError(f"--vary {key_text(spec)}: unknown key {key}; allowed: {', '.join(SECTIONS[section].keys())}")
    if not text:
        raise UsageError(f"--vary {key_text(spec)}: no values; give LO:HI:COUNT or a list A,B,...")
    if text.startswith("["):
        values = parse_value(text)
        if not isinstance(values, list):
            raise UsageError(f"--vary {key_text(spec)}: {show(text)} is not a TOML array")
        if not values:
            raise UsageError(f"--vary {key_text(spec)}: the list is empty")
        return Vary(key, tuple(tuple(v) if isinstance(v, list) else v for v in values))
    if ":" in text:
        parts = text.split(":")
        sampled = method != "grid"
        if sampled and len(parts) != 2:
            raise UsageError(f"--vary {key_text(spec)}: with --method {method} a range is LO:HI (the method draws "
                             f"--samples points), got {show(text)}")
        if not sampled and len(parts) != 3:
            raise UsageError(f"--vary {key_text(spec)}: a grid range is LO:HI:COUNT, got {show(text)}")
        lo, hi = _number(parts[0], "LO", spec), _number(parts[1], "HI", spec)
        if sampled:
            if lo == hi:
                raise UsageError(f"--vary {key_text(spec)}: the range is empty (LO = HI); give LO < HI")
            return Vary(key, bounds=(float(min(lo, hi)), float(max(lo, hi))))
        count = parse_value(parts[2].strip())
        if isinstance(count, bool) or not isinstance(count, int):
            raise UsageError(f"--vary {key_text(spec)}: COUNT must be a whole number, got {show(parts[2].strip())}")
        if count < 1:
            raise UsageError(f"--vary {key_text(spec)}: the range is empty (COUNT = {count}); COUNT must be at least 1")
        if count > 1 and lo == hi:
            raise UsageError(f"--vary {key_text(spec)}: the range is empty (LO = HI); give LO != HI or one value")
        return Vary(key, _linspace(lo, hi, count))
    values = tuple(parse_value(part.strip()) for part in text.split(","))
    if any(isinstance(v, str) and not v for v in values):
        raise UsageError(f"--vary {key_text(spec)}: an empty value in the list {show(text)}")
    return Vary(key, values)


def _linspace(lo, hi, count: int) -> tuple:
    """COUNT values from LO to HI, ends exact; integers where LO, HI and
    every step are whole (an integer key such as disturbance.seed)."""
    if count == 1:
        return (lo,)
    step = (hi - lo) / (count - 1)
    if isinstance(lo, int) and isinstance(hi, int) and (hi - lo) % (count - 1) == 0:
        return tuple(lo + k * ((hi - lo) // (count - 1)) for k in range(count))
    # lo + k * step, the last value set to hi itself (no 39999.99999999999).
    return tuple(float(lo) + k * step for k in range(count - 1)) + (float(hi),)


@dataclasses.dataclass(frozen=True)
class Case:
    """One run: its position, its varied values, controller and scenario."""

    index: int
    values: dict
    controller: str
    scenario: Scenario
    key: str


@dataclasses.dataclass(frozen=True)
class Plan:
    """A planned sweep: what varies, how, and every case in order."""

    source: str | None
    sets: tuple
    varies: tuple[Vary, ...]
    controllers: tuple[str, ...]
    method: str
    samples: int | None
    seed: int
    cases: tuple[Case, ...]
    version: str

    @property
    def varied_keys(self) -> tuple[str, ...]:
        return tuple(v.key for v in self.varies)


def case_key(sc: Scenario, version: str) -> str:
    """sha256 of the resolved scenario (every value, inside units), the
    version and, for a user's factory, its source file's bytes (an edited
    controller is run afresh)."""
    record = {"scenario": sc.to_json(), "version": version}
    if ":" in sc.controller.name:
        record["factory_source"] = factory_digest(sc.controller.name)
    text = json.dumps(record, sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def factory_digest(name: str) -> str:
    """sha256 of the file a factory name points to (``file.py:make``, or the
    module of ``package.module:make`` where it can be found without running
    it), else ``"unknown"``."""
    import importlib.util

    where = name.rpartition(":")[0]
    try:
        if where.endswith(".py"):
            path = Path(where).expanduser()
        else:
            spec = importlib.util.find_spec(where)
            path = Path(spec.origin) if spec is not None and spec.origin else None
        return hashlib.sha256(path.read_bytes()).hexdigest() if path is not None else "unknown"
    except (Exception, SystemExit):  # noqa: BLE001 - a missing or unimportable file: its run says why
        return "unknown"


def _points(varies, method: str, samples: int | None, seed: int) -> list[dict]:
    """The varied values of every point, in order: a grid is the product of
    the keys' values (the first --vary outermost); a sampling method draws
    ``samples`` points in the ranged keys' box, crossed with the listed keys."""
    listed = [v for v in varies if v.bounds is None]
    ranged = [v for v in varies if v.bounds is not None]
    draws = [{}]
    if ranged:
        import numpy as np

        d = len(ranged)
        if method == "random":
            unit = np.random.default_rng(seed).random((samples, d))
        else:
            import warnings

            from scipy.stats import qmc

            engine = qmc.Sobol(d, scramble=True, rng=seed) if method == "sobol" else qmc.LatinHypercube(d, rng=seed)
            with warnings.catch_warnings():  # Sobol's balance wants 2^k points; any count is still a valid sample
                warnings.simplefilter("ignore", UserWarning)
                unit = engine.random(samples)
        draws = [{v.key: float(v.bounds[0] + u * (v.bounds[1] - v.bounds[0])) for v, u in zip(ranged, row)} for row in unit]
    out = []
    for combo in itertools.product(*(v.values for v in listed)):
        fixed = dict(zip((v.key for v in listed), combo))
        for draw in draws:
            point = {**fixed, **draw}
            out.append({v.key: point[v.key] for v in varies})
    return out


def _as_layer(point: dict) -> dict:
    layer: dict[str, dict] = {}
    for key, value in point.items():
        section, _, name = key.partition(".")
        layer.setdefault(section, {})[name] = list(value) if isinstance(value, tuple) else value
    return layer


def _describe(point: dict, controller: str) -> str:
    return ", ".join([f"{k}={show(v, 30)}" for k, v in point.items()] + [f"controller {controller}"])


def plan_sweep(source=None, sets=(), varies=(), *, controllers=None, method="grid", samples=None, seed=0,
               max_cases: int | None = MAX_CASES, progress=None) -> Plan:
    """Every case of a sweep, validated (UsageError, one line, for the first
    bad spec or case).

    Parameters
    ----------
    source, sets : the base scenario (a TOML path or shipped name) and its
        ``--set`` overrides.
    varies : ``--vary`` specs (strings) or :class:`Vary`.
    controllers : names or factories (default: the scenario's controller).
    method, samples, seed : how the points are drawn (see :data:`METHODS`).
    max_cases : refuse a sweep of more cases than this (None: no limit),
        before any case is built.
    progress : called as ``progress(done, total)`` while the cases are
        built and validated, first as ``progress(0, total)`` once the count
        is known.
    """
    varies = _checked_varies(varies, method, samples, seed)
    seen = {v.key for v in varies}
    base_layers = [] if source is None else [(load_toml(source), str(source))]
    base_layers.append((parse_overrides(sets), "--set"))
    base = resolve(*base_layers)
    names = tuple(controllers) if controllers else (base.controller.name,)
    if controllers and "controller.name" in seen:
        raise UsageError("vary the controller with --controllers or --vary controller.name=..., not both")
    if len(set(names)) != len(names):
        raise UsageError(f"--controllers names a controller twice: {','.join(names)}")
    bases = {}
    for name in names:
        try:
            bases[name] = base.with_controller(name)
        except UsageError as exc:
            raise UsageError(f"--controllers: {exc}") from None
    total = math.prod(len(v.values) for v in varies if v.bounds is None) * len(names)
    total *= samples if any(v.bounds is not None for v in varies) else 1
    if max_cases is not None and total > max_cases:
        raise UsageError(f"the sweep has {total:,} cases, more than --max-cases {max_cases:,} (about 1 ms each to plan, "
                         "seconds each to run): vary fewer values, sample the box (--method sobol --samples N), or "
                         "raise --max-cases")
    if progress is not None:
        progress(0, total)
    # Each value on its own first, so that a bad one is named by its --vary.
    for v in varies:
        for value in v.values or v.bounds:
            for name, one in bases.items():
                try:
                    Scenario.from_mapping(_as_layer({v.key: value}), base=one)
                except UsageError as exc:
                    which = f" with controller {name}" if len(bases) > 1 else ""
                    raise UsageError(f"--vary {v.key}={show(value, 30)}{which}: {exc}") from None
    version = project_version()
    cases = []
    for point in _points(varies, method, samples, seed):
        layer = _as_layer(point)
        for name in names:
            try:
                sc = Scenario.from_mapping(layer, base=bases[name])
            except UsageError as exc:
                raise UsageError(f"case {len(cases)} ({_describe(point, name)}): {exc}") from None
            cases.append(Case(len(cases), point, sc.controller.name, sc, case_key(sc, version)))
            if progress is not None:
                progress(len(cases), total)
    _warn_cases(cases)
    return Plan(None if source is None else str(source), tuple(sets), varies, names, method, samples, seed, tuple(cases),
                version)


def _checked_varies(varies, method, samples, seed) -> tuple:
    """The sweep's ``--vary`` specs parsed, with its method, samples and
    seed checked (UsageError, one line)."""
    if method not in METHODS:
        raise UsageError(f"--method must be one of {', '.join(METHODS)}, got {show(method)}")
    if method == "grid" and samples is not None:
        raise UsageError("--samples is for --method random, sobol or lhs; a grid's size is the product of its counts")
    if method != "grid" and (samples is None or isinstance(samples, bool) or not isinstance(samples, int) or samples < 1):
        raise UsageError(f"--method {method} needs --samples N, a whole number of at least 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise UsageError(f"--seed must be a non-negative integer, got {show(seed)}")
    varies = tuple(v if isinstance(v, Vary) else parse_vary(v, method) for v in varies)
    if not varies:
        raise UsageError("nothing to sweep: give at least one --vary SECTION.KEY=VALUES")
    seen = set()
    for v in varies:
        if v.key in seen:
            raise UsageError(f"--vary {v.key} is given twice")
        seen.add(v.key)
    if method != "grid" and not any(v.bounds is not None for v in varies):
        raise UsageError(f"--method {method} draws from ranges: give at least one --vary SECTION.KEY=LO:HI")
    return varies


def _warn_cases(cases) -> None:
    """The cases' scenario warnings (CraneMJWarning), each once, the first five."""
    texts = list(dict.fromkeys(w for case in cases for w in case.scenario.warnings()))
    for text in texts[:5]:
        warn(text, stacklevel=3)
    if len(texts) > 5:
        warn(f"and {len(texts) - 5} more warnings over the cases", stacklevel=3)


# -- store -----------------------------------------------------------------------

def load_stored(folder: Path, case: Case, version: str) -> dict | None:
    """The stored outcome of ``case`` in ``folder``, or None (absent, from
    another version or scenario, or unreadable: then it is run again)."""
    path = folder / f"{case.key}.json"
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if (not isinstance(stored, dict) or stored.get("version") != version
            or stored.get("scenario") != _as_json(case.scenario)):
        return None
    problem = outcome_problem(stored.get("outcome"))
    if problem is not None:
        warn(f"{path}: {problem}; the case is run again", stacklevel=3)
        return None
    return stored["outcome"]


def _finite_or_none(v) -> bool:
    return v is None or (isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v))


def outcome_problem(outcome) -> str | None:
    """What is wrong with a stored case's outcome (valid JSON, this version
    and scenario, but edited or written by other code), or None: a status of
    "ok" with every metric column, or "diverged" with its time; numbers
    finite or null, the cause text or null, no other keys."""
    from .sweep_engines import METRIC_COLUMNS

    if not isinstance(outcome, dict):
        return f"the outcome is {type(outcome).__name__}, not a table"
    status = outcome.get("status")
    if status not in ("ok", "diverged"):
        return f"outcome.status is {show(status, 30)}; a stored case is 'ok' or 'diverged'"
    unknown = sorted(set(outcome) - {"status", "diverged_time", "cause", "wall_s", *METRIC_COLUMNS}, key=str)
    if unknown:
        return f"outcome has unknown keys {', '.join(show(k, 30) for k in unknown[:3])}"
    missing = [k for k in ("diverged_time", "cause", "wall_s", *(METRIC_COLUMNS if status == "ok" else ()))
               if k not in outcome]
    if missing:
        return f"outcome lacks {', '.join(missing[:3])}"
    for key in ("diverged_time", "wall_s", *METRIC_COLUMNS):
        if not _finite_or_none(outcome.get(key)):
            return f"outcome.{key} is {show(outcome[key], 30)}, not a finite number or null"
    if outcome["cause"] is not None and not isinstance(outcome["cause"], str):
        return f"outcome.cause is {show(outcome['cause'], 30)}, not text or null"
    if (status == "diverged") != (outcome["diverged_time"] is not None) or outcome["wall_s"] is None:
        return "outcome.diverged_time does not match its status" if outcome["wall_s"] is not None else "outcome.wall_s is null"
    return None


def _as_json(sc: Scenario):
    """The scenario as a stored case reads back (JSON has lists, not tuples)."""
    return json.loads(json.dumps(sc.to_json()))


def store(folder: Path, case: Case, outcome: dict, version: str) -> None:
    """Keep a finished case (written whole or not at all). A case that raised
    something other than a divergence is not kept: the next run tries it again."""
    if outcome["status"] == "error":
        return
    write_json(folder / f"{case.key}.json", {"version": version, "scenario": case.scenario.to_json(), "outcome": outcome})


class SweepProgress:
    """"sweep: done/total cases (pct), rate cases/s, ETA" on stderr, at most
    every ``interval`` s; the rate counts only the cases run now, not those
    read back from an earlier run."""

    def __init__(self, total: int, reused: int, *, quiet: bool = False, interval: float = 0.5, stream=None):
        self.total, self.reused, self.quiet, self.interval = total, reused, quiet, interval
        self.stream = stream or sys.stderr
        self.start = self.last = time.perf_counter()
        self.done = reused
        if not quiet and reused:
            print(f"sweep: {reused}/{total} cases done in an earlier run, kept", file=self.stream, flush=True)

    def __call__(self, finished: int) -> None:
        self.done += finished
        now = time.perf_counter()
        if self.quiet or (self.done < self.total and now - self.last < self.interval):
            return
        self.last = now
        ran = self.done - self.reused
        rate = ran / max(now - self.start, 1e-9)
        tty = getattr(self.stream, "isatty", lambda: False)()
        text = f"sweep: {self.done}/{self.total} cases ({100 * self.done / self.total:.0f} %), {rate:.3g} cases/s"
        if self.done < self.total:
            text += f", ETA {(self.total - self.done) / rate:.0f} s" if rate > 0 else ""
        else:
            text += f", done in {now - self.start:.1f} s"
        end = "" if tty and self.done < self.total else "\n"
        print(("\r" if tty else "") + text, end=end, file=self.stream, flush=True)


def run_sweep(plan: Plan, out_dir, *, jobs=None, engine="local", address=None, axes=None, quiet=False,
              fig_format="png") -> dict:
    """Run the cases of ``plan`` not stored in ``out_dir/cases`` yet, then
    write results.parquet, results.csv, report.md and the heat maps into
    ``out_dir`` as one set. Returns {"rows", "ran", "reused", "run_s", "write_s"}."""
    from ..media.figures import check_format
    from . import sweep_engines, sweep_report

    if engine not in ENGINES:
        raise UsageError(f"--engine must be one of {', '.join(ENGINES)}, got {show(engine)}")
    if address and engine != "dask":
        raise UsageError("--address is the dask scheduler's: use it with --engine dask")
    sweep_engines.check_engine(engine)
    axes = sweep_report.heatmap_axes(plan, axes)
    fig_format = check_format(fig_format)  # the heat maps': png, svg or pdf
    out_dir = Path(out_dir)
    folder = out_dir / CASES_DIR
    outcomes: dict[int, dict] = {}
    for case in plan.cases:
        stored = load_stored(folder, case, plan.version)
        if stored is not None:
            outcomes[case.index] = stored
    todo = [c for c in plan.cases if c.index not in outcomes]
    progress = SweepProgress(len(plan.cases), len(outcomes), quiet=quiet)
    t0 = time.perf_counter()
    if todo:
        folder.mkdir(parents=True, exist_ok=True)
        for group, results in sweep_engines.run_cases(todo, jobs=jobs, engine=engine, address=address, quiet=quiet):
            for case, outcome in zip(group, results):
                store(folder, case, outcome, plan.version)
                outcomes[case.index] = outcome
            progress(len(group))
    run_s = time.perf_counter() - t0
    rows = [sweep_report.row(case, outcomes[case.index]) for case in plan.cases]
    t1 = time.perf_counter()
    sweep_report.write_outputs(out_dir, plan, rows, axes=axes, ran=len(todo), run_s=run_s, fig_format=fig_format)
    write_s = time.perf_counter() - t1
    if not quiet:
        print(f"wrote {out_dir}/results.parquet, results.csv, report.md{' and heat maps' if axes else ''} "
              f"({len(todo)} cases run, {len(plan.cases) - len(todo)} kept from an earlier run)", file=sys.stderr)
    return {"rows": rows, "ran": len(todo), "reused": len(plan.cases) - len(todo), "run_s": run_s, "write_s": write_s}
