"""Where a sweep's cases run: a process pool on this machine, or a dask cluster.

The unit of work is a group of cases that share a plant (what the MuJoCo
model compiles in), run one after another in one worker on one compiled
model; every engine runs the same :func:`run_group`, so every engine gives
the same outcomes. A worker also keeps the last few models it compiled
(:func:`cached_model`, per thread: a run writes its wind into the model), so
a plant that comes back in a later group is not compiled again.

Dask is the cluster engine: ``pip install distributed`` is all a worker
needs besides crane-mj, a cluster is two commands (``dask scheduler``,
``dask worker ADDRESS``), and ``distributed.LocalCluster`` runs the same code
in one process for the tests. Workers build their own models; only the
scenarios go out and the small outcomes come back.
"""

from __future__ import annotations

import collections
import math
import sys
import threading
import time

from ..errors import DesignError, DivergenceError, UsageError
from ..plant import build_model, plant_from_scenario
from .pool import WorkerPool, capped_jobs, cpu_count, sigterm_as_interrupt
from .metrics import METRIC_NAMES, PAYLOAD_METRIC_NAMES
from .simulate import simulate

#: Models a worker keeps (one per plant, least recently used dropped).
CACHE_SIZE = 8
#: How long a sweep waits for a cluster's first worker, s.
WORKER_WAIT_S = 60.0
#: Groups per worker at the least, so that the workers finish together.
GROUPS_PER_WORKER = 4

_local = threading.local()


def _cache() -> collections.OrderedDict:
    if not hasattr(_local, "models"):
        _local.models = collections.OrderedDict()
        _local.compiled = 0
    return _local.models


def cached_model(plant):
    """The model compiled for a plant, from this thread's cache.

    Parameters
    ----------
    plant : Plant
        The key: the whole frozen Plant (every value build_model reads:
        masses, rope, gravity, numerics, motors, hoist, wind).

    Returns
    -------
    mujoco.MjModel
    """
    models = _cache()
    model = models.get(plant)
    if model is None:
        model = build_model(plant)
        _local.compiled += 1
        models[plant] = model
        if len(models) > CACHE_SIZE:
            models.popitem(last=False)
    else:
        models.move_to_end(plant)
    return model


def models_compiled() -> int:
    """Models this thread has compiled through :func:`cached_model` so far.

    Returns
    -------
    int
    """
    _cache()
    return _local.compiled


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _flatten(metrics: dict) -> dict:
    """{"x": {"rise_time": ..}, "payload": {..}} as {"x.rise_time": .., "payload.time_to_50mm": ..}."""
    return {f"{group}.{name}": value for group, table in metrics.items() for name, value in table.items()}


#: The outcome's metric columns, in the table's order (a case that did not
#: run to the end has them empty).
METRIC_COLUMNS = (*(f"{axis}.{name}" for axis in ("x", "y") for name in METRIC_NAMES),
                  *(f"payload.{name}" for name in PAYLOAD_METRIC_NAMES),
                  *(f"{axis}.{name}" for axis in ("x", "y") for name in ("force_demand_peak", "force_limit")))


def _drive_demand(traj) -> dict:
    """Per axis, the largest force the drive was asked for (the controller's
    command plus the matched disturbance, N) and the drive's limit (N, None
    if it has none): a demand above the limit means the drive saturated."""
    import numpy as np

    out = {}
    for axis in ("x", "y"):
        c = traj.columns
        out[f"{axis}.force_demand_peak"] = float(np.abs(c[f"u_cmd_{axis}"] + c[f"w_{axis}"]).max())
        out[f"{axis}.force_limit"] = traj.plant.motor(axis).force_limit
    return out


def run_case(sc) -> dict:
    """One sweep case's outcome.

    Parameters
    ----------
    sc : Scenario
        The case.

    Returns
    -------
    dict
        status ("ok", "diverged", "design failed", "error"), diverged_time
        (s) and cause, the flattened metrics (SI units), the drive demand (N),
        wall_s (s).
    """
    t0 = time.perf_counter()
    outcome = {"status": "ok", "diverged_time": None, "cause": None}
    try:
        result = simulate(sc, model=cached_model(plant_from_scenario(sc)))
        outcome.update(_flatten(result.metrics))
        outcome.update(_drive_demand(result.trajectory))
    except DivergenceError as exc:
        outcome.update(status="diverged", diverged_time=float(exc.time), cause=_one_line(exc))
    except DesignError as exc:  # the case's answer (the same every time), not a crash: kept, the sweep goes on
        outcome.update(status="design failed", cause=_one_line(exc).replace("controller design failed", "design failed", 1))
    except Exception as exc:  # noqa: BLE001 - recorded as the case's outcome; the sweep goes on
        outcome.update(status="error", cause=_one_line(exc))
    outcome["wall_s"] = time.perf_counter() - t0
    return outcome


def run_group(scenarios) -> list[dict]:
    """The outcomes of cases that share a plant, in order (in a worker).

    Parameters
    ----------
    scenarios : sequence of Scenario

    Returns
    -------
    list of dict
        :func:`run_case`'s, in order.
    """
    return [run_case(sc) for sc in scenarios]


def group_cases(cases, jobs=None) -> list[list]:
    """Cases grouped by plant, in case order.

    With several workers each group is at most len(cases) /
    (GROUPS_PER_WORKER x workers) long, so that the work spreads (a sweep of
    one plant is not one worker's).

    Parameters
    ----------
    cases : sequence of Case
    jobs : int or None
        Workers (None: every core).

    Returns
    -------
    list of list
    """
    workers = jobs or cpu_count()
    longest = len(cases) if workers == 1 else max(1, math.ceil(len(cases) / (GROUPS_PER_WORKER * workers)))
    by_plant: dict = {}
    groups = []
    for case in cases:
        plant = plant_from_scenario(case.scenario)
        group = by_plant.get(plant)
        if group is None or len(group) >= longest:
            group = by_plant[plant] = []
            groups.append(group)
        group.append(case)
    return groups


def run_cases(cases, *, jobs=None, engine="local", address=None, quiet=False):
    """Run sweep cases on an engine.

    Parameters
    ----------
    cases : sequence of Case
    jobs : int or None
        Workers (None: every core).
    engine : {"local", "dask"}
        Local processes or a dask cluster.
    address : str or None
        The dask scheduler's, ``tcp://HOST:8786``.
    quiet : bool
        No progress on stderr.

    Yields
    ------
    (list, list of dict)
        A group of cases and their outcomes, as groups finish (any order).
    """
    if engine == "dask":
        yield from _run_dask(cases, jobs=jobs, address=address, quiet=quiet)
        return
    groups = group_cases(cases, jobs)
    jobs, note = capped_jobs(jobs, len(groups))
    if note and not quiet:
        print(f"crane-mj: {note.replace('runs', 'plant groups')}", file=sys.stderr)
    with sigterm_as_interrupt(), WorkerPool(jobs) as pool:
        for i, outcomes in pool.run([(run_group, [c.scenario for c in g]) for g in groups]):
            yield groups[i], outcomes


def check_engine(engine: str) -> None:
    """Refuse an engine whose library is missing, before anything runs.

    Parameters
    ----------
    engine : str
        "local" or "dask".

    Raises
    ------
    crane_mj.errors.UsageError
        Naming the extra to install.
    """
    if engine == "dask":
        _import_distributed()


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise UsageError("--engine dask needs dask.distributed: pip install 'crane-mj[cluster]'") from None
    return distributed


def _run_dask(cases, *, jobs=None, address=None, quiet=False):
    import contextlib

    distributed = _import_distributed()

    with contextlib.ExitStack() as stack:
        if address:
            try:
                client = stack.enter_context(distributed.Client(address, timeout="10s"))
            except (OSError, TimeoutError) as exc:
                raise UsageError(f"--address {address}: no dask scheduler answered ({_one_line(exc)})") from None
            try:
                client.wait_for_workers(1, timeout=WORKER_WAIT_S)
            except TimeoutError:
                raise UsageError(f"--address {address}: no dask worker joined the scheduler in {WORKER_WAIT_S:g} s") from None
        else:
            # No address: a cluster of this machine's cores (one thread each: MuJoCo runs hold the GIL).
            cluster = stack.enter_context(distributed.LocalCluster(n_workers=jobs or cpu_count(), threads_per_worker=1,
                                                                   dashboard_address=None))
            client = stack.enter_context(distributed.Client(cluster))
        # Groups sized for the cluster's worker threads (--jobs if given).
        workers = jobs or sum(client.nthreads().values()) or 1
        groups = group_cases(cases, workers)
        if not quiet:
            print(f"crane-mj: dask scheduler {client.scheduler.address}, {workers} worker threads", file=sys.stderr)
        futures = [client.submit(run_group, [c.scenario for c in g], pure=False) for g in groups]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in distributed.as_completed(futures):
                yield groups[index[fut.key]], fut.result()
        finally:
            client.cancel(futures)

