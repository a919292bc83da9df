"""One scenario end to end: plant, model, designs, inputs, closed loop."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from ..errors import DesignError, UsageError, warn
from ..plant import Plant, build_model, plant_from_scenario
from ..controllers import DOUBLE, PLANNED, RopePlan, speed_command
from ..plant.analytic import axis_matrices
from ..plant.model import CraneState, travel_limits
from ..scenario import Scenario
from .design import design_controllers, is_factory_name, user_controller
from .hooks import build_hook
from .inputs import hoist_plan, inputs_from_scenario
from .loop import run_closed_loop
from .planner import PLAN_BAND, plan_axes
from .sensing import build_observer
from .streamed import streamed_inputs
from .trajectory import Trajectory

if TYPE_CHECKING:
    from ..controllers.base import CraneController
    from . import stream


def controllers_for(sc: Scenario, limits=None):
    """The controllers a scenario asks for.

    Parameters
    ----------
    sc : Scenario
        ``controller.name`` and its options, the drives' modes.
    limits : dict or None
        The rails, {axis: (low m, high m)} (travel_limits of the compiled
        model), for the designs that plan; None compiles the model for them.

    Returns
    -------
    dict or CraneController
        {axis: Controller}, on an axis whose drive takes a speed reference the
        design's speed-commanding form (m/s); for ``controller.name =
        "package.module:factory"`` (or ``file.py:factory``) the whole-crane
        controller the user's factory makes for the scenario
        (crane_mj.sim.design.user_controller).
    """
    c = sc.controller
    if is_factory_name(c.name):
        return user_controller(c.name, sc)
    planners = drive_limits = rope = None
    try:
        if c.name in PLANNED:
            planners, drive_limits = _planning(sc, limits)
            rope = RopePlan(hoist_plan(sc))
        if c.name in DOUBLE:  # its filter predicts with the force the drive can give
            plant = plant_from_scenario(sc)
            drive_limits = {axis: (plant.motor(axis).force_limit, None) for axis in ("x", "y")}
        options = c.options()
        if c.name in ("planned", "mpc") and "payload_observer" not in options and not sc.sensing.is_perfect() \
                and c.plan_model != "double":
            # The payload observer differentiates the payload's position three times: on a
            # Kalman filter's estimate (a sway sample's correction every 40 ms) its force
            # estimate is kilonewtons of noise. Sensed, it is off unless asked for.
            options["payload_observer"] = 0.0
        out = design_controllers(c.name, sc.design_params(), design_axis=c.design_axis, options=options,
                                 schedule_lengths=c.schedule_lengths if c.schedule == "rope" else None,
                                 planners=planners, drive_limits=drive_limits, rope=rope)
        for axis, law in out.items():
            if sc.drive(axis).mode == "speed":
                out[axis] = speed_command(c.name, law, *axis_matrices(sc.design_params(), axis))
        return out
    except ValueError as exc:  # UsageError included: the planner's "no move" is a design that failed
        raise DesignError(f"controller design failed: {exc}") from None


def _planning(sc: Scenario, limits):
    """Each axis's planner (called by the design with its fractions of the
    limits) and each drive's (force N, speed m/s) limits."""
    if limits is None:
        limits = travel_limits(build_model(plant_from_scenario(sc)))
    c = sc.crane
    model = sc.controller.plan_model or "single"
    moved = c.hanging_mass if model == "double" else c.payload_mass  # the double plan counts the hook it moves
    drive_limits = {axis: (sc.drive(axis).effective_force_limit(c.driven_mass(axis) + moved),
                           sc.drive(axis).speed_limit) for axis in ("x", "y")}
    for axis, (force, speed) in drive_limits.items():
        moves = getattr(sc.reference, axis) != getattr(sc.initial, axis)
        if sc.controller.name in ("mpc", "nmpc") and (force is None or speed is None) and moves:
            raise UsageError(f"controller.name = {sc.controller.name!r} needs drive_{axis}.speed_limit and drive_{axis}.accel_limit "
                             "(or force_limit): it plans and constrains within them")
        if force is None or speed is None:  # an axis that stays: nothing to constrain but its own state
            drive_limits[axis] = (force or 1e6, speed or 1.0)

    plans = {}

    def planner(axis):
        # Both axes are planned together (the one that is not binding arrives
        # with the other), once per set of fractions and objective.
        def plan(force_fraction, speed_fraction, objective="rest", band=PLAN_BAND):
            key = (force_fraction, speed_fraction, objective, band)
            if key not in plans:
                plans[key] = plan_axes(sc, limits, force_fraction, speed_fraction, objective=objective, band=band,
                                       model=model)
            return plans[key][axis]

        return plan

    return {axis: planner(axis) for axis in ("x", "y")}, drive_limits


def run_scenario(sc: Scenario, *, model: mujoco.MjModel | None = None, data: mujoco.MjData | None = None,
                 progress: Callable[[int, int], object] | None = None,
                 controller: CraneController | dict | Callable | None = None,
                 sink: stream.ParquetSink | stream.CsvSink | stream.Tee | None = None) -> Trajectory | None:
    """Run a scenario in closed loop: its trajectory, without the metrics.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    model : mujoco.MjModel or None
        One compiled for its plant, to reuse; None compiles one.
    data : mujoco.MjData or None
        Data for ``model`` to run in; None makes one.
    progress : callable or None
        Called as ``progress(samples_done, samples)`` (see
        crane_mj.sim.loop.run_closed_loop).
    controller : CraneController, dict or None
        In place of the scenario's: a whole-crane controller
        (crane_mj.controllers.base.CraneController, or any object called as
        ``c(t, state_x, state_y, rope_length, reference_x, reference_y)``
        with a ``reset()``), or per-axis controllers ``{"x": Controller,
        "y": Controller}``; None for the one ``sc.controller`` names. Its
        commands go to the drives as they are (a force in N, or a speed in
        m/s on a speed drive).

    sink : crane_mj.sim.stream sink or None
        None to return the trajectory; else the run is streamed: its inputs
        computed per block (crane_mj.sim.streamed), each block's recorded
        samples handed to the sink (crane_mj.sim.stream), nothing of the
        run's length kept, and None returned (the MPC's solve-time columns
        are not among the streamed ones).

    Returns
    -------
    Trajectory or None
        The recorded columns (SI units); None for a streamed run.

    Raises
    ------
    ValueError
        For a model compiled for another plant.
    crane_mj.errors.UsageError
        For a controller of the wrong shape or set points beyond the travel.

    Notes
    -----
    OpenBLAS runs on one thread meanwhile: the designs' and the Kalman
    filter's matrices are 4x4 to 10x10, and on a busy machine its threads
    waiting for a core made one such matrix exponential take 10 ms instead of
    0.02 ms (threadpoolctl; the setting is put back after the run). The
    limit is set again before the closed loop, so that it reaches the BLAS
    libraries loaded while the run was prepared too (scipy's own OpenBLAS
    comes with the first design or filter that imports scipy.linalg).
    """
    with _one_blas_thread():
        return _run(sc, model, data, progress, controller, sink)


def _one_blas_thread():
    """threadpoolctl's context limiting every BLAS loaded now to one thread
    (and putting back what it found on exit)."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(1, user_api="blas")


def _run(sc, model, data, progress, controller, sink=None) -> Trajectory | None:
    plant = plant_from_scenario(sc)
    if model is None:
        model = build_model(plant)
    elif not _compiled_for(model, plant):
        raise ValueError(f"the model was compiled for another plant than this scenario's ({plant.variant()}); "
                         "build it with crane_mj.plant.build_model(plant_from_scenario(scenario))")
    data = data if data is not None else mujoco.MjData(model)
    inputs = inputs_from_scenario(sc, plant) if sink is None else streamed_inputs(sc, plant)
    _check_travel(inputs, travel_limits(model))
    hook = build_hook(sc, plant, inputs, model, data)
    observer = build_observer(sc, model, data, CraneState(model, data), has_hoist=plant.hoist is not None)
    if controller is None:
        controller = controllers_for(sc, travel_limits(model))
    elif isinstance(controller, dict):
        unknown = set(controller) - {"x", "y"}
        if unknown:
            raise UsageError(f"controller: per-axis controllers for unknown axes {sorted(unknown)}; axes are x and y")
    elif not (callable(controller) and callable(getattr(controller, "reset", None))):
        raise UsageError(f"controller must be a whole-crane controller (called as c(t, state_x, state_y, rope_length, "
                         f"reference_x, reference_y), with reset()) or {{'x': ..., 'y': ...}}, got {type(controller).__name__}")
    with _one_blas_thread():  # what preparing the run loaded (scipy's OpenBLAS) runs on one thread too
        tr = run_closed_loop(model, plant, controller, inputs, hook=hook, data=data, progress=progress,
                             observer=observer, sink=sink)
    if sink is not None:
        return None
    return _with_solve_times(tr, controller) if isinstance(controller, dict) else tr


def _with_solve_times(tr: Trajectory, controllers: dict) -> Trajectory:
    """The MPC's solve times (ms) as columns ``solve_ms_x``/``_y``: NaN but at
    the recorded sample of each solve (where record_every keeps fewer samples
    than solves, the last solve of each sample's interval)."""
    extra = {}
    for axis, c in controllers.items():
        times = getattr(c, "solve_times", None)
        if not times:
            continue
        col = np.full(len(tr.t), np.nan)
        t = np.array([s[0] for s in times])
        k = np.clip(np.searchsorted(tr.t, t - 1e-9), 0, len(tr.t) - 1)
        col[k] = [1e3 * s[1] for s in times]
        extra[f"solve_ms_{axis}"] = col
        missed = np.array([not s[2] for s in times])
        extra[f"solve_held_{axis}"] = np.zeros(len(tr.t))
        extra[f"solve_held_{axis}"][k[missed]] = 1.0
        slow = np.array([s[1] > c.period for s in times[1:]])  # the first, cold solve has no deadline
        if missed.any() or slow.any():
            # The run says so (one line per axis), and goes on.
            held = (f"{int(missed.sum())} were dropped and the last plan held"
                    + (f" (the last solver error: {c.last_error})" if getattr(c, "last_error", None) else ""))
            warn(f"{getattr(c, 'name', 'mpc')} {axis}: {int(slow.sum())} of {len(times)} solves took longer than the "
                 f"{1e3 * c.period:g} ms control period (wall clock); {held}")
        if getattr(c, "unbounded_solves", 0):
            warn(f"{getattr(c, 'name', 'mpc')} {axis}: OSQP did not converge in {c.unbounded_solves} of {len(times)} "
                 "solves (a soft speed or sway bound far violated); the tracking optimum without those bounds, its "
                 "force clipped to the drive's limit, acted there")
    if not extra:
        return tr
    return dataclasses.replace(tr, columns={**tr.columns, **extra})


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
        source = getattr(inputs, "source", None)  # streamed inputs: scanned in blocks
        lo, hi = source.reference_range(axis) if source is not None else (inputs.reference[axis].min(),
                                                                            inputs.reference[axis].max())
        if not (low <= lo and hi <= high):
            far = hi if hi > high else lo
            raise UsageError(f"the set point {axis} = {far:g} m (reference or waypoints) is beyond {where}, "
                             f"[{low:g}, {high:g}] m")
