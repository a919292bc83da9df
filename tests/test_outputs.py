"""Output paths: only regular files are replaced; symlinks are written
through; FIFOs, devices, sockets and directories are refused in one line;
``-`` is standard output; a results folder is replaced as a whole."""

import json
import os
import socket
import threading
from pathlib import Path

import pytest

from crane_mj import io
from crane_mj.cli import main
from crane_mj.errors import UsageError
from crane_mj.io import atomic_path, staged_folder, write_json, write_text


def _hidden(folder):
    return sorted(p.name for p in Path(folder).iterdir() if p.name.startswith("."))


def _one_line(exc_info):
    text = str(exc_info.value)
    assert text and "\n" not in text
    return text


def test_a_symlink_is_written_through_to_its_target(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    target = elsewhere / "latest.json"
    target.write_text("old\n")
    link = tmp_path / "out.json"
    link.symlink_to(os.path.relpath(target, tmp_path))
    write_json(link, {"a": 1})
    assert link.is_symlink() and json.loads(target.read_text()) == {"a": 1}
    with atomic_path(link) as tmp:  # the binary writers' way: the temporary file beside the target
        assert Path(tmp).parent == elsewhere.resolve() and Path(tmp).suffix == ".json"
        Path(tmp).write_bytes(b"{}\n")
    assert link.is_symlink() and target.read_bytes() == b"{}\n"
    assert _hidden(tmp_path) == [] and _hidden(elsewhere) == []
    # A dangling link gets its target, as a shell redirection would give it.
    dangling = tmp_path / "new.txt"
    dangling.symlink_to("made.txt")
    write_text(dangling, "x")
    assert dangling.is_symlink() and (tmp_path / "made.txt").read_text() == "x"


def test_symlinks_to_what_is_not_a_file_are_refused(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "to-fifo").symlink_to("fifo")
    (tmp_path / "to-dir").symlink_to(".")
    (tmp_path / "loop").symlink_to("loop")
    (tmp_path / "nowhere").symlink_to("missing/x")
    for name, words in (("to-fifo", "FIFO"), ("to-dir", "directory"), ("loop", "loop"), ("nowhere", "does not exist")):
        with pytest.raises(UsageError) as exc:
            write_text(tmp_path / name, "x")
        assert words in _one_line(exc), name
        assert (tmp_path / name).is_symlink()
    assert _hidden(tmp_path) == []


def _in_a_thread(fn, timeout=5.0):
    """fn's exception, or a failure if it blocks (a FIFO opened for writing waits for a reader)."""
    box = {}

    def target():
        try:
            fn()
        except BaseException as exc:  # noqa: BLE001
            box["exc"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(timeout)
    assert not t.is_alive(), "blocked"
    return box.get("exc")


def test_fifo_socket_device_and_directory_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(tmp_path / "sock"))
    (tmp_path / "dir").mkdir()
    try:
        for path, words in ((fifo, "FIFO"), (tmp_path / "sock", "socket"), (Path(os.devnull), "device"),
                            (tmp_path / "dir", "directory")):
            for write in (lambda: write_text(path, "x"), lambda: write_json(path, {}), lambda: atomic_path(path).__enter__()):
                exc = _in_a_thread(write)
                assert isinstance(exc, UsageError) and words in str(exc) and "\n" not in str(exc), (path, exc)
    finally:
        sock.close()
    assert fifo.is_fifo() and (tmp_path / "dir").is_dir()
    assert _hidden(tmp_path) == []


def test_a_directory_at_an_output_path_is_refused_by_the_command(tmp_path, capsys):
    (tmp_path / "d").mkdir()
    assert main(["run", "--quiet", "--json", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "directory" in err[0]


def test_a_file_in_the_way_of_the_parent_is_one_line(tmp_path):
    (tmp_path / "afile").write_text("x")
    for path in (tmp_path / "afile" / "x.json", tmp_path / "afile" / "sub" / "x.json"):
        with pytest.raises(UsageError) as exc:
            write_json(path, {})
        assert "afile is a file, not a directory" in _one_line(exc)
    with pytest.raises(UsageError) as exc:
        with staged_folder(tmp_path / "afile" / "results"):
            pass
    assert "afile is a file" in _one_line(exc)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_dash_and_dev_stdout_write_to_stdout(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_json("-", {"a": 1})
    assert json.loads(capsys.readouterr().out) == {"a": 1}
    write_text("/dev/stdout", "hello\n")
    assert capsys.readouterr().out == "hello\n"
    with atomic_path("-") as tmp:  # a writer that wants a file name (np.savetxt for --csv)
        Path(tmp).write_text("t,x\n0,1\n")
    assert capsys.readouterr().out == "t,x\n0,1\n"
    assert not Path("-").exists() and list(tmp_path.iterdir()) == []
    # The command: only the JSON on stdout with --quiet.
    assert main(["run", "--quiet", "--json", "-", "--set", "sim.duration=0.2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "metrics" in json.dumps(out) and list(tmp_path.iterdir()) == []


# -- a folder of results --------------------------------------------------------

def _fill(stage, **files):
    for name, text in files.items():
        (stage / name).write_text(text)


def test_a_results_folder_is_swapped_in_whole_and_keeps_what_is_not_ours(tmp_path):
    out = tmp_path / "results"
    with staged_folder(out) as stage:
        assert stage.parent == tmp_path and stage.name.startswith(".")
        _fill(stage, **{"report.md": "1", "metrics.json": "1"})
    assert sorted(os.listdir(out)) == ["metrics.json", "report.md"]
    (out / "compare").mkdir()  # another command's results inside
    (out / "compare" / "report.md").write_text("compare")
    (out / "notes.txt").write_text("mine")
    inode = os.stat(out / "compare").st_ino
    with staged_folder(out, names=("report.md", "metrics.json")) as stage:
        _fill(stage, **{"report.md": "2", "metrics.json": "2"})
        assert (out / "report.md").read_text() == "1"  # nothing replaced before the end
    assert (out / "report.md").read_text() == "2" and (out / "metrics.json").read_text() == "2"
    assert (out / "notes.txt").read_text() == "mine" and (out / "compare" / "report.md").read_text() == "compare"
    assert os.stat(out / "compare").st_ino == inode  # moved, not copied
    assert _hidden(tmp_path) == [] and _hidden(out) == []


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_a_failed_run_leaves_the_old_folder_as_it_was(tmp_path, error):
    out = tmp_path / "results"
    out.mkdir()
    _fill(out, **{"report.md": "old", "metrics.json": "old"})
    with pytest.raises(error):
        with staged_folder(out) as stage:
            _fill(stage, **{"report.md": "new"})
            raise error
    assert {p.name: p.read_text() for p in out.iterdir()} == {"report.md": "old", "metrics.json": "old"}
    assert _hidden(tmp_path) == []
    with pytest.raises(RuntimeError):  # a folder it had to create goes again
        with staged_folder(tmp_path / "a" / "b" / "results"):
            raise RuntimeError
    assert not (tmp_path / "a").exists()


def test_the_swap_without_an_atomic_exchange(tmp_path, monkeypatch):
    monkeypatch.setattr(io, "_exchange", lambda a, b: False)
    out = tmp_path / "results"
    out.mkdir()
    _fill(out, **{"report.md": "old", "keep.txt": "k"})
    with staged_folder(out) as stage:
        _fill(stage, **{"report.md": "new"})
    assert {p.name: p.read_text() for p in out.iterdir()} == {"report.md": "new", "keep.txt": "k"}
    assert _hidden(tmp_path) == []


def test_a_symlinked_folder_or_the_current_directory_stays_in_place(tmp_path, monkeypatch):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to("real")
    with staged_folder(tmp_path / "link") as stage:
        _fill(stage, **{"report.md": "via link"})
    assert (tmp_path / "link").is_symlink() and (real / "report.md").read_text() == "via link"
    # Inside the folder (``--out .``): files renamed in one by one, the folder itself kept.
    monkeypatch.chdir(real)
    inode = os.stat(real).st_ino
    with staged_folder(".") as stage:
        assert stage.parent == real
        _fill(stage, **{"report.md": "here"})
    assert os.stat(real).st_ino == inode and (real / "report.md").read_text() == "here"
    assert _hidden(real) == [] and _hidden(tmp_path) == []


def test_an_output_in_the_folder_that_is_not_a_file_refuses_the_run(tmp_path, capsys):
    out = tmp_path / "results"
    out.mkdir()
    (tmp_path / "mine.md").write_text("mine")
    (out / "report.md").symlink_to(tmp_path / "mine.md")
    # Refused before anything runs: the swap would replace the link with a file.
    assert main(["reproduce", "--out", str(out), "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "report.md is a symlink" in err[0]
    assert (out / "report.md").is_symlink() and (tmp_path / "mine.md").read_text() == "mine"
    assert _hidden(tmp_path) == []


def test_the_exchange_is_atomic_where_the_system_has_it(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "x").write_text("a")
    if not io._exchange(a, b):
        pytest.skip("no renameat2 RENAME_EXCHANGE here")
    assert (b / "x").read_text() == "a" and not (a / "x").exists()
