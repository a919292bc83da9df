"""One scenario end to end: model, designs, disturbances, closed loop, metrics."""

from __future__ import annotations

import dataclasses

import numpy as np

from . import scenario as scn
from .design import design_controllers
from .disturbance import matched_disturbance, payload_force
from .errors import UsageError
from .metrics import trajectory_metrics
from .model import build_model
from .runner import STATE_COLUMNS, Trajectory, run_closed_loop


@dataclasses.dataclass
class Result:
    scenario: dict
    trajectory: Trajectory
    metrics: dict

    def to_json(self) -> dict:
        return {"scenario": self.scenario, "metrics": self.metrics}


def initial_state(sc: dict) -> np.ndarray:
    i = sc["initial"]
    return np.array([
        i["x"], i["y"], np.radians(i["sway_x_deg"]), np.radians(i["sway_y_deg"]),
        i["x_dot"], i["y_dot"], np.radians(i["sway_x_rate_deg"]), np.radians(i["sway_y_rate_deg"]),
    ])


def simulate(sc: dict, model=None) -> Result:
    """Run a resolved scenario (``crane_mj.scenario.resolve``)."""
    params = scn.crane_params(sc)
    model = model if model is not None else build_model(params)
    try:
        ctrls = design_controllers(
            sc["controller"]["name"], scn.design_params(sc), design_axis=sc["controller"]["design_axis"],
            options=scn.controller_options(sc),
        )
    except ValueError as exc:
        raise UsageError(f"controller design failed: {exc}") from None
    dt = params.timestep
    n = int(round(sc["sim"]["duration"] / dt))
    t = np.arange(n + 1) * dt
    traj = run_closed_loop(
        model, ctrls, duration=sc["sim"]["duration"],
        references={"x": sc["reference"]["x"], "y": sc["reference"]["y"]},
        control_period=sc["sim"]["control_period"],
        matched_disturbance=matched_disturbance(sc["disturbance"], t, dt),
        payload_force=payload_force(sc["disturbance"], t),
        initial=initial_state(sc),
    )
    return Result(sc, traj, trajectory_metrics(traj))


CSV_COLUMNS = ("t", *STATE_COLUMNS, "u_x", "u_y")


def trajectory_table(traj: Trajectory) -> np.ndarray:
    """The CSV's columns: t, the 8 states (rad for angles), forces applied to the motors (N)."""
    return np.column_stack([traj.t, traj.state, traj.force_applied])
