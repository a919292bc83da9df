"""Controllers that command a speed-controlled drive (a frequency converter
with its own speed loop) instead of a force.

- :class:`SpeedServo`: the open-loop travel of industry: the set point's
  rate fed forward, no position or sway feedback. With
  a shaped set point it is the input-shaping baseline.
- :class:`ForceToSpeed`: a force-designed feedback law (LQR, SMC, ...) on
  a speed drive: the force it asks for, over the driven mass it was designed
  on, is the acceleration the speed reference ramps at (the drive's speed
  loop then delivers that acceleration, so the design's force is the one that
  acts in the limit of a stiff speed loop).
"""

from __future__ import annotations

from .base import Controller, check_model, check_positive


class SpeedServo(Controller):
    """v_ref = dr/dt, the set point's rate (a backward difference over the
    control tick): open-loop travel, the speed loop's integral holding the
    speed. No position trim: on realistic_speed.toml a trim of 0.5 1/s,
    unwinding the speed loop's lag after the move, re-excited 230 mm of the
    sway a ZV-shaped move had avoided (86 mm without it)."""

    name = "servo"
    stateful = True

    def __init__(self):
        self.reset()

    def reset(self):
        self._t = self._r = None

    def __call__(self, t, s, r, l=None):
        rate = 0.0 if self._t is None or t <= self._t else (r - self._r) / (t - self._t)
        self._t, self._r = t, r
        return rate


class ForceToSpeed(Controller):
    """v_ref(t) = v_ref(t - T) + T u / M for a force law u, M = 1 / B[1] of
    its design model (the driven mass), T the control tick. The reference
    starts at the measured speed and never leaves the measured speed by more
    than ``slip`` m/s, so that a drive held at its force limit does not wind
    the reference up.

    Parameters
    ----------
    law : Controller
        The force law (N).
    driven_mass : float
        M, kg.
    slip : float
        The most the reference may leave the measured speed by, m/s.
    """

    stateful = True

    def __init__(self, law: Controller, driven_mass: float, slip: float = 0.2):
        self.law, self.mass, self.slip = law, check_positive(driven_mass, "driven_mass"), check_positive(slip, "slip")
        self.name = f"{law.name} (speed)"
        self.has_sliding_variable = law.has_sliding_variable
        self.reset()

    @property
    def sigma(self):
        return self.law.sigma

    def reset(self):
        self.law.reset()
        self._t = self._v = None

    def __call__(self, t, s, r, l=None):
        u = self.law(t, s, r, l)
        v = s[1]
        if self._t is None:
            self._t, self._v = t, v
            return v
        ref = self._v + (t - self._t) * u / self.mass
        ref = min(max(ref, v - self.slip), v + self.slip)
        self._t, self._v = t, ref
        return ref


def speed_command(name: str, controller: Controller, A, B) -> Controller:
    """The speed-commanding form of a controller, for a ``mode = "speed"`` drive.

    Parameters
    ----------
    name : str
        The design's name.
    controller : Controller
        The design (its force in N).
    A : array_like, shape (4, 4)
        The axis's state matrix, 1/s, for [position m, velocity m/s, angle
        rad, angular velocity rad/s].
    B : array_like, shape (4, 1)
        Its input matrix for the drive force, N.

    Returns
    -------
    Controller
        The position servo becomes a :class:`SpeedServo`, any other law a
        :class:`ForceToSpeed` on the design's driven mass 1 / B[1]; its
        output is a speed set point, m/s.
    """
    A, B = check_model(A, B)
    if name == "servo":
        return SpeedServo()
    return ForceToSpeed(controller, 1.0 / float(B[1, 0]))
