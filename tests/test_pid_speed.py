"""The one-pass LQR-PID law against the per-loop law it replaces.

controllers/pid.py compiles one straight-line pass per design (the speed of
the closed loop); here the same equations are written the slow, readable way,
one method per loop, as the module docstring states them. The two must agree
to the bit: the one-pass law keeps every rounding of this one (no timing is
asserted here; scripts/bench.py measures it).
"""

import collections
import copy
import pickle

import numpy as np
import pytest

from crane_mj import controllers as ctl
from crane_mj.controllers.base import Controller
from crane_mj.controllers.pid_structures import MoveBand
from crane_mj.plant import build_model, plant_from_scenario
from crane_mj.plant.analytic import axis_matrices
from crane_mj.scenario import CraneParams, resolve
from crane_mj.sim.inputs import inputs_from_scenario
from crane_mj.sim.loop import run_closed_loop

AX, BX = axis_matrices(CraneParams(), "x")
K, _ = ctl.lqr_gain(AX, BX)
G = ctl.PIDGains


class ReferencePID(Controller):
    """The LQR-PID cascade, loop by loop (see controllers/pid.py's docstring)."""

    stateful = True

    def __init__(self, K, loops, eni="position"):
        self.K = tuple(float(k) for k in K)
        self.loops = tuple(loops)
        self.eni = eni  # "force": each loop's own force gates it; "position": the position error's
        self.branches = collections.Counter()  # ticks per (loop, EnI regime): the test checks coverage
        self.reset()

    def reset(self):
        self._integral = [0.0, 0.0, 0.0, 0.0]
        self._filter = None
        self._t_prev = None
        self._band = None
        self._moves = MoveBand(self.K[0])

    def _integrate(self, i, e, dt):
        g = self.loops[i]
        if g.Ki:
            if g.EnI >= 1.0:
                w = 1.0
            else:
                gate = self.K[0] * self._e0 if self.eni == "position" else self.K[i] * e
                q = gate / (g.EnI * self._band)
                self.branches[i, "in" if abs(q) < 1 else "out", "+" if q >= 0 else "-"] += 1
                w = 1.0 - abs(gate) / (g.EnI * self._band)
            if w > 0.0:
                self._integral[i] += w * e * dt
        return self._integral[i]

    def _derivative(self, i, e, dt, ref=0.0):
        g = self.loops[i]
        if not g.Kd:
            return 0.0
        ed = e + (g.c - 1.0) * ref if g.c != 1.0 else e  # c ref - y, eq. 2.12
        if self._filter[i] is None:
            self._filter[i] = ed  # started at rest: no kick
        f = (self._filter[i] + g.N * dt * ed) / (1.0 + g.N * dt)
        self._filter[i] = f
        return g.Kd * g.N * (ed - f)

    def _pid(self, i, e, dt, ref=0.0):
        g = self.loops[i]
        p = e + (g.b - 1.0) * ref if g.b != 1.0 else e  # b ref - y, eq. 2.11
        return g.Kp * p + g.Ki * self._integrate(i, e, dt) + self._derivative(i, e, dt, ref)

    def __call__(self, t, s, r, l=None):
        K = self.K
        self._band = self._moves(r, s[0])  # the EnI band of the move under way
        if self._t_prev is None:
            dt = 0.0
        else:
            dt = t - self._t_prev
        self._t_prev = t
        e0, e2, e3 = r - s[0], -s[2], -s[3]
        self._e0 = e0
        if self._filter is None:
            self._filter = [None] * 4
        p0 = self.loops[0]
        ep0 = e0 + (p0.b - 1.0) * r if p0.b != 1.0 else e0
        v_ref = K[0] / K[1] * (p0.Kp * ep0 + self._derivative(0, e0, dt, r))
        e1 = v_ref - s[1]
        u = K[0] * p0.Ki * self._integrate(0, e0, dt) + K[1] * self._pid(1, e1, dt, v_ref)
        return u + K[2] * self._pid(2, e2, dt) + K[3] * self._pid(3, e3, dt)


UNIT = tuple(G(Kp=1.0, Ki=0.0, Kd=0.0) for _ in range(4))
LOOPS = {
    "thesis": ctl.THESIS_PID,
    "unit": UNIT,
    # Kd on every loop, EnI < 1 on three.
    "all-kd": (G(1.2, 0.3, 0.05, N=15, EnI=0.2), G(1.5, 0.5, 0.02, N=30, EnI=0.5),
               G(2.0, 0.2, 0.1, EnI=0.7), G(1.5, 0.1, 0.03, N=50, EnI=1.0)),
    # Zero gains in every position, EnI < 1 on three loops, one above 1.
    "mixed": (G(0.0, 0.3, 0.2, N=5, EnI=0.3), G(1.5, 0.0, 0.02, EnI=0.5),
              G(2.0, 0.2, 0.0, EnI=0.1), G(0.0, 0.4, 0.1, N=8, EnI=0.9)),
    "sparse": (G(1, 0, 0), G(0.0, 0.7, 0.0, EnI=0.4), G(0.0, 0.0, 0.0), G(0.0, 0.0, 0.3, N=12, EnI=1.5)),
    # Set-point weights b, c away from 1 where a reference reaches them (position, velocity).
    "weighted": (G(1.2, 0.3, 0.05, N=15, b=0.6, c=0.0, EnI=0.2), G(1.5, 0.5, 0.02, N=30, b=0.8, c=0.5, EnI=0.5),
                 G(2.0, 0.2, 0.1, b=0.3, c=2.0, EnI=0.7), G(1.5, 0.1, 0.03, N=50, EnI=1.0)),
}


def _states(n, seed, r0, step):
    """A noisy, decaying oscillation from r0 towards r0 + step (positions,
    speeds and sways of a crane's step response, in samples rather than
    seconds), so every error passes slowly through its EnI band and out
    again, on both sides."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    decay = np.exp(-k / (0.3 * n))
    x = r0 + step * (1.0 - decay * np.cos(2 * np.pi * k / (0.4 * n)))
    v = 0.3 * step * decay * np.sin(2 * np.pi * k / (0.4 * n)) + 0.03 * np.cos(2 * np.pi * k / 70)
    theta = 0.08 * decay * np.sin(2 * np.pi * k / 150) + 1e-3 * np.sin(2 * np.pi * k / 999)
    omega = 0.15 * decay * np.cos(2 * np.pi * k / 150) + 2e-3 * np.cos(2 * np.pi * k / 777)
    s = np.stack([x, v, theta, omega], axis=1) * (1.0 + 1e-3 * rng.normal(size=(n, 4)))
    return [tuple(row) for row in s.tolist()]


@pytest.mark.parametrize("eni", ["force", "position"])
@pytest.mark.parametrize("h", [1e-3, 5e-3])
@pytest.mark.parametrize("name", list(LOOPS))
def test_one_pass_law_is_the_per_loop_law_to_the_bit(name, h, eni):
    loops = LOOPS[name]
    fast, ref = ctl.LQRPID(K, loops, eni=eni), ReferencePID(K, loops, eni)
    for seed, (r0, step) in enumerate([(0.0, 1.0), (3.0, -2.0), (-0.5, 20.0)]):
        states = _states(3000, seed, r0, step)
        fast.reset()
        ref.reset()
        for k, s in enumerate(states):
            t = k * h  # as the closed loop forms it: dt wobbles in its last bits
            r = r0 + step if k < 2500 else r0  # a second move, back to the start
            got, want = fast(t, s, r, 10.0), ref(t, s, r, 10.0)
            assert got == want, (name, h, seed, k, got, want)
    adaptive = [i for i, g in enumerate(loops) if g.Ki and g.EnI < 1.0]
    for i in adaptive:  # every regime of every EnI weight, for tens of ticks at least
        regimes = {key[1:]: n for key, n in ref.branches.items() if key[0] == i}
        assert len(regimes) == 4 and min(regimes.values()) >= 20, (i, regimes)


@pytest.mark.parametrize("name", list(LOOPS))
def test_non_finite_and_zero_states_give_what_the_per_loop_law_gives(name):
    # NaN and inf propagate as before (0 * inf is NaN: Kp = 0 terms are kept),
    # and a crane at rest on its set point gets the same zero.
    nan, inf = float("nan"), float("inf")
    sequences = [[(nan, 0.0, 0.0, 0.0), (0.1, 0.0, 0.0, 0.0)], [(0.0, 0.0, 0.0, 0.0), (inf, 0.0, 0.0, 0.0), (0.1, 0.0, 0.0, 0.0)],
                 [(0.0, 0.0, nan, 0.0), (0.1, 0.0, 0.0, 0.0)], [(0.0, 0.0, 0.0, -inf), (0.0, 0.0, 0.0, 0.0)],
                 [(0.0, -0.0, 0.0, -0.0), (-0.0, 0.0, -0.0, 0.0), (0.0, 0.0, 0.0, 0.0)]]
    for seq in sequences:
        fast, ref = ctl.LQRPID(K, LOOPS[name]), ReferencePID(K, LOOPS[name])
        for k, s in enumerate(seq):
            got, want = fast(k * 1e-3, s, 0.0), ref(k * 1e-3, s, 0.0)
            if np.isnan(want):  # (a NaN's sign bit means nothing)
                assert np.isnan(got), (seq, k, got)
            else:
                assert got == want and np.signbit(got) == np.signbit(want), (seq, k, got, want)


def test_closed_loop_with_the_one_pass_law_is_the_per_loop_run():
    # Through run_closed_loop (which calls controller.__call__, the one-pass
    # law itself): the same forces on both axes, sample for sample, at 5 ms.
    sc = resolve(({"controller": {"name": "lqr-pid"}, "reference": {"x": 1.0, "y": 1.0},
                   "sim": {"duration": 3.0, "control_period": 0.005}}, "test"))
    plant = plant_from_scenario(sc)
    model = build_model(plant)
    runs = []
    for make in (ctl.LQRPID, ReferencePID):
        controllers = {"x": make(K, LOOPS["all-kd"]), "y": make(K, ctl.THESIS_PID)}
        traj = run_closed_loop(model, plant, controllers, inputs_from_scenario(sc, plant))
        runs.append(np.stack([traj["u_cmd_x"], traj["u_cmd_y"]]))
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.parametrize("clone", [copy.copy, copy.deepcopy, lambda c: pickle.loads(pickle.dumps(c))])
def test_a_copy_is_the_same_design_starting_afresh(clone):
    # The law's state lives in its closure; a copy is the design, reset.
    loops = LOOPS["all-kd"]
    c = ctl.LQRPID(K, loops)
    states = _states(400, 3, 0.0, 1.0)
    for k, s in enumerate(states[:200]):
        c(k * 1e-3, s, 1.0)
    d, fresh = clone(c), ctl.LQRPID(K, loops)
    assert d.K == c.K and d.loops == c.loops
    for k, s in enumerate(states[:100]):
        assert d(k * 1e-3, s, 1.0) == fresh(k * 1e-3, s, 1.0)


def test_reset_starts_afresh_and_call_paths_agree():
    c = ctl.LQRPID(K, LOOPS["mixed"])
    states = _states(300, 5, 0.0, 1.0)
    first = [c(k * 1e-3, s, 1.0) for k, s in enumerate(states)]
    c.reset()
    # c(...) goes through the class's __call__, c.__call__ is the law itself.
    again = [c.__call__(k * 1e-3, s, 1.0) if k % 2 else c(k * 1e-3, s, 1.0) for k, s in enumerate(states)]
    assert first == again
