"""The remembered Riccati solutions (controllers.riccati): scipy's answer
bit for bit, hit or miss; a file that is not the answer is never believed;
a run with a warm memo does not import scipy."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg

from crane_mj.controllers import riccati
from crane_mj.controllers.lqr import THESIS_Q, THESIS_R, lqr_gain
from crane_mj.controllers.smc import sliding_surface
from crane_mj.plant.analytic import axis_matrices
from crane_mj.scenario import CraneParams

A, B = axis_matrices(CraneParams(), "x")
Q = np.diag(THESIS_Q)
R = np.array([[THESIS_R]])


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("CRANE_MJ_CACHE", str(tmp_path))
    return tmp_path


def _no_scipy(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("scipy's solver was called: the memo was not used")

    monkeypatch.setattr(scipy.linalg, "solve_continuous_are", refuse)


def test_hit_and_miss_are_scipys_answer_bit_for_bit(cache, monkeypatch):
    direct = scipy.linalg.solve_continuous_are(A, B, Q, R)
    miss = riccati.care(A, B, Q, R)
    assert [p.name for p in cache.iterdir()] and len(list(cache.glob("care-*.npy"))) == 1
    _no_scipy(monkeypatch)
    hit = riccati.care(A, B, Q, R)
    assert miss.tobytes() == direct.tobytes() and hit.tobytes() == direct.tobytes()
    # The designs on top: the same gain and surface from the memo.
    K, _ = lqr_gain(A, B)
    assert np.array_equal(K, (B.T @ direct / THESIS_R).ravel())


def test_a_different_problem_is_a_different_file(cache):
    riccati.care(A, B, Q, R)
    riccati.care(A, B, Q, 2 * R)
    sliding_surface(A, B)
    assert len(list(cache.glob("care-*.npy"))) == 3


def _anti_stabilising():
    # -P' with P' the stabilising solution for -A: the same equation, A - G X anti-stable.
    return -scipy.linalg.solve_continuous_are(-A, B, Q, R)


def test_the_check_knows_the_stabilising_solution_from_the_others():
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    assert riccati.is_stabilising_solution(A, B, Q, R, P)
    X = _anti_stabilising()
    G = B @ np.linalg.solve(R, B.T)
    rel = np.linalg.norm(A.T @ X + X @ A - X @ G @ X + Q) / np.linalg.norm(Q)
    assert rel < 1e-9  # it does solve the equation ...
    assert not riccati.is_stabilising_solution(A, B, Q, R, X)  # ... but the loop would be unstable
    # A P off by one part in a million leaves a residual far above RESIDUAL (a wrong formula would pass it).
    assert not riccati.is_stabilising_solution(A, B, Q, R, P * (1 + 1e-6))
    assert not riccati.is_stabilising_solution(A, B, Q, R, P[:3, :3])
    assert not riccati.is_stabilising_solution(A, B, Q, R, np.full_like(P, np.nan))


@pytest.mark.parametrize("content", ["anti", "wrong", "torn", "text", "empty", "npz", "ints", "object"])
def test_a_file_that_is_not_the_answer_is_solved_again(cache, content):
    direct = scipy.linalg.solve_continuous_are(A, B, Q, R)
    riccati.care(A, B, Q, R)
    (path,) = cache.glob("care-*.npy")
    if content == "anti":
        np.save(path, _anti_stabilising())
    elif content == "wrong":
        np.save(path, direct * 1.001)
    elif content == "torn":
        path.write_bytes(path.read_bytes()[:90])
    elif content == "text":
        path.write_text("not an array")
    elif content == "empty":  # a crash between the rename and the data reaching the disk
        path.write_bytes(b"")
    elif content == "npz":
        with open(path, "wb") as f:
            np.savez(f, P=direct)
    elif content == "ints":
        np.save(path, direct.astype(np.int64))
    else:
        np.save(path, np.array([direct], dtype=object), allow_pickle=True)
    assert riccati.care(A, B, Q, R).tobytes() == direct.tobytes()
    assert np.load(path).tobytes() == direct.tobytes()  # and the file mended


def test_off_keeps_nothing_and_an_unwritable_folder_only_costs_the_solve(tmp_path, monkeypatch):
    monkeypatch.setenv("CRANE_MJ_CACHE", "off")
    assert riccati.cache_dir() is None
    direct = scipy.linalg.solve_continuous_are(A, B, Q, R)
    assert riccati.care(A, B, Q, R).tobytes() == direct.tobytes()
    blocker = tmp_path / "file"
    blocker.write_text("a file where the folder would go")
    monkeypatch.setenv("CRANE_MJ_CACHE", str(blocker / "cache"))
    assert riccati.care(A, B, Q, R).tobytes() == direct.tobytes()
    assert list(tmp_path.iterdir()) == [blocker]  # no temporary file left behind


def test_the_default_folder_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.delenv("CRANE_MJ_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert riccati.cache_dir() == tmp_path / "crane-mj"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert riccati.cache_dir() == tmp_path / ".cache" / "crane-mj"


@pytest.mark.parametrize("preset", ["lqr/x/none", "lqr-smc/y/sine"])
def test_a_warm_run_imports_neither_scipy_nor_python_control(tmp_path, preset):
    """The start-up promise of `crane-mj run` (issue #18): the second run of a
    design reads its memo and never loads scipy (0.2 s), python-control
    (0.8 s), nor matplotlib, rerun or imageio, which no output asked for."""
    env = dict(os.environ, CRANE_MJ_CACHE=str(tmp_path))
    code = ("import sys; from crane_mj.cli import main; rc = main(['run', '--quiet', '--preset', %r]);"
            "print(rc, sorted({m.split('.')[0] for m in sys.modules} & {'scipy', 'control', 'matplotlib', 'rerun', 'imageio'}), 'numpy.ma' in sys.modules)") % preset
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    second = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert first.stdout.split()[0] == "0" and "scipy" in first.stdout  # cold: solved by scipy
    assert second.stdout.strip() == "0 [] False"  # numpy.ma: 20 ms, once pulled in by np.unique


def test_a_remembered_solution_is_readable_as_the_umask_allows(cache):
    """mkstemp makes 0600 files: in a folder shared by a group (CRANE_MJ_CACHE)
    every other user would miss. The file gets 0644 less the umask."""
    old = os.umask(0o022)
    try:
        riccati.care(A, B, Q, R)
    finally:
        os.umask(old)
    (path,) = cache.glob("care-*.npy")
    assert path.stat().st_mode & 0o777 == 0o644


def _solve_in_a_worker(folder):
    os.environ["CRANE_MJ_CACHE"] = folder
    return riccati.care(A, B, Q, R).tobytes()


def test_workers_solving_the_same_design_at_once_leave_one_whole_file(cache):
    """reproduce's and the sweep's workers meet in the memo: four processes
    writing the same key at the same moment all get scipy's bytes, and the
    folder holds that one file and no temporary ones."""
    import multiprocessing as mp

    with mp.get_context("fork").Pool(4) as pool:
        got = pool.map(_solve_in_a_worker, [str(cache)] * 8)
    direct = scipy.linalg.solve_continuous_are(A, B, Q, R).tobytes()
    assert set(got) == {direct}
    assert [p.name for p in cache.iterdir()] == [p.name for p in cache.glob("care-*.npy")]
    assert len(list(cache.iterdir())) == 1 and np.load(next(cache.iterdir())).tobytes() == direct
