"""crane-mj: a MuJoCo gantry crane for designing and proving anti-sway control.

The front door (imported on first use, so that ``import crane_mj`` stays light)::

    import crane_mj as cm
    sc = cm.load_scenario("scripts/scenarios/realistic.toml", ["controller.name=lqr-smc"])
    result = cm.simulate(sc)            # trajectory with named columns, and metrics
    print(result.metrics["payload"])
"""

_EXPORTS = {
    "Scenario": "crane_mj.scenario",
    "load_scenario": "crane_mj.scenario",
    "Plant": "crane_mj.plant",
    "build_model": "crane_mj.plant",
    "plant_from_scenario": "crane_mj.plant",
    "Trajectory": "crane_mj.sim",
    "run_scenario": "crane_mj.sim",
    "simulate": "crane_mj.analysis",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'crane_mj' has no attribute {name!r}")
