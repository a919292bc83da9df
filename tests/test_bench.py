"""The benchmark scripts run and print their table (no timing is asserted:
speed is measured by the scripts themselves, never by tests)."""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_bench_prints_both_baselines_and_the_closed_loops():
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench.py"), "--seconds", "0.05", "--repeats", "1"],
                         capture_output=True, text=True, check=True, cwd=ROOT).stdout
    rows = {line[:26].strip(): line.split()[-3:] for line in out.splitlines()[2:]}
    assert set(rows) == {"bare mj_step, at rest", "bare mj_step, moving", "closed loop LQR", "closed loop LQR-SMC"}
    assert float(rows["bare mj_step, at rest"][1]) == 1.0 and float(rows["bare mj_step, moving"][2]) == 1.0
