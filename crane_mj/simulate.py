"""One scenario end to end: model, designs, disturbances, closed loop, metrics."""

from __future__ import annotations

import dataclasses

import numpy as np

from . import scenario as scn
from .design import design_controllers
from .disturbance import matched_disturbance, payload_force
from .errors import UsageError
from .drive import Drive, DriveSpec, trapezoid
from .metrics import payload_metrics, trajectory_metrics
from .model import PlantOptions, build_model
from .reference import references
from .runner import STATE_COLUMNS, Trajectory, run_closed_loop
from .runner_ext import Extras, Hoist
from .wind import WindSpec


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


def plant_options(sc: dict) -> PlantOptions:
    """The MJCF additions a scenario asks for (force limits, friction, hoist)."""
    params = scn.crane_params(sc)
    limits = {}
    for axis in ("x", "y"):
        spec = drive_spec(sc, axis)
        moved = params.driven_mass(axis) + params.payload_mass
        f = spec.effective_force_limit(moved)
        if f is not None:
            limits[axis] = f
    fr = sc["friction"]
    return PlantOptions(
        force_limits=limits,
        viscous={a: fr[f"viscous_{a}"] for a in ("x", "y") if fr[f"viscous_{a}"]},
        coulomb={a: fr[f"coulomb_{a}"] for a in ("x", "y") if fr[f"coulomb_{a}"]},
        hoist=sc["hoist"]["target_length"] is not None,
    )


def drive_spec(sc: dict, axis: str) -> DriveSpec:
    return DriveSpec(**sc[f"drive_{axis}"])


def rope_length_plan(sc: dict, t: np.ndarray):
    """Planned rope length, speed and acceleration per sample (m, m/s, m/s^2)."""
    l0 = sc["crane"]["rope_length"]
    h = sc["hoist"]
    if h["target_length"] is None:
        return np.full_like(t, l0), np.zeros_like(t), np.zeros_like(t)
    pos, vel = trapezoid(t, h["start"], h["target_length"] - l0, h["speed_limit"], h["accel_limit"])
    acc = np.gradient(vel, t)
    return l0 + pos, vel, acc


def simulate(sc: dict, model=None) -> Result:
    """Run a resolved scenario (``crane_mj.scenario.resolve``)."""
    params = scn.crane_params(sc)
    plant = plant_options(sc)
    model = model if model is not None else build_model(params, plant=plant)
    c = sc["controller"]
    try:
        ctrls = design_controllers(
            c["name"], scn.design_params(sc), design_axis=c["design_axis"], options=scn.controller_options(sc),
            schedule_lengths=c["schedule_lengths"] if c["schedule"] == "rope" else None,
        )
    except ValueError as exc:
        raise UsageError(f"controller design failed: {exc}") from None
    dt = params.timestep
    n = int(round(sc["sim"]["duration"] / dt))
    t = np.arange(n + 1) * dt
    length, speed, accel = rope_length_plan(sc, t)
    refs = references(sc, t, length)
    drives = {}
    for axis in ("x", "y"):
        spec = drive_spec(sc, axis)
        if not spec.is_ideal():
            drives[axis] = Drive(spec, params.driven_mass(axis) + params.payload_mass, dt)
    hoist = None
    if plant.hoist:
        hoist = Hoist(length=length, speed=speed, accel=accel, payload_mass=params.payload_mass, gravity=params.gravity,
                      force_limit=sc["hoist"]["force_limit"])
    extras = Extras(drives=drives, wind=WindSpec(**sc["wind"]), hoist=hoist, rope_length=params.rope_length)
    traj = run_closed_loop(
        model, ctrls, duration=sc["sim"]["duration"], references=refs,
        control_period=sc["sim"]["control_period"],
        matched_disturbance=matched_disturbance(sc["disturbance"], t, dt),
        payload_force=payload_force(sc["disturbance"], t),
        initial=initial_state(sc), extras=extras,
    )
    metrics = trajectory_metrics(traj)
    metrics["payload"] = payload_metrics(traj, params.rope_length)
    return Result(sc, traj, metrics)


CSV_COLUMNS = ("t", *STATE_COLUMNS, "u_x", "u_y")


def trajectory_table(traj: Trajectory) -> np.ndarray:
    """The CSV's columns: t, the 8 states (rad for angles), forces applied to the motors (N)."""
    return np.column_stack([traj.t, traj.state, traj.force_applied])
