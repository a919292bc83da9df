"""Solved moves remembered across processes (crane_mj/sim/ocp_cache.py)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from crane_mj.sim import ocp, ocp_cache
from crane_mj.sim.planner import _guesses

G, L = 9.81, 10.0
PERIOD = 2 * math.pi * math.sqrt(L / G)
# A 20 m move on a constant 10 m rope, the acceleration binding (test_planner's closed-form case).
P = ocp.AxisOCP(distance=20.0, driven_mass=240e3, payload_mass=16e3, gravity=G, rope=((0.0, L, 0.0, 0.0),),
                force_limit=1e7, speed_limit=1.5, accel_limit=1.5 / PERIOD * 1.001)


def _no_ipopt(monkeypatch):
    """Any solve by IPOPT from here on fails the test."""
    def refuse(self, p, guess):
        raise AssertionError("IPOPT was asked to solve a move the cache holds")

    monkeypatch.setattr(ocp._Problem, "solve", refuse)


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """P solved by IPOPT into a fresh cache folder: (folder, the solution)."""
    folder = tmp_path_factory.mktemp("ocp-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CRANE_MJ_CACHE", str(folder))
        return folder, ocp.solve(P, _guesses(P))


def test_a_solved_move_is_read_back_as_it_was_solved(solved, monkeypatch):
    folder, sol = solved
    assert len(list(folder.glob("ocp-*.npz"))) == 1
    monkeypatch.setenv("CRANE_MJ_CACHE", str(folder))
    _no_ipopt(monkeypatch)
    again = ocp.solve(P, _guesses(P))
    for name in ("t_nodes", "command", "t_fine", "states"):
        assert np.array_equal(getattr(again, name), getattr(sol, name)), name
    assert (again.optimum, again.end, again.end_sway) == (sol.optimum, sol.end, sol.end_sway)


@pytest.mark.parametrize("change", [{"distance": 20.5}, {"payload_mass": 17e3}, {"force_limit": 9e6},
                                    {"rope": ((0.0, 10.5, 0.0, 0.0),)}, {"objective": "band"}])
def test_any_other_number_is_another_key(change):
    n = ocp.intervals_for(P, _guesses(P)[0].duration)
    base = ocp_cache.key(P, n, _guesses(P))
    other = dataclasses.replace(P, **change)
    assert ocp_cache.key(other, n, _guesses(P)) != base  # the problem's numbers
    assert ocp_cache.key(P, 2 * n, _guesses(P)) != base  # the grid
    assert ocp_cache.key(P, n, _guesses(P)[1:]) != base  # the guesses


def _corrupt(folder, how):
    (path,) = folder.glob("ocp-*.npz")
    if how == "torn":
        path.write_bytes(path.read_bytes()[:100])
    else:
        with np.load(path) as f:
            t, u, opt = f["t_nodes"], f["command"], f["optimum"]
        if how == "half the force":  # a move that stops short of the goal
            u = 0.5 * u
        elif how == "over the bound":
            u = u * (1.0 + 1e-3)
        np.savez(path, t_nodes=t, command=u, optimum=opt)
    return path


@pytest.mark.parametrize("how", ["torn", "half the force", "over the bound"])
def test_a_file_that_is_not_the_answer_is_solved_again(solved, tmp_path, monkeypatch, how):
    folder, sol = solved
    (mine := tmp_path / "cache").mkdir()
    for f in folder.glob("ocp-*.npz"):
        (mine / f.name).write_bytes(f.read_bytes())
    path = _corrupt(mine, how)
    monkeypatch.setenv("CRANE_MJ_CACHE", str(mine))
    calls, real = [], ocp._Problem.solve
    monkeypatch.setattr(ocp._Problem, "solve", lambda self, p, g: calls.append(g) or real(self, p, g))
    again = ocp.solve(P, _guesses(P))
    assert calls  # IPOPT solved it
    assert again.optimum == pytest.approx(sol.optimum, rel=1e-9)  # the same optimum (MX or SX: rounding apart)
    with np.load(path) as f:  # and the good answer replaced the bad file
        assert np.array_equal(f["command"], again.command)


def test_off_keeps_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("CRANE_MJ_CACHE", "off")
    assert ocp_cache.key(P, 50, _guesses(P)) is None
    monkeypatch.setenv("CRANE_MJ_CACHE", str(tmp_path / "unwritable" / "x"))
    (tmp_path / "unwritable").write_text("a file where the folder would be")
    k = ocp_cache.key(P, 50, _guesses(P))
    ocp_cache.store(k, np.array([0.0, 1.0]), np.array([1.0]), 1.0)  # costs nothing, raises nothing
    assert ocp_cache.load(k, P) is None
