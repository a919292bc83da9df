"""The thesis's runs as scenario layers: 3 controllers x 2 axes x 3
disturbance cases, each a 1 m step on one axis with the controller designed
on the x-axis model."""

from __future__ import annotations

from .. import thesis
from ..errors import UsageError

THESIS_CONTROLLERS = ("lqr", "lqr-pid", "lqr-smc")
EXTRA_CONTROLLERS = ("smc-boundary", "smc-twisting")
THESIS_CASES = ("none", "white", "sine")

#: Default white-noise intensity of the reproduction (the report says why).
WHITE_STD = 1.0e5  # N
WHITE_BANDWIDTH = 10.0  # Hz


def thesis_preset(controller: str, axis: str, case: str, *, white_std: float = WHITE_STD,
                  white_bandwidth: float = WHITE_BANDWIDTH, seed: int = 0, duration: float = 30.0) -> dict:
    """The scenario layer of one thesis run: 1 m step on ``axis``, the
    controller designed on the x-axis model, disturbance ``case`` on that axis."""
    from .schema import CONTROLLERS

    if controller not in CONTROLLERS or controller == "none":
        raise UsageError(f"preset controller must be one of {', '.join(CONTROLLERS[1:])}, got {controller!r}")
    if axis not in ("x", "y"):
        raise UsageError(f"preset axis must be x or y, got {axis!r}")
    if case not in THESIS_CASES:
        raise UsageError(f"preset disturbance must be one of {', '.join(THESIS_CASES)}, got {case!r}")
    layer = {
        "sim": {"duration": duration},
        "reference": {"x": 1.0 if axis == "x" else 0.0, "y": 1.0 if axis == "y" else 0.0},
        "controller": {"name": controller, "design_axis": "x"},
        "disturbance": {"kind": case, "axes": [axis]},
    }
    if case == "sine":
        layer["disturbance"].update(amplitude=thesis.SINE_AMPLITUDE, frequency=thesis.SINE_FREQUENCY)
    if case == "white":
        layer["disturbance"].update(std=white_std, bandwidth=white_bandwidth, seed=seed)
    return layer


def parse_preset(text: str) -> tuple[str, str, str]:
    parts = text.split("/")
    if len(parts) != 3:
        raise UsageError(f"--preset must be CONTROLLER/AXIS/DISTURBANCE, e.g. lqr/x/sine; got {text!r}")
    return parts[0], parts[1], parts[2]
