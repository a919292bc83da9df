"""LQR-PID: the thesis's four PID loops (Table 3.2) combined with the LQR gains.

Structure (the thesis's block diagrams are lost; this is our reading, the
best of those scripts/pid_search.py ranks, docs/pid_search.md; the others are
``structure`` and ``eni`` options, controllers/pid_structures.py). The
LQR law u = K_0 e_0 + K_1 e_1 + K_2 e_2 + K_3 e_3 (e = x_ref - x) is read as
a cascade: the position loop asks for a velocity, the velocity loop for a
force, and the sway loops add their forces. The position loop's integral acts
beside the cascade, at force level through K_0:

    v_ref = (K_0 / K_1) (Kp_0 e_0 + D_0)                      e_0 = r - x
    u     = K_1 PID_1(v_ref - x_dot) + K_0 Ki_0 int(w_0 e_0 dt)
            + K_2 PID_2(-theta) + K_3 PID_3(-theta_dot)
    PID_i(e) = Kp e + Ki int(w_i e dt) + Kd N s/(s + N) e

With Kp = 1 and Ki = Kd = 0 on every loop this is exactly the LQR, so the
PID loops are visibly an augmentation of the LQR state feedback. With Table
3.2's proportional gains the position loop is 1.2 x 1.5 = 1.8 times stiffer
while velocity damping rises only 1.5 times, which is what makes the response
faster than the LQR's (on the linear model its rise time is the thesis's
6.333 s with the integrators off). The angle loop's integral is, for a
pendulum, feedback of the payload's speed (int theta ~ -(x_dot + l theta_dot)
/ g): it is what damps the overshoot (0.103 m without it, 0.042 m with it,
under the force rule below).

Why these choices, each tried against the alternatives on the linear model
(figures under the force rule below: x overshoot in m / x MSE; LQR 0.0544 /
0.0908; docs/pid_search.md ranks every structure and rule on all the figures):
- One PID in front of each LQR gain: the velocity loop's integral of
  (0 - x_dot) is a spring back to the start, which stalls the step at 40 %;
  with that integral switched off it is slower than the LQR (0.028 / 0.104).
- The position integral inside the cascade (into v_ref): the velocity loop's
  integrator then integrates it again, a double integral of the position
  error that winds up (0.055 / 0.082). Beside the cascade: 0.042 / 0.082.
- Set-point weights (eq. 2.11-2.12): each P acts on b ref - y and each D on
  c ref - y, the integral on ref - y; they matter only where a loop's
  reference is not zero (the position loop's r, the velocity loop's v_ref).
  Table 3.2 has b = c = 1; the one derivative it has (angle) has reference
  zero, so derivative on the error or on the measurement (c = 0) is the same.

Adaptive integrator (EnI): loop i integrates with weight
w_i = max(0, 1 - |K_0 e_0| / (EnI_i |K_0 dr|)) = max(0, 1 - |e_0| / (EnI_i |dr|)),
i.e. not at all while the position error exceeds EnI_i of the move dr,
ramping to full weight as it vanishes: the thesis's "0 % gain while the
error is outside EnI of the reference", every loop gated on the one error
that has a reference (``eni="position"``, the best of the search,
docs/pid_search.md). dr is the size of the move under way
(controllers/pid_structures.py, MoveBand): from where the crane was when
the set point began to move to the set point, growing with it through a
smooth or trapezoid move, afresh at each new move (1 m when zero). An EnI of
100 % (the sway loops in Table 3.2) switches the adaptation off: that loop
integrates at full weight always.

``eni="force"``, the rule shipped before the search, gates each loop on the
force its own error asks for instead, w_i = max(0, 1 - |K_i e_i| /
(EnI_i |K_0 dr|)); it rises faster on y (6.88 s against 14.76 s on the
linear model) but rejects the thesis's band-limited noise less (median white
x MSE 0.26 against 0.20; the thesis 0.10) and overshoots more on x (0.0425 m
against 0.0311 m; the thesis 0.0215 m).

Known behaviour: after the overshoot the velocity loop's integrator pulls
the crane back below the set point before it settles, so the 2 % settling
time is longer than the LQR's, as in the thesis (14.74 s against 13.98 s
there; 25.6 s here on x).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from .base import Controller, check_positive
from .lqr import THESIS_Q, THESIS_R, lqr_gain
from .pid_structures import ENI_RULES, STRUCTURES, structured_law

if TYPE_CHECKING:
    import numpy as np


@dataclasses.dataclass(frozen=True)
class PIDGains:
    """One loop of thesis Table 3.2.

    Attributes
    ----------
    Kp, Ki, Kd : float
        Proportional (dimensionless), integral (1/s) and derivative (s)
        gains of PID_i(e) = Kp e + Ki int(w e dt) + Kd N s/(s + N) e, which
        multiplies the LQR gain K_i of its state (Kp = 1, Ki = Kd = 0 is
        the LQR).
    N : float
        The derivative filter's corner, rad/s.
    b, c : float
        Set-point weights of the proportional and derivative terms.
    EnI : float
        The band in which the integrator runs, a fraction (0.2 for 20 %).

    Raises
    ------
    ValueError
        For a negative gain or a non-positive N or EnI.
    """

    Kp: float
    Ki: float
    Kd: float
    N: float = 20.0
    b: float = 1.0
    c: float = 1.0
    EnI: float = 1.0

    def __post_init__(self):
        for f in ("Kp", "Ki", "Kd", "b", "c"):
            check_positive(getattr(self, f), f, allow_zero=True)
        check_positive(self.N, "N")
        check_positive(self.EnI, "EnI")


#: Thesis Table 3.2: position, velocity, angle, angular velocity.
THESIS_PID = (
    PIDGains(Kp=1.2, Ki=0.3, Kd=0.0, EnI=0.20),
    PIDGains(Kp=1.5, Ki=0.5, Kd=0.0, EnI=0.50),
    PIDGains(Kp=2.0, Ki=0.2, Kd=0.1, EnI=1.00),
    PIDGains(Kp=1.5, Ki=0.0, Kd=0.0, EnI=1.00),
)


class LQRPID(Controller):
    """LQR-PID (see the module docstring for the structure; ``structure`` and
    ``eni`` choose another of controllers/pid_structures.py).

    The per-tick law is a closure made once per design (:func:`_one_pass`),
    the velocity and sway loops closures of their own (:func:`_pid_loop`):
    constants and states sit in closure cells (cheaper to reach than
    attributes), the integrator is skipped where Ki = 0 and the filter where
    Kd = 0. It does the per-loop form's arithmetic operation for operation
    (tests/test_pid_speed.py keeps that form as the reference), so its output
    is the same to the bit.

    Parameters
    ----------
    K : array_like, shape (4,)
        The LQR gain, N per state unit.
    loops : sequence of PIDGains
        The four loops of Table 3.2.
    structure : str
        Where the PIDs sit (controllers/pid_structures.py).
    eni : str
        The adaptive integrator's rule.
    """

    name = "lqr-pid"
    stateful = True

    def __init__(self, K, loops=THESIS_PID, *, structure="cascade", eni="position"):
        if len(loops) != 4:
            raise ValueError(f"LQR-PID needs 4 loops (one per state), got {len(loops)}")
        self.K = tuple(float(k) for k in K)
        if any(k == 0 for k in self.K):
            raise ValueError(f"LQR-PID needs non-zero LQR gains, got K = {self.K}")
        if structure not in STRUCTURES:
            raise ValueError(f"LQR-PID structure must be one of {', '.join(STRUCTURES)}, got {structure!r}")
        if eni not in ENI_RULES:
            raise ValueError(f"LQR-PID EnI rule must be one of {', '.join(ENI_RULES)}, got {eni!r}")
        self.loops = tuple(loops)
        self.structure, self.eni = structure, eni
        self.reset()

    def reset(self):
        # A fresh closure is a fresh state; the loop looks ``__call__`` up once per run.
        if self.structure == "cascade" and self.eni in ("force", "position"):
            self._law = _one_pass(self.K, self.loops, self.eni)
        else:
            self._law = structured_law(self.K, self.loops, self.structure, self.eni)
        self.__call__ = self._law

    def __call__(self, t, s, r, l=None):
        return self._law(t, s, r, l)

    def __getstate__(self):  # the closure does not pickle: a copy starts afresh
        return {"K": self.K, "loops": self.loops, "structure": self.structure, "eni": self.eni}

    def __setstate__(self, state):
        self.K, self.loops = state["K"], state["loops"]
        self.structure, self.eni = state["structure"], state["eni"]
        self.reset()


def _pid_loop(K, gains, by_position=False):
    """One loop's PID through its LQR gain K, as a closure keeping its
    integral and derivative filter: ``term(e, dt, band, first, ref)`` returns
    K (Kp e_P + Ki int(w e dt) + Kd N s/(s + N) e_D), with the EnI weight w
    of the force K e asks for (of the position error's force ``g0`` with
    ``by_position``, the "position" rule), e = ref - y and the set-point weighted e_P = e + (b - 1) ref,
    e_D = e + (c - 1) ref (eq. 2.11-2.12: b ref - y, c ref - y)."""
    kp, ki, kd, n, eni = gains.Kp, gains.Ki, gains.Kd, gains.N, gains.EnI
    b1, c1 = gains.b - 1.0, gains.c - 1.0
    adapts = eni < 1.0  # EnI = 100 % switches the adaptation off (see the module docstring)
    integral = f = 0.0

    def term(e, dt, band, first, ref=0.0, g0=0.0):
        nonlocal integral, f
        if ki:
            w = 1.0 - abs(g0 if by_position else K * e) / (eni * band) if adapts else 1.0
            if w > 0.0:
                integral += w * e * dt
        d = 0.0
        if kd:
            ed = e + c1 * ref if c1 else e
            # Kd N s/(s + N) by backward Euler, the filter started at rest (no kick).
            f = (ed if first else f) + n * dt * ed
            f = f / (1.0 + n * dt)
            d = kd * n * (ed - f)
        return K * (kp * (e + b1 * ref if b1 else e) + ki * integral + d)
    return term


def _one_pass(K, loops, eni="force"):
    """The cascade law with its state, as a closure (see LQRPID), under the
    EnI rule ``eni``: "force" or "position" (controllers/pid_structures.py)."""
    K0, K1, K2, K3 = K
    ratio = K0 / K1
    p0 = loops[0]
    kp0, ki0, kd0, n0, en0, ad0 = p0.Kp, p0.Ki, p0.Kd, p0.N, p0.EnI, p0.EnI < 1.0
    b0, c0 = p0.b - 1.0, p0.c - 1.0
    pos = eni == "position"
    velocity, angle, rate = (_pid_loop(k, g, pos) for k, g in zip(K[1:], loops[1:]))
    kb = abs(K0)
    t_prev = band = r_last = x_start = None
    size, held = 0.0, False  # the move's size, m; whether the set point held still on the last tick
    i0 = f0 = 0.0  # the position loop's integral and derivative filter

    def law(t, s, r, l=None):
        nonlocal t_prev, band, r_last, x_start, size, held, i0, f0
        first = t_prev is None
        if first:
            band = kb * (abs(r - s[0]) or 1.0)
            r_last, x_start, size = r, s[0], abs(r - s[0])
            dt = 0.0
        else:
            dt = t - t_prev
            if r != r_last:  # the EnI band of the move (pid_structures.MoveBand's rule)
                if held:
                    x_start, size = s[0], abs(r - s[0])
                else:
                    size = max(size, abs(r - x_start))
                band = kb * (size or 1.0)
                r_last, held = r, False
            else:
                held = True
        t_prev = t
        e0 = r - s[0]
        # Position loop: P and D make the velocity reference, its I acts beside the cascade.
        d0 = 0.0
        if kd0:
            ed = e0 + c0 * r if c0 else e0
            f0 = ((ed if first else f0) + n0 * dt * ed) / (1.0 + n0 * dt)
            d0 = kd0 * n0 * (ed - f0)
        v_ref = ratio * (kp0 * (e0 + b0 * r if b0 else e0) + d0)
        e1 = v_ref - s[1]
        if ki0:
            w = 1.0 - abs(K0 * e0) / (en0 * band) if ad0 else 1.0
            if w > 0.0:
                i0 += w * e0 * dt
        u = K0 * ki0 * i0
        g0 = K0 * e0  # the position error's force: what the "position" rule gates on
        u = u + velocity(e1, dt, band, first, v_ref, g0)
        u = u + angle(-s[2], dt, band, first, 0.0, g0)
        return u + rate(-s[3], dt, band, first, 0.0, g0)

    return law


def lqr_pid(A: np.ndarray, B: np.ndarray, *, Q=THESIS_Q, R: float = THESIS_R, loops=THESIS_PID,
            structure: str = "cascade", eni: str = "position") -> LQRPID:
    """LQR gains from (A, B, Q, R) with the PID loops of Table 3.2 combined.

    Parameters
    ----------
    A : array_like, shape (4, 4)
        The axis's state matrix, 1/s, for [position m, velocity m/s, angle
        rad, angular velocity rad/s].
    B : array_like, shape (4, 1)
        Its input matrix for the drive force, N.
    Q : array_like
        LQR state weight, 4x4 or its diagonal (thesis diag(5e8, 1e2, 5e11, 1e2)).
    R : float
        LQR input weight (thesis 0.1).
    loops : sequence of PIDGains
        Four loops (position, velocity, angle, angular velocity; Table 3.2).
    structure : {"cascade", "cascade-inner", "parallel", "beside", "output"}
        Where the PIDs sit (controllers/pid_structures.py).
    eni : {"position", "force", "latch", "off"}
        The adaptive integrator's rule (controllers/pid_structures.py);
        "force" is the rule shipped before the search.

    Returns
    -------
    LQRPID
        Its force in N per tick.
    """
    K, _ = lqr_gain(A, B, Q=Q, R=R)
    return LQRPID(K, loops, structure=structure, eni=eni)
