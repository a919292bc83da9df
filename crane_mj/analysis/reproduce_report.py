"""The reproduction's report.md: our numbers beside the thesis's."""

from __future__ import annotations

import math

from .. import thesis
from ..labels import LABELS
from ..scenario import presets
from .tables import fmt

_COLUMNS = {
    "none": ("rise_time", "settling_time", "overshoot", "mse"),
    "white": ("mse", "peak", "settling_time", "max_sway_deg"),
    "sine": ("mse", "rise_time", "overshoot", "max_sway_deg"),
}
_EFFORT = ("u_peak", "u_rms", "u_total_variation", "energy")
_HEAD = {"rise_time": "rise s", "settling_time": "settling s", "overshoot": "overshoot m", "mse": "MSE", "peak": "peak m",
         "max_sway_deg": "max sway deg", "u_peak": "u peak N", "u_rms": "u rms N", "u_total_variation": "TV N/s", "energy": "energy J"}


def _cell(ours, ref):
    if ref is None:
        return fmt(ours)
    if ours is None:
        return f"- / {fmt(ref)}"
    return f"{fmt(ours)} / {fmt(ref)} ({ours - ref:+.4f})"


def _table(metrics, names, case):
    published = thesis.RESULTS[case]
    cols = _COLUMNS[case]
    lines = ["| axis | controller | " + " | ".join(_HEAD[c] for c in cols) + " |", "|---|---|" + "---|" * len(cols)]
    for axis in ("x", "y"):
        for c in names:
            m = metrics[(c, axis, case)]
            ref = published.get((c, axis), {})
            lines.append(f"| {axis} | {LABELS.get(c, c)} | " + " | ".join(_cell(m[k], ref.get(k)) for k in cols) + " |")
    return "\n".join(lines)


def _effort_table(metrics, names, case):
    lines = ["| axis | controller | " + " | ".join(_HEAD[c] for c in _EFFORT) + " |", "|---|---|" + "---|" * len(_EFFORT)]
    for axis in ("x", "y"):
        for c in names:
            m = metrics[(c, axis, case)]
            lines.append(f"| {axis} | {LABELS.get(c, c)} | " + " | ".join(fmt(m[k]) for k in _EFFORT) + " |")
    return "\n".join(lines)


def _agreement(metrics, case, pairs) -> tuple[bool, float, str, list[str]]:
    """Whether the runs ``pairs`` [(controller, axis)] agree with the thesis
    within thesis.TOLERANCE: (all within, largest |difference|, where, the
    misses as text)."""
    worst, where, misses = 0.0, "-", []
    for c, a in pairs:
        for metric, (diff, tol, ok) in thesis.deviations(case, c, a, metrics[(c, a, case)]).items():
            if abs(diff) > worst:
                worst, where = abs(diff), f"{c}/{a} {metric}"
            if not ok:
                misses.append(f"{c}/{a} {metric} by {diff:+.4f} (tolerance {tol:g})")
    return not misses, worst, where, misses


def _claimed(case, names):
    return [(c, a) for cs, c, a in thesis.REPRODUCED if cs == case and c in names]


def _tolerances() -> str:
    t = thesis.TOLERANCE
    return f"{t['rise_time']:g} s / {t['overshoot']:g} m / {t['mse']:g}"


def _design_facts() -> dict:
    """|S B| of the thesis's SMC and the fastest LQR pole, on the x-axis model (the designs of every run)."""
    from .. import controllers as ctl
    from ..plant.analytic import axis_matrices
    from ..scenario import CraneParams

    A, B = axis_matrices(CraneParams(), "x")
    _, _, S = ctl.sliding_surface(A, B)
    _, poles = ctl.lqr_gain(A, B)
    return {"SB": abs(float(S @ B.ravel())), "fastest_pole": float(abs(poles).max())}


def _white_ordering(m, have) -> str:
    """Whether the white-noise MSE ranks as the thesis's on each axis: LQR > LQR-PID > LQR-SMC."""
    if not (have("lqr") and have("lqr-pid") and have("lqr-smc")):
        return ""
    held = [a for a in "xy" if m("lqr", a, "white", "mse") > m("lqr-pid", a, "white", "mse") > m("lqr-smc", a, "white", "mse")]
    if len(held) == 2:
        return "; here that ordering holds on both axes"
    return f"; here that ordering holds on {' and '.join(held) or 'neither axis'}"


def render_report(metrics, names, kinematic, opts, spread=None, *, fig_format: str = "png") -> str:
    """reproduce's report.md.

    Parameters
    ----------
    metrics : dict
        {(controller, axis, case): the axis's metrics}.
    names : sequence of str
        The controllers run.
    kinematic : dict
        :func:`crane_mj.analysis.reproduce.kinematic_check`'s figures.
    opts : dict
        The run's settings.
    spread : dict or None
        :func:`crane_mj.analysis.reproduce.noise_distribution`.
    fig_format : {"png", "svg", "pdf"}
        The format of the figures it links.

    Returns
    -------
    str
        Markdown: the thesis's tables beside ours, the checks, the figures.
    """
    design = _design_facts()
    m = lambda c, a, case, k: metrics[(c, a, case)][k]  # noqa: E731
    have = lambda c: c in names  # noqa: E731
    out = ["# Thesis reproduction on the MuJoCo crane", "",
           "Every number below was computed by this run on the nonlinear 3D MuJoCo model (RK4, 1 ms; controllers at "
           "1 kHz, zero-order hold, acting only through the motors). Cells read **ours / thesis (ours - thesis)**; "
           "the thesis's values come from `crane_mj/thesis.py` (spec section 4). Every controller is designed once on "
           "the x-axis model (M = 240 t) and reused unchanged on the y axis (M = 40 t), as the thesis did.",
           f"Duration {opts['duration']:g} s; 1 m set-point step at t = 0 from rest.", ""]

    out += ["## 1. No disturbance", "", _table(metrics, names, "none"), ""]
    para = []
    pairs = _claimed("none", names)
    if pairs:
        ok, d, where, misses = _agreement(metrics, "none", pairs)
        rows = ", ".join(f"{LABELS.get(c, c)} {a}" for c, a in pairs)
        if ok:
            para.append(f"{rows} agree with the thesis: the largest difference in those rows is {d:.4f} ({where}), "
                        f"inside the tolerance of {_tolerances()} (`crane_mj/thesis.py`).")
        else:
            para.append(f"{rows} do not all agree with the thesis within {_tolerances()}: " + "; ".join(misses) + ".")
        para.append(f"The pendulum angles stay below {max(m(c, a, 'none', 'max_sway_deg') for c in names for a in 'xy'):.2f} "
                    "deg, so the nonlinear plant stays close to the linear one the thesis simulated.")
    if have("lqr-smc"):
        ours, printed = m("lqr-smc", "y", "none", "mse"), thesis.NO_DISTURBANCE[("lqr-smc", "y")]["mse"]
        linear = thesis.LINEAR_SMC_Y_MSE
        same = abs(ours - linear) <= thesis.TOLERANCE["mse"]
        para.append(f"The y-axis LQR-SMC row differs ({fmt(ours)} MSE against {fmt(printed)}): the thesis prints its x-axis "
                    "figures again for y. On the y plant the x-axis design's S B is six times larger, so the switching term "
                    "and the equivalent control no longer cancel the plant exactly; on the linear model the same run gives "
                    f"{fmt(linear)} (spec section 4), " + ("as here." if same else f"and here {fmt(ours)}."))
    if have("lqr-pid") and have("lqr"):
        claims = []
        for a in "xy":
            pid, lqr = m("lqr-pid", a, "none", "mse"), m("lqr", a, "none", "mse")
            claims.append(f"{a} {fmt(pid)} {'<' if pid < lqr else '>='} LQR {fmt(lqr)}")
        mse_kept = all(m("lqr-pid", a, "none", "mse") < m("lqr", a, "none", "mse") for a in "xy")
        rise_kept = all(m("lqr-pid", a, "none", "rise_time") is not None and m("lqr", a, "none", "rise_time") is not None
                        and m("lqr-pid", a, "none", "rise_time") < m("lqr", a, "none", "rise_time") for a in "xy")
        pid_os, lqr_os = m("lqr-pid", "x", "none", "overshoot"), m("lqr", "x", "none", "overshoot")
        para.append("LQR-PID is our reading of a lost block diagram (a position -> velocity cascade in front of the LQR "
                    "gains, the position integral beside it, every integrator gated on the position error: the best "
                    "of the structures ranked in `docs/pid_search.md`, see `controllers/pid.py`). "
                    + ("It keeps" if mse_kept else "It does not keep") + f" the thesis's ranking of MSE ({'; '.join(claims)}), "
                    + ("with a faster rise on both axes, " if rise_kept else "though not a faster rise on both axes, ")
                    + (f"and its smaller overshoot on x ({fmt(pid_os)} m against LQR's {fmt(lqr_os)} m), "
                       if pid_os < lqr_os else
                       f"but not its smaller overshoot on x ({fmt(pid_os)} m against LQR's {fmt(lqr_os)} m), ")
                    + "though not its exact figures: with Table 3.2's gains no structure of the search (`docs/pid_search.md`) reproduced "
                    f"{fmt(thesis.NO_DISTURBANCE[('lqr-pid', 'x')]['mse'])}. After "
                    f"the overshoot ours swings back below the set point by {fmt(m('lqr-pid', 'x', 'none', 'undershoot'))} m "
                    f"on x and {fmt(m('lqr-pid', 'y', 'none', 'undershoot'))} m on y (LQR: "
                    f"{fmt(m('lqr', 'x', 'none', 'undershoot'))} m; the velocity loop's integral), so it settles later "
                    "than the thesis's.")
    out += [" ".join(para), "", "Control effort and chattering index (total variation of the force per second):", "",
            _effort_table(metrics, names, "none"), ""]
    if have("lqr-smc") and have("smc-boundary") and have("smc-twisting"):
        tv = m("lqr-smc", "x", "none", "u_total_variation")
        # A switching term that flips every 1 ms step makes TV = its peak to peak x 1000 per second.
        pp = tv * thesis.CONTROL_PERIOD
        verdict = ("as the thesis reports" if abs(pp / thesis.CHATTERING_PEAK_TO_PEAK - 1) < 0.5 else
                   f"where the thesis reports about {thesis.CHATTERING_PEAK_TO_PEAK:.0e} N")
        out += [f"Classic SMC chatters at {fmt(tv)} N/s on x, a switching term of about {pp:.1e} N peak to peak at "
                f"1 kHz, {verdict}. The boundary-layer and super-twisting variants on the same surface cut that by "
                f"{tv / m('smc-boundary', 'x', 'none', 'u_total_variation'):.0f}x and "
                f"{tv / m('smc-twisting', 'x', 'none', 'u_total_variation'):.0f}x with MSE within "
                f"{100 * max(abs(m(v, 'x', 'none', 'mse') / m('lqr-smc', 'x', 'none', 'mse') - 1) for v in ('smc-boundary', 'smc-twisting')):.1f} %. "
                f"On y, with the x-axis design, the cuts are {m('lqr-smc', 'y', 'none', 'u_total_variation') / m('smc-boundary', 'y', 'none', 'u_total_variation'):.0f}x "
                f"and {m('lqr-smc', 'y', 'none', 'u_total_variation') / m('smc-twisting', 'y', 'none', 'u_total_variation'):.0f}x.", ""]

    out += ["## 2. White noise in the input path", ""]
    out += _white_section(metrics, names, opts, spread or {}, m, have, design)
    out += ["Control effort of the one-seed runs:", "", _effort_table(metrics, names, "white"), ""]

    out += ["## 3. Sinusoid 1e4 N, 0.05 Hz in the input path", "", _table(metrics, names, "sine"), ""]
    para = []
    if have("lqr"):
        ok, d, where, misses = _agreement(metrics, "sine", [("lqr", "x"), ("lqr", "y")])
        ref = thesis.SINUSOID
        figures = (f"{fmt(m('lqr', 'x', 'sine', 'mse'))} / {fmt(ref[('lqr', 'x')]['mse'])} on x, "
                   f"{fmt(m('lqr', 'y', 'sine', 'mse'))} / {fmt(ref[('lqr', 'y')]['mse'])} on y")
        para.append(f"LQR's MSE matches the thesis on both axes ({figures})." if ok else
                    f"LQR's MSE does not match the thesis within {thesis.TOLERANCE['mse']:g} ({figures}): " + "; ".join(misses) + ".")
    if have("lqr-smc"):
        rise = m("lqr-smc", "x", "sine", "mse") - m("lqr-smc", "x", "none", "mse")
        verdict = ("rejects the matched sinusoid completely on x" if abs(rise) <= thesis.TOLERANCE["mse"] else
                   f"does not reject the matched sinusoid completely on x (MSE {rise:+.4f})")
        para.append(f"LQR-SMC {verdict} ({fmt(m('lqr-smc', 'x', 'sine', 'mse'))} against "
                    f"{fmt(m('lqr-smc', 'x', 'none', 'mse'))} without it): |S B w| = "
                    f"{design['SB'] * thesis.SINE_AMPLITUDE:.2g} against eta0 = 1.")
    if have("lqr-pid"):
        para.append("LQR-PID's figures differ from the thesis's for the reason given in section 1.")
    out += [" ".join(para), "", _effort_table(metrics, names, "sine"), ""]

    out += ["## 4. Kinematic check (thesis figures 3.2/3.3)", "",
            "The trolley follows x_t = t, y_t = t (1 + sin t) (computed-torque through the motors; largest slide tracking "
            f"error {kinematic['slide_tracking_error_m']:.2e} m). theta_x stays zero in both models (x_t has no acceleration; "
            f"largest difference {kinematic['max_abs_diff_theta_x_deg']:.2e} deg). theta_y from the linear model and from "
            + (f"MuJoCo part as theta_y grows: they differ by more than 1 deg from t = "
               f"{fmt(kinematic['theta_y_parts_1deg_at_s'])} s, when theta_y is {fmt(kinematic['theta_y_at_parting_deg'])} deg; "
               if kinematic["theta_y_parts_1deg_at_s"] is not None else
               "MuJoCo stay within 1 deg of each other in this short check; ")
            + f"over {kinematic['seconds']:g} s the largest difference is {kinematic['max_abs_diff_theta_y_deg']:.1f} deg.", "",
            f"![theta_x](kinematic_theta_x.{fig_format})", f"![theta_y](kinematic_theta_y.{fig_format})", ""]

    from .analyze import reproduce_margins_section

    out += reproduce_margins_section(names)
    out += ["## Plots", ""]
    for case in ("none", "white", "sine"):
        for axis in ("x", "y"):
            out.append(f"![{case} {axis}]({case}_{axis}.{fig_format})")
    out.append("")
    return "\n".join(out)


def _pid_below_smc(m, have) -> str:
    """A sentence for each axis where LQR-PID's white-noise MSE is below SMC's (the thesis has it above)."""
    if not (have("lqr-pid") and have("lqr-smc")):
        return ""
    out = ""
    for a in "xy":
        pid, smc = m("lqr-pid", a, "white", "mse"), m("lqr-smc", a, "white", "mse")
        if pid < smc:
            out += (f" On {a} LQR-PID's MSE ({fmt(pid)}) stays below SMC's ({fmt(smc)}), unlike the thesis's: without "
                    f"noise it is already lower ({fmt(m('lqr-pid', a, 'none', 'mse'))} against "
                    f"{fmt(m('lqr-smc', a, 'none', 'mse'))}), and our noise raises it by only "
                    f"{pid - m('lqr-pid', a, 'none', 'mse'):+.4f}.")
    return out


def _filtered_text(metrics, names, opts, m, have, design) -> list[str]:
    """Why the filtered model's intensity (the reproduction's model before the band-limited fit)."""
    return [f"The thesis does not state the noise intensity. We use Gaussian noise of standard deviation "
            f"{opts['white_std']:g} N band-limited to {opts['white_bandwidth']:g} Hz (4th-order Butterworth), seed {opts['seed']} "
            "(flags `--white-model filtered`, `--white-std`, `--white-bandwidth`, `--seed`). Why: in the thesis's table the noise dominates the LQR's "
            f"error (MSE {fmt(thesis.WHITE_NOISE[('lqr', 'x')]['mse'])} against {fmt(thesis.NO_DISTURBANCE[('lqr', 'x')]['mse'])} "
            "without it), so the intensity must be large against the LQR's peak force "
            + (f"({m('lqr', 'x', 'none', 'u_peak'):.2g} N); " if have("lqr") else "; ")
            + f"{opts['white_std']:g} N makes the noise-driven error of the same order as the step's own, while |S B| w stays "
            f"below SMC's reaching rate eta0 = 1 for all but the {1 / (design['SB'] * opts['white_std']):.2g}-sigma peaks, "
            "so SMC's matched-disturbance rejection is tested, not assumed. "
            f"{opts['white_bandwidth']:g} Hz is {opts['white_bandwidth'] * 2 * math.pi / design['fastest_pole']:.0f} times "
            f"the fastest closed-loop pole ({design['fastest_pole']:.2g} rad/s) and below the "
            "500 Hz Nyquist limit of the 1 kHz loop. The thesis's LQR figures (MSE "
            f"{fmt(thesis.WHITE_NOISE[('lqr', 'x')]['mse'])}, {thesis.WHITE_NOISE[('lqr', 'x')]['peak']:.2f} m peak) imply still "
            "stronger low-frequency noise than ours, so compare the ordering (LQR worst, then LQR-PID, SMC at its "
            "no-disturbance value), not the absolute LQR and LQR-PID numbers"
            + _white_ordering(m, have)
            + (f"; here LQR's MSE rises by {m('lqr', 'x', 'white', 'mse') - m('lqr', 'x', 'none', 'mse'):+.4f} and SMC's by "
               f"{m('lqr-smc', 'x', 'white', 'mse') - m('lqr-smc', 'x', 'none', 'mse'):+.4f}." if have("lqr") and have("lqr-smc") else ".")
            + _pid_below_smc(m, have), "",
            ""]



def _white_section(metrics, names, opts, spread, m, have, design) -> list[str]:
    seed = opts["seed"]
    out = []
    if opts.get("white_model", "filtered") == "filtered":
        out += [f"### One seed (seed {seed}): a sample, not the answer", "", _table(metrics, names, "white"), ""]
        out += _filtered_text(metrics, names, opts, m, have, design)
    else:
        P, ts = opts["white_power"], opts["white_sample_time"]
        fitted = P == presets.WHITE_POWER and ts == presets.WHITE_SAMPLE_TIME
        out += ["The thesis does not state its noise. We model it as Simulink's Band-Limited White Noise block (the "
                f"thesis's tool): a Gaussian force held for Ts = {ts:g} s with variance P / Ts, P = {P:.3g} N^2 s "
                f"(standard deviation {math.sqrt(P / ts):.3g} N), added to the drive command, the same sequence on the x "
                "and the y runs (flags `--white-model`, `--white-power`, `--white-sample-time`, `--seed`). "
                + (f"Both values were fitted on the linear model (`scripts/noise_fit.py`, 200 seeds): **P to the thesis's "
                   f"LQR x MSE** (its median over the seeds is {fmt(thesis.WHITE_NOISE[('lqr', 'x')]['mse'])}), **Ts to "
                   "the LQR-SMC row**: SMC rejects a matched force only while |S B w| < eta0 = 1, i.e. |w| < "
                   f"{1 / design['SB']:.2g} N, so broadband noise (Ts of 1 s or less) at the power the LQR row needs "
                   "breaks it, while a slow staircase leaves it at its undisturbed figures, as in the thesis. Every other "
                   "figure of the table is then a prediction: LQR y's MSE, the six peaks, LQR-SMC's MSE (its y figures "
                   "are the thesis's x figures printed again, section 1), and LQR-PID's, which depend on its lost "
                   "structure too."
                   if fitted else
                   f"These are not the fitted values (P = {presets.WHITE_POWER:.3g} N^2 s to the LQR x MSE, Ts = "
                   f"{presets.WHITE_SAMPLE_TIME:g} s to the LQR-SMC row; `crane_mj/scenario/presets.py`)."), ""]
        out += [f"### One seed (seed {seed}): a sample, not the answer", "", _table(metrics, names, "white"), "",
                f"With Ts = {ts:g} s a {opts['duration']:g} s run holds only {math.ceil(opts['duration'] / ts)} force "
                f"level{'s' * (math.ceil(opts['duration'] / ts) != 1)}, so one seed's figures scatter widely: compare the thesis's figures with the distribution below, "
                "not with this row.", ""]
    out += _distribution(metrics, spread, m, have)
    return out


def _distribution(metrics, spread, m, have) -> list[str]:
    if not spread:
        return ["(No distribution over seeds in this run: `crane-mj reproduce --noise-seeds N` gives one.)", ""]
    n = len(next(iter(spread.values()))["seeds"])
    lines = [f"### Over {n} seeds", "",
             "Median [10-90 % range] over seeds " + _seed_range(next(iter(spread.values()))["seeds"])
             + ", and the percentile at which the thesis's figure falls among our runs (50 %: at our median).", "",
             "| axis | controller | MSE median [10-90 %] | thesis MSE | at | peak m median [10-90 %] | thesis peak | at |",
             "|---|---|---|---|---|---|---|---|"]
    inside, outside = 0, []
    for key, entry in spread.items():
        c, a = key.split("/")
        cells = []
        for metric in ("mse", "peak"):
            d = entry[metric]
            cells += [f"{fmt(d['median'])} [{fmt(d['p10'])}-{fmt(d['p90'])}]", fmt(d["thesis"]),
                      "-" if d["thesis_percentile"] is None else f"{d['thesis_percentile']:.0f} %"]
            if d["thesis"] is not None and not (c == "lqr" and a == "x" and metric == "mse"):
                if d["p10"] <= d["thesis"] <= d["p90"]:
                    inside += 1
                else:
                    outside.append(f"{LABELS.get(c, c)} {a} {_HEAD[metric].split()[0]} ({fmt(d['thesis'])} at {d['thesis_percentile']:.0f} %)")
        lines.append(f"| {a} | {LABELS.get(c, c)} | " + " | ".join(cells) + " |")
    para = [f"One seed is a sample, not the answer: over {n} seeds the thesis's figure lies inside our 10-90 % range "
            f"for {inside} of the {inside + len(outside)} figures besides the fitted LQR x MSE"
            + (f"; outside it: {', '.join(outside)}." if outside else ".")]
    if any(o.startswith(f"{LABELS.get('lqr-smc', 'lqr-smc')} y ") for o in outside):
        para.append("(LQR-SMC y: the thesis prints its x-axis figures again, section 1; ours on y is the linear "
                    f"model's {fmt(thesis.LINEAR_SMC_Y_MSE)} without noise.)")
    if n < 50:
        para.append(f"With {n} seeds the 10 % and 90 % points are rough; `--noise-seeds 100` steadies them.")
    med = {k: v["mse"]["median"] for k, v in spread.items()}
    if all(f"{c}/{a}" in med for c in ("lqr", "lqr-pid", "lqr-smc") for a in "xy"):
        held = [a for a in "xy" if med[f"lqr/{a}"] > med[f"lqr-pid/{a}"] > med[f"lqr-smc/{a}"]]
        para.append("The thesis's ranking of the medians (LQR worst, then LQR-PID, then LQR-SMC) holds on "
                    + (" and ".join(held) if held else "neither axis") + ".")
        for a in "xy":
            lqr_rise = med[f"lqr/{a}"] - m("lqr", a, "none", "mse")
            pid_rise = med[f"lqr-pid/{a}"] - m("lqr-pid", a, "none", "mse")
            smc_rise = med[f"lqr-smc/{a}"] - m("lqr-smc", a, "none", "mse")
            th = thesis.WHITE_NOISE
            th_cut = 1 - (th[("lqr-pid", a)]["mse"] - thesis.NO_DISTURBANCE[("lqr-pid", a)]["mse"]) / (
                th[("lqr", a)]["mse"] - thesis.NO_DISTURBANCE[("lqr", a)]["mse"])
            text = f"On {a} the noise changes LQR's median MSE by {lqr_rise:+.4f} and LQR-SMC's by {smc_rise:+.4f}"
            if lqr_rise > 0:
                text += (f"; LQR-PID removes {100 * (1 - pid_rise / lqr_rise):.0f} % of LQR's noise-driven MSE (the "
                         f"thesis's {100 * th_cut:.0f} %)")
            para.append(text + ".")
    return lines + ["", " ".join(para), ""]


def _seed_range(seeds) -> str:
    return f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else ", ".join(map(str, seeds))
