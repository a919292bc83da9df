import os

# Two pytest-xdist workers on two cores: a BLAS thread per core in each
# worker only waits for the other worker's (scipy's OpenBLAS on two threads
# made the MPC's design 8x the process time on this machine). Set before
# numpy is first imported, here and in every worker and command the suite
# starts (they inherit it); a test of the threads sets its own.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

# MuJoCo loads its OpenGL backend when first imported: load it here with EGL
# (offscreen without a display), before any test calls the command line in
# this process (which, for a command that renders nothing, would load it
# with none).
os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco  # noqa: E402,F401

import atexit  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402

# Designs remember their Riccati solutions (controllers.riccati) and the
# planner its solved moves (crane_mj.sim.ocp_cache): the suite, its xdist
# workers and every command it starts keep them in one folder of the run's
# own (made by the first process, whose environment the workers inherit),
# never the user's ~/.cache: the run starts cold and a plan solved in one
# worker is read back in the other. Files are written whole under a
# temporary name, so two processes may share the folder. A test that needs
# a cold or a missing cache sets its own.
if os.environ.get("CRANE_MJ_TEST_CACHE") and os.environ.get("CRANE_MJ_CACHE") == os.environ["CRANE_MJ_TEST_CACHE"]:
    _CACHE = os.environ["CRANE_MJ_TEST_CACHE"]  # a worker of the run: its folder, removed by its maker
else:
    _CACHE = tempfile.mkdtemp(prefix="crane-mj-test-cache.")
    os.environ["CRANE_MJ_CACHE"] = os.environ["CRANE_MJ_TEST_CACHE"] = _CACHE
    atexit.register(shutil.rmtree, _CACHE, True)

import pytest  # noqa: E402

#: What a stubbed figure writes: a PNG signature, so that "is it a PNG" still reads true.
STUB_PNG = b"\x89PNG\r\n\x1a\n(figure not drawn in this test)"


def _stub_figure(path, *args, **kwargs):
    from pathlib import Path

    Path(path).write_bytes(STUB_PNG)


@pytest.fixture
def stub_figures(monkeypatch):
    """Case and compare figures written as a stub, not drawn (matplotlib's
    layout and rasterising cost about a CPU second a figure). For tests of
    what the commands run, order and write, not of the figures: those are
    drawn for real in test_media, test_video_charts and test_reproduce_speed.
    Workers forked from the test process draw with the stub too."""
    from crane_mj.analysis import compare
    from crane_mj.media import plots

    monkeypatch.setattr(plots, "case_figure", _stub_figure)
    monkeypatch.setattr(compare, "_plot", _stub_figure)
    return STUB_PNG
