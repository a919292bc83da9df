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
