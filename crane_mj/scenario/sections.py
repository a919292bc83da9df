"""The scenario's sections: frozen dataclasses, one per table of a scenario
file, with the unit, rule and the one default of every value, and the
bounds they are held to."""

from __future__ import annotations

import dataclasses
import math

from .. import thesis
from ..errors import UsageError
from .fields import Section, check_value, document_fields, field, show

AXES = ("x", "y")

#: Controller names as scenarios spell them, and the design options each
#: takes (the keyword options of its design function in crane_mj.controllers;
#: a test keeps the two in step).
CONTROLLER_OPTIONS = {
    "none": (),
    "lqr": ("Q", "R"),
    "lqr-double": ("Q", "R"),
    "lqr-pid": ("Q", "R", "structure", "eni"),
    "lqr-smc": ("Qs", "eta0", "eta1"),
    "smc-boundary": ("Qs", "eta0", "eta1", "phi"),
    "smc-twisting": ("Qs", "k1", "k2", "discretization", "horizon"),
    "servo": ("bandwidth", "damping"),
    "planned": ("Q", "R", "plan_force_fraction", "plan_speed_fraction", "plan_objective", "plan_band", "payload_observer",
                "plan_model"),
    "mpc": ("Q", "R", "plan_force_fraction", "plan_speed_fraction", "mpc_rate", "mpc_horizon", "mpc_max_sway",
            "mpc_realtime", "payload_observer", "plan_model"),
    "nmpc": ("Q", "R", "plan_force_fraction", "plan_speed_fraction", "mpc_rate", "mpc_horizon", "mpc_max_sway",
             "mpc_realtime", "nmpc_iterations"),
}
CONTROLLERS = tuple(CONTROLLER_OPTIONS)
DISTURBANCE_KINDS = ("none", "white", "bandlimited", "sine", "step")
INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")

#: Most physics steps one run may take: 1e8 steps is hours of wall time and,
#: at about 1 kB a step recorded, more memory than most machines have; a
#: duration or timestep beyond it is a typo, not a run.
MAX_STEPS = 10**8
#: Shortest physics step, s: nothing in a crane moves within a microsecond,
#: and the input shaper counts its delay (up to pi sqrt(l / g) ~ 1e4 s within
#: the bounds below) in steps, which must fit a 64-bit integer.
MIN_TIMESTEP = 1e-6

# Bounds of the physical values, far beyond any crane (the thesis's masses are
# 1.6e4 to 2e5 kg, its rope 10 m): within them every product the model and the
# designs form stays finite and MuJoCo's mass matrix stays invertible; beyond
# them MuJoCo warns of a singular inertia and numpy of overflows.
MAX_MASS = 1e9  # kg
ROPE_RANGE = (0.01, 1e4)  # m
GRAVITY_RANGE = (1e-3, 1e3)  # m/s^2
MAX_POSITION = 1e6  # m, set points and start positions
RATE_RANGE = (1e-6, 1e6)  # speed (m/s) and acceleration (m/s^2) limits of a move
#: Largest LQR/SMC weight: 1e29 past the thesis's largest (5e11); scipy's
#: Riccati solver overflows on far larger ones instead of failing cleanly.
MAX_WEIGHT = 1e40
#: Largest servo bandwidth, rad/s: its square times a mass must stay finite.
MAX_BANDWIDTH = 1e6
#: The spreader sits this far above the container's centre of mass, m (the
#: layout crane_mj.plant.model builds; it is here so that the scenario can
#: warn about it). A rope shorter than it, with some room for the spreader
#: itself, draws the container inside the trolley.
SPREADER_GAP = 1.4
MIN_HANGING_ROPE = 1.5
#: The trolley's pivot (the rope's top) above the floor, m, and the
#: container's half height below the rope's end, m (assets/crane.xml; a test
#: compares them with the compiled model). A rope longer than the difference
#: (crane.rope_length, hoist.target_length) would sink the container into the floor.
PIVOT_HEIGHT = 24.5
CONTAINER_HALF_HEIGHT = 1.295
MAX_HANGING_ROPE = PIVOT_HEIGHT - CONTAINER_HALF_HEIGHT


def check_axis(axis: str) -> None:
    if axis not in AXES:
        raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")


@dataclasses.dataclass(frozen=True)
class CraneParams(Section):
    """The crane's masses and rope (thesis Table 3.1)."""

    section = "crane"
    bridge_mass: float = field(200_000.0, unit="kg", rule="pos", doc="bridge (girders, legs, end carriages), moves along x",
                               limit=MAX_MASS)
    trolley_mass: float = field(40_000.0, unit="kg", rule="pos", doc="trolley, moves along y on the bridge", limit=MAX_MASS)
    payload_mass: float = field(16_000.0, unit="kg", rule="pos",
                                doc="payload (with the hook unless hook_mass is set), a point mass at the rope's end",
                                limit=MAX_MASS)
    rope_length: float = field(10.0, unit="m", rule="pos",
                               doc="pivot to payload, or to the hook when hook_mass is set (at t = 0 when hoisting)",
                               minimum=ROPE_RANGE[0], limit=ROPE_RANGE[1])
    gravity: float = field(9.81, unit="m/s^2", rule="pos", doc="acts along -z", minimum=GRAVITY_RANGE[0],
                           limit=GRAVITY_RANGE[1])
    hook_mass: float | None = field(None, unit="kg", rule="pos", minimum=1e-3, limit=MAX_MASS,
                                    doc="hook block, a point mass at the rope's end with the payload on slings below it "
                                        "(a double pendulum; docs/payload.md); unset: no hook")
    sling_length: float | None = field(None, unit="m", rule="pos", minimum=ROPE_RANGE[0], limit=ROPE_RANGE[1],
                                       doc="hook to the payload's centre of mass (needs hook_mass)")
    payload_size: tuple | None = field(None, "vec3", unit="m", rule="pos", minimum=0.01, limit=100.0,
                                       doc="[length, width, height] of a rigid box payload of uniform density "
                                           "(needs hook_mass); unset: a point mass")
    rope_stiffness: float | None = field(None, unit="N", rule="pos", limit=1e12,
                                         doc="elastic rope: axial stiffness EA, the rope of length L a spring of "
                                             "rope_stiffness / L N/m; unset: inextensible")
    rope_damping: float | None = field(None, unit="N s", rule="nonneg", limit=1e12,
                                       doc="elastic rope's damping, rope_damping / L N s/m (needs rope_stiffness)")

    def _check(self):
        # MuJoCo refuses bodies lighter than mjMINVAL; far below any crane.
        for name in ("bridge_mass", "trolley_mass", "payload_mass"):
            if getattr(self, name) < 1e-3:
                raise UsageError(f"crane.{name} must be at least 1e-3 kg, got {getattr(self, name)!r}")
        if (self.hook_mass is None) != (self.sling_length is None):
            raise UsageError("crane.hook_mass and crane.sling_length go together (the hook block and the slings "
                             f"below it): set both or neither, got hook_mass = {self.hook_mass!r}, "
                             f"sling_length = {self.sling_length!r}")
        if self.payload_size is not None and self.hook_mass is None:
            raise UsageError("crane.payload_size (a box on slings) needs crane.hook_mass and crane.sling_length")
        if self.payload_size is not None and self.sling_length - self.payload_size[2] / 2 < 1.0:
            raise UsageError(f"crane.sling_length must be at least 1 m more than half of crane.payload_size's height "
                             f"(the lifting beam and the slings above the box), got {self.sling_length:g} m for a "
                             f"{self.payload_size[2]:g} m tall box")
        if self.rope_damping is not None and self.rope_stiffness is None:
            raise UsageError("crane.rope_damping needs crane.rope_stiffness (an inextensible rope has no damping)")
        if self.rope_stiffness is not None:
            stretch = self.hanging_mass * self.gravity * self.rope_length / self.rope_stiffness
            if stretch > 0.1 * self.rope_length:
                raise UsageError(f"crane.rope_stiffness = {self.rope_stiffness:g} N stretches the loaded rope by "
                                 f"{stretch:.3g} m, more than 10 % of its length: it is EA in N (a 30 mm steel wire "
                                 "rope about 4e7, times the number of falls), the rope stretches about 1 %")
        if self.hook_mass is not None and self.rope_length + self.sling_length > MAX_HANGING_ROPE:
            raise UsageError(f"crane.rope_length + crane.sling_length must be at most {MAX_HANGING_ROPE:g} m, got "
                             f"{self.rope_length + self.sling_length:g}: the payload would sink into the floor")

    @property
    def hanging_mass(self) -> float:
        """All the rope carries, kg: the payload and the hook block (when set)."""
        return self.payload_mass + (self.hook_mass or 0.0)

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


@dataclasses.dataclass(frozen=True)
class Sim(Section):
    """Time: how long, the physics step and integrator, the control tick, and when a run counts as diverged."""

    section = "sim"
    duration: float = field(30.0, unit="s", rule="pos", doc="simulated time")
    timestep: float = field(0.001, unit="s", rule="pos", doc="physics step (at most 0.1 s)", limit=0.1)
    integrator: str = field("RK4", "str", choices=INTEGRATORS, doc="MuJoCo's integrator")
    control_period: float | None = field(None, unit="s", rule="pos",
                                         doc="controller tick, a whole number of steps (default one step)")
    max_sway: float = field(math.radians(60.0), unit="rad", rule="pos", degrees=True,
                            doc="a sway angle beyond this stops the run as diverged")
    record_every: int = field(1, "int", rule="pos", limit=10**9,
                              doc="record every Nth physics step (and the last); metrics see that resolution")

    def _check(self):
        if self.duration < self.timestep:
            raise UsageError(f"sim.duration must be at least one timestep ({self.timestep} s), got {self.duration}")
        # Before anything counts steps: 30 s at 1e-300 s is 3e301 of them,
        # which no integer, array or afternoon holds.
        steps = self.duration / self.timestep
        if steps > MAX_STEPS:
            raise UsageError(f"sim.duration / sim.timestep is {steps:.3g} steps ({self.duration:g} s at {self.timestep:g} s); "
                             f"a run may take at most {MAX_STEPS:.0e} steps: shorten sim.duration or lengthen sim.timestep")
        if self.timestep < MIN_TIMESTEP:
            raise UsageError(f"sim.timestep must be at least {MIN_TIMESTEP:g} s (and at most 0.1 s), got {self.timestep!r}")
        if self.control_period is not None:
            if self.control_period > self.duration:
                raise UsageError(f"sim.control_period must be at most sim.duration ({self.duration:g} s), "
                                 f"got {self.control_period:g}")
            if self.control_ratio is None:
                raise UsageError(f"sim.control_period must be a whole number of sim.timestep ({self.timestep} s), "
                                 f"got {self.control_period}")

    @property
    def steps(self) -> int:
        """Physics steps of the run (duration rounded to whole steps)."""
        return int(round(self.duration / self.timestep))

    @property
    def last_step(self) -> float:
        """Time of the run's last physics step, s: a change at a later time
        reaches only the final sample, which is recorded but not stepped."""
        return (self.steps - 1) * self.timestep

    @property
    def control_ratio(self) -> int | None:
        """Physics steps per control tick (None if the period is not a whole number of them)."""
        if self.control_period is None:
            return 1
        ratio = round(self.control_period / self.timestep)
        if ratio < 1 or abs(ratio * self.timestep - self.control_period) > 1e-9 * self.control_period:
            return None
        return int(ratio)


@dataclasses.dataclass(frozen=True)
class Reference(Section):
    """The set points: a move from t = 0 (m), later waypoints, and the shape of each move."""

    section = "reference"
    x: float = field(1.0, unit="m", doc="x set point from t = 0", limit=MAX_POSITION)
    y: float = field(0.0, unit="m", doc="y set point from t = 0", limit=MAX_POSITION)
    waypoints: tuple = field((), "waypoints", doc="later set points [[t s, x m, y m], ...]", limit=MAX_POSITION)
    profile: str = field("step", "str", choices=("step", "smooth", "trapezoid"),
                         doc="shape of each move: step; smooth (minimum jerk over smooth_time); trapezoid (drive limits)")
    smooth_time: float = field(10.0, unit="s", rule="pos", doc="duration of a smooth move")


@dataclasses.dataclass(frozen=True)
class Initial(Section):
    """The state at t = 0: positions (m), speeds (m/s), sway angles (deg) and rates (deg/s)."""

    section = "initial"
    x: float = field(0.0, unit="m", limit=MAX_POSITION)
    y: float = field(0.0, unit="m", limit=MAX_POSITION)
    x_dot: float = field(0.0, unit="m/s")
    y_dot: float = field(0.0, unit="m/s")
    sway_x: float = field(0.0, unit="rad", degrees=True, limit=math.pi / 2, doc="theta_x")
    sway_y: float = field(0.0, unit="rad", degrees=True, limit=math.pi / 2, doc="theta_y")
    sway_x_rate: float = field(0.0, unit="rad/s", degrees=True)
    sway_y_rate: float = field(0.0, unit="rad/s", degrees=True)
    sling_x: float = field(0.0, unit="rad", degrees=True, limit=math.pi / 2,
                           doc="the slings' angle relative to the rope, as sway_x (needs crane.hook_mass)")
    sling_y: float = field(0.0, unit="rad", degrees=True, limit=math.pi / 2,
                           doc="the slings' angle relative to the rope, as sway_y (needs crane.hook_mass)")
    sling_x_rate: float = field(0.0, unit="rad/s", degrees=True)
    sling_y_rate: float = field(0.0, unit="rad/s", degrees=True)

    def generalized(self) -> tuple:
        """[x, y, theta_x, theta_y, x_dot, y_dot, theta_x_dot, theta_y_dot]."""
        return (self.x, self.y, self.sway_x, self.sway_y, self.x_dot, self.y_dot, self.sway_x_rate, self.sway_y_rate)

    def slings(self) -> tuple:
        """[sling_x, sling_y, sling_x_dot, sling_y_dot] (rad, rad/s), relative to the rope."""
        return (self.sling_x, self.sling_y, self.sling_x_rate, self.sling_y_rate)


@dataclasses.dataclass(frozen=True)
class Controller(Section):
    """The feedback law on both axes, what its design assumes, and its options (each off means the law's own default)."""

    section = "controller"
    name: str = field("lqr", "str", choices=CONTROLLERS,
                      doc="the feedback law on both axes, or a user's factory: 'package.module:factory' or 'file.py:factory'")
    design_axis: str = field("x", "str", choices=("x", "own"),
                             doc="x: designed once on the x-axis model and reused on y, as the thesis; own: per axis")
    design_payload_mass: float | None = field(None, unit="kg", rule="pos", doc="payload the design assumes (mismatch)",
                                              minimum=1e-3, limit=MAX_MASS)
    design_rope_length: float | None = field(None, unit="m", rule="pos", doc="rope length the design assumes (mismatch)",
                                             minimum=ROPE_RANGE[0], limit=ROPE_RANGE[1])
    schedule: str = field("off", "str", choices=("off", "rope"), doc="rope: blend designs over the rope length")
    schedule_lengths: tuple = field((3.0, 5.0, 7.5, 10.0, 14.0, 20.0), "numlist", unit="m", rule="pos",
                                    doc="grid of the schedule", minimum=ROPE_RANGE[0], limit=ROPE_RANGE[1])
    Q: tuple | None = field(None, "vec4", rule="nonneg", doc="LQR state weight diagonal (thesis 5e8, 1e2, 5e11, 1e2); lqr-double: the angle and "
                            "rate weights on the hook's and the payload's angles both",
                            limit=MAX_WEIGHT)
    R: float | None = field(None, rule="pos", doc="LQR input weight (thesis 0.1)", limit=MAX_WEIGHT)
    Qs: tuple | None = field(None, "vec4", rule="pos", doc="SMC surface weight diagonal (thesis 2e3, 1e4, 2e6, 2e6)",
                             limit=MAX_WEIGHT)
    eta0: float | None = field(None, unit="1/s", rule="pos", doc="SMC reaching rate (1)")
    eta1: float | None = field(None, unit="N", rule="nonneg", doc="SMC disturbance bound (0)")
    phi: float | None = field(None, rule="pos", doc="boundary layer width (unset: controllers.smc.BOUNDARY_LAYER)")
    k1: float | None = field(None, rule="pos", doc="super-twisting gain (1.5)")
    k2: float | None = field(None, rule="pos", doc="super-twisting gain (1.1)")
    discretization: str | None = field(None, "str", choices=("implicit", "explicit"), doc="super-twisting law")
    horizon: float | None = field(None, unit="s", rule="pos", doc="super-twisting prediction horizon (0.05)")
    bandwidth: float | None = field(None, unit="rad/s", rule="pos", doc="servo bandwidth (3)", limit=MAX_BANDWIDTH)
    damping: float | None = field(None, rule="pos", doc="servo damping ratio (1)", limit=MAX_BANDWIDTH)
    structure: str | None = field(None, "str", choices=("cascade", "cascade-inner", "parallel", "parallel-rate", "beside", "output"),
                                  doc="LQR-PID: where the PIDs sit (docs/pid_search.md)")
    eni: str | None = field(None, "str", choices=("force", "position", "latch", "off"),
                            doc="LQR-PID: the adaptive integrator's rule (docs/pid_search.md)")

    plan_force_fraction: float | None = field(None, rule="pos", doc="planned, mpc, nmpc: share of the drive's force limit "
                                              "the plan uses (0.85; the rest is the feedback's)", limit=1.0)
    plan_speed_fraction: float | None = field(None, rule="pos", doc="planned, mpc, nmpc: share of the drive's speed limit "
                                              "the plan uses (0.97)", limit=1.0)
    plan_objective: str | None = field(None, "str", choices=("rest", "band"),
                                       doc='planned: what the plan minimises: "rest" the time to rest at the goal, '
                                           '"band" the time after which the payload stays within plan_band of it (rest)')
    plan_model: str | None = field(None, "str", choices=("single", "double"),
                                   doc='planned, mpc: the model they plan, predict and feed back on: "single" the pendulum '
                                       'of the payload on the rope, "double" a hook crane\'s hook block and payload on '
                                       'slings (crane.hook_mass; docs/payload.md) (single)')
    plan_band: float | None = field(None, unit="m", rule="pos", doc='planned: the band of plan_objective = "band" (0.05)',
                                    limit=1e3)
    payload_observer: float | None = field(None, unit="rad/s", rule="nonneg",
                                           doc="planned, mpc: bandwidth of the estimate of the force on the payload (a gust) "
                                               "whose shift holds the payload on the plan (6 with exact sensing, off where sensed); 0: off", limit=100.0)
    mpc_rate: float | None = field(None, unit="Hz", rule="pos", doc="mpc, nmpc: solves per second (mpc 20, nmpc 10)", minimum=1.0,
                                   limit=1000.0)
    mpc_horizon: float | None = field(None, unit="s", rule="pos", doc="mpc, nmpc: prediction horizon (3)", minimum=0.01,
                                      limit=60.0)
    mpc_max_sway: float | None = field(None, unit="rad", rule="pos", degrees=True,
                                       doc="mpc, nmpc: sway-angle constraint, soft (5 deg)", limit=math.pi / 4)
    mpc_realtime: bool | None = field(None, "bool", doc="mpc, nmpc: drop a solve slower than its period (wall clock: the run "
                                      "then depends on the machine's load); off: such solves are counted and used (false)")
    nmpc_iterations: int | None = field(None, "int", rule="pos", doc="nmpc: cap on the SQP iterations per solve "
                                        "(1: the real-time iteration)", limit=100)

    def __post_init__(self):
        # A user's factory ("package.module:factory", "file.py:factory") is
        # checked for its form here and imported only when a run designs it.
        if isinstance(self.name, str) and ":" in self.name:
            where, _, attr = self.name.rpartition(":")
            if not where.strip() or not attr.isidentifier():
                raise UsageError(f"controller.name must be one of {', '.join(CONTROLLERS)} or a factory "
                                 f"'package.module:factory' or 'path/to/file.py:factory', got {show(self.name)}")
            for f in dataclasses.fields(self):
                if f.name != "name":
                    object.__setattr__(self, f.name, check_value(f"{self.section}.{f.name}", f, getattr(self, f.name)))
            for key in self.option_names():
                if getattr(self, key) is not None:
                    raise UsageError(f"controller.{key} is a built-in design's option; a factory controller "
                                     f"({self.name}) takes none (its factory reads the scenario)")
            if self.schedule == "rope":
                raise UsageError('controller.schedule = "rope" blends built-in designs; a factory controller '
                                 f"({self.name}) schedules itself")
            return
        if isinstance(self.name, str) and self.name not in CONTROLLERS:
            raise UsageError(f"controller.name must be one of {', '.join(CONTROLLERS)} or a factory "
                             f"'package.module:factory' or 'path/to/file.py:factory', got {show(self.name)}")
        super().__post_init__()

    def _check(self):
        allowed = CONTROLLER_OPTIONS[self.name]
        for key in self.option_names():
            if getattr(self, key) is not None and key not in allowed:
                raise UsageError(f"controller.{key} is not an option of controller {self.name!r}; "
                                 f"its options: {', '.join(allowed) or 'none'}")
        if self.schedule == "rope" and self.name == "none":
            raise UsageError('controller.schedule = "rope" needs a controller')
        if self.schedule == "rope" and self.design_rope_length is not None:
            raise UsageError('controller.design_rope_length cannot be combined with controller.schedule = "rope", '
                             "which designs on each of controller.schedule_lengths; set one of them")

    @staticmethod
    def option_names() -> tuple[str, ...]:
        return tuple(sorted({o for opts in CONTROLLER_OPTIONS.values() for o in opts}))

    def options(self) -> dict:
        """The chosen controller's design options that are set."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k in CONTROLLER_OPTIONS.get(self.name, ())
                if (v := getattr(self, k)) is not None}

    def with_name(self, name: str) -> "Controller":
        """Controller ``name`` at its default options; design axis, design payload and rope, and schedule kept.
        A user's factory (``file.py:factory``, ``package.module:factory``) keeps the design payload and rope
        only: the built-in designs' options and schedule are not its."""
        if name == self.name:
            return self
        if isinstance(name, str) and ":" in name:  # a user's factory: its form checked by __post_init__
            return Controller(name=name, design_payload_mass=self.design_payload_mass,
                              design_rope_length=self.design_rope_length)
        if name not in CONTROLLERS:
            raise UsageError(f"unknown controller {show(name)}; allowed: {', '.join(CONTROLLERS)}, "
                             "or a factory 'path/to/file.py:factory' or 'package.module:factory'")
        return Controller(name=name, design_axis=self.design_axis, design_payload_mass=self.design_payload_mass,
                          design_rope_length=self.design_rope_length, schedule=self.schedule if name != "none" else "off",
                          schedule_lengths=self.schedule_lengths)


@dataclasses.dataclass(frozen=True)
class Disturbance(Section):
    """A matched force added to the drive command (the thesis's input path) and a steady force on the payload."""

    section = "disturbance"
    kind: str = field("none", "str", choices=DISTURBANCE_KINDS,
                      doc="matched force added to the drive command: filtered white noise, band-limited white noise "
                          "(Simulink's block), sinusoid or step")
    amplitude: float = field(thesis.SINE_AMPLITUDE, unit="N", doc="sinusoid or step amplitude")
    frequency: float = field(thesis.SINE_FREQUENCY, unit="Hz", rule="pos", doc="sinusoid frequency")
    phase: float = field(0.0, unit="rad", degrees=True, doc="sinusoid phase")
    std: float = field(1.0e4, unit="N", rule="nonneg", doc="white-noise standard deviation")
    bandwidth: float = field(10.0, unit="Hz", rule="pos", doc="white-noise bandwidth (4th-order Butterworth)")
    power: float = field(1.0e9, unit="N^2 s", rule="nonneg",
                         doc="band-limited noise power: each held sample has variance power / sample_time")
    sample_time: float = field(1.0, unit="s", rule="pos", limit=1e9,
                               doc="band-limited noise: each Gaussian sample is held this long (whole physics steps)")
    seed: int = field(0, "int", rule="nonneg", doc="noise seed (white and bandlimited)")
    shared_axes: bool = field(False, "bool", doc="noise: the same sequence on both axes (else one stream per axis)")
    start: float = field(0.0, unit="s", rule="nonneg", doc="the disturbance acts from this time")
    axes: tuple = field(("x", "y"), "axes", doc="axes it acts on")
    payload_force_x: float = field(0.0, unit="N", doc="unmatched horizontal force on the payload from start")
    payload_force_y: float = field(0.0, unit="N", doc="unmatched horizontal force on the payload from start")


@dataclasses.dataclass(frozen=True)
class Drive(Section):
    """One axis's drive; all off means the thesis's ideal force actuator."""

    section = "drive"
    force_limit: float | None = field(None, unit="N", rule="pos", doc="motor force limit (MJCF ctrlrange/forcerange)")
    speed_limit: float | None = field(None, unit="m/s", rule="pos", doc="speed the drive governs to",
                                      minimum=RATE_RANGE[0], limit=RATE_RANGE[1])
    accel_limit: float | None = field(None, unit="m/s^2", rule="pos",
                                      doc="force mode: becomes the force limit (driven mass + payload) x accel_limit; "
                                          "speed mode: the ramp of the speed reference",
                                      minimum=RATE_RANGE[0], limit=RATE_RANGE[1])
    lag: str = field("none", "str", choices=("none", "first", "second"), doc="drive lag")
    time_constant: float = field(0.1, unit="s", rule="pos", doc="first-order lag (MJCF filter under RK4, filterexact otherwise)")
    natural_frequency: float = field(10.0, unit="rad/s", rule="pos", doc="second-order lag")
    damping_ratio: float = field(0.7, rule="pos", doc="second-order lag")
    delay: float = field(0.0, unit="s", rule="nonneg", doc="transport delay (MJCF actuator delay), whole steps (rounded up)")
    mode: str = field("force", "str", choices=("force", "speed"),
                      doc="force: the controller commands the motor's force; speed: a frequency converter's speed loop "
                          "(ramp at accel_limit, clamp at speed_limit, PI) takes a speed reference")
    speed_bandwidth: float = field(5.0, unit="rad/s", rule="pos", doc="speed loop (mode = speed): critically damped PI",
                                   limit=MAX_BANDWIDTH)

    def is_ideal(self) -> bool:
        return (self.force_limit is None and self.speed_limit is None and self.accel_limit is None
                and self.lag == "none" and self.delay == 0 and self.mode == "force")

    def effective_force_limit(self, moved_mass: float) -> float | None:
        """The motor's force limit (N): in force mode the tighter of
        force_limit and moved_mass * accel_limit; in speed mode force_limit
        (the acceleration limit is the speed reference's ramp there)."""
        if self.mode == "speed":
            return self.force_limit
        limits = [f for f in (self.force_limit, None if self.accel_limit is None else moved_mass * self.accel_limit)
                  if f is not None]
        return min(limits) if limits else None


@dataclasses.dataclass(frozen=True)
class DriveX(Drive):
    """The bridge's drive (x); all off means the thesis's ideal force actuator."""

    section = "drive_x"


@dataclasses.dataclass(frozen=True)
class DriveY(Drive):
    """The trolley's drive (y); all off means the thesis's ideal force actuator."""

    section = "drive_y"


@dataclasses.dataclass(frozen=True)
class Friction(Section):
    """Slide friction the controllers do not know about."""

    section = "friction"
    viscous_x: float = field(0.0, unit="N s/m", rule="nonneg", doc="bridge slide damping")
    viscous_y: float = field(0.0, unit="N s/m", rule="nonneg", doc="trolley slide damping")
    coulomb_x: float = field(0.0, unit="N", rule="nonneg", doc="bridge slide frictionloss")
    coulomb_y: float = field(0.0, unit="N", rule="nonneg", doc="trolley slide frictionloss")


@dataclasses.dataclass(frozen=True)
class Hoist(Section):
    """Hoisting during the run: the rope's target length and the hoist's plan and servo; off keeps the rope's length."""

    section = "hoist"
    target_length: float | None = field(None, unit="m", rule="pos",
                                        doc="setting it adds a hoist slide along the rope and its servo",
                                        minimum=ROPE_RANGE[0], limit=ROPE_RANGE[1])
    start: float = field(0.0, unit="s", rule="nonneg", doc="the hoist starts moving")
    speed_limit: float = field(0.5, unit="m/s", rule="pos", minimum=RATE_RANGE[0], limit=RATE_RANGE[1])
    accel_limit: float = field(0.2, unit="m/s^2", rule="pos", minimum=RATE_RANGE[0], limit=RATE_RANGE[1])
    force_limit: float | None = field(None, unit="N", rule="pos", doc="hoist motor force limit")
    bandwidth: float = field(10.0, unit="rad/s", rule="pos", doc="hoist servo, critically damped", limit=MAX_BANDWIDTH)


@dataclasses.dataclass(frozen=True)
class Wind(Section):
    """Drag 1/2 rho C_d A |v_rel| v_rel on the payload (MuJoCo's fluid model)."""

    section = "wind"
    speed: float = field(0.0, unit="m/s", doc="steady wind")
    direction: float = field(0.0, unit="rad", degrees=True, doc="0 = +x, 90 = +y")
    gust_speed: float = field(0.0, unit="m/s", doc="peak of a (1 - cos) gust on top of the steady wind")
    gust_start: float = field(0.0, unit="s", rule="nonneg")
    gust_duration: float = field(10.0, unit="s", rule="pos")
    drag_coefficient: float = field(1.1, rule="pos", doc="a box broadside: about 1.1")
    area: float = field(15.7, unit="m^2", rule="pos", doc="a 20 ft container's side, 6.06 x 2.59")
    air_density: float = field(1.225, unit="kg/m^3", rule="pos")

    def is_calm(self) -> bool:
        return self.speed == 0 and self.gust_speed == 0


@dataclasses.dataclass(frozen=True)
class Shaping(Section):
    """An input shaper on the reference, tuned on the pendulum frequency of the planned rope."""

    section = "shaping"
    shaper: str = field("none", "str", choices=("none", "zv", "zvd", "ei", "zv-zv", "zvd-zvd", "ei-ei"),
                        doc="input shaper on the reference; zv-zv, zvd-zvd, ei-ei: two-mode, on the hook's and the "
                            "payload's frequencies (needs crane.hook_mass; docs/payload.md)")
    vtol: float = field(0.05, rule="pos", doc="EI shaper's tolerated vibration")
    frequency: str = field("pendulum", "str", choices=("pendulum", "coupled"),
                           doc="pendulum: sqrt(g/l); coupled: sqrt(g (1 + m_p/M) / l); two-mode: the double pendulum's "
                               "with the pivot held (pendulum) or the drive force held (coupled)")


#: What the controllers act on: the exact state (the thesis), the raw sensor
#: values (velocities by filtered differentiation), a Kalman filter on the
#: sensors, or a sensorless observer (encoders and the motor's force only).
ESTIMATORS = ("perfect", "measured", "kalman", "sensorless")
SWAY_SENSORS = ("camera", "inclinometer", "none")


@dataclasses.dataclass(frozen=True)
class Sensing(Section):
    """What a real anti-sway system measures, and the estimator the
    controllers act on. The defaults beyond ``estimator`` are a camera on
    the trolley: 25 Hz, 60 ms late, 0.1 deg of noise, 1 % of samples lost,
    1 mm encoders."""

    section = "sensing"
    estimator: str = field("perfect", "str", choices=ESTIMATORS,
                           doc="perfect: the exact MuJoCo state; measured: raw sensors; kalman; sensorless")
    sway_sensor: str = field("camera", "str", choices=SWAY_SENSORS,
                             doc="camera: the payload's offset seen from the trolley; inclinometer: the rope's angle")
    sway_rate: float = field(25.0, unit="Hz", rule="pos", doc="sway samples per second (on the control clock)",
                             limit=1e6)
    sway_latency: float = field(0.06, unit="s", rule="nonneg", doc="a sway sample reaches the controller this late",
                                limit=60.0)
    sway_noise: float = field(math.radians(0.1), unit="rad", rule="nonneg", degrees=True,
                              doc="Gaussian noise of a sway sample (std)", limit=math.pi / 4)
    sway_bias: float = field(0.0, unit="rad", degrees=True, doc="constant offset of the sway sensor (inclinometer)",
                             limit=math.pi / 4)
    dropout: float = field(0.01, rule="nonneg", doc="probability that a sway sample is lost", limit=0.999)
    outlier: float = field(0.0, rule="nonneg", doc="probability that a sway sample is an outlier", limit=0.999)
    outlier_size: float = field(math.radians(5.0), unit="rad", rule="nonneg", degrees=True,
                                doc="an outlier is off by this, either sign", limit=math.pi / 2)
    encoder_resolution: float = field(0.001, unit="m", rule="nonneg", doc="bridge and trolley encoders (0: exact)",
                                      limit=10.0)
    hoist_resolution: float = field(0.001, unit="m", rule="nonneg", doc="hoist encoder, the rope length (0: exact)",
                                    limit=10.0)
    force_noise: float = field(5.0e3, unit="N", rule="pos",
                               doc="unknown force on each drive the filter allows for (white, per root Hz)",
                               limit=1e12)
    payload_force_noise: float = field(1.0e3, unit="N", rule="nonneg",
                                       doc="unknown horizontal force on the payload the filter allows for (wind), per root Hz",
                                       limit=1e12)
    disturbance_state: bool = field(False, "bool",
                                    doc="estimate a slowly varying unknown force on each drive (friction)")
    disturbance_drift: float = field(2.0e3, unit="N", rule="pos",
                                     doc="how fast that force may drift (per root s)", limit=1e12)
    gate: float = field(4.0, rule="pos", doc="a sway sample further than this many sigma from the prediction is ignored",
                        limit=1e6)
    differentiator: float = field(0.05, unit="s", rule="pos",
                                  doc="time constant of the filtered derivative (estimator = measured)", limit=60.0)
    seed: int = field(0, "int", rule="nonneg", doc="seed of the sensor noise, dropouts and outliers")

    def is_perfect(self) -> bool:
        return self.estimator == "perfect"

    def uses_sway_sensor(self) -> bool:
        return self.estimator in ("measured", "kalman") and self.sway_sensor != "none"

    def _check(self):
        if self.estimator in ("measured", "kalman") and self.sway_sensor == "none":
            raise UsageError(f'sensing.estimator = "{self.estimator}" needs a sway sensor (camera or inclinometer); '
                             'without one use sensing.estimator = "sensorless"')
        if self.dropout + self.outlier >= 1.0:
            raise UsageError(f"sensing.dropout + sensing.outlier must be below 1, got {self.dropout + self.outlier:g}")


SECTIONS = {cls.section: cls for cls in (CraneParams, Sim, Reference, Initial, Controller, Disturbance, DriveX, DriveY,
                                         Friction, Hoist, Wind, Shaping, Sensing)}
for _section in (*SECTIONS.values(), Drive):  # help() lists each section's keys, units and meaning
    document_fields(_section)
