"""The scenario schema: the :class:`Scenario` of frozen-dataclass sections
(crane_mj.scenario.sections), and the rules between them.

With nothing set, a :class:`Scenario` is the thesis's x-axis LQR run: a 1 m
set-point step on x at t = 0 from rest, 30 s, RK4 at 1 ms, no disturbance.
Everything beyond the thesis is off by default.
"""

from __future__ import annotations

import dataclasses
import math

from ..errors import UsageError
from .fields import show
from .sections import (  # noqa: F401 - the schema re-exports its sections
    AXES, CONTROLLER_OPTIONS, CONTROLLERS, DISTURBANCE_KINDS, INTEGRATORS, MAX_STEPS, MIN_TIMESTEP, MAX_MASS,
    ROPE_RANGE, GRAVITY_RANGE, MAX_POSITION, RATE_RANGE, MAX_WEIGHT, MAX_BANDWIDTH, SPREADER_GAP, MIN_HANGING_ROPE,
    PIVOT_HEIGHT, CONTAINER_HALF_HEIGHT, MAX_HANGING_ROPE,
    check_axis, CraneParams, Sim, Reference, Initial, Controller, Disturbance, Drive, DriveX, DriveY, Friction,
    Hoist, Wind, Shaping, Sensing, ESTIMATORS, SWAY_SENSORS, SECTIONS,
)


@dataclasses.dataclass(frozen=True)
class Scenario:
    """Everything one simulation needs, validated.

    Build it with :func:`crane_mj.load_scenario` (files, shipped names,
    overrides), :meth:`from_mapping`, or from its sections in Python; every
    key, its unit and range is listed in docs/scenarios.md. Values are SI
    inside (angles in rad; scenario files give some keys in degrees, as
    their names say).

    Attributes
    ----------
    crane : CraneParams
        Masses kg, rope length m, gravity m/s^2.
    sim : Sim
        Duration s, timestep s, integrator, control period s.
    reference : Reference
        The set points, m: a step, waypoints, a speed profile.
    initial : Initial
        The initial state: positions m, speeds m/s, sway angles and rates.
    controller : Controller
        The control law by name and its design options.
    disturbance : Disturbance
        Forces on the drives (matched) or the payload, N: steps, sines,
        white noise.
    drive_x, drive_y : DriveX, DriveY
        Each drive: force mode (N) or speed mode (m/s), limits, lag s,
        delay s.
    friction : Friction
        Viscous N s/m and Coulomb N friction per axis.
    hoist : Hoist
        Hoisting: target rope length m, start s, speed and acceleration
        limits, servo bandwidth rad/s, force limit N.
    wind : Wind
        Wind speed m/s and direction, a gust, drag coefficient, area m^2,
        air density kg/m^3.
    shaping : Shaping
        The input shaper of the set point.
    sensing : Sensing
        Sensors and the estimator (noise, latency s, rates Hz).

    Raises
    ------
    crane_mj.errors.UsageError
        For a value out of its range, in one line naming the key.
    """

    crane: CraneParams = dataclasses.field(default_factory=CraneParams)
    sim: Sim = dataclasses.field(default_factory=Sim)
    reference: Reference = dataclasses.field(default_factory=Reference)
    initial: Initial = dataclasses.field(default_factory=Initial)
    controller: Controller = dataclasses.field(default_factory=Controller)
    disturbance: Disturbance = dataclasses.field(default_factory=Disturbance)
    drive_x: DriveX = dataclasses.field(default_factory=DriveX)
    drive_y: DriveY = dataclasses.field(default_factory=DriveY)
    friction: Friction = dataclasses.field(default_factory=Friction)
    hoist: Hoist = dataclasses.field(default_factory=Hoist)
    wind: Wind = dataclasses.field(default_factory=Wind)
    shaping: Shaping = dataclasses.field(default_factory=Shaping)
    sensing: Sensing = dataclasses.field(default_factory=Sensing)

    def __post_init__(self):
        for name, cls in SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise TypeError(f"Scenario.{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")
        self._check()

    @classmethod
    def from_mapping(cls, mapping: dict, *, base: "Scenario | None" = None) -> "Scenario":
        """A scenario from ``{section: {key: value}}`` over ``base``.

        Parameters
        ----------
        mapping : dict
            Sections and keys as scenario files give them (edge keys, degrees
            where the key says so).
        base : Scenario or None
            The values the mapping changes (None: the defaults).

        Returns
        -------
        Scenario

        Raises
        ------
        crane_mj.errors.UsageError
            For an unknown section or key or a value out of range.
        """
        if not isinstance(mapping, dict):
            raise UsageError("a scenario must be a table of sections")
        base = base or cls()
        changes = {}
        for section, table in mapping.items():
            if section not in SECTIONS:
                raise UsageError(f"unknown section {show(section)}; allowed: {', '.join(SECTIONS)}")
            changes[section] = SECTIONS[section].from_mapping(table, base=getattr(base, section))
        return dataclasses.replace(base, **changes)

    def to_mapping(self) -> dict:
        """The scenario in scenario-file form.

        Returns
        -------
        dict
            ``{section: {key: value}}``, edge keys and degrees: what
            :meth:`from_mapping` takes back.
        """
        return {name: getattr(self, name).to_mapping() for name in SECTIONS}

    def to_json(self) -> dict:
        """Every value, SI units inside (radians).

        Returns
        -------
        dict
            ``dataclasses.asdict`` of the scenario.
        """
        return dataclasses.asdict(self)

    def replace(self, **changes) -> "Scenario":
        """A copy with whole sections replaced, validated.

        Parameters
        ----------
        **changes
            Section name -> section (``sim=Sim(duration=5.0)``).

        Returns
        -------
        Scenario
        """
        return dataclasses.replace(self, **changes)

    def drive(self, axis: str) -> Drive:
        """The drive section of an axis.

        Parameters
        ----------
        axis : {"x", "y"}

        Returns
        -------
        Drive
            ``drive_x`` or ``drive_y``.
        """
        check_axis(axis)
        return self.drive_x if axis == "x" else self.drive_y

    def design_params(self) -> CraneParams:
        """The crane the controller is designed for.

        Returns
        -------
        CraneParams
            The crane with ``controller.design_payload_mass`` (kg) and
            ``controller.design_rope_length`` (m) in place of the true ones where
            they are set (a mismatch).
        """
        c = self.controller
        changes = {k: v for k, v in (("payload_mass", c.design_payload_mass), ("rope_length", c.design_rope_length))
                   if v is not None}
        return self.crane.replace(**changes) if changes else self.crane

    def with_controller(self, name: str) -> "Scenario":
        """A copy with controller ``name`` (its other design options kept).

        Parameters
        ----------
        name : str
            A design (``"lqr"``, ...) or a factory ``"package.module:factory"``.

        Returns
        -------
        Scenario
        """
        return self.replace(controller=self.controller.with_name(name))

    def _check(self):
        for key, length in (("crane.rope_length", self.crane.rope_length), ("hoist.target_length", self.hoist.target_length)):
            if length is not None and length > MAX_HANGING_ROPE:
                raise UsageError(f"{key} must be at most {MAX_HANGING_ROPE:g} m, got {length:g}: the rope hangs from the "
                                 f"trolley's pivot {PIVOT_HEIGHT:g} m above the floor and the container reaches "
                                 f"{CONTAINER_HALF_HEIGHT:g} m below the rope's end")
        if self.crane.hook_mass is not None and self.hoist.target_length is not None and \
                self.hoist.target_length + self.crane.sling_length > MAX_HANGING_ROPE:
            raise UsageError(f"hoist.target_length + crane.sling_length must be at most {MAX_HANGING_ROPE:g} m, got "
                             f"{self.hoist.target_length + self.crane.sling_length:g}: the payload would sink into the floor")
        if self.crane.rope_stiffness is not None and self.hoist.target_length is not None and \
                self.hoist.force_limit is not None:
            raise UsageError("hoist.force_limit cannot be combined with crane.rope_stiffness: with an elastic rope the "
                             "hoist's servo drives a drum that holds the rope still (docs/payload.md), not the load; "
                             "unset one of them")
        if self.crane.hook_mass is None:
            for f in ("sling_x", "sling_y", "sling_x_rate", "sling_y_rate"):
                if getattr(self.initial, f) != 0:
                    raise UsageError(f"initial.{f}_deg needs crane.hook_mass and crane.sling_length: the slings hang "
                                     "below a hook block, and without one there are none to start swinging")
        for axis in AXES:
            drive = self.drive(axis)
            if drive.mode == "force" and drive.speed_limit is not None and drive.delay > 0:
                raise UsageError(f"drive_{axis}.speed_limit cannot be combined with drive_{axis}.delay: the speed governor "
                                 "acts on the drive's output, which MuJoCo's transport delay lies beyond; set one of them")
        ref = self.reference
        for k, axis in enumerate(AXES):
            start = getattr(self.initial, axis)
            moves = getattr(ref, axis) != start or any(w[1 + k] != getattr(ref, axis) for w in ref.waypoints)
            drive = self.drive(axis)
            if ref.profile == "trapezoid" and moves and (drive.speed_limit is None or drive.accel_limit is None):
                raise UsageError(f'reference.profile = "trapezoid" needs drive_{axis}.speed_limit and drive_{axis}.accel_limit')
        d = self.disturbance
        nyquist = 0.5 / self.sim.timestep
        if d.kind == "white" and d.bandwidth >= nyquist:
            raise UsageError(f"disturbance.bandwidth must be below the Nyquist frequency {nyquist:g} Hz, got {d.bandwidth}")
        # The noise is scaled by its filter's impulse response, computed over
        # 20 periods of the corner frequency: a corner too low for that to fit
        # the step budget would allocate without end.
        lowest = 20.0 / (MAX_STEPS * self.sim.timestep)
        if d.kind == "white" and d.bandwidth < lowest:
            raise UsageError(f"disturbance.bandwidth must be at least {lowest:.3g} Hz at sim.timestep = {self.sim.timestep:g} s "
                             f"(20 periods of the noise filter in at most {MAX_STEPS:.0e} steps), got {d.bandwidth!r}")
        c = self.controller
        for axis in AXES:
            drive = self.drive(axis)
            if drive.mode == "speed" and drive.speed_bandwidth * self.sim.timestep > 0.5:
                raise UsageError(f"drive_{axis}.speed_bandwidth x sim.timestep must be at most 0.5 for a stable speed loop, "
                                 f"got {drive.speed_bandwidth * self.sim.timestep:g}")
        # The super-twisting law divides by its horizon squared: below one
        # physics step the prediction means nothing (and 1e-300 s squared is 0).
        if c.horizon is not None and c.horizon < self.sim.timestep:
            raise UsageError(f"controller.horizon must be at least sim.timestep ({self.sim.timestep:g} s), got {c.horizon!r}; "
                             f"leave it unset for one control tick")
        if self.drive_x.lag == "second" or self.drive_y.lag == "second":
            for axis in AXES:
                drive = self.drive(axis)
                if drive.lag == "second" and drive.natural_frequency * self.sim.timestep > 0.5:
                    raise UsageError(f"drive_{axis}.natural_frequency x sim.timestep must be at most 0.5 for a stable "
                                     f"second-order lag, got {drive.natural_frequency * self.sim.timestep:g}")
        self._check_payload_designs()

    def _check_payload_designs(self):
        """The designs on the double pendulum (issue #27) need the hook block they are designed on."""
        hook = getattr(self.crane, "hook_mass", None) is not None
        if self.shaping.shaper in ("zv-zv", "zvd-zvd", "ei-ei") and not hook:
            raise UsageError(f'shaping.shaper = "{self.shaping.shaper}" is a two-mode shaper for a hook block and a '
                             "payload on slings: set crane.hook_mass and crane.sling_length, or use zv, zvd or ei")
        if self.controller.plan_model == "double":
            self._check_double_plan(hook)
        if self.controller.name == "lqr-double":
            if not hook:
                raise UsageError('controller.name = "lqr-double" is designed on the double pendulum: set crane.hook_mass '
                                 'and crane.sling_length, or use "lqr"')
            if not (self.sensing.estimator == "perfect" or (self.sensing.estimator == "measured"
                                                             and self.sensing.sway_sensor == "inclinometer")):
                raise UsageError('controller.name = "lqr-double" takes the hook\'s state: sensing.estimator = "perfect" '
                                 '(the rope\'s angle exactly) or "measured" with sensing.sway_sensor = "inclinometer" '
                                 "(the rope's angle as sampled); the camera sees the payload's centre and the "
                                 "Kalman filters are the single pendulum's")
            for axis in AXES:
                if self.drive(axis).mode == "speed":
                    raise UsageError(f'controller.name = "lqr-double" commands a force: drive_{axis}.mode = "speed" '
                                     "is not built for it")

    def _check_double_plan(self, hook: bool):
        """controller.plan_model = "double": a hook crane, the hook's state sensed, one rope length."""
        c, key = self.controller, 'controller.plan_model = "double"'
        if not hook:
            raise UsageError(f'{key} plans on the double pendulum: set crane.hook_mass and crane.sling_length, or use "single"')
        if c.plan_objective == "band":
            raise UsageError(f'{key} plans to rest; controller.plan_objective = "band" is planned on the single pendulum only')
        if c.payload_observer:
            raise UsageError(f"{key} has no payload-force observer (it is the single pendulum's): leave "
                             "controller.payload_observer unset or 0")
        if self.hoist.target_length is not None:
            raise UsageError(f"{key} is designed at one rope length: hoist.target_length (a hoist while moving) is "
                             'not built for it; use "single"')
        if not (self.sensing.estimator == "perfect" or (self.sensing.estimator == "measured"
                                                         and self.sensing.sway_sensor == "inclinometer")):
            raise UsageError(f'{key} takes the hook\'s state, as lqr-double: sensing.estimator = "perfect" or '
                             '"measured" with sensing.sway_sensor = "inclinometer"')

    def warnings(self) -> list[str]:
        """Settings that are valid but cannot act within the run.

        Returns
        -------
        list of str
            One line each naming the key and why (the command line prints them;
            :func:`crane_mj.load_scenario` issues them as CraneMJWarning).
        """
        sim = self.sim
        last = sim.last_step
        run = f"the run's last step (t = {last:g} s, sim.duration = {sim.duration:g} s)"
        out = []
        for i, (t, _, _) in enumerate(self.reference.waypoints):
            if t > last:
                out.append(f"reference.waypoints[{i}] at t = {t:g} s comes after {run}: it cannot act")
        d = self.disturbance
        if (d.kind != "none" or d.payload_force_x or d.payload_force_y) and d.start > last:
            out.append(f"disturbance.start = {d.start:g} s comes after {run}: the disturbance cannot act")
        h = self.hoist
        if h.target_length is not None:
            if h.start > last:
                out.append(f"hoist.start = {h.start:g} s comes after {run}: the hoist cannot move")
            if h.target_length < MIN_HANGING_ROPE:
                out.append(f"hoist.target_length = {h.target_length:g} m is shorter than about {MIN_HANGING_ROPE:g} m, "
                           f"the {SPREADER_GAP:g} m from the container's centre to its spreader: "
                           f"the container would be hoisted into the trolley")
        if self.crane.rope_length < MIN_HANGING_ROPE:
            out.append(f"crane.rope_length = {self.crane.rope_length:g} m is shorter than about {MIN_HANGING_ROPE:g} m, "
                       f"the {SPREADER_GAP:g} m from the container's centre to its spreader: "
                       f"the container is drawn inside the trolley")
        c = self.crane
        if c.rope_stiffness is not None:
            # The bounce is fastest on the shortest rope the run reaches (k = EA / L).
            shortest = min(c.rope_length, h.target_length if h.target_length is not None else c.rope_length)
            bounce = math.sqrt(c.rope_stiffness / shortest / c.hanging_mass)
            if bounce * sim.timestep > 0.5:
                out.append(f"crane.rope_stiffness = {c.rope_stiffness:g} N bounces the load at {bounce:.3g} rad/s, "
                           f"{bounce * sim.timestep:.2g} rad per sim.timestep: RK4 resolves it poorly past 0.5 and "
                           f"is unstable past 2.8 (shorten sim.timestep below {0.5 / bounce:.2g} s)")
        w = self.wind
        if w.gust_speed and w.gust_start > last:
            out.append(f"wind.gust_start = {w.gust_start:g} s comes after {run}: the gust cannot blow")
        s = self.sensing
        if s.uses_sway_sensor() and sim.control_ratio:
            period = sim.timestep * sim.control_ratio
            every = max(1, round(1.0 / (s.sway_rate * period)))
            if abs(every * period * s.sway_rate - 1.0) > 1e-6:
                out.append(f"sensing.sway_rate = {s.sway_rate:g} Hz is not a whole number of control ticks "
                           f"({period:g} s): the sensor is sampled every {every} tick(s), {1.0 / (every * period):g} Hz")
            late = round(s.sway_latency / period)
            if abs(late * period - s.sway_latency) > 1e-9:
                out.append(f"sensing.sway_latency = {s.sway_latency:g} s is rounded to {late} control tick(s), "
                           f"{late * period:g} s")
        for axis in AXES:
            delay = self.drive(axis).delay
            # A command reaches the drive after the delay in whole steps,
            # rounded up as in crane_mj.plant.delay_samples: one due after the
            # last step never arrives (compared in time: 1e300 s is no step count).
            if delay > (sim.steps - 1 + 1e-9) * sim.timestep:
                out.append(f"drive_{axis}.delay = {delay:g} s outlasts {run}: no command reaches the drive")
        return out
