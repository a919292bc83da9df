"""Controllers that command a speed-controlled drive (a frequency converter
with its own speed loop) instead of a force.

- :class:`SpeedServo`: the open-loop travel of industry: the set point's
  rate fed forward and a proportional position trim, no sway feedback. With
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
    """v_ref = dr/dt + k (r - x): the set point's rate (a backward difference
    over the control tick) and a position trim of gain ``k`` 1/s."""

    name = "servo"
    stateful = True

    def __init__(self, position_gain: float):
        self.k = check_positive(position_gain, "position_gain", allow_zero=True)
        self.reset()

    def reset(self):
        self._t = self._r = None

    def __call__(self, t, s, r, l=None):
        rate = 0.0 if self._t is None or t <= self._t else (r - self._r) / (t - self._t)
        self._t, self._r = t, r
        return rate + self.k * (r - s[0])


class ForceToSpeed(Controller):
    """v_ref(t) = v_ref(t - T) + T u / M for a force law u, M = 1 / B[1] of
    its design model (the driven mass), T the control tick. The reference
    starts at the measured speed and never leaves the measured speed by more
    than ``slip`` m/s, so that a drive held at its force limit does not wind
    the reference up."""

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


#: Position trim of the speed servo, 1/s: well below the pendulum's
#: sqrt(g / l) (1 rad/s at 10 m, 1.4 at 5 m), so that the trim does not
#: excite the sway a shaped set point avoids; the feed-forward does the travel.
SERVO_TRIM = 0.0


def speed_command(name: str, controller: Controller, A, B) -> Controller:
    """The speed-commanding form of controller ``name`` designed on (A, B):
    the position servo becomes a :class:`SpeedServo`, any other law a
    :class:`ForceToSpeed` on the design's driven mass 1 / B[1]."""
    A, B = check_model(A, B)
    if name == "servo":
        return SpeedServo(SERVO_TRIM)
    return ForceToSpeed(controller, 1.0 / float(B[1, 0]))
