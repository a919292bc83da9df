"""The simulation: controller designs, per-sample inputs, the one closed
loop and the trajectory it records."""

from .run import controllers_for, run_scenario
from .trajectory import Trajectory

__all__ = ["Trajectory", "controllers_for", "run_scenario"]
