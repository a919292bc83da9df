"""Physical and numerical parameters of the crane (thesis Table 3.1 defaults)."""

from __future__ import annotations

import dataclasses
import math

#: Integrators accepted by :class:`CraneParams` (MuJoCo's names).
INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")


@dataclasses.dataclass(frozen=True)
class CraneParams:
    """Parameters of the gantry crane.

    Parameters
    ----------
    bridge_mass : float
        Mass of the bridge (girders, legs, end carriages) in kg; moves along x.
    trolley_mass : float
        Mass of the trolley in kg; moves along y on the bridge.
    payload_mass : float
        Mass of the payload with hook in kg, a point mass at the rope's end.
    rope_length : float
        Distance from the trolley's pivot to the payload in m.
    gravity : float
        Gravitational acceleration in m/s^2 (acts along -z).
    timestep : float
        Physics step in s.
    integrator : str
        MuJoCo integrator, one of :data:`INTEGRATORS`.
    """

    bridge_mass: float = 200_000.0
    trolley_mass: float = 40_000.0
    payload_mass: float = 16_000.0
    rope_length: float = 10.0
    gravity: float = 9.81
    timestep: float = 0.001
    integrator: str = "RK4"

    def __post_init__(self):
        for field in ("bridge_mass", "trolley_mass", "payload_mass", "rope_length", "gravity", "timestep"):
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{field} must be a number, got {value!r}")
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"{field} must be positive and finite, got {value!r}")
            object.__setattr__(self, field, float(value))
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {self.integrator!r}")

    @property
    def driven_mass_x(self) -> float:
        """Mass moved by the x drive without the payload, kg (bridge + trolley)."""
        return self.bridge_mass + self.trolley_mass

    @property
    def driven_mass_y(self) -> float:
        """Mass moved by the y drive without the payload, kg (trolley)."""
        return self.trolley_mass

    def driven_mass(self, axis: str) -> float:
        """Driven mass of ``axis`` ('x' or 'y') in kg, the thesis's M."""
        check_axis(axis)
        return self.driven_mass_x if axis == "x" else self.driven_mass_y

    def replace(self, **changes) -> "CraneParams":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


#: Parameters a user may set under ``crane.`` (scenario files, ``--set``).
CRANE_KEYS = ("bridge_mass", "trolley_mass", "payload_mass", "rope_length", "gravity")

AXES = ("x", "y")


def check_axis(axis: str) -> None:
    if axis not in AXES:
        raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")


def params_from_mapping(mapping: dict, base: CraneParams | None = None, section: str = "crane") -> CraneParams:
    """CraneParams from a ``crane`` table (scenario file or ``--set``).

    Unknown keys and bad values raise :class:`crane_mj.errors.UsageError`
    naming ``section.key`` and what is allowed.
    """
    from .errors import UsageError

    base = base or CraneParams()
    unknown = [key for key in mapping if key not in CRANE_KEYS]
    if unknown:
        raise UsageError(f"unknown key {section}.{unknown[0]}; allowed: {', '.join(CRANE_KEYS)}")
    try:
        return base.replace(**mapping)
    except ValueError as exc:  # CraneParams names the field and the value
        raise UsageError(f"{section}.{exc}") from None
