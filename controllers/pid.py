"""LQR-PID: the thesis's four PID loops (Table 3.2) combined with the LQR gains.

Structure (the thesis's block diagrams are lost; this is our reading). The
LQR law u = K_0 e_0 + K_1 e_1 + K_2 e_2 + K_3 e_3 (e = x_ref - x) is read as
a cascade: the position loop asks for a velocity, the velocity loop for a
force, and the sway loops add their forces:

    v_ref = (K_0 / K_1) PID_0(r - x)
    u     = K_1 PID_1(v_ref - x_dot) + K_2 PID_2(-theta) + K_3 PID_3(-theta_dot)
    PID_i(e) = Kp e + Ki int(w_i e dt) + Kd N s/(s + N) e

With Kp = 1 and Ki = Kd = 0 on every loop this is exactly the LQR, so the
PID loops are visibly an augmentation of the LQR state feedback; with
Table 3.2's proportional gains the position loop is 1.2 x 1.5 = 1.8 times
stiffer while velocity damping rises only 1.5 times, which is what makes the
response faster than the LQR's (on the linear model its rise time is the
thesis's 6.333 s with the integrators off). Why a cascade rather than one PID
in front of each LQR gain: there, the velocity loop's integral of (0 - x_dot)
is a spring pulling the crane back to where it started, which stalls the
step at 40 % of the way (tried, see the README). Set-point weights b and c
are 1 in Table 3.2, so they do not appear.

Adaptive integrator (EnI): loop i integrates with weight
w_i = max(0, 1 - |K_i e_i| / (EnI_i |K_0 dr|)), i.e. not at all while the
force its error asks for exceeds EnI of the force the position step dr asks
for, ramping to full weight as the error vanishes. Measuring every loop in
force makes one rule serve loops whose references are zero. dr is the step
from the position at the first call to r (1 m when that is zero).
"""

from __future__ import annotations

import dataclasses

from .base import Controller, check_positive
from .lqr import THESIS_Q, THESIS_R, lqr_gain


@dataclasses.dataclass(frozen=True)
class PIDGains:
    """One loop of thesis Table 3.2 (EnI as a fraction, 0.2 for 20 %)."""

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
    """LQR-PID cascade (see the module docstring for the structure)."""

    name = "lqr-pid"

    def __init__(self, K, loops=THESIS_PID):
        if len(loops) != 4:
            raise ValueError(f"LQR-PID needs 4 loops (one per state), got {len(loops)}")
        self.K = tuple(float(k) for k in K)
        if any(k == 0 for k in self.K):
            raise ValueError(f"LQR-PID needs non-zero LQR gains, got K = {self.K}")
        self.loops = tuple(loops)
        self.reset()

    def reset(self):
        self._integral = [0.0, 0.0, 0.0, 0.0]
        self._filter = None
        self._t_prev = None
        self._band = None

    def _pid(self, i, e, dt):
        g = self.loops[i]
        v = g.Kp * e
        if g.Ki:
            w = 1.0 - abs(self.K[i] * e) / (g.EnI * self._band)
            if w > 0.0:
                self._integral[i] += w * e * dt
            v += g.Ki * self._integral[i]
        if g.Kd:
            # Kd N s/(s + N) by backward Euler: f' = N (e - f), D = Kd N (e - f).
            f = (self._filter[i] + g.N * dt * e) / (1.0 + g.N * dt)
            self._filter[i] = f
            v += g.Kd * g.N * (e - f)
        return v

    def __call__(self, t, s, r):
        K = self.K
        if self._t_prev is None:
            self._band = abs(K[0]) * (abs(r - s[0]) or 1.0)
            dt = 0.0
        else:
            dt = t - self._t_prev
        self._t_prev = t
        v_ref = K[0] / K[1] * self._pid(0, r - s[0], dt)
        errors = (v_ref - s[1], -s[2], -s[3])
        if self._filter is None:  # start the derivative filters at rest: no kick
            self._filter = [0.0, *errors]
        return K[1] * self._pid(1, errors[0], dt) + K[2] * self._pid(2, errors[1], dt) + K[3] * self._pid(3, errors[2], dt)


def lqr_pid(A, B, *, Q=THESIS_Q, R=THESIS_R, loops=THESIS_PID) -> LQRPID:
    """LQR gains from (A, B, Q, R) with the PID loops of Table 3.2 in front."""
    K, _ = lqr_gain(A, B, Q=Q, R=R)
    return LQRPID(K, loops)
