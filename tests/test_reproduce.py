"""`crane-mj reproduce`: files, tables, and the thesis's headline figures."""

import json
import re

import pytest

from crane_mj import thesis
from crane_mj.cli import main

FILES = ["report.md", "metrics.json", "kinematic_theta_x.png", "kinematic_theta_y.png"] + [
    f"{case}_{axis}.png" for case in ("none", "white", "sine") for axis in ("x", "y")
]
CONTROLLERS = ("lqr", "lqr-pid", "lqr-smc", "smc-boundary", "smc-twisting")


def test_reduced_matrix_writes_every_file(tmp_path):
    out = tmp_path / "reduced"
    assert main(["reproduce", "--out", str(out), "--duration", "2", "--jobs", "2"]) == 0
    for name in FILES:
        assert (out / name).stat().st_size > 0, name
    runs = json.loads((out / "metrics.json").read_text())["runs"]
    assert set(runs) == {f"{c}/{a}/{d}" for c in CONTROLLERS for a in ("x", "y") for d in ("none", "white", "sine")}
    report = (out / "report.md").read_text()
    rows = [line for line in report.splitlines() if line.startswith("| x |") or line.startswith("| y |")]
    assert len(rows) == 2 * 3 * 5 * 2  # (results + effort tables) x cases x controllers x axes
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")][2:]
        assert all(re.match(r"^(-|[-+0-9.e]+)( / [-0-9.e]+ \([-+0-9.e]+\))?$", c) or c.startswith("- / ") for c in cells), row
    assert not list(out.glob(".*"))  # no temporary files left behind


def test_reproduce_rejects_bad_flags(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--jobs", "0"]) == 2
    assert main(["reproduce", "--out", str(tmp_path / "r"), "--white-bandwidth", "700"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "--jobs" in err[0] and "Nyquist" in err[1]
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
