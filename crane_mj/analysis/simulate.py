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
