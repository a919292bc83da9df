import os

# As crane_mj does on import: MuJoCo must see its OpenGL backend before any
# test module imports mujoco directly (EGL renders offscreen without a display).
os.environ.setdefault("MUJOCO_GL", "egl")
