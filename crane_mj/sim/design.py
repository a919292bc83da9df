"""Design each axis's controller on the analytic model (the stage between
the scenario and the closed loop)."""

from __future__ import annotations

import numpy as np

from .. import controllers as ctl
from ..plant.analytic import axis_matrices
from ..plant.double import double_axis_matrices, double_payload_input
from ..scenario import AXES, CraneParams

DESIGN_AXES = ("x", "own")


def design_controllers(name: str, params: CraneParams, *, design_axis: str = "x", axes=AXES, options=None,
                       schedule_lengths=None, planners=None, drive_limits=None, rope=None) -> dict:
    """Each axis's controller for a design name.

    Parameters
    ----------
    name : str
        A built-in design (``"lqr"``, ...); "none" gives no controllers.
    params : CraneParams
        The crane the designer believes in (it may differ from the simulated
        plant).
    design_axis : {"x", "own"}
        "x" designs once on the x-axis model (M = bridge + trolley) and uses
        that design unchanged on y, as the thesis does; "own" designs each
        axis on its own model.
    axes : sequence of str
        The axes to control.
    options : dict or None
        The design's options.
    schedule_lengths : sequence of float or None
        Rope lengths, m: design on each and blend the forces at the current
        length (:class:`crane_mj.controllers.GainScheduled`).
    planners : dict or None
        {axis: planner(force_fraction, speed_fraction) -> AxisPlan}, for the
        designs that follow a plan (crane_mj.controllers.PLANNED).
    drive_limits : dict or None
        {axis: (force N, speed m/s)}, for the same.
    rope : RopePlan or None
        The hoist's planned rope length, for the MPCs (the linear one makes
        its models of the lengths it passes through at design; the nonlinear
        one predicts with it).

    Returns
    -------
    dict
        {axis: Controller}, forces in N.
    """
    if design_axis not in DESIGN_AXES:
        raise ValueError(f"design_axis must be 'x' or 'own', got {design_axis!r}")
    if name == "none":
        return {}
    options = dict(options or {})
    if name in ctl.PLANNED:
        return _design_planned(name, params, design_axis, axes, options, schedule_lengths, planners, drive_limits, rope)
    if name in ctl.DOUBLE:
        return _design_double(params, design_axis, axes, options, schedule_lengths, drive_limits)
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


def _design_double(params: CraneParams, design_axis: str, axes, options: dict, schedule_lengths, drive_limits) -> dict:
    """Each axis's LQR on the double pendulum (controllers.double): the 6-state model of the axis
    the design is made on, the filter's noise inputs, the drive's force limit of the axis it runs on."""
    if schedule_lengths:
        raise ValueError('lqr-double is designed at the rope length of t = 0; controller.schedule = "rope" '
                         "(a blend of designs over the hoist's lengths) is not built for it")
    out = {}
    for axis in axes:
        model_axis = "x" if design_axis == "x" else axis
        A, B = double_axis_matrices(params, model_axis)
        G = np.hstack([B, double_payload_input(params, model_axis)])
        limit = (drive_limits or {}).get(axis, (None, None))[0]
        out[axis] = ctl.lqr_double(A, B, G, limit, **options)
    return out


#: A user's controller factory as the scenario names it: ``package.module:factory``
#: (an importable module) or ``path/to/file.py:factory`` (a Python file).
FACTORY_HELP = "'package.module:factory' or 'path/to/file.py:factory'"


def is_factory_name(name) -> bool:
    """Whether a controller name names a user's factory rather than a built-in design.

    Parameters
    ----------
    name : str
        ``controller.name``.

    Returns
    -------
    bool
        True for ``file.py:factory`` and ``package.module:factory``.
    """
    return isinstance(name, str) and ":" in name


def load_factory(name: str):
    """The factory function ``name`` names (see :data:`FACTORY_HELP`).

    Raises
    ------
    UsageError : one line, naming what could not be imported or found.
    """
    import importlib
    import importlib.util
    import sys
    from pathlib import Path

    from ..errors import UsageError

    where, _, attr = name.rpartition(":")
    if not where or not attr.isidentifier():
        raise UsageError(f"controller {name!r} must be {FACTORY_HELP}")
    if where.endswith(".py"):
        path = Path(where).expanduser()
        if not path.is_file():
            raise UsageError(f"controller {name!r}: no file {where}")
        # A fresh module per file (its name from the resolved path): two files
        # called controller.py do not collide, and a file is run once per process.
        import hashlib

        key = "crane_mj_user_" + hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:12]
        module = sys.modules.get(key)
        if module is None:
            spec = importlib.util.spec_from_file_location(key, path)
            module = importlib.util.module_from_spec(spec)
            try:
                spec.loader.exec_module(module)
            except (Exception, SystemExit) as exc:  # noqa: BLE001 - the user's file: any error is theirs, reported in one line
                raise UsageError(f"controller {name!r}: importing {where} failed: {type(exc).__name__}: {exc}") from None
            sys.modules[key] = module
    else:
        try:
            module = importlib.import_module(where)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - as above, for a module
            raise UsageError(f"controller {name!r}: cannot import {where}: {type(exc).__name__}: {exc}") from None
    factory = getattr(module, attr, None)
    if factory is None or not callable(factory):
        what = "no" if factory is None else "a non-callable"
        raise UsageError(f"controller {name!r}: {where} has {what} factory {attr!r}")
    return factory


def user_controller(name: str, scenario):
    """The controller a user's factory makes for ``scenario``.

    The factory is called as ``factory(scenario)`` (a
    :class:`crane_mj.scenario.Scenario`: its ``design_params()`` is the crane
    to design on) and returns a whole-crane controller
    (:class:`crane_mj.controllers.base.CraneController`: called as
    ``c(t, state_x, state_y, rope_length, reference_x, reference_y)``) or
    a per-axis {"x": Controller, "y": Controller}, wrapped here.

    Raises
    ------
    UsageError : the factory cannot be loaded, does not take one argument,
        fails, or returns something else.
    """
    import inspect

    from ..controllers.base import PerAxis
    from ..errors import UsageError

    factory = load_factory(name)
    try:
        inspect.signature(factory).bind(scenario)
    except TypeError:
        raise UsageError(f"controller {name!r}: the factory must take one argument, the scenario; "
                         f"its signature is {attr_signature(factory)}") from None
    except ValueError:
        pass  # no signature to read (a builtin): calling it decides
    try:
        out = factory(scenario)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - the user's code
        raise UsageError(f"controller {name!r}: the factory failed: {type(exc).__name__}: {exc}") from None
    if isinstance(out, dict) and set(out) <= {"x", "y"} and all(callable(c) for c in out.values()):
        return PerAxis(out)
    call = getattr(out, "__call__", None)
    if call is None or not callable(getattr(out, "reset", None)):
        raise UsageError(f"controller {name!r}: the factory returned {type(out).__name__}; it must return a "
                         "whole-crane controller (callable as c(t, state_x, state_y, rope_length, reference_x, "
                         "reference_y), with reset()) or {'x': Controller, 'y': Controller}")
    try:
        inspect.signature(call).bind(0.0, (0.0,) * 4, (0.0,) * 4, 1.0, 0.0, 0.0)
    except TypeError:
        raise UsageError(f"controller {name!r}: the controller must be callable as c(t, state_x, state_y, "
                         f"rope_length, reference_x, reference_y); its signature is {attr_signature(call)}") from None
    except ValueError:
        pass
    return out


def attr_signature(f) -> str:
    """A callable's signature as text, for a message.

    Parameters
    ----------
    f : callable

    Returns
    -------
    str
    """
    import inspect

    try:
        return str(inspect.signature(f))
    except (TypeError, ValueError):
        return "unknown"


def with_factory(sc, name: str, option: str = "controller.name"):
    """A scenario run by a user's controller factory.

    What the design assumes (design payload and rope) is kept; the built-in
    designs' options and schedule are dropped.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    name : str
        ``file.py:factory`` or ``package.module:factory``.
    option : str
        What to call the setting in the message of a bad name.

    Returns
    -------
    Scenario
    """
    import dataclasses

    from ..errors import UsageError

    if not is_factory_name(name):
        raise UsageError(f"{option} must be {FACTORY_HELP}, got {name!r}")
    c = sc.controller
    return sc.replace(controller=type(c)(name=name, design_payload_mass=c.design_payload_mass,
                                         design_rope_length=c.design_rope_length))


def _design_planned(name, params, design_axis, axes, options, schedule_lengths, planners, drive_limits, rope=None) -> dict:
    """The planned tracker (its inner LQR scheduled over the rope length if
    asked) or the MPC (re-linearised at each solve through the model)."""
    if planners is None:
        raise ValueError(f"controller {name!r} follows a plan: it needs the scenario's planner")
    if options.pop("plan_model", None) == "double":
        return _design_planned_double(name, params, design_axis, axes, options, schedule_lengths, planners,
                                      drive_limits)
    out = {}
    for axis in axes:
        model_axis = "x" if design_axis == "x" else axis
        A, B = axis_matrices(params, model_axis)
        if name == "mpc":
            def model(length, axis=model_axis):
                return axis_matrices(params.replace(rope_length=length), axis)

            out[axis] = ctl.mpc(A, B, planners[axis], model, drive_limits[axis], rope, **options)
        elif name == "nmpc":
            def model(length, axis=model_axis):
                return axis_matrices(params.replace(rope_length=length), axis)

            physics = (params.driven_mass(model_axis), params.payload_mass, params.gravity)
            out[axis] = ctl.nmpc(A, B, planners[axis], model, drive_limits[axis], rope, physics, **options)
        elif schedule_lengths:
            # The integral LQR designed on each grid length, blended, acting on the error.
            one = ctl.planned(A, B, planners[axis], rope, **options)
            weights = {k: options[k] for k in ("Q", "R") if k in options}
            laws = [ctl.IntegralLQR(*ctl.integral_lqr(*axis_matrices(params.replace(rope_length=l), model_axis),
                                                      Q=weights.get("Q", ctl.TRACKING_Q), R=weights.get("R", ctl.THESIS_R)))
                    for l in schedule_lengths]
            out[axis] = ctl.PlannedTracker(one.plan, ctl.GainScheduled(schedule_lengths, laws), observer=one.observer,
                                           rope_length=one.rope_length)
        else:
            out[axis] = ctl.planned(A, B, planners[axis], rope, **options)
        if drive_limits is not None and isinstance(out[axis], ctl.PlannedTracker):
            out[axis].force_limit = drive_limits[axis][0]
    return out


def _design_planned_double(name, params, design_axis, axes, options, schedule_lengths, planners, drive_limits) -> dict:
    """The planned tracker or the MPC of a hook crane on the double pendulum (controller.plan_model =
    "double"): the 6-state model of the axis the design is made on (at the rope of t = 0), lqr-double's
    filter, the drive's limits of the axis it runs on."""
    from ..controllers.mpc_double import mpc_double
    from ..controllers.planned_double import planned_double

    if name not in ("planned", "mpc"):
        raise ValueError(f'controller.plan_model = "double" is built for planned and mpc, not {name!r}')
    if schedule_lengths:
        raise ValueError('controller.plan_model = "double" is designed at the rope length of t = 0; '
                         'controller.schedule = "rope" is not built for it')
    options = {k: v for k, v in options.items() if k not in ("plan_objective", "payload_observer")}  # rest; none
    out = {}
    for axis in axes:
        model_axis = "x" if design_axis == "x" else axis
        A, B = double_axis_matrices(params, model_axis)
        G = np.hstack([B, double_payload_input(params, model_axis)])
        limits = (drive_limits or {}).get(axis, (None, None))
        if name == "mpc":
            out[axis] = mpc_double(A, B, G, planners[axis], limits, **options)
        else:
            out[axis] = planned_double(A, B, G, planners[axis], limits[0], **options)
    return out
