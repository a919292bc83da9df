"""One scenario end to end: plant, model, designs, inputs, closed loop."""

from __future__ import annotations

import mujoco

from ..errors import UsageError
from ..plant import Plant, build_model, plant_from_scenario
from ..controllers import speed_command
from ..plant.analytic import axis_matrices
from ..plant.model import CraneState, travel_limits
from ..scenario import Scenario
from .design import design_controllers, is_factory_name, user_controller
from .hooks import build_hook
from .inputs import inputs_from_scenario
from .loop import run_closed_loop
from .sensing import build_observer
from .trajectory import Trajectory


def controllers_for(sc: Scenario):
    """{axis: Controller} designed as the scenario asks; on an axis whose
    drive takes a speed reference, the design's speed-commanding form. For
    ``controller.name = "package.module:factory"`` (or ``file.py:factory``),
    the whole-crane controller the user's factory makes for the scenario
    (crane_mj.sim.design.user_controller)."""
    c = sc.controller
    if is_factory_name(c.name):
        return user_controller(c.name, sc)
    try:
        out = design_controllers(c.name, sc.design_params(), design_axis=c.design_axis, options=c.options(),
                                 schedule_lengths=c.schedule_lengths if c.schedule == "rope" else None)
        for axis, law in out.items():
            if sc.drive(axis).mode == "speed":
                out[axis] = speed_command(c.name, law, *axis_matrices(sc.design_params(), axis))
        return out
    except ValueError as exc:
        raise UsageError(f"controller design failed: {exc}") from None


def run_scenario(sc: Scenario, *, model: mujoco.MjModel | None = None, data: mujoco.MjData | None = None,
                 progress=None, controller=None) -> Trajectory:
    """The trajectory of a scenario (``model``: one compiled for its plant, to
    reuse; ``progress``: see crane_mj.sim.loop.run_closed_loop).

    ``controller``: in place of the scenario's, a whole-crane controller
    (crane_mj.controllers.base.CraneController, or any object called as
    ``c(t, state_x, state_y, rope_length, reference_x, reference_y)`` with a
    ``reset()``), or per-axis controllers {"x": Controller, "y": Controller};
    None for the one ``sc.controller`` names. Its commands go to the drives
    as they are (a force in N, or a speed in m/s on a speed drive).

    OpenBLAS runs on one thread meanwhile: the designs' and the Kalman
    filter's matrices are 4x4 to 10x10, and on a busy machine its threads
    waiting for a core made one such matrix exponential take 10 ms instead of
    0.02 ms (threadpoolctl; the setting is put back after the run).
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1, user_api="blas"):
        return _run(sc, model, data, progress, controller)


def _run(sc, model, data, progress, controller) -> Trajectory:
    plant = plant_from_scenario(sc)
    if model is None:
        model = build_model(plant)
    elif not _compiled_for(model, plant):
        raise ValueError(f"the model was compiled for another plant than this scenario's ({plant.variant()}); "
                         "build it with crane_mj.plant.build_model(plant_from_scenario(scenario))")
    data = data if data is not None else mujoco.MjData(model)
    inputs = inputs_from_scenario(sc, plant)
    _check_travel(inputs, travel_limits(model))
    hook = build_hook(sc, plant, inputs, model, data)
    observer = build_observer(sc, model, data, CraneState(model, data), has_hoist=plant.hoist is not None)
    if controller is None:
        controller = controllers_for(sc)
    elif isinstance(controller, dict):
        unknown = set(controller) - {"x", "y"}
        if unknown:
            raise UsageError(f"controller: per-axis controllers for unknown axes {sorted(unknown)}; axes are x and y")
    elif not (callable(controller) and callable(getattr(controller, "reset", None))):
        raise UsageError(f"controller must be a whole-crane controller (called as c(t, state_x, state_y, rope_length, "
                         f"reference_x, reference_y), with reset()) or {{'x': ..., 'y': ...}}, got {type(controller).__name__}")
    return run_closed_loop(model, plant, controller, inputs, hook=hook, data=data, progress=progress,
                           observer=observer)


__all__ = ["Plant", "controllers_for", "run_scenario"]


def _compiled_for(model: mujoco.MjModel, plant: Plant) -> bool:
    """Whether ``model`` has what ``plant`` compiles in (a check of the parts
    a scenario switches on, not of every number)."""
    has_hoist = plant.hoist is not None
    return (model.opt.timestep == plant.timestep and (model.opt.density > 0) == (plant.wind is not None)
            and model.nu == 2 + has_hoist
            and all(bool(model.actuator(f"drive_{a}").ctrllimited[0]) == (plant.motor(a).force_limit is not None)
                    and (model.actuator(f"drive_{a}").dyntype[0] != 0) == (plant.motor(a).lag_time_constant is not None)
                    for a in ("x", "y")))


def _check_travel(inputs, limits) -> None:
    """Refuse a start or a set point beyond the rails (one line, before running)."""
    for k, axis in enumerate(("x", "y")):
        low, high = limits[axis]
        where = "the runway" if axis == "x" else "the bridge's girders"
        start = inputs.initial[k]
        if not low <= start <= high:
            raise UsageError(f"initial.{axis} = {start:g} m is beyond {where}, [{low:g}, {high:g}] m")
        r = inputs.reference[axis]
        if len(r) and not (low <= r.min() and r.max() <= high):
            far = r.max() if r.max() > high else r.min()
            raise UsageError(f"the set point {axis} = {far:g} m (reference or waypoints) is beyond {where}, "
                             f"[{low:g}, {high:g}] m")
