"""`crane-mj reproduce`: files, tables, and the thesis's headline figures."""

import json
import re

import pytest

from crane_mj import thesis
from crane_mj.analysis.reproduce import NOISE_SEEDS, noise_distribution, percentile_of
from crane_mj.cli import main

FILES = ["report.md", "metrics.json", "kinematic_theta_x.png", "kinematic_theta_y.png"] + [
    f"{case}_{axis}.png" for case in ("none", "white", "sine") for axis in ("x", "y")
]
CONTROLLERS = ("lqr", "lqr-pid", "lqr-smc", "smc-boundary", "smc-twisting")


def test_reduced_matrix_writes_every_file(tmp_path, stub_figures):
    # What the matrix runs and writes; the case figures themselves are drawn in
    # test_reproduce_speed (pixel checks) and test_media.
    out = tmp_path / "reduced"
    assert main(["reproduce", "--out", str(out), "--duration", "2", "--jobs", "2"]) == 0
    for name in FILES:
        assert (out / name).stat().st_size > 0, name
    runs = json.loads((out / "metrics.json").read_text())["runs"]
    assert set(runs) == {f"{c}/{a}/{d}" for c in CONTROLLERS for a in ("x", "y") for d in ("none", "white", "sine")}
    spread = json.loads((out / "metrics.json").read_text())["white_noise_distribution"]
    assert set(spread) == {f"{c}/{a}" for c in CONTROLLERS[:3] for a in ("x", "y")}  # the thesis's controllers
    assert all(v["seeds"] == list(range(NOISE_SEEDS)) and len(v["mse"]["samples"]) == NOISE_SEEDS for v in spread.values())
    report = (out / "report.md").read_text()
    rows = [line for line in report.splitlines() if line.startswith("| x |") or line.startswith("| y |")]
    spread_rows = [row for row in rows if "[" in row]
    rows = [row for row in rows if "[" not in row]
    assert len(spread_rows) == 3 * 2  # the distribution: thesis controllers x axes
    assert len(rows) == 2 * 3 * 5 * 2  # (results + effort tables) x cases x controllers x axes
    for row in spread_rows:
        cells = [c.strip() for c in row.strip("|").split("|")][2:]
        assert len(cells) == 6 and all(re.match(r"^[-0-9.e]+ \[[-0-9.e]+-[-0-9.e]+\]$", c) for c in cells[::3]), row
        assert all(re.match(r"^\d+ %$", c) for c in cells[2::3]), row
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")][2:]
        assert all(re.match(r"^(-|[-+0-9.e]+)( / [-0-9.e]+ \([-+0-9.e]+\))?$", c) or c.startswith("- / ") for c in cells), row
    assert not list(out.glob(".*"))  # no temporary files left behind


def test_reproduce_rejects_bad_flags(tmp_path, capsys):
    out = ["--out", str(tmp_path / "r")]
    assert main(["reproduce", *out, "--jobs", "0"]) == 2
    assert main(["reproduce", *out, "--white-model", "filtered", "--white-bandwidth", "700"]) == 2
    assert main(["reproduce", *out, "--white-std", "1e5"]) == 2  # an option of the filtered model only
    assert main(["reproduce", *out, "--white-model", "filtered", "--white-power", "1e10"]) == 2
    assert main(["reproduce", *out, "--white-sample-time", "0.0015"]) == 2
    assert main(["reproduce", *out, "--noise-seeds", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 6 and "--jobs" in err[0] and "Nyquist" in err[1]
    assert "--white-std is an option of --white-model filtered" in err[2]
    assert "--white-power is an option of --white-model bandlimited" in err[3]
    assert "--white-sample-time must be a whole number of the 1 ms physics step" in err[4]
    assert "--noise-seeds must be non-negative" in err[5]
    assert not (tmp_path / "r").exists()


def test_kinematic_check_parts_as_theta_y_grows(tmp_path):
    from crane_mj.analysis.reproduce import kinematic_check

    kin = kinematic_check(tmp_path)
    assert kin["max_abs_diff_theta_x_deg"] < 1e-6  # x_t = t: no acceleration, no sway, both models
    assert kin["theta_y_parts_1deg_at_s"] is not None and abs(kin["theta_y_at_parting_deg"]) > 5
    assert kin["slide_tracking_error_m"] < 1e-3
    assert (tmp_path / "kinematic_theta_y.png").stat().st_size > 0


def _thesis_metrics(shift=0.0):
    """Every run's metrics as the thesis printed them (the rest at LQR's), rise times shifted by ``shift``."""
    base = {"rise_time": 7.5, "settling_time": 14.0, "overshoot": 0.05, "undershoot": 0.0, "mse": 0.09, "peak": 1.0,
            "max_sway_deg": 0.7, "residual_sway_deg": 0.0, "u_peak": 7e4, "u_rms": 8e3, "u_total_variation": 4e3,
            "energy": 9e3}
    out = {}
    for case in ("none", "white", "sine"):
        for axis in ("x", "y"):
            for c in CONTROLLERS:
                m = dict(base, **thesis.RESULTS[case].get((c, axis), {}))
                m["rise_time"] += shift
                out[(c, axis, case)] = m
    out[("lqr-smc", "y", "none")]["mse"] = thesis.LINEAR_SMC_Y_MSE
    return out


def test_report_claims_agreement_only_when_the_check_holds():
    from crane_mj.analysis.reproduce_report import render_report

    kin = {"slide_tracking_error_m": 1e-5, "max_abs_diff_theta_x_deg": 0.0, "max_abs_diff_theta_y_deg": 9.0,
           "theta_y_parts_1deg_at_s": 4.0, "theta_y_at_parting_deg": 10.0, "seconds": 10.0}
    opts = {"duration": 30.0, "white_std": 1e5, "white_bandwidth": 10.0, "seed": 0}
    good = render_report(_thesis_metrics(), CONTROLLERS, kin, opts)
    assert "agree with the thesis: the largest difference" in good and "as here." in good
    # Rise times three tolerances late: no claim of agreement, and the miss named.
    shift = thesis.TOLERANCE["rise_time"] * 3
    bad = render_report(_thesis_metrics(shift=shift), CONTROLLERS, kin, opts)
    assert "agree with the thesis: the largest" not in bad
    assert "do not all agree with the thesis" in bad and f"lqr/x rise_time by {shift:+.4f}" in bad


def test_percentile_of_counts_below_and_half_the_ties():
    assert percentile_of([1, 2, 3, 4], 2.5) == 50.0
    assert percentile_of([1, 2, 3, 4], 3) == 62.5  # two below, one tie (half)
    assert percentile_of([1, 2, 3, 4], 0) == 0.0 and percentile_of([1, 2, 3, 4], 9) == 100.0


def _spread(shift=0.0):
    """A distribution of 10 seeds for each thesis run, its values around the thesis's figures (+ ``shift``)."""
    samples = {}
    for (c, a), ref in thesis.WHITE_NOISE.items():
        for seed in range(10):
            k = (seed - 4.5) / 10  # the thesis's figure at the median
            samples[(c, a, seed)] = {m: ref[m] * (1 + 0.2 * k) + shift for m in ("mse", "peak")}
    return noise_distribution(samples, CONTROLLERS[:3])


def test_noise_distribution_medians_ranges_and_the_thesis_percentile():
    spread = _spread()
    d = spread["lqr/x"]["mse"]
    ref = thesis.WHITE_NOISE[("lqr", "x")]["mse"]
    assert d["median"] == pytest.approx(ref, rel=1e-12) and d["thesis_percentile"] == 50.0
    # numpy's linear percentile of the 10 evenly spaced values: 10 % at 0.9 of a step above the lowest.
    step = 0.02 * ref
    assert d["p10"] == pytest.approx(ref * (1 - 0.09) + 0.9 * step, rel=1e-12)


def test_report_states_the_distribution_from_its_numbers():
    from crane_mj.analysis.reproduce_report import render_report
    from crane_mj.scenario import presets

    kin = {"slide_tracking_error_m": 1e-5, "max_abs_diff_theta_x_deg": 0.0, "max_abs_diff_theta_y_deg": 9.0,
           "theta_y_parts_1deg_at_s": 4.0, "theta_y_at_parting_deg": 10.0, "seconds": 10.0}
    opts = {"duration": 30.0, "white_model": "bandlimited", "white_power": presets.WHITE_POWER,
            "white_sample_time": presets.WHITE_SAMPLE_TIME, "seed": 0}
    good = render_report(_thesis_metrics(), CONTROLLERS, kin, opts, _spread())
    assert "a sample, not the answer" in good and "**P to the thesis's LQR x MSE**" in good
    assert "inside our 10-90 % range for 11 of the 11 figures" in good
    assert "(LQR worst, then LQR-PID, then LQR-SMC) holds on x and y" in good
    # Every value 1 m above: no figure inside the range, each named with its percentile.
    far = render_report(_thesis_metrics(), CONTROLLERS, kin, opts, _spread(shift=1.0))
    assert "for 0 of the 11 figures" in far and "LQR-SMC x MSE (0.0869 at 0 %)" in far
    other = render_report(_thesis_metrics(), CONTROLLERS, kin, dict(opts, white_power=1e9), _spread())
    assert "These are not the fitted values" in other and "**P to the thesis's" not in other
