"""The plant: the MJCF compiled for a plant description through MjSpec, the
analytic models the controllers are designed on, and the linearisation of
the MuJoCo model that checks them against each other."""

from .plant import FluidDrag, HoistServo, Motor, Plant, plant_from_scenario
from .model import AXIS_ACTUATORS, AXIS_JOINTS, CraneState, build_model, build_spec

__all__ = ["AXIS_ACTUATORS", "AXIS_JOINTS", "CraneState", "FluidDrag", "HoistServo", "Motor", "Plant", "build_model",
           "build_spec", "plant_from_scenario"]
