"""Whole-or-nothing outputs.

A file is written under a temporary name beside it and renamed into place
(``atomic_path``); a folder of results is filled as a hidden sibling and
swapped in as a whole at the end (``staged_folder``), so that a failed or
interrupted run leaves the previous results as they were.

Only regular files are ever replaced. A symlink is written through: the
temporary file goes beside the link's target and is renamed onto the target,
so the link survives and points at the new contents, as an editor or a shell
redirection would leave it. A directory, FIFO, socket or device at the path is
refused with a UsageError, without opening it (a FIFO would block). ``-`` and
``/dev/stdout`` mean standard output.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import re
import shutil
import signal
import stat
import sys
import tempfile
import threading
from pathlib import Path

from .errors import UsageError, warn

STDOUT = ("-", "/dev/stdout")


# -- our temporary names, and the stale ones a killed run left -----------------

def _host_tag() -> str:
    import hashlib
    import socket

    return hashlib.sha1(socket.gethostname().encode()).hexdigest()[:6]


_HOST = _host_tag()
_TAG = re.compile(r"cmj([0-9a-f]{6})p([0-9]+)\.")


def temp_tag() -> str:
    """The part of our temporary names that says whose they are: this host
    and this process (``cmj<host>p<pid>``), so that a later run can tell a
    stale one (its process gone, after ``kill -9``) from one in use."""
    return f"cmj{_HOST}p{os.getpid()}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # another user's process (or a number no pid can be): not ours to judge
    return True


def remove_stale(folder, prefix: str, suffix: str = "") -> list[str]:
    """Remove what a killed run of ours left in a folder.

    Entries named ``prefix + temp_tag() + "." ... + suffix`` of this host whose
    process is gone (a file, or a staging folder with its contents) go; another
    host's or a live process's are kept; so is anything not so named.

    Parameters
    ----------
    folder : str or os.PathLike
        Where to look.
    prefix : str
        The names' start before :func:`temp_tag`.
    suffix : str
        Their end.

    Returns
    -------
    list of str
        The names removed.
    """
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        name = entry.name
        if not name.startswith(prefix) or not name.endswith(suffix):
            continue
        m = _TAG.match(name, len(prefix))
        if m is None or m.group(1) != _HOST or _alive(int(m.group(2))):
            continue
        try:
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path)
            else:
                os.unlink(entry.path)
            removed.append(name)
        except OSError:
            pass
    return removed


@contextlib.contextmanager
def naming(path, *, temp=None):
    """Inside, an OSError that names no file (a full disk's ENOSPC raised by
    a write) or names the temporary file ``temp`` is raised again naming
    ``path``, the output the user asked for.

    Parameters
    ----------
    path : str or os.PathLike
        The output the user asked for.
    temp : str, os.PathLike or None
        Its temporary file.
    """
    try:
        yield
    except OSError as exc:
        if exc.errno is not None and (exc.filename is None or (temp is not None and os.fspath(exc.filename) == os.fspath(temp))):
            raise type(exc)(exc.errno, exc.strerror, os.fspath(path)) from exc
        raise


def is_stdout(path) -> bool:
    """Whether a path names standard output.

    Parameters
    ----------
    path : str or os.PathLike
        ``-`` and ``/dev/stdout`` do (never replaced, written to).

    Returns
    -------
    bool
    """
    return os.fspath(path) in STDOUT


def _what(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "not a regular file"


def output_target(path) -> Path:
    """The file that writing ``path`` replaces.

    Parameters
    ----------
    path : str or os.PathLike
        The output.

    Returns
    -------
    pathlib.Path
        ``path`` itself, or a symlink's target (followed to the end).

    Raises
    ------
    crane_mj.errors.UsageError
        In one line, where that is anything but a regular file or a name not
        taken yet.
    """
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return path
    except NotADirectoryError:
        return path  # a file where a folder should be: the parent check says so
    if not stat.S_ISLNK(st.st_mode):
        if not stat.S_ISREG(st.st_mode):
            raise UsageError(f"output {path} is {_what(st.st_mode)}, not a regular file")
        return path
    target = Path(os.path.realpath(path))
    try:
        st = os.stat(path)
    except FileNotFoundError:  # a dangling link: create its target, as a shell redirection would
        if not target.parent.is_dir():
            raise UsageError(f"output {path} is a symlink to {target}, in a folder that does not exist") from None
        return target
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise UsageError(f"output {path} is a symlink loop") from None
        raise
    if not stat.S_ISREG(st.st_mode):
        raise UsageError(f"output {path} is a symlink to {target}, which is {_what(st.st_mode)}, not a regular file")
    return target


def _make_folder(folder: Path, output) -> list[Path]:
    """Create ``folder`` and its missing parents; return those created, outermost first.
    UsageError where a file is in the way."""
    missing = []
    p = folder
    while not os.path.lexists(p) and p != p.parent:
        missing.append(p)
        p = p.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        blocker = folder
        while not os.path.lexists(blocker) and blocker != blocker.parent:
            blocker = blocker.parent
        raise UsageError(f"output {output}: {blocker} is a file, not a directory") from None
    return missing[::-1]


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _copy_to_stdout(tmp: Path) -> None:
    data = tmp.read_bytes()
    out = sys.stdout
    out.flush()
    buf = getattr(out, "buffer", None)
    if buf is not None:
        buf.write(data)
        buf.flush()
    else:
        out.write(data.decode("utf-8", "replace"))
        out.flush()


@contextlib.contextmanager
def atomic_path(path: os.PathLike | str, *, _in_set: bool = False):
    """Yield a temporary path beside ``path``; rename it to ``path`` on success.

    The temporary name keeps the suffix, so writers that choose a format by
    extension (imageio, matplotlib, rerun) see the real one. Through a symlink
    the file replaced is the link's target; ``-`` (or ``/dev/stdout``) copies
    what was written to standard output.

    Parameters
    ----------
    path : str or os.PathLike
        The output.

    Yields
    ------
    pathlib.Path
        The temporary path to write.

    Raises
    ------
    crane_mj.errors.UsageError
        Where ``path`` is not a regular file or a free name
        (:func:`output_target`).
    """
    if is_stdout(path):
        with tempfile.TemporaryDirectory(prefix="crane-mj-stdout.") as tmpdir:
            tmp = Path(tmpdir) / "stdout"
            yield tmp
            _copy_to_stdout(tmp)
        return
    target = output_target(path)
    _make_folder(target.parent, path)
    remove_stale(target.parent, f".{target.stem}.", target.suffix)
    tmp = None
    try:
        with signals_deferred():  # an interrupt after mkstemp, before tmp is set, would leave it behind
            try:
                fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}.{temp_tag()}.", suffix=target.suffix, dir=target.parent)
            except OSError as exc:  # name the output, not the temporary file
                raise OSError(exc.errno, exc.strerror, os.fspath(path)) from None
            os.close(fd)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 would make results private
        # An error naming no file (a full disk) names the output; in a set, only
        # one naming this temporary file (the set's writer names the rest).
        with naming(path, temp=tmp) if not _in_set else _naming_temp(path, tmp):
            yield Path(tmp)
        if output_target(path) != target:  # replaced by something else while it was written
            raise UsageError(f"output {path} changed while it was written")
        os.replace(tmp, target)
    except BaseException:
        if tmp is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        raise


@contextlib.contextmanager
def output_set(*paths):
    """Temporary paths for a set of outputs (None left out), renamed into
    place together once the block has written them all: if any writer fails,
    none of the set's files appear. An error that names no file cannot be
    told to one output of the set: wrap each writer in :func:`naming`.

    Parameters
    ----------
    *paths : str, os.PathLike or None
        The outputs.

    Yields
    ------
    list
        Their temporary paths (None where a path is None), in order.
    """
    with contextlib.ExitStack() as stack:
        # Each atomic_path renames as its context exits, after the whole block.
        yield [None if p is None else stack.enter_context(atomic_path(p, _in_set=True)) for p in paths]


@contextlib.contextmanager
def _naming_temp(path, tmp):
    try:
        yield
    except OSError as exc:
        if exc.errno is not None and exc.filename is not None and os.fspath(exc.filename) == os.fspath(tmp):
            raise type(exc)(exc.errno, exc.strerror, os.fspath(path)) from exc
        raise


def write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all (:func:`atomic_path`).

    Parameters
    ----------
    path : str or os.PathLike
        The file (``-``: standard output).
    text : str
        UTF-8.
    """
    if is_stdout(path):
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")


def write_json(path, obj) -> None:
    """Write ``obj`` as indented JSON to ``path`` whole or not at all.

    Parameters
    ----------
    path : str or os.PathLike
        The file (``-``: standard output).
    obj : object
        JSON-serialisable (NaN and infinities refused).
    """
    write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


# -- signals -------------------------------------------------------------------

class signals_deferred:
    """Hold SIGINT and SIGTERM inside (``with signals_deferred() as held:``),
    then act on the first that came, through the handler that was there.

    For the renames and removals that must not stop halfway, and for waits
    inside library code where an exception raised by a signal handler could
    leave a lock taken: ``held.take()`` returns (and forgets) what came, so
    that the code inside can stop at a point of its choosing. Python runs
    signal handlers in the main thread only: elsewhere there is nothing to hold.
    A signal that the process ignores stays ignored.
    """

    def __init__(self, signums=(signal.SIGINT, signal.SIGTERM)):
        self.signums = signums
        self.caught: list[int] = []
        self.old: dict = {}
        self.done = False

    def _hold(self, signum, frame):
        if self.done:  # came while the handlers were being put back: this one's turn now
            signal.signal(signum, self.old[signum])
            self._dispatch(signum)
        else:
            self.caught.append(signum)

    def _dispatch(self, signum):
        handler = self.old[signum]
        if callable(handler):
            handler(signum, None)
        else:  # SIG_DFL: the default action, now that the work is consistent
            signal.raise_signal(signum)

    def take(self) -> list[int]:
        """What came while held, forgotten here.

        Returns
        -------
        list of int
            The signal numbers, in order.
        """
        caught, self.caught = self.caught, []
        return caught

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for signum in self.signums:
                handler = signal.getsignal(signum)
                if handler is None or handler is signal.SIG_IGN:
                    continue
                self.old[signum] = handler
                signal.signal(signum, self._hold)
        return self

    def __exit__(self, *exc):
        self.done = True
        for signum, handler in self.old.items():
            signal.signal(signum, handler)
        caught = self.take()
        if caught:
            self._dispatch(caught[0])
        return False


# -- folders -------------------------------------------------------------------

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):  # old kernel, or a file system without it
        return False
    raise OSError(err, os.strerror(err), os.fspath(b))


def _check_entries(folder: Path, names, output) -> None:
    for name in names:
        with contextlib.suppress(FileNotFoundError, NotADirectoryError):
            mode = os.lstat(folder / name).st_mode
            if not stat.S_ISREG(mode):
                what = "a symlink" if stat.S_ISLNK(mode) else _what(mode)
                raise UsageError(f"output {Path(output) / name} is {what}; the results folder is replaced as a whole, "
                                 "so only regular files can be there")


def _contains_cwd(folder: Path) -> bool:
    try:
        cwd = os.path.realpath(os.getcwd())
    except OSError:
        return False
    return cwd == os.fspath(folder) or cwd.startswith(os.fspath(folder).rstrip(os.sep) + os.sep)


def _move_files(stage: Path, target: Path) -> None:
    """The fallback commit: each file renamed into the existing folder."""
    for name in sorted(os.listdir(stage)):
        os.replace(stage / name, target / name)


def _swap_in(stage: Path, target: Path, output) -> None:
    if not os.path.lexists(target):
        try:
            os.rename(stage, target)
            return
        except OSError:
            if not target.is_dir():
                raise
    staged = set(os.listdir(stage))
    _check_entries(target, staged, output)
    # What the folder holds besides this run's files (another command's results,
    # the user's notes) moves over into the new folder after the swap. A folder
    # among them that we may not move (not ours to write) rules the swap out.
    others = sorted(set(os.listdir(target)) - staged)
    if any((target / n).is_dir() and not os.path.islink(target / n) and not os.access(target / n, os.W_OK) for n in others):
        _move_files(stage, target)
        stage.rmdir()
        return
    os.chmod(stage, stat.S_IMODE(os.stat(target).st_mode))
    try:
        if _exchange(stage, target):
            old = stage
        else:
            old = stage.with_name(stage.name + ".old")
            os.rename(target, old)
            try:
                os.rename(stage, target)
            except BaseException:
                os.rename(old, target)
                raise
    except OSError:  # the folder cannot be renamed after all: replace file by file
        _move_files(stage, target)
        stage.rmdir()
        return
    stranded = []
    for name in others:
        try:
            os.rename(old / name, target / name)
        except OSError:
            stranded.append(name)
    if stranded:  # never deleted: say where they are
        warn(f"could not move {', '.join(stranded)} into the new {output}; left in {old}")
    else:
        shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def _naming_stage(stage: Path, output):
    """An OSError naming a file in the hidden stage names it in ``output``;
    one naming no file names ``output``."""
    try:
        yield
    except OSError as exc:
        if exc.errno is None:
            raise
        name = None if exc.filename is None else os.fspath(exc.filename)
        if name is None:
            raise type(exc)(exc.errno, exc.strerror, os.fspath(output)) from exc
        if name == os.fspath(stage) or name.startswith(os.fspath(stage) + os.sep):
            raise type(exc)(exc.errno, exc.strerror, os.fspath(Path(output) / os.path.relpath(name, stage))) from exc
        raise


@contextlib.contextmanager
def staged_folder(path, names=()):
    """Yield an empty hidden folder beside ``path`` to write a set of results into.

    On success it takes ``path``'s place as a whole (an atomic exchange where
    the system has one), keeping whatever else the old folder held; on any
    exception or interrupt it is removed and ``path`` is left as it was, with
    no half-filled mix of old and new files. ``names`` are the files the run
    will write: where one of them exists as anything but a regular file the
    run is refused before it starts.

    Where ``path`` cannot be renamed (the current directory or one above it, a
    mount point, a parent we may not write), the stage goes inside ``path``
    and the files are renamed in one by one at the end.

    Parameters
    ----------
    path : str or os.PathLike
        The results folder.
    names : iterable of str
        The files the run will write.

    Yields
    ------
    pathlib.Path
        The stage to write into.

    Raises
    ------
    crane_mj.errors.UsageError
        Where ``path`` is not a folder, or one of ``names`` in it is not a
        regular file.
    """
    output = path
    target = Path(os.path.realpath(path))  # a symlinked results folder: swap its target, keep the link
    if os.path.lexists(target) and not target.is_dir():
        raise UsageError(f"output {output} is not a directory")
    created = _make_folder(target.parent, output)
    in_place = target.is_dir() and (os.path.ismount(target) or _contains_cwd(target)
                                    or not os.access(target.parent, os.W_OK | os.X_OK))
    if target.is_dir():
        _check_entries(target, names, output)
    home = target if in_place else target.parent
    remove_stale(home, f".{target.name}.", ".tmp")
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.{temp_tag()}.", suffix=".tmp", dir=home))
    committed = False
    try:
        os.chmod(stage, 0o777 & ~_umask())
        with _naming_stage(stage, output):
            yield stage
        with signals_deferred():  # a signal now waits for the folder to be whole again
            if in_place:
                _check_entries(target, os.listdir(stage), output)
                _move_files(stage, target)
                stage.rmdir()
            else:
                _swap_in(stage, target, output)
            committed = True
    except BaseException:
        if committed:  # interrupted just after: the new results stand
            raise
        with signals_deferred():
            shutil.rmtree(stage, ignore_errors=True)
            for folder in reversed(created):
                with contextlib.suppress(OSError):
                    folder.rmdir()
        raise
