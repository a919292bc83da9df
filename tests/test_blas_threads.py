"""The one-thread BLAS limit of run_scenario reaches the libraries that run
in the closed loop, scipy's own OpenBLAS included (loaded only when a
design or the Kalman filter first imports scipy.linalg, after the limit
was first set), and is put back afterwards."""

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("threadpoolctl")

# In a fresh process: scipy must not be imported before the run, or the
# limit set at the run's start would reach it anyway and this would test nothing.
PROBE = r"""
import json, sys
import threadpoolctl
from crane_mj.scenario import load_scenario
from crane_mj.sim.run import run_scenario

def blas():
    return [(i["filepath"], i["num_threads"]) for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]

class Probe:
    # A user's whole-crane controller that reads the BLAS limits from inside the loop.
    seen = None
    def reset(self):
        pass
    def __call__(self, t, state_x, state_y, rope_length, reference_x, reference_y):
        if Probe.seen is None:
            Probe.seen = blas()
        return 0.0, 0.0

before = blas()
assert "scipy.linalg" not in sys.modules, "scipy was imported before the run"
# The Kalman filter's designs (matrix exponentials, a DARE) import scipy.linalg while the run is prepared.
run_scenario(load_scenario(None, ["sim.duration=0.05", "sensing.estimator=kalman"]), controller=Probe())
print(json.dumps({"before": before, "during": Probe.seen, "after": blas(),
                  "scipy": "scipy.linalg" in sys.modules}))
"""


def test_the_blas_limit_reaches_scipys_openblas_inside_the_run():
    env = dict(os.environ, OPENBLAS_NUM_THREADS="2")  # two threads to limit, on any machine with two cores
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    seen = json.loads(out.stdout.splitlines()[-1])
    assert seen["scipy"]
    if not seen["before"] or max(n for _, n in seen["before"]) < 2:
        pytest.skip("OpenBLAS runs one thread here anyway: no limit to see")
    during = dict(seen["during"])
    assert any("scipy" in path for path in during), f"scipy's BLAS not loaded during the loop: {during}"
    assert set(during.values()) == {1}, during  # every BLAS the loop calls, scipy's too, on one thread
    # Put back after the run: numpy's as it was, scipy's (loaded during the run) at its own default.
    before = dict(seen["before"])
    after = dict(seen["after"])
    assert all(after[p] == n for p, n in before.items()), (before, after)
    assert all(n >= 2 for n in after.values()), after
