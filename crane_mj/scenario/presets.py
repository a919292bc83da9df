"""The thesis's runs as scenario layers: 3 controllers x 2 axes x 3
disturbance cases, each a 1 m step on one axis with the controller designed
on the x-axis model."""

from __future__ import annotations

from .. import thesis
from ..errors import UsageError

THESIS_CONTROLLERS = ("lqr", "lqr-pid", "lqr-smc")
EXTRA_CONTROLLERS = ("smc-boundary", "smc-twisting")
THESIS_CASES = ("none", "white", "sine")

#: The white-noise case's two models: "bandlimited", Simulink's Band-Limited
#: White Noise block (the thesis's likely one, and the reproduction's
#: default), and "filtered", Gaussian noise through a Butterworth low-pass.
WHITE_MODELS = ("bandlimited", "filtered")
#: Band-limited noise of the reproduction, fitted on the linear model by
#: scripts/noise_fit.py (seeds 0-199, the same sequence on both axes;
#: docs/noise_fit.md). The power so that the median LQR x MSE is the thesis's
#: 0.6172; the sample time from the LQR-SMC row, which breaks under faster
#: noise of the power the LQR row needs (Ts = 1 s: its median MSE 0.105, the
#: thesis's 0.0869 at the 8th percentile). Ts from 2 to 5 s fit the other
#: predictions equally well (mean |percentile - 50| of 9.9 to 10.6, within the
#: 3.5-point sampling error of a percentile from 200 seeds); 5 s, the issue's
#: linear study's best, is kept. The report says which figures are then predictions.
WHITE_SAMPLE_TIME = 5.0  # s
WHITE_POWER = 2.84e10  # N^2 s (a held sample's standard deviation: sqrt(P / Ts) = 7.5e4 N)
#: Seeds of the white-noise distribution by default: 8 add 3 controllers x
#: 2 axes x 7 runs of 30 s (the matrix's own seed is reused). Measured on this
#: 2-core machine, back to back (load about 2): `crane-mj reproduce` 26.2 s
#: wall with them, 13.5 s with `--noise-seeds 0`, within its ~30 s budget. The
#: report says how rough 8 seeds are; `--noise-seeds 100` (about 2.5 minutes)
#: steadies the percentiles.
NOISE_SEEDS = 8
#: The filtered model's intensity (the reproduction's before the band-limited fit).
WHITE_STD = 1.0e5  # N
WHITE_BANDWIDTH = 10.0  # Hz


def thesis_preset(controller: str, axis: str, case: str, *, white_model: str = "bandlimited",
                  white_power: float = WHITE_POWER, white_sample_time: float = WHITE_SAMPLE_TIME,
                  white_std: float = WHITE_STD, white_bandwidth: float = WHITE_BANDWIDTH, seed: int = 0,
                  duration: float = 30.0, options: dict | None = None) -> dict:
    """The scenario layer of one thesis run.

    A 1 m step on ``axis``, the controller designed on the x-axis model (with
    its design ``options``), disturbance ``case`` on that axis.

    Parameters
    ----------
    controller : str
        A built-in design (``"lqr"``, ...).
    axis : {"x", "y"}
        The axis of the step and the disturbance.
    case : {"none", "white", "sine"}
        The thesis's disturbance case (the sine: 1e4 N at 0.05 Hz).
    white_model : {"bandlimited", "filtered"}
        The white case's noise: band-limited (``white_power`` held for
        ``white_sample_time``, the same sequence whichever the axis, as the
        thesis's x and y tables most likely share one) or filtered
        (``white_std`` through a ``white_bandwidth`` Butterworth).
    white_power : float
        N^2 s.
    white_sample_time : float
        s.
    white_std : float
        N.
    white_bandwidth : float
        Hz.
    seed : int
        The noise's seed.
    duration : float
        s.
    options : dict or None
        The controller's design options (``controller`` section keys).

    Returns
    -------
    dict
        A layer ``{section: {key: value}}`` for :func:`crane_mj.scenario.layers.resolve`.

    Raises
    ------
    crane_mj.errors.UsageError
        For an unknown controller, axis, case or noise model.
    """
    from .schema import CONTROLLERS

    if controller not in CONTROLLERS or controller == "none":
        raise UsageError(f"preset controller must be one of {', '.join(CONTROLLERS[1:])}, got {controller!r}")
    if axis not in ("x", "y"):
        raise UsageError(f"preset axis must be x or y, got {axis!r}")
    if case not in THESIS_CASES:
        raise UsageError(f"preset disturbance must be one of {', '.join(THESIS_CASES)}, got {case!r}")
    if white_model not in WHITE_MODELS:
        raise UsageError(f"the white-noise model must be one of {', '.join(WHITE_MODELS)}, got {white_model!r}")
    layer = {
        "sim": {"duration": duration},
        "reference": {"x": 1.0 if axis == "x" else 0.0, "y": 1.0 if axis == "y" else 0.0},
        "controller": {"name": controller, "design_axis": "x", **(options or {})},
        "disturbance": {"kind": case, "axes": [axis]},
    }
    if case == "sine":
        layer["disturbance"].update(amplitude=thesis.SINE_AMPLITUDE, frequency=thesis.SINE_FREQUENCY)
    if case == "white" and white_model == "bandlimited":
        layer["disturbance"].update(kind="bandlimited", power=white_power, sample_time=white_sample_time, seed=seed,
                                    shared_axes=True)
    elif case == "white":
        layer["disturbance"].update(std=white_std, bandwidth=white_bandwidth, seed=seed)
    return layer


def parse_preset(text: str) -> tuple[str, str, str]:
    """``"lqr/x/sine"`` as its three parts.

    Parameters
    ----------
    text : str
        CONTROLLER/AXIS/DISTURBANCE.

    Returns
    -------
    (str, str, str)
        Checked by :func:`thesis_preset`.

    Raises
    ------
    crane_mj.errors.UsageError
        Unless it has three parts.
    """
    parts = text.split("/")
    if len(parts) != 3:
        raise UsageError(f"--preset must be CONTROLLER/AXIS/DISTURBANCE, e.g. lqr/x/sine; got {text!r}")
    return parts[0], parts[1], parts[2]
