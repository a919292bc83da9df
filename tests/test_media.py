"""Rerun recordings, offscreen videos and plots."""

import collections
import os
import subprocess
import sys

import imageio.v3 as iio
import mujoco
import numpy as np
import pytest
from rerun.chunk import RrdReader
from scipy.spatial.transform import Rotation

from crane_mj.cli import main
from crane_mj.media.plots import axis_signals, case_figure
from crane_mj.media.record import write_recording
from crane_mj.media.video import RenderError, frame_indices, parse_size, render_frames, render_video
from crane_mj.plant import CraneState, build_model
from crane_mj.scenario import load_scenario
from crane_mj.sim import run_scenario

HOIST = {"target_length": 6.0, "start": 0.5, "speed_limit": 1.0, "accel_limit": 0.5}


def _run(name, duration=2.0, **layer):
    return run_scenario(load_scenario({"sim": {"duration": duration}, "controller": {"name": name}, **layer}))


@pytest.fixture(scope="module")
def hoisting():
    """6 s of LQR while the rope is hoisted from 10 m to 6 m."""
    return _run("lqr", duration=6.0, reference={"x": 2.0}, hoist=HOIST)


def _rows(path):
    rows = collections.Counter()
    static = set()
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.is_static:
            static.add(chunk.entity_path)
        else:
            rows[chunk.entity_path] += chunk.to_record_batch().num_rows
    return rows, static


def _last(path, entity, component):
    """The last logged value of ``component`` on ``entity``."""
    value = None
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.entity_path == entity and not chunk.is_static:
            value = chunk.to_record_batch().column(component).to_pylist()[-1][0]
    return np.array(value)


def test_recording_holds_every_run_with_its_rows(tmp_path):
    runs = [(name, _run(name, reference={"x": 1.0, "y": 0.5})) for name in ("lqr", "lqr-smc")]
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
        assert rows[f"/world/{name}/payload_point"] == 101
        assert rows[f"/plots/force/{name}/u_x_command"] == samples  # forces at every physics step
        assert rows[f"/plots/position/{name}/x"] == 401  # smooth states at 200 Hz
        assert rows[f"/plots/sway/{name}/theta_y"] == 401
    assert rows["/plots/sigma/lqr-smc/sigma_x"] == samples
    assert not any(p.startswith("/plots/sigma/lqr/") for p in rows)  # LQR has no sliding variable
    assert not any("/rope" in p for p in rows)  # a fixed rope neither stretches nor gets a plot
    assert "/world/site/boxes" in static  # rails


def test_reproduce_style_groups_get_their_own_subtrees(tmp_path):
    traj = _run("lqr", duration=0.5)
    path = tmp_path / "groups.rrd"
    write_recording(path, [("none_x", "LQR", traj), ("sine_x", "LQR", traj)])
    rows, _ = _rows(path)
    assert rows["/world/none_x/LQR/bridge"] and rows["/world/sine_x/LQR/bridge"]
    assert rows["/plots/none_x/position/LQR/x"] == rows["/plots/sine_x/position/LQR/x"] == 101


def test_recorded_poses_put_the_container_on_mujocos_payload_site(tmp_path, hoisting):
    path = tmp_path / "h.rrd"
    write_recording(path, [("LQR", hoisting)])
    rows, static = _rows(path)
    # Hoisting: the container slides along the rope and the rope stretches, at 50 Hz.
    assert rows["/world/LQR/bridge/trolley/payload/load"] == rows["/world/LQR/bridge/trolley/payload/rope"] == 301
    assert rows["/plots/rope/LQR/rope_length"] == 1201
    # The nested transforms, composed, put the load body (whose origin is the
    # payload site) where MuJoCo recorded the site at the last sample.
    pos, rot = np.zeros(3), Rotation.identity()
    for entity in ("bridge", "bridge/trolley", "bridge/trolley/payload", "bridge/trolley/payload/load"):
        pos = pos + rot.apply(_last(path, f"/world/LQR/{entity}", "Transform3D:translation"))
        rot = rot * Rotation.from_quat(_last(path, f"/world/LQR/{entity}", "Transform3D:quaternion"))
    site = np.array([hoisting[c][-1] for c in ("payload_x", "payload_y", "payload_z")])
    assert np.abs(pos - site).max() < 1e-6
    assert np.abs(_last(path, "/world/LQR/payload_point", "Points3D:positions") - site).max() < 1e-4  # float32
    # The rope reaches from the pivot to the hook: 4 m shorter at the end.
    stretch = _last(path, "/world/LQR/bridge/trolley/payload/rope", "Transform3D:scale")
    assert stretch[2] == pytest.approx((hoisting["rope_length"][-1] - 1.4) / (10.0 - 1.4), abs=1e-3)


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


def _red(frame):
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (r > 120) & (g < 80) & (b < 80)  # the container, rgba 0.70 0.15 0.12


def _red_centroid(frame):
    ys, xs = np.nonzero(_red(frame))
    return len(xs), (xs.mean() if len(xs) else np.nan)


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
            "--size", "480x272", "--fps", "10", "--no-charts"]  # with charts the fourth tile is the legend (test_video_charts)
    assert main(argv) == 0
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 11 and frames.shape[1:3] == (272, 480)
    # 3 tiles on a 2x2 grid: the fourth tile stays black, the others are not.
    assert frames[0][136:, 240:].max() == 0 and frames[0][:136, :240].mean() > 20


def test_no_gl_backend_is_a_clear_error(tmp_path):
    runs = [("LQR", _run("lqr", duration=0.2))]
    with pytest.raises(RenderError) as info:
        render_video(tmp_path / "x.mp4", runs, size=(64, 64), backends=("bogus",))
    msg = str(info.value)
    assert "no OpenGL backend" in msg and "bogus" in msg and "\n" not in msg
    assert not list(tmp_path.iterdir())


def test_an_io_error_at_the_end_of_a_render_is_raised_not_rerendered(tmp_path, monkeypatch):
    # The file cannot be put in place (as if its folder vanished): the error
    # must reach the caller, not send the render to a fresh process that
    # would hide it.
    runs = [("LQR", _run("lqr", duration=0.2))]
    real = os.replace

    def vanished(src, dst, *args, **kwargs):
        if str(tmp_path) in str(dst):
            raise FileNotFoundError(2, "No such file or directory", str(dst))
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(os, "replace", vanished)
    spawned = []
    monkeypatch.setattr("crane_mj.media.video._render_in", lambda *a: spawned.append(a))
    with pytest.raises(FileNotFoundError):
        render_video(tmp_path / "x.gif", runs, size=(64, 64), fps=10)
    assert not spawned and not list(tmp_path.iterdir())


def test_importing_the_media_sets_no_gl_backend():
    # Only rendering defaults MUJOCO_GL; importing (and recording) leaves it alone.
    code = ("import os, crane_mj.media.video, crane_mj.media.record, crane_mj.media.plots; "
            "print(os.environ.get('MUJOCO_GL'))")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "None"


def test_unknown_mujoco_gl_from_the_command_line(tmp_path):
    env = {"MUJOCO_GL": "bogus", "PATH": "/usr/bin:/bin"}
    argv = [sys.executable, "-m", "crane_mj", "run", "--quiet", "--set", "sim.duration=1", "--video", str(tmp_path / "v.mp4")]
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "MUJOCO_GL" in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "v.mp4").exists()


@pytest.mark.parametrize("gl", ["osmesa", "bogus"])
@pytest.mark.parametrize("command", [["run", "--quiet", "--set", "sim.duration=1"], ["linearize"]])
def test_commands_that_do_not_render_ignore_the_gl_backend(gl, command, tmp_path):
    # Bug: MUJOCO_GL=osmesa without OSMesa broke every command (MuJoCo loads
    # its backend on import); a run with no video needs none.
    env = {"MUJOCO_GL": gl, "PATH": "/usr/bin:/bin"}
    proc = subprocess.run([sys.executable, "-m", "crane_mj", *command], env=env, capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert proc.returncode == 0 and proc.stderr == ""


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


def _project(model, data, camera, points, width, height):
    """(row, column) pixel of world ``points`` (m) in ``camera``'s image."""
    c = model.camera(camera).id
    rel = (points - data.cam_xpos[c]) @ data.cam_xmat[c].reshape(3, 3)  # camera frame, looking along -z
    f = (height / 2) / np.tan(np.radians(model.cam_fovy[c]) / 2)
    return np.column_stack([height / 2 - f * rel[:, 1] / -rel[:, 2], width / 2 + f * rel[:, 0] / -rel[:, 2]])


def test_hoisting_video_draws_the_rope(hoisting):
    # The hoist's rope is a tendon: drawn only if its path is computed. At
    # 480x368 the follow camera sees it about a pixel wide.
    width, height = 480, 368
    times = [0.0, 2.0, 4.0, 6.0]
    frames = render_frames(hoisting, times, size=(width, height), camera="follow")
    assert frames.shape == (4, height, width, 3)
    model = build_model(hoisting.plant)
    data = mujoco.MjData(model)
    crane = CraneState(model, data)
    for frame, t in zip(frames, times):
        k = int(round(t / 1e-3))
        crane.set_generalized([hoisting[c][k] for c in ("x", "y", "theta_x", "theta_y")] + [0.0] * 4,
                              hoist=hoisting["hoist"][k])
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_camlight(model, data)
        pivot, hook = data.site("pivot").xpos, data.site("hook").xpos
        # The middle of the rope, below the girder in front of its top and the spreader below.
        along = _project(model, data, "follow", np.array([pivot + s * (hook - pivot) for s in np.linspace(0.5, 0.85, 15)]),
                         width, height)
        dark = frame.max(axis=2) < 70  # the rope, rgba 0.1 0.1 0.1; sky and ground are lighter
        hits = [dark[int(r) - 1:int(r) + 2, int(c) - 1:int(c) + 2].any() for r, c in along]
        assert np.mean(hits) > 0.8, t
        assert _red(frame).sum() > 100  # and the container is in view


def test_hoisting_video_shows_the_container_rising(tmp_path, hoisting):
    path = tmp_path / "h.mp4"
    assert render_video(path, [("LQR", hoisting)], size=(320, 176), fps=10, camera="overview") == 61
    frames = iio.imread(path, index=None, plugin="FFMPEG")
    # The container rises by 4 m: its red pixels move up the frame.
    ys = [np.nonzero(_red(f))[0].mean() for f in (frames[0], frames[-1])]
    assert ys[1] < ys[0] - 3


def test_case_figure_takes_trajectories_or_their_signals(tmp_path):
    runs = [(name, _run(name, duration=1.0, reference={"x": 1.0})) for name in ("lqr", "lqr-smc")]
    case_figure(tmp_path / "a.png", runs, "x", "two controllers", window=(0.5, 0.55))
    case_figure(tmp_path / "b.png", {name: axis_signals(tr, "x") for name, tr in runs}, "x", "two", window=(0.5, 0.55))
    assert iio.imread(tmp_path / "a.png").shape == iio.imread(tmp_path / "b.png").shape
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png"]
