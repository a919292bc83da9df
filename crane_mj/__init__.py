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


def simulate(scenario, *, controller=None, model=None, progress=None):
    """Run a scenario in closed loop and measure it.

    Parameters
    ----------
    scenario : crane_mj.scenario.Scenario, or what :func:`load_scenario`
        takes (a path to a TOML file, a mapping, None for the default).
    controller : None for the scenario's own ``controller.name``; else a
        whole-crane controller (:class:`CraneController`, or any object
        called per control tick as ``c(t, state_x, state_y, rope_length,
        reference_x, reference_y)`` with t in s, each state [m, m/s, rad,
        rad/s], the rope length and set points in m, returning the drive
        commands (u_x, u_y) in N, with a ``reset()``), or per-axis
        controllers {"x": Controller, "y": Controller}.
    model : mujoco.MjModel compiled for the scenario's plant, to reuse, or None.
    progress : called as ``progress(samples_done, samples)``, or None.

    Returns
    -------
    crane_mj.analysis.simulate.Result : ``.trajectory`` (named columns:
        ``result.trajectory["payload_x"]``, m; ``.t``, s), ``.metrics`` (the
        payload's and the axes' figures: overshoot, settling, residual sway).
    """
    from .analysis.metrics import run_metrics
    from .analysis.simulate import Result
    from .scenario import Scenario, load_scenario
    from .sim.run import run_scenario

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    traj = run_scenario(sc, model=model, progress=progress, controller=controller)
    return Result(sc, traj, run_metrics(traj))


def linearize(crane, axis: str = "x", *, source: str = "analytic"):
    """The crane's linear model about rest along one axis.

    Parameters
    ----------
    crane : a Scenario (its ``design_params()``: the crane the designer
        believes in), CraneParams, or Plant.
    axis : "x" (bridge: M = bridge + trolley) or "y" (trolley).
    source : "analytic" (the thesis's eq. 3.6) or "mujoco" (central
        differences of the compiled MuJoCo model, crane_mj.plant.linearize).

    Returns
    -------
    (A, B) : 4x4 and 4x1 arrays for the state [x m, x_dot m/s, theta rad,
        theta_dot rad/s] and the drive force in N.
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


def design(name: str, A, B, **options):
    """Design the built-in per-axis controller ``name`` (one of
    :data:`DESIGNS`: lqr, lqr-pid, lqr-smc, smc-boundary, smc-twisting,
    servo) on the linear model (A 4x4, B 4x1; see :func:`linearize`).

    ``options``: the design's keyword options (``Q``, ``R`` for LQR, ...).
    Returns a :class:`Controller`, called per tick as
    ``force = c(t, state, reference, rope_length)`` (N; s, [m, m/s, rad,
    rad/s], m, m). ValueError for an unknown name or option.
    """
    from . import controllers

    return controllers.design(name, A, B, **options)
