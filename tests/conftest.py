import os

# MuJoCo loads its OpenGL backend when first imported: load it here with EGL
# (offscreen without a display), before any test calls the command line in
# this process (which, for a command that renders nothing, would load it
# with none).
os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco  # noqa: E402,F401

import atexit  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402

# Designs remember their Riccati solutions (controllers.riccati): the suite,
# and every command it starts, keeps them in a folder of its own, not the
# user's ~/.cache. A test that needs a cold or a missing cache sets its own.
_CACHE = tempfile.mkdtemp(prefix="crane-mj-test-cache.")
os.environ["CRANE_MJ_CACHE"] = _CACHE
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
