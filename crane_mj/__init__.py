"""crane-mj: a MuJoCo gantry crane for designing and proving anti-sway control."""

import os

# MuJoCo chooses its OpenGL backend when first imported; EGL renders offscreen
# without a display (Mesa's llvmpipe on CPU-only machines). A user's own
# MUJOCO_GL wins. See crane_mj.video for the fallback.
os.environ.setdefault("MUJOCO_GL", "egl")
