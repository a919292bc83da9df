"""Rerun recordings and offscreen videos."""

import collections
import subprocess
import sys

import imageio.v3 as iio
import mujoco
import numpy as np
import pytest
from rerun.chunk import RrdReader

from crane_mj import scenario as scn
from crane_mj.cli import main
from crane_mj.model import CraneState, build_model
from crane_mj.record import payload_quaternions, write_recording
from crane_mj.simulate import simulate
from crane_mj.video import RenderError, frame_indices, parse_size, render_video


def _run(name, duration=2.0, **layer):
    sc = scn.resolve(({"sim": {"duration": duration}, "controller": {"name": name}, **layer}, "test"))
    return sc, simulate(sc)


def _rows(path):
    rows = collections.Counter()
    static = set()
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.is_static:
            static.add(chunk.entity_path)
        else:
            rows[chunk.entity_path] += chunk.to_record_batch().num_rows
    return rows, static


def test_payload_orientation_matches_mujoco():
    m = build_model()
    d = mujoco.MjData(m)
    crane = CraneState(m, d)
    angles = np.array([[0.3, -0.2], [-0.8, 0.5], [0.1, 1.0]])
    q = payload_quaternions(angles[:, 0], angles[:, 1])
    for (tx, ty), xyzw in zip(angles, q):
        crane.set_generalized([0, 0, tx, ty, 0, 0, 0, 0])
        mujoco.mj_kinematics(m, d)
        wxyz = d.body("payload").xquat
        assert abs(abs(np.dot(wxyz, xyzw[[3, 0, 1, 2]])) - 1) < 1e-12


def test_recording_holds_every_run_with_its_rows(tmp_path):
    runs = []
    for name in ("lqr", "lqr-smc"):
        sc, r = _run(name, reference={"x": 1.0, "y": 0.5})
        runs.append((name, scn.crane_params(sc), r.trajectory))
    path = tmp_path / "two.rrd"
    write_recording(path, runs)
    rows, static = _rows(path)
    samples = 2001  # 2 s at 1 ms, t = 0 included
    for name in ("lqr", "lqr-smc"):
        for body in ("bridge", "bridge/trolley", "bridge/trolley/payload"):
            assert rows[f"/world/{name}/{body}"] == 101  # transforms at 50 Hz
        for geometry in ("bridge/boxes", "bridge/trolley/boxes", "bridge/trolley/payload/load/boxes",
                         "bridge/trolley/payload/rope/lines"):
            assert f"/world/{name}/{geometry}" in static  # geometry once, static
        assert f"/world/{name}/trail" in static
        assert rows[f"/plots/force/{name}/u_x_command"] == samples  # forces at every physics step
        assert rows[f"/plots/position/{name}/x"] == 401  # smooth states at 200 Hz
        assert rows[f"/plots/sway/{name}/theta_y"] == 401
    assert rows["/plots/sigma/lqr-smc/sigma_x"] == samples
    assert not any(p.startswith("/plots/sigma/lqr/") for p in rows)  # LQR has no sliding variable
    assert "/world/site/boxes" in static  # rails


def test_reproduce_style_groups_get_their_own_subtrees(tmp_path):
    sc, r = _run("lqr", duration=0.5)
    params = scn.crane_params(sc)
    path = tmp_path / "groups.rrd"
    write_recording(path, [("none_x", "LQR", params, r.trajectory), ("sine_x", "LQR", params, r.trajectory)])
    rows, _ = _rows(path)
    assert rows["/world/none_x/LQR/bridge"] and rows["/world/sine_x/LQR/bridge"]
    assert rows["/plots/none_x/position/LQR/x"] == rows["/plots/sine_x/position/LQR/x"] == 101


def test_frame_times():
    t = np.arange(30_001) * 1e-3
    idx = frame_indices(t, 30.0)
    assert len(idx) == 901 and idx[0] == 0 and idx[-1] == 30_000 and idx[1] == 33


@pytest.mark.parametrize("text, ok", [("1280x720", True), ("320x176", True), ("1000x700", False), ("big", False), ("0x0", False)])
def test_parse_size(text, ok):
    if ok:
        assert parse_size(text) == tuple(int(v) for v in text.split("x"))
    else:
        with pytest.raises(Exception, match="--size"):
            parse_size(text)


def _red_centroid(frame):
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    mask = (r > 120) & (g < 80) & (b < 80)  # the container, rgba 0.70 0.15 0.12
    ys, xs = np.nonzero(mask)
    return mask.sum(), (xs.mean() if len(xs) else np.nan)


def test_video_shows_the_payload_moving(tmp_path):
    path = tmp_path / "run.mp4"
    argv = ["run", "--set", "sim.duration=4", "--set", "reference.x=10", "--quiet", "--video", str(path),
            "--size", "640x352", "--camera", "overview"]
    assert main(argv) == 0
    frames = iio.imread(path, index=None, plugin="FFMPEG")
    assert frames.shape == (121, 352, 640, 3)  # 4 s at 30 fps, t = 0 included
    first, last = _red_centroid(frames[0]), _red_centroid(frames[-1])
    assert first[0] > 50 and last[0] > 50  # the container is visible
    assert last[1] - first[1] > 15  # and it moved (about 5 m along x, to the right in the overview)
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 1.0


def test_side_by_side_gif(tmp_path):
    path = tmp_path / "cmp.gif"
    argv = ["render", "--set", "sim.duration=1", "--controllers", "lqr,lqr-smc,smc-boundary", "--out", str(path),
            "--size", "480x272", "--fps", "10"]
    assert main(argv) == 0
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 11 and frames.shape[1:3] == (272, 480)
    # 3 tiles on a 2x2 grid: the fourth tile stays black, the others are not.
    assert frames[0][136:, 240:].max() == 0 and frames[0][:136, :240].mean() > 20


def test_no_gl_backend_is_a_clear_error(tmp_path):
    sc, r = _run("lqr", duration=0.2)
    runs = [("LQR", scn.crane_params(sc), r.trajectory)]
    with pytest.raises(RenderError) as info:
        render_video(tmp_path / "x.mp4", runs, size=(64, 64), backends=("bogus",))
    msg = str(info.value)
    assert "no OpenGL backend" in msg and "bogus" in msg and "\n" not in msg
    assert not list(tmp_path.iterdir())


def test_unknown_mujoco_gl_from_the_command_line(tmp_path):
    env = {"MUJOCO_GL": "bogus", "PATH": "/usr/bin:/bin"}
    proc = subprocess.run([sys.executable, "-m", "crane_mj", "run", "--quiet"], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "MUJOCO_GL" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("argv, needle", [
    (["run", "--video", "x.avi"], ".mp4 or .gif"),
    (["run", "--rrd", "x.txt"], "--rrd"),
    (["run", "--video", "x.mp4", "--camera", "top"], "--camera"),
    (["render", "--out", "x.mp4", "--controllers", "lqr,pid"], "--controllers"),
])
def test_media_options_rejected_before_running(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert needle in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_hoisting_run_records_and_renders_the_changing_rope(tmp_path):
    sc, r = _run("lqr", duration=6.0, hoist={"target_length": 6.0, "start": 0.5, "speed_limit": 1.0, "accel_limit": 0.5})
    params = scn.crane_params(sc)
    write_recording(tmp_path / "h.rrd", [("LQR", params, r.trajectory)])
    rows, _ = _rows(tmp_path / "h.rrd")
    assert rows["/world/LQR/bridge/trolley/payload/load"] == rows["/world/LQR/bridge/trolley/payload/rope"] == 301
    path = tmp_path / "h.mp4"
    assert render_video(path, [("LQR", params, r.trajectory)], size=(320, 176), fps=10, camera="overview") == 61
    frames = iio.imread(path, index=None, plugin="FFMPEG")
    # The container rises by 4 m: its red pixels move up the frame.
    ys = [np.nonzero((f[..., 0] > 120) & (f[..., 1] < 80) & (f[..., 2] < 80))[0].mean() for f in (frames[0], frames[-1])]
    assert ys[1] < ys[0] - 3
