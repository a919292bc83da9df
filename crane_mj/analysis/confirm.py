"""``crane-mj analyze --confirm``: the linear analysis's stability limits
bisected on the nonlinear MuJoCo plant.

For one controller and axis: the transport delay (``drive_<axis>.delay``)
and the scaling of the controller's output at which the closed loop stops
being stable, each found by bisection over MuJoCo runs (crane_mj.sim.run_scenario)
and printed beside the prediction (the scenario's delay plus the delay
margin; the gain margin up, and down where it is not 0).

Each run is a small step from rest, held for :data:`RUN_SECONDS`; the
growth criterion (:func:`grows`, docs/analysis.md): the peak of the
trajectory's deviation (trolley position error and the payload's offset
l theta, m) per window of two periods of the critical oscillation, fitted
log-linearly over the run's second half; the loop is unstable when that
envelope grows (fitted rate > 0) and its last peak is above
:data:`FLOOR` of the step, or when the run diverges; for the boundary-layer
SMC also when sigma leaves the layer in the second half (the saturation
turns the linear growth into a bounded limit cycle).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import controllers as ctl
from ..errors import DivergenceError
from ..scenario import Scenario

RUN_SECONDS = 120.0
#: The step the runs start from, m (smaller where the law's linear part needs it: :func:`small_step`).
STEP = 0.05
#: Below this fraction of the step the envelope is at rest whatever its trend.
FLOOR = 1e-3
#: Bisection stops when the bracket is this narrow, relative.
RTOL = 0.004


class Scaled(ctl.Controller):
    """The law's force times ``gain`` (the loop gain scaled at the plant input).

    Parameters
    ----------
    law : Controller
        The law (its force in N).
    gain : float
        The factor, dimensionless.
    """

    def __init__(self, law, gain: float):
        self.law, self.gain = law, float(gain)
        self.name, self.stateful = law.name, law.stateful

    def reset(self):
        self.law.reset()

    def __call__(self, t, s, r, l=None):
        return self.gain * self.law(t, s, r, l)


def small_step(controller) -> float:
    """The set-point step a confirmation run takes.

    Parameters
    ----------
    controller : Controller
        The design.

    Returns
    -------
    float
        m: :data:`STEP`, or less where the law is linear only in a band of
        sigma (a fifth of the boundary layer; of the super-twisting law's dead
        zone H^2 k2).
    """
    law = getattr(controller, "law", controller)
    band = None
    if isinstance(law, ctl.BoundaryLayerSMC):
        band = law.phi
    elif isinstance(law, ctl.SuperTwistingSMC):
        band = (law.horizon or 1e-3) ** 2 * law.k2
    if band is None:
        return STEP
    return min(STEP, 0.2 * band / abs(law.S[0]))


def confirm_run(sc: Scenario, axis: str, *, delay: float | None = None, gain: float = 1.0, step: float = STEP,
                period: float = 2 * math.pi, seconds: float = RUN_SECONDS) -> dict:
    """One MuJoCo run from rest with a small step, at a drive delay and loop gain.

    Parameters
    ----------
    sc : Scenario
    axis : {"x", "y"}
    delay : float or None
        The drive's delay, s (None: the scenario's).
    gain : float
        The axis controller's force times this.
    step : float
        The set-point step, m.
    period : float
        The critical oscillation's period, s (the growth windows are two).
    seconds : float
        The run's length, s.

    Returns
    -------
    dict
        :func:`grows`'s verdict: grows, rate 1/s, why.
    """
    from ..scenario.sections import Disturbance, Hoist, Reference, Wind
    from ..sim.run import controllers_for, run_scenario

    ref = {a: getattr(sc.initial, a) for a in ("x", "y")}
    ref[axis] += step
    # No disturbance, no wind, no hoisting: the step alone excites the loop.
    changes = {"reference": Reference(**ref), "disturbance": Disturbance(), "wind": Wind(), "hoist": Hoist()}
    if delay is not None:
        name = f"drive_{axis}"
        changes[name] = dataclasses.replace(getattr(sc, name), delay=delay)
    run = sc.replace(sim=dataclasses.replace(sc.sim, duration=seconds), **changes)
    laws = controllers_for(run)
    laws[axis] = Scaled(laws[axis], gain)
    try:
        tr = run_scenario(run, controller=laws)
    except DivergenceError as exc:
        return {"grows": True, "why": f"diverged at t = {exc.time:.1f} s", "rate": None}
    state = tr.state(axis)
    target = getattr(run.reference, axis)
    dev = np.maximum(np.abs(state[:, 0] - target), np.abs(state[:, 2]) * run.crane.rope_length)
    out = grows(tr.t, dev, step, window=2 * period)
    law = getattr(laws[axis].law, "law", laws[axis].law)  # through a planned tracker's feedback
    if isinstance(law, ctl.BoundaryLayerSMC):
        # Inside the layer the law is linear; an unstable linear part grows until the saturation bounds it
        # (a limit cycle, not a divergence): leaving the layer in the second half is growth.
        sigma = (state - [target, 0.0, 0.0, 0.0]) @ law.S
        left = float(np.abs(sigma[tr.t >= tr.t[-1] / 2]).max()) >= law.phi
        if left:
            out.update(grows=True, why=out["why"] + "; sigma left the boundary layer")
    return out


def grows(t, deviation, step: float, window: float) -> dict:
    """The growth criterion of a run.

    The per-window peaks of ``deviation`` over the second half of the run,
    fitted as log(peak) = a + rate t.

    Parameters
    ----------
    t : numpy.ndarray
        Times, s.
    deviation : numpy.ndarray
        m.
    step : float
        The step, m (a peak under a fraction of it is not growth).
    window : float
        s.

    Returns
    -------
    dict
        grows (bool), rate (1/s), last_peak_m, why.
    """
    t = np.asarray(t)
    half = t >= t[-1] / 2
    edges = np.arange(t[half][0], t[-1], window)
    peaks, times = [], []
    for a in edges:
        inside = half & (t >= a) & (t < a + window)
        if inside.sum() > 1:
            k = np.argmax(deviation[inside])
            peaks.append(deviation[inside][k])
            times.append(t[inside][k])
    peaks = np.maximum(np.array(peaks), 1e-300)
    rate = float(np.polyfit(times, np.log(peaks), 1)[0]) if len(peaks) > 2 else 0.0
    big = peaks[-1] > FLOOR * step
    return {"grows": bool(rate > 0 and big), "rate": rate, "last_peak_m": float(peaks[-1]),
            "why": f"envelope rate {rate:+.4f} 1/s, last peak {peaks[-1]:.3g} m"}


def bisect_limit(unstable, lo: float, hi: float, rtol: float = RTOL, log: bool = False, atol: float = 0.0):
    """The boundary between ``lo`` (stable) and ``hi`` (unstable), by bisection.

    Each end is widened outward (up to 4 times, by the bracket's width) until
    it is so.

    Parameters
    ----------
    unstable : callable
        value -> bool (a run).
    lo, hi : float
        The first bracket.
    rtol : float
        Relative tolerance.
    log : bool
        Bisect in log (for gains).
    atol : float
        Absolute tolerance.

    Returns
    -------
    tuple or None
        (estimate, lo, hi, runs); None where no bracket was found.
    """
    runs = 0
    for _ in range(4):
        runs += 1
        if not unstable(lo):
            break
        lo = lo / 2 if log else lo - (hi - lo)
        if lo <= 0:
            return None
    else:
        return None
    for _ in range(4):
        runs += 1
        if unstable(hi):
            break
        hi = hi * 2 if log else hi + (hi - lo)
    else:
        return None
    while abs(hi - lo) > max(rtol * abs(hi), atol):
        mid = math.sqrt(lo * hi) if log else 0.5 * (lo + hi)
        runs += 1
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    return (math.sqrt(lo * hi) if log else 0.5 * (lo + hi)), lo, hi, runs


def confirm(sc: Scenario, name: str, axis: str, predicted: dict, *, seconds: float = RUN_SECONDS, log=None) -> dict:
    """Predicted beside found for the delay and the gain limits of ``name`` on ``axis``.

    ``predicted``: that axis's entry of crane_mj.analysis.analyze.analyze.
    Returns {"delay": {...}, "gain_up": {...}, "gain_down": {...}}, each with
    ``predicted``, ``found``, ``difference`` (relative), the bracket and the
    number of runs; ``found`` None where there was nothing to bisect.

    Parameters
    ----------
    sc : Scenario
    name : str
        The controller.
    axis : {"x", "y"}
    predicted : dict
        That axis's entry of crane_mj.analysis.analyze.analyze.
    seconds : float
        Each run's length, s.
    log : callable or None
        Called with a line of progress.

    Returns
    -------
    dict
        {"delay": {...} (s), "gain_up": {...}, "gain_down": {...}} (factors).
    """
    from ..sim.run import controllers_for
    from .analyze import drive_model, sampled_extra_delay

    one = sc.with_controller(name)
    step = small_step(controllers_for(one)[axis])
    out = {"step_m": step, "run_s": seconds}
    dm, w = predicted.get("delay_margin_s"), predicted.get("delay_margin_rad_s")
    if dm is not None:
        base = drive_model(one, axis).delay
        target = base + dm

        def delayed(d):
            return confirm_run(one, axis, delay=d, step=step, period=2 * math.pi / w, seconds=seconds)["grows"]

        # MuJoCo keeps whole steps of delay: the bracket stops at one step.
        found = bisect_limit(delayed, base + 0.8 * dm, base + 1.2 * dm, atol=one.sim.timestep)
        out["delay"] = _row(target, found, f"drive_{axis}.delay s")
        extra = sampled_extra_delay(one, axis, delayed=True)  # the sampled loop's own delay: the limit is lower by as much
        out["delay"]["predicted_with_hold"] = target - extra
        if found is not None:
            out["delay"]["difference_with_hold"] = found[0] / (target - extra) - 1
    with_hold = _margins_with_hold(one, axis)
    for key, wkey in (("gain_margin_up", "gain_margin_up_rad_s"), ("gain_margin_down", "gain_margin_down_rad_s")):
        k, wk = predicted.get(key), predicted.get(wkey)
        if k is None or wk is None or k == 0:
            continue

        def scaled(g, wk=wk):
            return confirm_run(one, axis, gain=g, step=step, period=2 * math.pi / wk, seconds=seconds)["grows"]

        # Unstable above the upper limit, below the lower one.
        found = (bisect_limit(scaled, k ** 0.9, k ** 1.1, log=True) if k > 1 else
                 _flip(bisect_limit(lambda g: scaled(1.0 / g), (1 / k) ** 0.9, (1 / k) ** 1.1, log=True)))
        row = out[key.replace("_margin", "")] = _row(k, found, "gain factor")
        held = with_hold.get(key)
        if held:  # the same loop with the hold's half period of delay more
            row["predicted_with_hold"] = held
            if found is not None:
                row["difference_with_hold"] = found[0] / held - 1
        if log:
            log(f"{name} {axis} {key}: predicted {k:.4g}, found {out[key.replace('_margin', '')]['found']}")
    return out


def _margins_with_hold(sc: Scenario, axis: str) -> dict:
    """The loop margins of ``sc``'s controller on ``axis`` with the sampled
    loop's own delay added (crane_mj.analysis.analyze.sampled_extra_delay:
    the hold, RK4's read of the delay history, the lag's actearly)."""
    import dataclasses

    from ..plant.analytic import axis_matrices
    from ..sim.run import controllers_for
    from . import margins as mg
    from .analyze import control_period, drive_model, sampled_extra_delay

    period = control_period(sc)
    try:
        law = mg.linear_law(controllers_for(sc)[axis], sc.crane.rope_length, period)
    except mg.NotLinear:
        return {}
    drive = drive_model(sc, axis)
    drive = dataclasses.replace(drive, delay=drive.delay + sampled_extra_delay(sc, axis))
    A, B = axis_matrices(sc.design_params(), axis)
    return mg.loop_margins(A, B, law, drive)


def _flip(found):
    if found is None:
        return None
    est, lo, hi, runs = found
    return 1.0 / est, 1.0 / hi, 1.0 / lo, runs


def _row(predicted: float, found, what: str) -> dict:
    if found is None:
        return {"what": what, "predicted": predicted, "found": None, "difference": None, "bracket": None, "runs": None}
    est, lo, hi, runs = found
    return {"what": what, "predicted": predicted, "found": est, "difference": est / predicted - 1,
            "bracket": [lo, hi], "runs": runs}
