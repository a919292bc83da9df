"""A planned trajectory as feed-forward, tracked by a linear feedback law.

The plan (crane_mj.sim.planner) is computed before the run; here it is only
a table sampled on a uniform grid. The tracker commands
``u = u_ff(t) + law(t, x - x_plan(t), 0, rope_length)``: the plan's force
plus the inner law (an LQR, gain-scheduled over the rope length or not)
acting on the error state, so that the feedback rejects what the plan does
not know (the gust, the friction, a payload of another mass).
"""

from __future__ import annotations

import math

import numpy as np

from .base import Controller, check_single_model
from .payload_force import model_physics

#: Shares of the drive's force and speed limits a plan may use by default:
#: the rest is the feedback's headroom (the realistic crane's unknown friction
#: takes about 8 % of its force limit at full speed).
PLAN_FORCE_FRACTION = 0.85
PLAN_SPEED_FRACTION = 0.97


class AxisPlan:
    """One axis's planned state and force on a uniform time grid.

    Parameters
    ----------
    dt : float
        Grid step, s (the first sample at t = 0).
    position, velocity, angle, rate : array_like
        Trolley (or bridge) position m, velocity m/s, sway angle rad and its
        rate rad/s per sample.
    force : array_like
        Feed-forward drive force per sample, N.
    arrival : float
        When the planned move ends, s (the state is held after the grid).
    optimum : float, optional
        The planner's optimal time T_opt of its objective, s: the arrival at
        rest ("rest"), or when the payload enters the band for good ("band");
        for an axis planned to arrive with a slower one, its own minimum time.
        Default: ``arrival``.
    objective : str, optional
        What the plan minimised: "rest", "band" or "effort" (a fixed arrival
        at the least squared force). Default "rest".

    Attributes
    ----------
    solve_seconds : float
        Wall time the planner took for this plan, s (0 where not planned).
    """

    def __init__(self, dt, position, velocity, angle, rate, force, arrival, optimum=None, objective="rest"):
        self.dt = float(dt)
        self.columns = np.array([position, velocity, angle, rate, force], dtype=float)
        if self.columns.ndim != 2 or self.columns.shape[1] < 2:
            raise ValueError("a plan needs at least two samples of each of position, velocity, angle, rate, force")
        self.arrival = float(arrival)
        self.optimum = self.arrival if optimum is None else float(optimum)
        self.objective = str(objective)
        self.solve_seconds = 0.0
        self._rows = [tuple(row) for row in self.columns.T.tolist()]

    @property
    def t(self) -> np.ndarray:
        return np.arange(self.columns.shape[1]) * self.dt

    def at(self, t: float) -> tuple:
        """(position, velocity, angle, rate, force) at ``t`` s, linear between samples."""
        x = t / self.dt
        k = int(math.floor(x)) if x > 0 else 0
        rows = self._rows
        if k >= len(rows) - 1:
            return rows[-1]
        w = x - k
        a, b = rows[k], rows[k + 1]
        return tuple(p + w * (q - p) for p, q in zip(a, b))


class DoubleAxisPlan(AxisPlan):
    """An :class:`AxisPlan` of a hook crane's double pendulum: ``angle`` and
    ``rate`` are the rope's (the hook's sway), and ``sling``, ``sling_rate``
    the sling's angle relative to the rope (rad) and its rate (rad/s) per
    sample. :meth:`at` gives the five columns of the single plan;
    :meth:`state_at` the 6-state [x, x', theta1, theta1', theta2, theta2'].

    Attributes
    ----------
    sling_columns : numpy.ndarray, shape (2, samples)
        The sling's angle rad and rate rad/s.
    """

    def __init__(self, dt, position, velocity, angle, rate, force, arrival, sling, sling_rate, optimum=None,
                 objective="rest"):
        super().__init__(dt, position, velocity, angle, rate, force, arrival, optimum=optimum, objective=objective)
        self.sling_columns = np.array([sling, sling_rate], dtype=float)
        if self.sling_columns.shape != (2, self.columns.shape[1]):
            raise ValueError("a double plan needs the sling's angle and rate at every sample of the plan")

    def state_at(self, t: float) -> np.ndarray:
        """The planned 6-state at ``t`` s (m, m/s, rad, rad/s, rad, rad/s), linear between samples."""
        x = max(t / self.dt, 0.0)
        n = self.columns.shape[1]
        k = min(int(x), n - 2)
        w = min(x - k, 1.0)
        both = np.vstack([self.columns[:4, k:k + 2], self.sling_columns[:, k:k + 2]])
        return both[:, 0] * (1.0 - w) + both[:, 1] * w


class IntegralLQR(Controller):
    """``u = -K (x - [r, 0, 0, 0]) - ki z``, z the integral of the position
    error (m s): the friction a plan does not know is a steady force, which
    a proportional law alone leaves as a position offset (3 kN over the
    thesis LQR's 7e4 N/m is 42 mm)."""

    name = "lqr-integral"
    stateful = True

    def __init__(self, K, ki):
        self.K = np.asarray(K, dtype=float).reshape(-1)
        self.ki = float(ki)
        self._k = tuple(float(k) for k in self.K)
        self.reset()

    def reset(self):
        self._z = 0.0
        self._t = None

    def __call__(self, t, s, r, l=None):
        e = s[0] - r
        if self._t is not None:
            self._z += e * (t - self._t)
        self._t = t
        k0, k1, k2, k3 = self._k
        return -(k0 * e + k1 * s[1] + k2 * s[2] + k3 * s[3]) - self.ki * self._z


class PlannedTracker(Controller):
    """``u = force_plan(t) + du + law(t, state - state_plan(t) - dstate, 0, rope_length)``.

    Parameters
    ----------
    plan : AxisPlan
        The planned state and force.
    law : Controller
        The feedback on the error state.
    name : str
        The controller's name.
    observer : crane_mj.controllers.payload_force.PayloadForceObserver or None
        The estimate of the force on the payload; its shift (dstate, du)
        holds the payload, not the trolley, on the plan against it. None:
        no shift (dstate = 0, du = 0).
    rope_length : float
        The rope length the design assumed, m: the shift's where a call
        gives none.
    """

    def __init__(self, plan: AxisPlan, law: Controller, name: str = "planned", observer=None, rope_length: float = 10.0):
        self.plan = plan
        self.law = law
        self.name = name
        self.observer = observer
        self.rope_length = float(rope_length)
        self.stateful = law.stateful or observer is not None
        self.has_sliding_variable = law.has_sliding_variable
        #: The drive's force limit, N (None: unlimited; crane_mj.sim.design
        #: sets it). A shift the drive cannot follow (the command past the
        #: limit for SATURATED_FALLBACK s in a row) is dropped for the rest
        #: of the run: the trolley, not the payload, then tracks the plan.
        self.force_limit = None
        self._share, self._saturated_since, self._free_since, self._last = 1.0, None, None, None
        self.sigma = None

    def reset(self):
        self.law.reset()
        if self.observer is not None:
            self.observer.reset()
        self.sigma = None
        self._share, self._saturated_since, self._free_since, self._last = 1.0, None, None, None

    def __call__(self, t, s, r, l=None):
        p0, p1, p2, p3, f = self.plan.at(t)
        obs = self.observer
        if obs is not None:
            length = self.rope_length if l is None else l
            obs(t, s, length)
            w = self._share
            if w > 0.0:
                d0, d1, d2, d3, du = obs.shift(length)
                p0, p1, p2, p3, f = p0 + w * d0, p1 + w * d1, p2 + w * d2, p3 + w * d3, f + w * du
        u = f + self.law(t, (s[0] - p0, s[1] - p1, s[2] - p2, s[3] - p3), 0.0, l)
        if obs is not None and self.force_limit is not None:
            self._watch_saturation(t, u)
        if self.has_sliding_variable:
            self.sigma = self.law.sigma
        return u


    def _watch_saturation(self, t, u):
        """The share of the observer's shift the tracker follows: dropped to
        0 once the command has stayed past the drive's limit for
        SATURATED_FALLBACK s (a drive too weak to carry the payload against
        the force, the shift's trolley offset l F / (m g) asking more than
        its headroom, would otherwise ring at the limit), and taken back in
        a SHIFT_RAMP s ramp once the command has stayed within the limit
        for SATURATED_FALLBACK s (slower than the sway: the drive follows)."""
        dt = 0.0 if self._last is None else t - self._last
        self._last = t
        if abs(u) > self.force_limit:
            self._free_since = None
            self._saturated_since = t if self._saturated_since is None else self._saturated_since
            if t - self._saturated_since >= SATURATED_FALLBACK:
                self._share = 0.0
            return
        self._saturated_since = None
        self._free_since = t if self._free_since is None else self._free_since
        if self._share < 1.0 and t - self._free_since >= SATURATED_FALLBACK:
            self._share = min(1.0, self._share + dt / SHIFT_RAMP)


#: s: how long the command may stay past the drive's limit before the
#: payload observer's shift is dropped, and within it before the shift is
#: taken back (PlannedTracker._watch_saturation): a tenth of the shortest
#: sway period in the envelope (4 m: 4 s), longer than a tick's kick.
SATURATED_FALLBACK = 0.3
#: s: the ramp that takes a dropped shift back in, two sway periods of a 10 m rope.
SHIFT_RAMP = 12.0

#: The trackers' default state weight: the thesis's, with the position
#: weighted 4x more (5e8 -> 2e9 per m^2): the plan already moves the crane,
#: the feedback only corrects it, and a stiffer one rejects the gust sooner.
TRACKING_Q = (2e9, 1e2, 5e11, 1e2)

#: Weight of the position error's integral in the tracker's LQR, per (m s)^2:
#: its closed-loop pole near 0.5 rad/s, slower than the sway, faster than
#: the move's end.
INTEGRAL_WEIGHT = 1e8


def integral_lqr(A, B, *, Q, R, weight=INTEGRAL_WEIGHT) -> tuple[np.ndarray, float]:
    """(K (4,), ki) of the LQR on the model augmented with the position
    error's integral z' = x_0: u = -K x - ki z."""
    from .lqr import lqr_gain
    import scipy.linalg

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(4, 1)
    Aa = np.zeros((5, 5))
    Aa[:4, :4], Aa[4, 0] = A, 1.0
    Ba = np.vstack([B, [[0.0]]])
    Qd = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q, dtype=float)
    Qa = scipy.linalg.block_diag(Qd, [[weight]])
    P = scipy.linalg.solve_continuous_are(Aa, Ba, Qa, np.array([[float(R)]]))
    K = (Ba.T @ P / float(R)).reshape(-1)
    return K[:4], float(K[4])


def planned(A, B, planner=None, rope=None, *, Q=None, R=None, plan_force_fraction=None, plan_speed_fraction=None,
            plan_objective=None, plan_band=None, payload_observer=None, plan_model=None):
    """Design the planned-trajectory tracker with an LQR on (A, B).

    Parameters
    ----------
    A, B : array_like
        Axis model (state [position, velocity, angle, angular velocity], input N).
    planner : callable
        ``planner(force_fraction, speed_fraction) -> AxisPlan``: the axis's
        plan within those fractions of the drive's force and speed limits
        (crane_mj.sim.design passes one made from the scenario).
    Q, R : keyword-only
        The inner LQR's weights (:data:`TRACKING_Q` and the thesis's R = 0.1 by default), on the model
        augmented with the position error's integral (weight
        :data:`INTEGRAL_WEIGHT`).
    plan_force_fraction, plan_speed_fraction : float, keyword-only
        Share of the force and speed limits the plan may use (PLAN_FORCE_FRACTION, PLAN_SPEED_FRACTION):
        the rest is the feedback's headroom.
    plan_objective : {"rest", "band"}, keyword-only
        What the plan minimises: the time to rest at the goal (default), or
        the time after which the payload stays within ``plan_band`` m of it.
        Passed to the planner as ``objective=`` and ``band=`` only when set.
    rope : crane_mj.controllers.RopePlan, optional
        The hoist's planned rope length, for the payload observer's model
        (the rope's pull changes with l''); None: a held rope.
    payload_observer : float, keyword-only
        Bandwidth of the estimate of the force on the payload, rad/s
        (crane_mj.controllers.payload_force, default
        PAYLOAD_OBSERVER_BANDWIDTH); 0 switches it off (the trolley, not the
        payload, then tracks the plan).
    plan_model : {None, "single"}, keyword-only
        The model (controller.plan_model): this design is the single
        pendulum's; "double" is refused here (controllers.planned_double.planned_double).
    """
    check_single_model(plan_model, "controllers.planned_double.planned_double")
    from .base import check_model, check_positive, check_weight
    from .lqr import THESIS_R

    if planner is None:
        raise ValueError("the planned controller needs a planner (the scenario's start, goal and limits)")
    A, B = check_model(A, B)
    Q = check_weight(TRACKING_Q if Q is None else Q, "Q")
    R = check_positive(THESIS_R if R is None else R, "R")
    extra = {k: v for k, v in (("objective", plan_objective), ("band", plan_band)) if v is not None}
    plan = planner(PLAN_FORCE_FRACTION if plan_force_fraction is None else plan_force_fraction,
                   PLAN_SPEED_FRACTION if plan_speed_fraction is None else plan_speed_fraction, **extra)
    return PlannedTracker(plan, IntegralLQR(*integral_lqr(A, B, Q=Q, R=R)), observer=payload_observer_for(A, B, payload_observer, rope),
                          rope_length=model_physics(A, B)[2])


def payload_observer_for(A, B, bandwidth=None, rope=None):
    """The payload-force observer of an axis model.

    Parameters
    ----------
    A, B : array_like
        The axis model (thesis eq. 3.6/3.7): the payload's mass, gravity and
        the driven mass are read from it.
    bandwidth : float or None
        rad/s; None: PAYLOAD_OBSERVER_BANDWIDTH; 0: off.
    rope : crane_mj.controllers.RopePlan or None
        The hoist's plan (its l'' in the rope's pull); None: a held rope.

    Returns
    -------
    PayloadForceObserver or None
        Five states (the force, its rate and curvature: the shift's force
        has the trolley's inertia); None where off.
    """
    from .payload_force import PAYLOAD_OBSERVER_BANDWIDTH, PayloadForceObserver

    bandwidth = PAYLOAD_OBSERVER_BANDWIDTH if bandwidth is None else float(bandwidth)
    if bandwidth < 0 or not math.isfinite(bandwidth):
        raise ValueError(f"payload_observer must be a bandwidth >= 0 rad/s (0: off), got {bandwidth!r}")
    if bandwidth == 0:
        return None
    mass, gravity, _ = model_physics(A, B)
    driven = 1.0 / float(np.asarray(B, dtype=float).reshape(-1)[1])
    return PayloadForceObserver(mass, gravity, bandwidth, driven_mass=driven, rope=rope)
