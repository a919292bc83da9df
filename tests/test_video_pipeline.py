"""The video pipeline: frames rendered on the caller's thread, finished and
encoded on a worker, in reused slots. The frames must be those of a
straightforward sequential render, and a failure on either side must end
the other, leave no file and reach the caller as one line."""

from __future__ import annotations

import threading

import imageio.v3 as iio
import numpy as np
import pytest

from crane_mj.cli import main
from crane_mj.errors import UsageError
from crane_mj.media import charts as strip
from crane_mj.media import video
from crane_mj.media.encode import SLOTS, EncodeError, FrameEncoder
from crane_mj.scenario import load_scenario
from crane_mj.sim import run_scenario

FPS = 10.0


@pytest.fixture(scope="module")
def runs():
    """1.5 s (16 frames at 10 fps, more than the slots in flight) of three controllers."""
    base = load_scenario(None, ["sim.duration=1.5", "reference.x=2", "reference.y=1"])
    return [(name, run_scenario(base.with_controller(name))) for name in ("lqr", "lqr-smc", "smc-boundary")]


def _sequential(runs, size, charts, trace):
    """The frames as a plain loop makes them: every tile rendered, captioned and
    charted in turn, then copied into a fresh canvas (the code before the pipeline)."""
    width, height = size
    cols, rows, tw, th = video.tile_grid(len(runs), width, height)
    scenes = video._scenes(runs, tw, th, "follow", charts=charts, trace=trace)
    legend = None
    if charts and len(runs) < cols * rows:
        legend = strip.legend_tile(tw, th, strip.shared_scales([traj for _, traj in runs]), trace=trace)
    indices = [video.frame_indices(scene.traj.t, FPS) for scene in scenes]
    frames = []
    try:
        for i in range(min(len(idx) for idx in indices)):
            if len(scenes) == 1:
                frames.append(scenes[0].frame(indices[0][i]).copy())
                continue
            canvas = np.zeros((height, width, 3), np.uint8)
            if legend is not None:
                r, c = divmod(len(scenes), cols)
                canvas[r * th:(r + 1) * th, c * tw:(c + 1) * tw] = legend
            for j, (scene, idx) in enumerate(zip(scenes, indices)):
                r, c = divmod(j, cols)
                canvas[r * th:(r + 1) * th, c * tw:(c + 1) * tw] = scene.frame(idx[i])
            frames.append(canvas)
    finally:
        for scene in scenes:
            scene.close()
    return np.stack(frames)


class _Recorder:
    """A writer that keeps a copy of every frame it is given (and can fail)."""

    def __init__(self, path=None, fps=None, fail_at=None, fail_on_close=False, error=None):
        self.frames, self.closed, self.fail_at, self.fail_on_close = [], False, fail_at, fail_on_close
        self.error = error or OSError(28, "No space left on device")
        self.threads = set()

    def append_data(self, frame):
        self.threads.add(threading.current_thread().name)
        if len(self.frames) == self.fail_at:
            raise self.error
        self.frames.append(np.array(frame))

    def close(self):
        self.closed = True
        if self.fail_on_close:
            raise self.error


def _encoder_threads():
    return [t for t in threading.enumerate() if t.name == "crane-mj video encoder"]


@pytest.mark.parametrize("n, size, charts, trace", [
    (1, (160, 96), False, False),  # one tile: the frame is the slot itself
    (1, (160, 96), True, True),  # with its chart and path, drawn on the worker
    (3, (336, 208), True, False),  # 2 x 2 tiles of 160 x 96, the legend in the fourth, drawn once into each slot
])
def test_frames_are_those_of_a_sequential_render(runs, monkeypatch, tmp_path, n, size, charts, trace):
    expected = _sequential(runs[:n], size, charts, trace)
    assert len(expected) == 16 > SLOTS  # every slot is reused
    recorders = []
    monkeypatch.setattr(video, "open_writer", lambda path, fps: recorders.append(_Recorder()) or recorders[-1])
    frames = video.render_video(tmp_path / "v.mp4", runs[:n], size=size, fps=FPS, charts=charts, trace=trace)
    (rec,) = recorders
    assert frames == len(rec.frames) == len(expected)
    # Exactly equal: the same renderer calls on the same state; nothing is
    # left over from a slot's previous frame.
    assert np.array_equal(np.stack(rec.frames), expected)
    assert rec.threads == {"crane-mj video encoder"} and rec.closed and not _encoder_threads()


def test_the_mp4_decodes_to_the_sequential_frames_encoded(runs, tmp_path):
    # Through the real encoder: the pipeline's file decodes to the frames of
    # the sequential render, encoded one after another with the same settings
    # (x264 is deterministic: the same input makes the same stream).
    expected = _sequential(runs[:1], (160, 96), True, False)
    reference = tmp_path / "ref.mp4"
    writer = video.open_writer(reference, FPS)
    for frame in expected:
        writer.append_data(frame)
    writer.close()
    path = tmp_path / "v.mp4"
    assert video.render_video(path, runs[:1], size=(160, 96), fps=FPS) == len(expected)
    decoded = iio.imread(path, index=None, plugin="FFMPEG")
    assert decoded.shape == expected.shape
    assert np.array_equal(decoded, iio.imread(reference, index=None, plugin="FFMPEG"))
    # and the lossy stream is near the frames themselves (yuv420p, crf 15)
    assert np.abs(decoded.astype(int) - expected.astype(int)).mean() < 6


def test_a_gif_keeps_every_frame_not_the_last_slot(runs, tmp_path):
    # The GIF writer keeps every frame until it closes: were they views of
    # the reused slots, they would all show the last frames.
    path = tmp_path / "v.gif"
    assert video.render_video(path, runs[:1], size=(160, 96), fps=FPS, charts=False) == 16
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 16
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1.0  # the caption's time and the crane moved
    assert len({frame.tobytes() for frame in frames}) == 16


@pytest.mark.parametrize("fail_on_close", [False, True])
def test_a_failing_encoder_is_one_line_and_leaves_no_file(runs, monkeypatch, tmp_path, fail_on_close):
    error = OSError(32, "Broken pipe\n\nFFMPEG COMMAND:\nffmpeg -y ...\n\nFFMPEG STDERR OUTPUT:\n")  # as imageio-ffmpeg's
    rec = _Recorder(fail_at=None if fail_on_close else 5, fail_on_close=fail_on_close, error=error)
    monkeypatch.setattr(video, "open_writer", lambda path, fps: rec)
    with pytest.raises(EncodeError) as info:
        video.render_video(tmp_path / "v.mp4", runs[:1], size=(160, 96), fps=FPS)
    assert isinstance(info.value, UsageError) and "\n" not in str(info.value) and "Broken pipe" in str(info.value)
    assert rec.closed and not _encoder_threads()
    assert not list(tmp_path.iterdir())  # neither the video nor its temporary file


def test_a_failing_encoder_stops_the_renderer(runs, monkeypatch, tmp_path):
    # The renderer learns of the failure within the slots in flight, not at the end.
    rendered = []
    real = video._Scene.render
    monkeypatch.setattr(video._Scene, "render", lambda self, k, tile: rendered.append(k) or real(self, k, tile))
    monkeypatch.setattr(video, "open_writer", lambda path, fps: _Recorder(fail_at=2))
    with pytest.raises(EncodeError):
        video.render_video(tmp_path / "v.mp4", runs[:1], size=(160, 96), fps=FPS)
    assert len(rendered) <= 2 + SLOTS + 1


def test_a_failing_encoder_on_the_command_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(video, "open_writer", lambda path, fps: _Recorder(fail_at=3))
    argv = ["run", "--quiet", "--set", "sim.duration=1", "--video", str(tmp_path / "v.mp4"), "--size", "160x96"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("crane-mj: error: encoding the video failed: ") and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("error", [KeyboardInterrupt, RuntimeError])
def test_an_error_while_rendering_ends_the_encoder(runs, monkeypatch, tmp_path, error):
    real = video._Scene.render

    def render(self, k, tile):
        if k > 500:  # past 0.5 s: a few frames already with the encoder
            raise error("stop")
        real(self, k, tile)

    monkeypatch.setattr(video._Scene, "render", render)
    recorders = []
    monkeypatch.setattr(video, "open_writer", lambda path, fps: recorders.append(_Recorder()) or recorders[-1])
    with pytest.raises(error):
        video.render_video(tmp_path / "v.mp4", runs[:1], size=(160, 96), fps=FPS)
    (rec,) = recorders
    assert rec.closed and not _encoder_threads() and len(rec.frames) <= 6
    assert not list(tmp_path.iterdir())


def test_an_interrupted_render_ends_ffmpeg_too(runs, monkeypatch, tmp_path):
    # With the real writer: the encoder subprocess is closed, the partial file removed.
    real = video._Scene.render
    monkeypatch.setattr(video._Scene, "render",
                        lambda self, k, tile: (_ for _ in ()).throw(KeyboardInterrupt) if k > 500 else real(self, k, tile))
    writers = []
    real_open = video.open_writer
    monkeypatch.setattr(video, "open_writer", lambda path, fps: writers.append(real_open(path, fps)) or writers[-1])
    with pytest.raises(KeyboardInterrupt):
        video.render_video(tmp_path / "v.mp4", runs[:1], size=(160, 96), fps=FPS)
    assert writers[0].closed and not _encoder_threads()
    assert not list(tmp_path.iterdir())


def test_the_encoder_finishes_frames_in_order_on_its_thread():
    slots = [np.zeros(4, np.uint8) for _ in range(SLOTS)]
    seen = []

    def finish(slot, i):
        seen.append((i, threading.current_thread().name))
        return slot + i

    rec = _Recorder()
    with FrameEncoder(rec, slots, finish) as enc:
        for i in range(20):
            slot = enc.slot()
            slot[:] = 2 * i
            enc.submit(slot, i)
    assert [i for i, _ in seen] == list(range(20)) and {name for _, name in seen} == {"crane-mj video encoder"}
    assert [int(f[0]) for f in rec.frames] == [3 * i for i in range(20)] and rec.closed


def test_a_finish_that_fails_reaches_a_waiting_caller():
    # The caller waits for a free slot while the worker dies: it must be woken, not hang.
    # A frame that fails to draw (captions, charts) is a bug: its own exception, not an encoder's one line.
    rec = _Recorder()
    gate = threading.Event()

    def finish(slot, i):
        gate.wait(5)
        raise ValueError("bad frame\nsecond line")

    enc = FrameEncoder(rec, [np.zeros(1)], finish)
    enc.submit(enc.slot(), 0)
    raised = []

    def wait_for_a_slot():  # the only slot is with the worker
        try:
            enc.slot()
        except ValueError as exc:
            raised.append((type(exc), str(exc)))

    caller = threading.Thread(target=wait_for_a_slot, daemon=True)
    caller.start()
    gate.set()
    caller.join(10)  # a hang fails the test instead of stalling it
    assert not caller.is_alive() and raised == [(ValueError, "bad frame\nsecond line")]
    enc.abort()
    assert rec.closed and not _encoder_threads()
