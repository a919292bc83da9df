"""Solved moves remembered across processes (crane_mj.sim.ocp's IPOPT answers).

A move's optimal-control solve costs seconds (4-8 CPU s the first time a
process meets its problem's structure, about 1 s after that), and the same
scenario's move is the same problem every time it is run: a command run
twice, a sweep resumed, the test suite's processes planning realistic.toml.
So each solution is kept in a file keyed by everything that decides it: the
problem's numbers (:class:`~crane_mj.sim.ocp.AxisOCP`, exactly), the grid's
intervals, every initial guess's values on that grid, the source of the
solver and of the rope's pieces (ocp.py, profiles.py: an edit is a new key),
CasADi's, numpy's and crane-mj's versions.

A file keeps only the solver's answer (node times, held commands, the
objective's optimum); the fine re-integration, the end and the end sway are
computed from it by the same code as after a solve, so a hit returns what
the solve returned. A file is believed only after a check that it is a
move of this problem: the shapes, finite numbers, the commands within the
force bound and the re-integrated move ending at the goal within the
plan's end-sway tolerance; any other (torn, foreign) is ignored and the
move solved again.

Where: the Riccati cache's folder (crane_mj.controllers.riccati.cache_dir:
``$CRANE_MJ_CACHE``, ``off`` to keep nothing; else the user's cache
folder). A folder that cannot be written costs the solve next time, nothing
else. A file is a few kB, one per distinct move.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
from pathlib import Path

import numpy as np

from ..controllers.riccati import cache_dir, store_atomically

#: Bumped when the file's layout or the key changes.
FORMAT = 1
#: How far (relative) a remembered command may pass the force bound: IPOPT
#: relaxes its bounds by its bound_relax_factor, 1e-8 of the scaled command
#: (measured 9.5e-9 over on realistic.toml's x move); 10x that.
BOUND_SLACK = 1e-7


@functools.cache
def _code() -> str:
    """The solver's and the rope pieces' source, and the versions that decide an answer."""
    import casadi

    from ..version import release

    h = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for name in ("ocp.py", "profiles.py"):
        h.update((here / name).read_bytes())
    return f"{h.hexdigest()} casadi {casadi.__version__} numpy {np.__version__} crane-mj {release()}"


def key(p, intervals: int, guesses) -> str | None:
    """The cache key of solving ``p`` on ``intervals`` from ``guesses``
    (each evaluated on its own grid as the solve evaluates it), or None
    where nothing is kept."""
    if cache_dir() is None:
        return None
    h = hashlib.sha256(f"ocp {FORMAT} {_code()} {dataclasses.astuple(p)!r} {int(intervals)}".encode())
    for g in guesses:
        t = np.linspace(0.0, g.duration, intervals + 1)
        states, command = g(t)
        h.update(repr(float(g.duration)).encode())
        for a in (np.asarray(states, dtype=float), np.asarray(command, dtype=float)):
            h.update(repr(a.shape).encode())
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:32]


def _path(k: str) -> Path | None:
    folder = cache_dir()
    return None if folder is None else folder / f"ocp-{k}.npz"


def load(k: str | None, p):
    """The remembered answer (t_nodes s, commands N, optimum s) of key ``k``,
    or None (none kept, or not one of ``p``'s force bound: the caller checks
    that it arrives)."""
    path = _path(k) if k else None
    if path is None:
        return None
    try:
        with np.load(path, allow_pickle=False) as f:
            t_nodes, command, optimum = f["t_nodes"], f["command"], f["optimum"]
        ok = (t_nodes.dtype == command.dtype == np.float64 and t_nodes.ndim == command.ndim == 1
              and len(t_nodes) == len(command) + 1 and optimum.shape == () and np.all(np.isfinite(t_nodes))
              and np.all(np.isfinite(command)) and np.all(np.diff(t_nodes) > 0) and t_nodes[0] == 0.0
              and np.abs(command).max() <= p.force_limit * (1.0 + BOUND_SLACK))
    except Exception:  # noqa: BLE001 - missing, empty, torn, foreign: any file that is not an answer is a miss
        return None
    if not ok:
        return None
    return t_nodes, command, float(optimum)


def store(k: str | None, t_nodes, command, optimum: float) -> None:
    """Keep an answer under ``k``, through a temporary name of this
    process's own (a reader sees all of it or none), mode 0644 less the umask."""
    path = _path(k) if k else None
    if path is None:
        return
    arrays = {"t_nodes": np.asarray(t_nodes, dtype=float), "command": np.asarray(command, dtype=float),
              "optimum": np.float64(optimum)}
    store_atomically(path, ".ocp", lambda f: np.savez(f, **arrays))
