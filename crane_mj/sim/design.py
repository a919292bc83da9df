"""Design each axis's controller on the analytic model (the stage between
the scenario and the closed loop)."""

from __future__ import annotations

from .. import controllers as ctl
from ..plant.analytic import axis_matrices
from ..scenario import AXES, CraneParams

DESIGN_AXES = ("x", "own")


def design_controllers(name: str, params: CraneParams, *, design_axis: str = "x", axes=AXES, options=None,
                       schedule_lengths=None, planners=None, drive_limits=None) -> dict:
    """{axis: Controller} for controller ``name`` ('none' gives no controllers).

    ``design_axis="x"`` designs once on the x-axis model (M = bridge +
    trolley) and uses that design unchanged on y, as the thesis does;
    ``"own"`` designs each axis on its own model. ``params`` is the crane the
    designer believes in (it may differ from the simulated plant).
    ``schedule_lengths`` (m): design on each of these rope lengths and blend
    the forces at the current length (:class:`crane_mj.controllers.GainScheduled`).
    ``planners`` ({axis: planner(force_fraction, speed_fraction) -> AxisPlan})
    and ``drive_limits`` ({axis: (force N, speed m/s)}) are for the designs
    that follow a plan (crane_mj.controllers.PLANNED).
    """
    if design_axis not in DESIGN_AXES:
        raise ValueError(f"design_axis must be 'x' or 'own', got {design_axis!r}")
    if name == "none":
        return {}
    options = dict(options or {})
    if name in ctl.PLANNED:
        return _design_planned(name, params, design_axis, axes, options, schedule_lengths, planners, drive_limits)
    out = {}
    for axis in axes:
        model_axis = "x" if design_axis == "x" else axis
        if schedule_lengths:
            designs = [ctl.design(name, *axis_matrices(params.replace(rope_length=l), model_axis), **options)
                       for l in schedule_lengths]
            out[axis] = ctl.GainScheduled(schedule_lengths, designs)
        else:
            out[axis] = ctl.design(name, *axis_matrices(params, model_axis), **options)
    return out


def _design_planned(name, params, design_axis, axes, options, schedule_lengths, planners, drive_limits) -> dict:
    """The planned tracker (its inner LQR scheduled over the rope length if
    asked) or the MPC (re-linearised at each solve through the model)."""
    if planners is None:
        raise ValueError(f"controller {name!r} follows a plan: it needs the scenario's planner")
    out = {}
    for axis in axes:
        model_axis = "x" if design_axis == "x" else axis
        A, B = axis_matrices(params, model_axis)
        if name == "mpc":
            def model(length, axis=model_axis):
                return axis_matrices(params.replace(rope_length=length), axis)

            out[axis] = ctl.mpc(A, B, planners[axis], model, drive_limits[axis], **options)
        elif schedule_lengths:
            # The integral LQR designed on each grid length, blended, acting on the error.
            one = ctl.planned(A, B, planners[axis], **options)
            weights = {k: options[k] for k in ("Q", "R") if k in options}
            laws = [ctl.IntegralLQR(*ctl.integral_lqr(*axis_matrices(params.replace(rope_length=l), model_axis),
                                                      Q=weights.get("Q", ctl.TRACKING_Q), R=weights.get("R", ctl.THESIS_R)))
                    for l in schedule_lengths]
            out[axis] = ctl.PlannedTracker(one.plan, ctl.GainScheduled(schedule_lengths, laws))
        else:
            out[axis] = ctl.planned(A, B, planners[axis], **options)
    return out
