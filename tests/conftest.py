import os

# MuJoCo loads its OpenGL backend when first imported: load it here with EGL
# (offscreen without a display), before any test calls the command line in
# this process (which, for a command that renders nothing, would load it
# with none).
os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco  # noqa: E402,F401
