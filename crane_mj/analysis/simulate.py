"""A scenario run and measured: the trajectory and its metrics."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import mujoco

from ..scenario import Scenario
from ..sim.run import run_scenario
from ..sim.trajectory import Trajectory
from .metrics import run_metrics


@dataclasses.dataclass(frozen=True, eq=False)
class Result:
    """A scenario run and measured (what :func:`crane_mj.simulate` returns).

    Attributes
    ----------
    scenario : Scenario
        The scenario that ran.
    trajectory : Trajectory
        Its recorded columns (SI units, see ``crane_mj.sim.trajectory.UNITS``).
    metrics : dict
        ``{"x": {...}, "y": {...}, "payload": {...}}``: each axis's figures
        (mse m^2, overshoot, settling time s, peak force N, chattering N/s,
        ...) and the payload's (time to +/- 50 mm s, residual sway mm, ...);
        ``"estimation"`` too for a run on sensors.
    """

    scenario: Scenario
    trajectory: Trajectory
    metrics: dict

    def to_json(self) -> dict:
        """The result, JSON-ready.

        Returns
        -------
        dict
            {"scenario": ..., "metrics": ...} (SI units, radians).
        """
        return {"scenario": self.scenario.to_json(), "metrics": self.metrics}

    def metrics_table(self):
        """The metrics as a flat pyarrow Table, one row per axis and one for
        the payload, units in the field metadata
        (:func:`crane_mj.analysis.metrics.metrics_table`)."""
        from .metrics import metrics_table

        return metrics_table(self.metrics)


def simulate(sc: Scenario, *, model: mujoco.MjModel | None = None,
             progress: Callable[[int, int], object] | None = None) -> Result:
    """Run a scenario and measure it.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    model : mujoco.MjModel or None
        One compiled for its plant, to reuse; None compiles one.
    progress : callable or None
        Called as ``progress(samples_done, samples)``.

    Returns
    -------
    Result
        The trajectory and its metrics (see :func:`crane_mj.simulate`, which
        also takes a file, a name or a mapping, and a controller).
    """
    traj = run_scenario(sc, model=model, progress=progress)
    return Result(sc, traj, run_metrics(traj))


def simulate_streamed(sc: Scenario, *, parquet=None, csv=None, model: mujoco.MjModel | None = None, progress=None,
                      controller=None) -> Result:
    """Run a scenario of any length in bounded memory: its recorded samples
    streamed, block by block, to a Parquet file and/or a CSV file, its
    metrics computed on the fly.

    Parameters
    ----------
    sc : the scenario.
    parquet, csv : paths (either or both, or neither for the metrics alone),
        each written to a temporary name beside it and renamed when the run
        is complete (``-``: standard output); the Parquet file has
        :meth:`crane_mj.sim.trajectory.Trajectory.to_arrow`'s schema, the CSV
        ``crane-mj run --csv``'s text.
    model, progress, controller : as :func:`crane_mj.sim.run.run_scenario`.

    Returns
    -------
    Result : ``trajectory`` None (the samples are in the files), ``metrics``
        as :func:`simulate`'s (the sums and means to rounding:
        crane_mj.analysis.metrics_stream).
    """
    from ..io import naming, output_set
    from ..sim.stream import CsvSink, ParquetSink, Tee
    from ..sim.streamed import InputSource
    from .metrics_stream import StreamingMetrics

    from ..plant import plant_from_scenario

    measure = StreamingMetrics(InputSource(sc, plant_from_scenario(sc)).final_reference())
    with output_set(parquet, csv) as (pq_tmp, csv_tmp):
        sinks = Tee(ParquetSink(pq_tmp) if pq_tmp else None, CsvSink(csv_tmp) if csv_tmp else None, measure)
        with naming(parquet or csv or "-"):  # a full disk names the output, not its temporary name
            try:
                run_scenario(sc, model=model, progress=progress, controller=controller, sink=sinks)
            finally:
                sinks.close()  # (a failed run's temporary files are removed by output_set)
    return Result(sc, None, measure.result())
