"""Offscreen MP4/GIF videos of recorded runs, rendered with mujoco.Renderer.

MuJoCo picks its OpenGL backend when it is first imported: ``crane_mj``
defaults MUJOCO_GL to "egl" (Mesa's llvmpipe serves EGL on machines without a
GPU). If that backend cannot render here, osmesa is tried in a fresh process;
if neither works, :class:`RenderError` says what failed and how to fix it.

Frames are rendered only at video times (not every physics step). On software
GL the expensive parts are switched off: shadows, reflections,
multisampling (``offsamples = 0``) and the planes' lighting subdivision.
"""

from __future__ import annotations

import functools
import math
import multiprocessing
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from .errors import UsageError
from .io import atomic_path

CAMERAS = ("follow", "overview")
FALLBACK_BACKENDS = ("egl", "osmesa")


class RenderError(UsageError):
    """No OpenGL backend could render offscreen (exit status 2, one line)."""


def parse_size(text: str) -> tuple[int, int]:
    """'1280x720' -> (1280, 720); both multiples of 16 (H.264 macro blocks)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UsageError(f"--size must be WIDTHxHEIGHT, e.g. 1280x720; got {text!r}") from None
    if w < 16 or h < 16 or w % 16 or h % 16 or w > 4096 or h > 4096:
        raise UsageError(f"--size must have both sides multiples of 16 between 16 and 4096, got {text!r}")
    return w, h


def _grid(n: int, width: int, height: int) -> tuple[int, int, int, int]:
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    return cols, rows, (width // cols) // 16 * 16, (height // rows) // 16 * 16


@functools.lru_cache(maxsize=8)
def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType sizes
        return ImageFont.load_default()


def _caption(frame: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    size = max(12, frame.shape[0] // 22)
    font = _font(size)
    # Draw on the top band only: converting the whole frame costs more than rendering text.
    band = Image.fromarray(frame[: 2 * size])
    ImageDraw.Draw(band).text((size // 2, size // 3), text, fill=(255, 255, 255), font=font,
                              stroke_width=max(1, size // 12), stroke_fill=(0, 0, 0))
    frame[: 2 * size] = np.asarray(band)
    return frame


def frame_indices(t: np.ndarray, fps: float) -> np.ndarray:
    """Sample index of each video frame (frame i at time i / fps)."""
    n_frames = int(math.floor(t[-1] * fps + 1e-9)) + 1
    times = np.arange(n_frames) / fps
    return np.clip(np.rint((times - t[0]) / (t[1] - t[0])).astype(int), 0, len(t) - 1)


def _render(path: str, runs: list, size, fps: float, camera: str) -> int:
    """Render ``runs`` [(label, CraneParams, Trajectory)] tiled."""
    import mujoco

    from .model import CraneState, PlantOptions, build_model

    width, height = size
    cols, rows, tw, th = _grid(len(runs), width, height)
    scenes = []
    for label, params, traj in runs:
        t = traj.t
        # Columns x, y, theta_x, theta_y, and the extra rope length when hoisting.
        states = traj.state[:, [0, 4, 2, 6]]
        hoisting = traj.rope_length is not None
        if hoisting:
            states = np.column_stack([states, traj.rope_length - params.rope_length])
        model = build_model(params, plant=PlantOptions(hoist=hoisting))
        model.vis.quality.offsamples = 0
        model.vis.quality.numquads = 1  # planes drawn as one quad: fine without shadows
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, tw)
        model.vis.global_.offheight = max(model.vis.global_.offheight, th)
        data = mujoco.MjData(model)
        renderer = mujoco.Renderer(model, th, tw)
        buffer = np.empty((th, tw, 3), dtype=np.uint8)
        scenes.append((label, model, data, CraneState(model, data), renderer, t, states, frame_indices(t, fps), buffer))
    n_frames = min(len(s[7]) for s in scenes)
    is_gif = Path(path).suffix.lower() == ".gif"
    import imageio.v2 as iio

    with atomic_path(path) as tmp:
        if is_gif:
            writer = iio.get_writer(tmp, mode="I", duration=1000.0 / fps, loop=0)
        else:
            # "ultrafast": the encoder shares the two cores with llvmpipe's rasteriser.
            writer = iio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=7, macro_block_size=16,
                                    ffmpeg_params=["-preset", "ultrafast"])
        try:
            for i in range(n_frames):
                canvas = np.zeros((height, width, 3), dtype=np.uint8) if len(scenes) > 1 else None
                for j, (label, model, data, crane, renderer, t, states, idx, buffer) in enumerate(scenes):
                    k = idx[i]
                    s = np.zeros(8)
                    s[:4] = states[k, :4]
                    crane.set_generalized(s)
                    if states.shape[1] > 4:
                        data.qpos[model.joint("hoist").qposadr[0]] = states[k, 4]
                    # Poses and the tracking camera's centre of mass only; no dynamics needed.
                    mujoco.mj_kinematics(model, data)
                    mujoco.mj_comPos(model, data)
                    mujoco.mj_camlight(model, data)
                    renderer.update_scene(data, camera=camera)
                    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
                    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
                    tile = _caption(renderer.render(out=buffer), f"{label}  t = {t[k]:5.2f} s")
                    if canvas is None:
                        canvas = tile
                    else:
                        r, c = divmod(j, cols)
                        canvas[r * th:(r + 1) * th, c * tw:(c + 1) * tw] = tile
                writer.append_data(canvas)
        finally:
            writer.close()
            for scene in scenes:
                scene[4].close()
    return n_frames


def _probe(backend: str) -> str | None:
    """None if ``backend`` renders a frame in a fresh process, else the reason."""
    code = ("import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>');"
            "r = mujoco.Renderer(m, 16, 16); d = mujoco.MjData(m); r.update_scene(d); r.render(); r.close()")
    env = dict(os.environ, MUJOCO_GL=backend)
    if backend == "osmesa":
        env["PYOPENGL_PLATFORM"] = "osmesa"
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    if proc.returncode == 0:
        return None
    lines = [line for line in proc.stderr.strip().splitlines() if line.strip()]
    return lines[-1][:200] if lines else f"exit status {proc.returncode}"


def _render_in(backend: str, *args) -> int:
    """Run :func:`_render` in a fresh process whose MuJoCo uses ``backend``."""
    saved = {k: os.environ.get(k) for k in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    os.environ["MUJOCO_GL"] = backend
    if backend == "osmesa":
        os.environ["PYOPENGL_PLATFORM"] = "osmesa"
    try:
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(1) as pool:
            return pool.apply(_render, args)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def render_video(path, runs, *, size=(1280, 720), fps: float = 30.0, camera: str = "follow", backends=None) -> int:
    """Write an MP4 (H.264) or, for a .gif path, a GIF of ``runs`` side by side.

    ``runs``: list of (label, CraneParams, Trajectory).
    Returns the number of frames. Raises :class:`RenderError` if no OpenGL
    backend works, ``UsageError`` for a bad camera or fps.
    """
    if camera not in CAMERAS:
        raise UsageError(f"--camera must be one of {', '.join(CAMERAS)}, got {camera!r}")
    if not (0 < fps <= 240):
        raise UsageError(f"--fps must be between 0 and 240, got {fps}")
    if Path(path).suffix.lower() not in (".mp4", ".gif"):
        raise UsageError(f"video path must end in .mp4 or .gif, got {path}")
    args = (str(path), list(runs), tuple(size), float(fps), camera)
    current = os.environ.get("MUJOCO_GL", "")
    candidates = list(dict.fromkeys(backends or (current or "egl", *FALLBACK_BACKENDS)))
    failures = []
    for backend in candidates:
        if backend == current and "mujoco" in sys.modules:
            try:
                return _render(*args)
            except Exception:  # noqa: BLE001 - MuJoCo may have been imported with another backend
                pass  # a fresh process decides, below
        reason = _probe(backend)
        if reason is None:
            return _render_in(backend, *args)
        failures.append(f"{backend}: {reason}")
    raise RenderError(
        "no OpenGL backend can render offscreen (" + "; ".join(failures) + "); install Mesa's EGL (libegl1) or OSMesa "
        "(libosmesa6), or set MUJOCO_GL to a backend that works"
    )
