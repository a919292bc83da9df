"""The continuous algebraic Riccati equation, solved by scipy and remembered.

``care(A, B, Q, R)`` returns scipy's ``solve_continuous_are`` for the
problem. Importing scipy.linalg costs 0.15-0.25 s, as much as the 30 s
thesis run's whole loop, and a design is the same every time a scenario is
run; so each solution is kept in a file, keyed by the problem's bytes,
numpy's version and scipy's installed files, and read back in later processes without
importing scipy at all.

A file is only ever a memo of scipy's own answer, and is believed only
after a check, with numpy alone, that it is the answer: the same shape, the
Riccati residual A^T P + P A - P B R^-1 B^T P + Q within ``RESIDUAL`` of the
terms' size (scipy's own is ~1e-15; a wrong P leaves a residual of order 1)
and A - B R^-1 B^T P stable. The stabilising solution is unique, so a P
that passes is it; another (a torn or foreign file, the anti-stabilising
solution) is ignored and solved for again.

Where: ``$CRANE_MJ_CACHE`` (a folder; ``off`` to keep nothing), else
``$XDG_CACHE_HOME/crane-mj``, else ``~/.cache/crane-mj``. A folder that
cannot be written only costs the solve: nothing fails for it. Nothing is
ever pruned: a file is ~0.2 kB, one per distinct design (a sweep over
parameters leaves one per case, an upgrade of scipy a new set); delete the
folder at will.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import secrets
from pathlib import Path

import numpy as np

#: Largest Riccati residual, relative to the sum of its terms' norms, that
#: a remembered solution may leave (scipy's own leaves ~1e-15 on the thesis's problems).
RESIDUAL = 1e-9
#: Bumped when the file's layout or the key changes.
FORMAT = 1


def cache_dir() -> Path | None:
    """The folder Riccati solutions are kept in.

    Returns
    -------
    pathlib.Path or None
        ``$CRANE_MJ_CACHE``, else ``$XDG_CACHE_HOME/crane-mj`` or
        ``~/.cache/crane-mj``; None when ``CRANE_MJ_CACHE=off`` (or no home
        directory).
    """
    where = os.environ.get("CRANE_MJ_CACHE", "").strip()
    if where.lower() in ("off", "0", "none", "false", "no"):
        return None
    if where:
        return Path(where).expanduser()
    base = os.environ.get("XDG_CACHE_HOME", "").strip()
    if not base:
        try:
            base = Path.home() / ".cache"
        except RuntimeError:  # no home directory to be found: keep nothing
            return None
    return Path(base) / "crane-mj"


@functools.cache
def _versions() -> str:
    """numpy's version, and scipy's installed files as Python's own bytecode
    cache tells sources apart: path, size and modification time (asking
    importlib.metadata for scipy's version costs 25 ms, importing it 200)."""
    import importlib.util

    spec = importlib.util.find_spec("scipy")
    stamp = []
    if spec is not None and spec.origin:
        for name in ("__init__.py", "version.py"):
            with contextlib.suppress(OSError):
                st = os.stat(Path(spec.origin).with_name(name))
                stamp.append(f"{name} {st.st_size} {st.st_mtime_ns}")
    return f"numpy {np.__version__} scipy {spec.origin if spec else None} {' '.join(stamp)}"


def _key(*arrays) -> str:
    h = hashlib.sha256(f"care {FORMAT} {_versions()}".encode())
    for a in arrays:
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:32]


def is_stabilising_solution(A, B, Q, R, P) -> bool:
    """Whether ``P`` is the CARE's unique stabilising solution.

    Parameters
    ----------
    A, B, Q, R : numpy.ndarray
        The continuous algebraic Riccati equation's matrices.
    P : numpy.ndarray
        The candidate.

    Returns
    -------
    bool
        True where P solves A^T P + P A - P B R^-1 B^T P + Q = 0 (to
        :data:`RESIDUAL`, relative) with A - B R^-1 B^T P stable.
    """
    n = A.shape[0]
    if P.shape != (n, n) or not np.all(np.isfinite(P)):
        return False
    G = B @ np.linalg.solve(R, B.T)
    terms = (A.T @ P, P @ A, P @ G @ P, Q)
    scale = sum(float(np.linalg.norm(t)) for t in terms)
    residual = float(np.linalg.norm(terms[0] + terms[1] - terms[2] + terms[3]))
    if not residual <= RESIDUAL * scale:
        return False
    return bool(np.linalg.eigvals(A - G @ P).real.max() < 0.0)


def care(A, B, Q, R) -> np.ndarray:
    """scipy.linalg.solve_continuous_are(A, B, Q, R), remembered across processes.

    Parameters
    ----------
    A, B, Q, R : array_like
        The continuous algebraic Riccati equation's matrices.

    Returns
    -------
    numpy.ndarray
        P, the stabilising solution (read back from :func:`cache_dir` where a
        checked one is stored).
    """
    A, B, Q, R = (np.ascontiguousarray(np.atleast_2d(np.asarray(m, dtype=float))) for m in (A, B, Q, R))
    folder = cache_dir()
    path = folder / f"care-{_key(A, B, Q, R)}.npy" if folder is not None else None
    if path is not None:
        try:
            P = np.load(path, allow_pickle=False)
            if isinstance(P, np.ndarray) and P.dtype == np.float64 and is_stabilising_solution(A, B, Q, R, P):
                return P
        except Exception:  # noqa: BLE001 - missing, empty, torn, foreign: any file that is not the answer is a miss
            pass
    import scipy.linalg

    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    if path is not None:
        _store(path, P)
    return P


def _store(path: Path, P: np.ndarray) -> None:
    """Write ``P`` to ``path`` (:func:`store_atomically`)."""
    store_atomically(path, ".care", lambda f: np.save(f, P, allow_pickle=False))


def store_atomically(path: Path, prefix: str, write) -> None:
    """A cache file written through a temporary name of this process's own
    (a reader sees all of it or none), created 0644 less the umask as any
    file is (mkstemp's 0600 would make a shared folder's files misses for
    the other users). A cache that cannot be written is left unwritten.

    Parameters
    ----------
    path : Path
        The file.
    prefix : str
        The temporary name's start (``prefix.pid.random`` plus path's suffix).
    write : callable
        ``write(f)`` writes the content to the open binary file ``f``.
    """
    tmp = path.with_name(f"{prefix}.{os.getpid()}.{secrets.token_hex(6)}{path.suffix}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except OSError:
        return  # a cache that cannot be written costs the solve next time, nothing else
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())  # the bytes on disk before the name: a crash leaves no empty file behind it
        os.replace(tmp, path)
    except OSError:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
