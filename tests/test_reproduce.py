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


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    assert main(["reproduce", "--out", str(out), "--jobs", "2"]) == 0
    return out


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


# Tolerances of the controller issue: times 0.03 s, overshoot 0.0005 m, MSE 0.0005.
TOL = {"rise_time": 0.03, "settling_time": 0.03, "overshoot": 0.0005, "mse": 0.0005}
HEADLINE = [("lqr", "x", "none"), ("lqr", "y", "none"), ("lqr-smc", "x", "none"), ("lqr", "x", "sine"),
            ("lqr", "y", "sine"), ("lqr-smc", "x", "sine")]


@pytest.mark.parametrize("controller, axis, case", HEADLINE)
def test_full_reproduction_headline_figures(full, controller, axis, case):
    got = json.loads((full / "metrics.json").read_text())["runs"][f"{controller}/{axis}/{case}"]
    for key, ref in thesis.RESULTS[case][(controller, axis)].items():
        assert got[key] == pytest.approx(ref, abs=TOL[key]), key


def test_full_reproduction_kinematic_check_parts_as_theta_y_grows(full):
    kin = json.loads((full / "metrics.json").read_text())["kinematic_check"]
    assert kin["max_abs_diff_theta_x_deg"] < 1e-6  # x_t = t: no acceleration, no sway, both models
    assert kin["theta_y_parts_1deg_at_s"] is not None and abs(kin["theta_y_at_parting_deg"]) > 5
    assert kin["slide_tracking_error_m"] < 1e-3
