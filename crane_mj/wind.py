"""Wind on the payload: drag F = 1/2 rho C_d A |v_rel| v_rel, an unmatched
disturbance; wind speed steady plus a (1 - cos) gust."""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass
class WindSpec:
    """speed m/s (steady), direction_deg (0 = +x, 90 = +y), gust_speed m/s
    (peak added to the steady wind), gust_start s, gust_duration s,
    drag_coefficient (a box broadside: about 1.1), area m^2 (a 20 ft
    container's side: 6.06 x 2.59 = 15.7), air_density kg/m^3."""

    speed: float = 0.0
    direction_deg: float = 0.0
    gust_speed: float = 0.0
    gust_start: float = 0.0
    gust_duration: float = 10.0
    drag_coefficient: float = 1.1
    area: float = 15.7
    air_density: float = 1.225

    def is_calm(self) -> bool:
        return self.speed == 0 and self.gust_speed == 0

    def velocity(self, t: np.ndarray) -> np.ndarray:
        """(samples, 2) horizontal wind velocity, m/s."""
        t = np.asarray(t, dtype=float)
        s = (t - self.gust_start) / self.gust_duration
        gust = np.where((s >= 0) & (s <= 1), 0.5 * self.gust_speed * (1 - np.cos(2 * np.pi * s)), 0.0)
        speed = self.speed + gust
        a = math.radians(self.direction_deg)
        return np.column_stack([speed * math.cos(a), speed * math.sin(a)])

    @property
    def drag_gain(self) -> float:
        """1/2 rho C_d A, N s^2/m^2."""
        return 0.5 * self.air_density * self.drag_coefficient * self.area
