"""Design each axis's controller on the analytic model (the stage between
the scenario and the closed loop)."""

from __future__ import annotations

from .. import controllers as ctl
from ..plant.analytic import axis_matrices
from ..scenario import AXES, CraneParams

DESIGN_AXES = ("x", "own")


def design_controllers(name: str, params: CraneParams, *, design_axis: str = "x", axes=AXES, options=None,
                       schedule_lengths=None) -> dict:
    """{axis: Controller} for controller ``name`` ('none' gives no controllers).

    ``design_axis="x"`` designs once on the x-axis model (M = bridge +
    trolley) and uses that design unchanged on y, as the thesis does;
    ``"own"`` designs each axis on its own model. ``params`` is the crane the
    designer believes in (it may differ from the simulated plant).
    ``schedule_lengths`` (m): design on each of these rope lengths and blend
    the forces at the current length (:class:`crane_mj.controllers.GainScheduled`).
    """
    if design_axis not in DESIGN_AXES:
        raise ValueError(f"design_axis must be 'x' or 'own', got {design_axis!r}")
    if name == "none":
        return {}
    options = dict(options or {})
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
