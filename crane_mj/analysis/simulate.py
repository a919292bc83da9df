"""A scenario run and measured: the trajectory and its metrics."""

from __future__ import annotations

import dataclasses

import mujoco

from ..scenario import Scenario
from ..sim.run import run_scenario
from ..sim.trajectory import Trajectory
from .metrics import run_metrics


@dataclasses.dataclass(frozen=True, eq=False)
class Result:
    scenario: Scenario
    trajectory: Trajectory
    metrics: dict

    def to_json(self) -> dict:
        return {"scenario": self.scenario.to_json(), "metrics": self.metrics}

    def metrics_table(self):
        """The metrics as a flat pyarrow Table, one row per axis and one for
        the payload, units in the field metadata
        (:func:`crane_mj.analysis.metrics.metrics_table`)."""
        from .metrics import metrics_table

        return metrics_table(self.metrics)


def simulate(sc: Scenario, *, model: mujoco.MjModel | None = None, progress=None) -> Result:
    """Run a scenario (``model``: one compiled for its plant, to reuse) and measure it."""
    traj = run_scenario(sc, model=model, progress=progress)
    return Result(sc, traj, run_metrics(traj))
