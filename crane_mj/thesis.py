"""The reference thesis's published numbers: the one table the report and
the tests both read (../shared/thesis-spec.md, sections 1, 2 and 4).

Nothing here feeds a simulation: these are the values results are compared to.
"""

#: Linear model entries as printed (spec section 1; printed to 4 digits,
#: B truncated rather than rounded).
LINEAR_MODEL = {
    "x": {"A12": 0.6540, "A32": -1.0464, "B1": 0.4167e-5, "B3": -0.0416e-5},
    "y": {"A12": 3.9240, "A32": -1.3734, "B1": 0.2500e-4, "B3": -0.0250e-4},
}

#: LQR gain on the x-axis model, eq. 3.14.
LQR_K = (0.0707e6, 0.2509e6, -1.8549e6, -0.9979e6)
#: LQR-SMC design on the x-axis model, eq. 3.26/3.27.
SMC_M = (0.1909, 11.5451, 0.2799)
SMC_S = (-0.2595, -0.9734, 11.5451, 0.3163)

#: Step response without disturbance (section 4.1): rise s, settling s, overshoot m, MSE.
NO_DISTURBANCE = {
    ("lqr", "x"): {"rise_time": 7.5120, "settling_time": 13.9810, "overshoot": 0.0544, "mse": 0.0908},
    ("lqr-pid", "x"): {"rise_time": 6.3330, "settling_time": 14.7410, "overshoot": 0.0215, "mse": 0.0641},
    ("lqr-smc", "x"): {"rise_time": 9.7160, "settling_time": 8.4220, "overshoot": 0.0026, "mse": 0.0871},
    ("lqr", "y"): {"rise_time": 15.0470, "settling_time": 13.1250, "overshoot": 0.0046, "mse": 0.0776},
    ("lqr-pid", "y"): {"rise_time": 5.9880, "settling_time": 15.7840, "overshoot": 0.0290, "mse": 0.0573},
    ("lqr-smc", "y"): {"rise_time": 9.7160, "settling_time": 8.4220, "overshoot": 0.0026, "mse": 0.0871},
}

#: White noise in the input path (intensity not stated): MSE and position peak (m).
WHITE_NOISE = {
    ("lqr", "x"): {"mse": 0.6172, "peak": 2.2673},
    ("lqr", "y"): {"mse": 0.5521, "peak": 2.2298},
    ("lqr-pid", "x"): {"mse": 0.1003, "peak": 1.2991},
    ("lqr-pid", "y"): {"mse": 0.0935, "peak": 1.3100},
    ("lqr-smc", "x"): {"mse": 0.0869, "peak": 1.0029},
    ("lqr-smc", "y"): {"mse": 0.0869, "peak": 1.0029},
}

#: Sinusoid 1e4 N at 0.05 Hz in the input path: MSE.
SINUSOID = {
    ("lqr", "x"): {"mse": 0.0948},
    ("lqr", "y"): {"mse": 0.0788},
    ("lqr-pid", "x"): {"mse": 0.0637},
    ("lqr-pid", "y"): {"mse": 0.0589},
    ("lqr-smc", "x"): {"mse": 0.0871},
    ("lqr-smc", "y"): {"mse": 0.0871},
}

#: LQR-SMC on y with the x-axis design, on the linear model (spec section 4,
#: "checked here"): the thesis prints its x-axis figures for y instead.
LINEAR_SMC_Y_MSE = 0.0837

#: Classic SMC's chattering as the thesis reports it (spec section 2): a
#: switching term of about this many N peak to peak at its 1 kHz control rate.
CHATTERING_PEAK_TO_PEAK = 5e5
CONTROL_PERIOD = 1e-3  # s

#: Sinusoid of the thesis's protocol (section 3).
SINE_AMPLITUDE = 1.0e4  # N
SINE_FREQUENCY = 0.05  # Hz

#: The results tables by disturbance case, as the reproduction names them.
RESULTS = {"none": NO_DISTURBANCE, "white": WHITE_NOISE, "sine": SINUSOID}

#: What "agrees with the thesis" means, per metric: the largest |ours - thesis|.
#: Times: 0.01 s, ten samples of the 1 kHz loop; achieved: 1 ms for LQR and
#: 6 ms for LQR-SMC's rise (the linear model gives 9.718 s there, the thesis
#: 9.716 s, ours on MuJoCo 9.710 s). Overshoot and MSE: 5e-5, half a unit of
#: the fourth decimal the thesis prints; achieved: at most 4.0e-5 (LQR y overshoot).
TOLERANCE = {"rise_time": 0.01, "settling_time": 0.01, "overshoot": 5e-5, "mse": 5e-5}

#: The published figures we claim to reproduce, with the reason any other is not claimed:
#: - LQR-PID (every case): the thesis's block diagram is lost; ours is a reading of it.
#: - LQR-SMC on y: the thesis prints its x-axis figures again (the linear model gives 0.0837 there).
#: - white noise: the thesis does not state the noise intensity.
REPRODUCED = (
    ("none", "lqr", "x"), ("none", "lqr", "y"), ("none", "lqr-smc", "x"),
    ("sine", "lqr", "x"), ("sine", "lqr", "y"), ("sine", "lqr-smc", "x"),
)


def deviations(case: str, controller: str, axis: str, ours: dict) -> dict[str, tuple[float, float, bool]]:
    """How a run's published metrics differ from the thesis's.

    Parameters
    ----------
    case : str
        "none", "white" or "sine".
    controller : str
        The controller.
    axis : {"x", "y"}
        The axis.
    ours : dict
        The run's axis metrics.

    Returns
    -------
    dict
        {metric: (ours - thesis, tolerance, within)}, in the metric's unit.
    """
    out = {}
    for metric, ref in RESULTS[case].get((controller, axis), {}).items():
        tol = TOLERANCE.get(metric)
        value = ours.get(metric)
        if tol is None:
            continue
        diff = float("inf") if value is None else value - ref
        out[metric] = (diff, tol, abs(diff) <= tol)
    return out
