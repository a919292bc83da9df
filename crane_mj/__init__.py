"""crane-mj: a MuJoCo gantry crane for designing and proving anti-sway control.

``crane_mj.__version__`` is the installed version (``crane-mj --version``).

The front door (each name imported on first use, so that ``import crane_mj``
stays light)::

    import crane_mj as cm
    sc = cm.load_scenario("realistic", ["controller.name=lqr-smc"])
    result = cm.simulate(sc)            # trajectory with named columns, and metrics
    print(result.metrics["payload"])

Your own controller: design on the analytic model (:func:`linearize`,
:func:`design`), wrap it in a :class:`CraneController` (both axes at once)
and pass it as ``cm.simulate(sc, controller=...)``; or name its factory in
the scenario, ``controller.name = "package.module:factory"``.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:  # the hints' names; at run time each is imported on first use
    import mujoco
    import numpy as np

    from .analysis.simulate import Result
    from .controllers.base import Controller, CraneController
    from .plant import Plant
    from .scenario import CraneParams, Scenario

_EXPORTS = {
    "Scenario": "crane_mj.scenario",
    "load_scenario": "crane_mj.scenario",
    "Plant": "crane_mj.plant",
    "build_model": "crane_mj.plant",
    "plant_from_scenario": "crane_mj.plant",
    "Trajectory": "crane_mj.sim",
    "run_scenario": "crane_mj.sim",
    "Result": "crane_mj.analysis.simulate",
    "analyze": "crane_mj.analysis.analyze",
    "Controller": "crane_mj.controllers.base",
    "CraneController": "crane_mj.controllers.base",
    "PerAxis": "crane_mj.controllers.base",
    "DESIGNS": "crane_mj.controllers",
}

__all__ = sorted([*_EXPORTS, "__version__", "design", "linearize", "simulate"])

from .version import UNKNOWN_VERSION, release as _release  # noqa: E402


def __getattr__(name):
    if name == "__version__":  # read on first use: importlib.metadata costs a few ms
        globals()["__version__"] = value = _release()
        return value
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'crane_mj' has no attribute {name!r}")


def simulate(scenario: Scenario | str | os.PathLike | dict | None, *,
             controller: CraneController | dict | Callable | None = None, model: mujoco.MjModel | None = None,
             progress: Callable[[int, int], object] | None = None) -> Result:
    """Run a scenario in closed loop and measure it.

    Parameters
    ----------
    scenario : Scenario, str, os.PathLike, dict or None
        The scenario, or what :func:`load_scenario` takes: a TOML file's
        path, a shipped scenario's name (``"realistic"``), a mapping
        ``{"crane": {"payload_mass": 30000.0}}`` (SI units), or None for the
        defaults (the thesis's 1 m x-axis LQR step, 30 s).
    controller : CraneController, dict or None, optional
        None for the scenario's own ``controller.name``. Else a whole-crane
        controller (:class:`CraneController`, or any object called per
        control tick as ``c(t, state_x, state_y, rope_length, reference_x,
        reference_y)`` with t in s, each state [m, m/s, rad, rad/s], the
        rope length and set points in m, returning the drive commands
        ``(u_x, u_y)`` in N (m/s on a speed drive), with a ``reset()``), or
        per-axis controllers ``{"x": Controller, "y": Controller}``.
    model : mujoco.MjModel or None, optional
        A model compiled for the scenario's plant
        (``build_model(plant_from_scenario(sc))``), to reuse across runs;
        None compiles one.
    progress : callable or None, optional
        Called as ``progress(samples_done, samples)`` during the run.

    Returns
    -------
    Result
        ``.trajectory`` (:class:`Trajectory`: named columns,
        ``result.trajectory["payload_x"]`` in m, ``.t`` in s), ``.metrics``
        (the payload's and each axis's figures: overshoot, settling time s,
        residual sway mm, peak force N, ...) and ``.scenario``.

    Raises
    ------
    crane_mj.errors.UsageError
        For a scenario that does not validate (one line naming the key) or a
        controller of the wrong shape.

    Examples
    --------
    >>> import crane_mj as cm
    >>> r = cm.simulate(cm.load_scenario(None, ["sim.duration=2"]))
    >>> round(float(r.trajectory["x"][-1]), 2) > 0
    True
    """
    from .analysis.metrics import run_metrics
    from .analysis.simulate import Result
    from .scenario import Scenario, load_scenario
    from .sim.run import run_scenario

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    traj = run_scenario(sc, model=model, progress=progress, controller=controller)
    return Result(sc, traj, run_metrics(traj))


def linearize(crane: Scenario | CraneParams | Plant, axis: str = "x", *,
              source: str = "analytic") -> tuple[np.ndarray, np.ndarray]:
    """The crane's linear model about rest along one axis.

    Parameters
    ----------
    crane : Scenario, CraneParams or Plant
        A scenario (its ``design_params()``: the crane the designer believes
        in, payload and rope mismatch included), the crane's parameters, or a
        plant.
    axis : {"x", "y"}
        "x": the bridge (moving mass bridge + trolley); "y": the trolley.
    source : {"analytic", "mujoco"}
        "analytic": the thesis's eq. 3.6; "mujoco": central differences of
        the compiled MuJoCo model (crane_mj.plant.linearize).

    Returns
    -------
    A : numpy.ndarray, shape (4, 4)
        State matrix for the state [x m, x_dot m/s, theta rad, theta_dot
        rad/s], 1/s.
    B : numpy.ndarray, shape (4, 1)
        Input matrix for the drive force in N.

    Raises
    ------
    crane_mj.errors.UsageError
        For another axis, source or type of ``crane``.
    """
    from .errors import UsageError
    from .plant import Plant, build_model
    from .plant.analytic import axis_matrices
    from .plant.linearize import linearize_model
    from .scenario import CraneParams, Scenario, check_axis

    check_axis(axis)
    if source not in ("analytic", "mujoco"):
        raise UsageError(f"source must be 'analytic' or 'mujoco', got {source!r}")
    if isinstance(crane, Scenario):
        params = crane.design_params()
    elif isinstance(crane, Plant):
        params = crane.crane
    elif isinstance(crane, CraneParams):
        params = crane
    else:
        raise UsageError(f"linearize takes a Scenario, CraneParams or Plant, got {type(crane).__name__}")
    if source == "analytic":
        return axis_matrices(params, axis)
    plant = crane if isinstance(crane, Plant) else Plant(crane=params)
    return linearize_model(build_model(plant))[axis]


def design(name: str, A: np.ndarray, B: np.ndarray, **options) -> Controller:
    """Design a built-in per-axis controller on a linear model.

    Parameters
    ----------
    name : str
        One of :data:`DESIGNS`: ``"lqr"``, ``"lqr-pid"``, ``"lqr-smc"``,
        ``"smc-boundary"``, ``"smc-twisting"``, ``"servo"``.
    A : array_like, shape (4, 4)
        State matrix, 1/s, for the state [m, m/s, rad, rad/s] (see
        :func:`linearize`).
    B : array_like, shape (4, 1)
        Input matrix for the drive force, N.
    **options
        The design's keyword options (``Q``, ``R`` for LQR; the sliding-mode
        gains; see docs/controllers.md).

    Returns
    -------
    Controller
        Called per control tick as ``force = c(t, state, reference,
        rope_length)``: t in s, state [m, m/s, rad, rad/s], the set point in
        m, the rope length in m; the drive force in N.

    Raises
    ------
    ValueError
        For an unknown name or option, or an uncontrollable (A, B).
    """
    from . import controllers

    return controllers.design(name, A, B, **options)
