"""The benchmark scripts run and print their table (no timing is asserted:
speed is measured by the scripts themselves, never by tests)."""

import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.slow  # runs the whole benchmark script in a fresh process (about 10 CPU s)
def test_bench_prints_both_cranes_baselines_and_closed_loops():
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench.py"), "--seconds", "0.05", "--repeats", "1",
                          "--startup-repeats", "1"],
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

    # The start-up figures of issue #18, each beside its floor and the ratio of the two.
    start = {line[:30].strip(): line[30:].split() for line in out.splitlines()[2:7]}
    assert list(start) == ["python -c pass", "crane-mj --help", "crane-mj run, memo warm", "crane-mj run, memo off", "loop"]
    sec, floor = float(start["crane-mj --help"][0]), float(start["python -c pass"][0])
    # The ratio is of the unrounded times; both are printed to 1 ms, and the floor is ~20 ms: 5 % covers the rounding.
    assert float(start["crane-mj --help"][-1]) == pytest.approx(sec / floor, rel=0.05)
    assert start["crane-mj run, memo warm"][1] == "loop"


def test_bench_reproduce_counts_the_runs_reproduce_makes():
    """The floor's run count: 5 controllers x 3 cases x 2 axes in the matrix,
    and per extra seed of the white-noise distribution (the matrix's own seed
    is reused) 2 axes x the thesis's 3 controllers."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import bench_reproduce
    finally:
        sys.path.pop(0)
    assert bench_reproduce.MATRIX_RUNS == 30
    assert bench_reproduce.noise_runs(0) == 0 and bench_reproduce.noise_runs(1) == 0
    assert bench_reproduce.MATRIX_RUNS + bench_reproduce.noise_runs(8) == 72


def test_bench_memory_prints_the_peaks_and_the_throughput_ratio():
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench_memory.py"), "--seconds", "1", "--long", "3",
                          "--speed-seconds", "1", "--repeats", "1"],
                         capture_output=True, text=True, check=True, cwd=ROOT).stdout
    runs = [line.split() for line in out.splitlines() if "peak RSS" in line and line.startswith("  ")]
    assert [(r[0], r[3]) for r in runs] == [("in", "1"), ("streamed", "1"), ("streamed", "3")]
    peaks = [float(r[r.index("RSS") + 1]) for r in runs]
    assert all(20 < p < 2000 for p in peaks)  # MiB: a Python process with MuJoCo, not KiB or bytes
    ratios = {line.split(":")[0]: float(line.rsplit(" ", 1)[1]) for line in out.splitlines() if line.startswith("peak RSS,")}
    assert ratios["peak RSS, 3 s streamed / 1 s streamed"] == pytest.approx(peaks[2] / peaks[1], abs=1e-3)
    assert out.splitlines()[-2].startswith("ratio streamed / in memory ")
