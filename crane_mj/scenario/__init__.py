"""Scenarios: the typed schema (frozen dataclasses), TOML files and
``--set`` overrides laid over the defaults, and the thesis's presets.

The bottom layer of the package: it imports nothing from the other layers.
"""

from .layers import load_scenario, load_toml, merge, parse_overrides, parse_value, resolve
from .presets import EXTRA_CONTROLLERS, THESIS_CASES, THESIS_CONTROLLERS, WHITE_BANDWIDTH, WHITE_STD, parse_preset, thesis_preset
from .schema import (AXES, CONTROLLER_OPTIONS, CONTROLLERS, DISTURBANCE_KINDS, INTEGRATORS, SECTIONS, Controller,
                     CraneParams, Disturbance, Drive, Friction, Hoist, Initial, Reference, Scenario, Sensing, Shaping, Sim,
                     Wind, ESTIMATORS, check_axis)

__all__ = [
    "AXES", "CONTROLLERS", "CONTROLLER_OPTIONS", "DISTURBANCE_KINDS", "EXTRA_CONTROLLERS", "INTEGRATORS", "SECTIONS",
    "THESIS_CASES", "THESIS_CONTROLLERS", "WHITE_BANDWIDTH", "WHITE_STD", "Controller", "CraneParams", "Disturbance",
    "Drive", "ESTIMATORS", "Friction", "Hoist", "Initial", "Reference", "Scenario", "Sensing", "Shaping", "Sim", "Wind", "check_axis",
    "load_scenario", "load_toml", "merge", "parse_overrides", "parse_preset", "parse_value", "resolve", "thesis_preset",
]
