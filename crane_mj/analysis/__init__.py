"""What a run means: metrics, the thesis reproduction and its report, the
controller comparison, the kinematic check."""

from .simulate import Result, simulate

__all__ = ["Result", "simulate"]
