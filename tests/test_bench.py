"""The benchmark scripts run and print their table (no timing is asserted:
speed is measured by the scripts themselves, never by tests)."""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_bench_prints_both_cranes_baselines_and_closed_loops():
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench.py"), "--seconds", "0.05", "--repeats", "1"],
                         capture_output=True, text=True, check=True, cwd=ROOT).stdout
    tables, crane = {}, None
    for line in out.splitlines()[1:]:
        if line.endswith("crane:"):
            crane = line[:-len(" crane:")]
            tables[crane] = {}
        elif crane and line.startswith("  ") and line[30:].split() and line[30:].split()[0][0].isdigit():
            tables[crane][line[:30].strip()] = float(line[30:].split()[1])  # the ratio column
    assert set(tables) == {"thesis", "realistic"}
    assert set(tables["thesis"]) == {"bare mj_step, moving", "closed loop lqr", "closed loop lqr-pid", "closed loop lqr-smc"}
    assert set(tables["realistic"]) == {"bare mj_step, moving", "closed loop lqr", "closed loop lqr-smc",
                                        "closed loop lqr+kalman", "closed loop lqr+sensorless"}
    assert tables["thesis"]["bare mj_step, moving"] == 1.0 and tables["realistic"]["bare mj_step, moving"] == 1.0
