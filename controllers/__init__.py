"""Controllers designed on the analytic linear model; no MuJoCo here.

Every design is a lower-case function ``design(A, B, *, options)`` returning a
:class:`Controller`, called per tick as ``controller(t, state, reference, rope_length)``.
"""

from __future__ import annotations

import inspect
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

from .base import Controller
from .lqr import LQR, THESIS_Q, THESIS_R, lqr, lqr_gain
from .double import DoubleLQR, lqr_double
from .pid import LQRPID, PIDGains, THESIS_PID, lqr_pid
from .mpc import MPC, mpc
from .nmpc import NMPC, nmpc
from .rope import RopePlan
from .planned import TRACKING_Q, AxisPlan, DoubleAxisPlan, IntegralLQR, PlannedTracker, integral_lqr, planned
from .schedule import GainScheduled
from .servo import PositionServo, servo
from .speed import ForceToSpeed, SpeedServo, speed_command
from .smc import (
    BoundaryLayerSMC,
    SlidingMode,
    SuperTwistingSMC,
    lqr_smc,
    regular_form,
    sliding_poles,
    sliding_surface,
    smc_boundary,
    smc_twisting,
)

#: Controller names as scenarios spell them, and their design functions.
DESIGNS = {
    "lqr": lqr,
    # On the 6-state double pendulum (crane.hook_mass): crane_mj.sim.design gives it that model.
    "lqr-double": lqr_double,
    "lqr-pid": lqr_pid,
    "lqr-smc": lqr_smc,
    "smc-boundary": smc_boundary,
    "smc-twisting": smc_twisting,
    "servo": servo,
    # Plan-following designs: crane_mj.sim.design gives them the scenario's planner (and the MPC its model and limits).
    "planned": planned,
    "mpc": mpc,
    "nmpc": nmpc,
}
#: Designs that follow a plan made from the scenario (start, goal, limits, hoist).
PLANNED = ("planned", "mpc", "nmpc")
#: Designs on the double pendulum (hook block and payload on slings).
DOUBLE = ("lqr-double",)


def design_options(name: str) -> tuple[str, ...]:
    """The keyword options a design accepts.

    Parameters
    ----------
    name : str
        A design of :data:`DESIGNS` (``"lqr"``, ``"lqr-smc"``, ...).

    Returns
    -------
    tuple of str
        Its keyword-only options (``("Q", "R")`` for LQR).

    Raises
    ------
    ValueError
        For an unknown design.
    """
    if name not in DESIGNS:
        raise ValueError(f"unknown controller {name!r}; allowed: {', '.join(DESIGNS)}")
    sig = inspect.signature(DESIGNS[name])
    return tuple(p.name for p in sig.parameters.values() if p.kind is inspect.Parameter.KEYWORD_ONLY)


def design(name: str, A: np.typing.ArrayLike, B: np.typing.ArrayLike, **options) -> Controller:
    """Design the controller ``name`` on a linear axis model.

    Parameters
    ----------
    name : str
        A design of :data:`DESIGNS`.
    A : array_like, shape (4, 4)
        State matrix, 1/s, for [position m, velocity m/s, angle rad, angular
        velocity rad/s].
    B : array_like, shape (4, 1)
        Input matrix for the drive force, N.
    **options
        The design's options (:func:`design_options`).

    Returns
    -------
    Controller
        Called per tick as ``force = c(t, state, reference, rope_length)``, N.

    Raises
    ------
    ValueError
        For an unknown design or option.
    """
    allowed = design_options(name)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"controller {name!r} has no option {unknown[0]!r}; allowed: {', '.join(allowed) or 'none'}")
    return DESIGNS[name](A, B, **options)


__all__ = [
    "AxisPlan", "DoubleAxisPlan", "IntegralLQR", "MPC", "NMPC", "PLANNED", "PlannedTracker", "THESIS_Q", "THESIS_R", "TRACKING_Q", "integral_lqr", "mpc", "nmpc",
    "planned", "RopePlan",
    "BoundaryLayerSMC", "Controller", "DESIGNS", "DOUBLE", "DoubleLQR", "lqr_double", "ForceToSpeed", "SpeedServo", "speed_command", "GainScheduled", "PositionServo", "servo", "LQR", "LQRPID", "PIDGains", "SlidingMode", "SuperTwistingSMC",
    "THESIS_PID", "design", "design_options", "lqr", "lqr_gain", "lqr_pid", "lqr_smc", "regular_form",
    "sliding_poles", "sliding_surface", "smc_boundary", "smc_twisting",
]
