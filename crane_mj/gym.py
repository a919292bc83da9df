"""A Gymnasium environment of the crane: one control tick per step.

``CraneEnv`` is built from any scenario. Each ``env.step`` is one control
tick of ``sim.control_ratio`` physics steps (0.1 s by default, 100 steps of
1 ms), the action held over them (zero-order hold), stepped through the
closed loop's own tick (:mod:`crane_mj.sim.tick`: prepared, started and
stepped as ``crane-mj run`` steps it, with the scenario's inputs, step hook
and observer, its divergence checks and its capture of MuJoCo's warnings):
driven by the scenario's LQR, its trajectory is the one ``crane-mj run``
gives (tests/test_gym.py holds the two to 1e-9).

Importing this module defaults MUJOCO_GL to "egl" when it is unset and
MuJoCo is not imported yet (as ``crane-mj render`` does), so that rendering,
and ``check_env``, work on a headless machine. It registers (docs/gym.md)

- ``CraneMJ-v0``: the shipped realistic crane (scripts/scenarios/realistic.toml:
  force limits from its acceleration limits, drive lag, friction)
  travelling 20 m on x and 8 m on y, rope 10 m, without its hoisting and
  its gust; 60 s, 600 ticks;
- ``CraneMJHoistWind-v0``: realistic.toml as shipped, the rope hoisted from
  10 m to 5 m during travel and a 10 m/s gust across the path;
- ``CraneMJRandom-v0``: realistic.toml with every episode drawn from
  :data:`RANDOM_RANGES` (start, goal, rope, hoist, payload mass, friction,
  gust, sensor noise): domain randomisation.

Observation (float64, 11): the sensed state of both axes as the controllers
see it, [x m, x_dot m/s, theta_x rad, theta_x_dot rad/s, y, y_dot, theta_y,
theta_y_dot, rope length m, final set point x m, y m] (the exact state with
perfect sensing, the observer's estimate and the measured rope otherwise).

Action (float32, 2) in [-1, 1]: each drive's command as a fraction of its
limit (:attr:`CraneEnv.action_scale`); beyond [-1, 1] it is clipped.

Reward per tick of length dt (s), in m^2 s::

    r = -dt min(c, c_max) - failed * c_max (2 T - t),   c = |e|^2 + |d|^2 + w |a|^2

with ``e`` the payload's horizontal error from the final set point (m),
``d`` the payload's horizontal offset from under the trolley (m: the sway),
``a`` the normalised action, ``w`` = 0.01, ``T`` the episode's length and
``t`` the time it failed. ``c_max`` bounds ``c`` over every state within the
rails (:func:`cost_bound`), so any episode that does not fail returns at
least ``-T c_max`` and any that fails (off the rails, diverged) returns
less: ending early never pays. Arrival ends the episode with nothing more
to pay, as staying at rest on the set point would cost. ``info`` holds each
term (``reward_error``, ``reward_sway``, ``reward_effort``,
``reward_failure``; they add up to the reward).

``terminated`` on arrival (``info["is_success"]``: the payload within 50 mm
of the set point, the slides and the payload's swing slower than
:data:`crane_mj.analysis.metrics.STOP_SPEED`), or on failure (the loop's
:meth:`crane_mj.sim.tick.Tick.diverged`: MuJoCo warned, a value became
non-finite, a sway past ``sim.max_sway_deg``, a slide past its rails;
``info["diverged"]`` says which). ``truncated`` at
``sim.duration`` (and by the registration's ``max_episode_steps``).
"""

from __future__ import annotations

import os
import sys

if "mujoco" not in sys.modules:  # as crane_mj.media.video.default_gl_backend: EGL serves headless machines
    os.environ.setdefault("MUJOCO_GL", "egl")

import contextlib  # noqa: E402
import dataclasses  # noqa: E402
import math  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as exc:  # an optional dependency: say which install brings it
    raise ImportError("crane_mj.gym needs Gymnasium 1.x: pip install 'crane-mj[gym]'") from exc

from .analysis.metrics import PAYLOAD_BAND, STOP_SPEED  # noqa: E402
from .plant import CraneState, build_model, plant_from_scenario  # noqa: E402
from .plant.analytic import payload_offset_xyz  # noqa: E402
from .plant.model import travel_limits  # noqa: E402
from .scenario import Scenario, load_scenario  # noqa: E402
from .sim.hooks import build_hook  # noqa: E402
from .sim.inputs import inputs_from_scenario  # noqa: E402
from .sim.sensing import build_observer  # noqa: E402
from .sim.tick import Prepared, Tick, capture_warnings, make_tick, prepare, start  # noqa: E402

#: Arrival: the payload within this of the final set point, m (the buyer's band of the metrics) ...
ARRIVAL_DISTANCE = PAYLOAD_BAND
#: ... with the slides' speeds and the payload's swing speed below this, m/s (the metrics' "stopped").
REST_SPEED = STOP_SPEED
#: Weight of the normalised action's square in the reward.
EFFORT_WEIGHT = 0.01
#: The environments' default control tick, s (10 Hz: what RL uses; the physics stays at sim.timestep).
CONTROL_PERIOD = 0.1
#: Command scale where a drive has no limit: a force of this acceleration times
#: the moved mass (N), or this speed (m/s) for a speed drive.
UNLIMITED_ACCEL = 1.0
UNLIMITED_SPEED = 1.0

#: CraneMJ-v0's changes to the shipped realistic.toml: no hoisting, no gust.
NO_HOIST_NO_WIND = {"hoist": {"target_length": None}, "wind": {"gust_speed": 0.0}}

#: CraneMJRandom-v0's draws, each uniform over its range, per episode (docs/gym.md):
#: start and goal (m), rope length (m), a hoist in ``hoist_probability`` of the
#: episodes (its target length m, start s), payload mass (kg), each friction
#: coefficient of realistic.toml scaled by a factor, a gust (peak m/s,
#: direction deg, start s, duration s), and in ``sensing_probability`` of the
#: episodes measured sensors (the "measured" estimator: sway sensor noise deg,
#: encoder resolution m, each drawn; its dropouts and noise seeded by the episode).
RANDOM_RANGES = {
    "start_x": (-5.0, 5.0), "start_y": (-6.0, 6.0),
    "goal_x": (5.0, 30.0), "goal_y": (-10.0, 10.0),
    "rope_length": (5.0, 15.0),
    "hoist_probability": 0.5, "hoist_target": (4.0, 15.0), "hoist_start": (0.0, 10.0),
    "payload_mass": (5_000.0, 30_000.0),
    "friction_scale": (0.5, 1.5),
    "gust_speed": (0.0, 12.0), "gust_direction": (0.0, 360.0), "gust_start": (0.0, 40.0), "gust_duration": (4.0, 12.0),
    "sensing_probability": 0.25, "sway_noise_deg": (0.0, 0.3), "encoder_resolution": (0.0, 0.002),
}


def shipped_scenario(name: str) -> Path:
    """The path of a shipped scenario file, ``name`` without ".toml"
    (scripts/scenarios/ of the repository, installed as the package data of
    ``crane_mj.scenarios``: :func:`crane_mj.scenario.shipped.find_shipped`,
    the one place the environments and the CLI find their scenarios).

    Raises
    ------
    ValueError : no shipped scenario of that name (the names allowed listed).
    """
    from .scenario.shipped import find_shipped, shipped_scenarios

    item = find_shipped(name)
    if item is None:
        raise ValueError(f"no shipped scenario {name!r}; shipped: {', '.join(shipped_scenarios()) or 'none found'}")
    return Path(os.fspath(item))


def _scenario(source, overrides) -> Scenario:
    """A Scenario from what CraneEnv takes: a Scenario, a shipped scenario's
    name, a TOML path, a mapping or None; then ``overrides``."""
    if isinstance(source, Scenario):
        return load_scenario(source.to_mapping(), overrides) if overrides else source
    if isinstance(source, str) and not source.endswith(".toml") and "/" not in source and os.sep not in source:
        source = shipped_scenario(source)
    return load_scenario(source, overrides)


def action_scale(sc: Scenario, plant=None) -> np.ndarray:
    """Each drive's command at action 1.

    Parameters
    ----------
    sc : Scenario
        The scenario (its drives).
    plant : Plant or None
        Its plant, where already made.

    Returns
    -------
    numpy.ndarray, shape (2,)
        [x, y]: the force limit (N) of a force drive (:data:`UNLIMITED_ACCEL`
        times the moved mass where it has none), or the speed limit (m/s) of a
        speed drive.
    """
    plant = plant if plant is not None else plant_from_scenario(sc)
    out = []
    for axis in ("x", "y"):
        drive = sc.drive(axis)
        if drive.mode == "speed":
            out.append(drive.speed_limit if drive.speed_limit is not None else UNLIMITED_SPEED)
        elif plant.motor(axis).force_limit is not None:
            out.append(float(plant.motor(axis).force_limit))
        else:
            out.append(UNLIMITED_ACCEL * (plant.crane.driven_mass(axis) + plant.crane.payload_mass))
    return np.array(out, dtype=np.float64)


def destination(sc: Scenario) -> tuple[float, float]:
    """Where the payload is to go.

    Parameters
    ----------
    sc : Scenario

    Returns
    -------
    (float, float)
        (x, y), m: the last waypoint, or the set point.
    """
    ref = sc.reference
    return (float(ref.waypoints[-1][1]), float(ref.waypoints[-1][2])) if ref.waypoints else (float(ref.x), float(ref.y))


def cost_bound(travel: dict, target, rope_max: float, effort: float) -> float:
    """``c_max``: the largest cost rate ``|e|^2 + |d|^2 + w |a|^2`` of a state within the rails.

    Parameters
    ----------
    travel : dict
        The rails, {axis: (low, high) m}.
    target : (float, float)
        The destination, m.
    rope_max : float
        The longest rope of the episode, m: the payload is at most this far
        from under the trolley.
    effort : float
        w, the action's weight (``|a|^2 <= 2``).

    Returns
    -------
    float
        m^2.
    """
    reach = max(math.hypot(x - target[0], y - target[1]) for x in travel["x"] for y in travel["y"])
    return (reach + rope_max) ** 2 + rope_max**2 + 2.0 * effort


def draw_scenario(base: Scenario, rng: np.random.Generator, ranges: dict | None = None) -> Scenario:
    """One draw of a randomised episode's scenario.

    Parameters
    ----------
    base : Scenario
        What is not drawn.
    rng : numpy.random.Generator
        The episode's generator.
    ranges : dict or None
        Ranges in place of :data:`RANDOM_RANGES`' (the same keys; missing
        keys keep the defaults): start and goal m, rope m, payload kg,
        friction scale, gust m/s, deg and s, hoist m and s, sensor noise deg
        and m, probabilities.

    Returns
    -------
    Scenario
        ``base`` with the draw and fresh noise seeds.

    Raises
    ------
    ValueError
        For an unknown range key.
    """
    r = {**RANDOM_RANGES, **(ranges or {})}
    unknown = set(r) - set(RANDOM_RANGES)
    if unknown:
        raise ValueError(f"unknown randomisation keys {sorted(unknown)}; allowed: {', '.join(RANDOM_RANGES)}")

    def u(key):
        low, high = r[key]
        return float(rng.uniform(low, high))

    f = base.friction
    change = {
        "initial": {"x": u("start_x"), "y": u("start_y")},
        "reference": {"x": u("goal_x"), "y": u("goal_y")},
        "crane": {"rope_length": u("rope_length"), "payload_mass": u("payload_mass")},
        "friction": {k: getattr(f, k) * u("friction_scale") for k in ("viscous_x", "viscous_y", "coulomb_x", "coulomb_y")},
        "wind": {"gust_speed": u("gust_speed"), "direction_deg": u("gust_direction"), "gust_start": u("gust_start"),
                 "gust_duration": u("gust_duration")},
        "hoist": ({"target_length": u("hoist_target"), "start": u("hoist_start")} if rng.uniform() < r["hoist_probability"]
                  else {"target_length": None}),
        "disturbance": {"seed": int(rng.integers(0, 2**31 - 1))},
        "sensing": {"seed": int(rng.integers(0, 2**31 - 1)), "estimator": "perfect"},
    }
    if rng.uniform() < r["sensing_probability"]:
        change["sensing"].update(estimator="measured", sway_noise_deg=u("sway_noise_deg"),
                                 encoder_resolution=u("encoder_resolution"))
    return load_scenario(base.to_mapping(), change)


@dataclasses.dataclass(eq=False)
class _Episode:
    """What one episode steps with (built by :meth:`CraneEnv.reset`): the
    closed loop's prepared run and its tick (crane_mj.sim.tick), the step
    reached, the scalar reads of the payload, the reward's constants."""

    scenario: Scenario
    prep: Prepared
    tick: Tick
    settings: contextlib.ExitStack
    k: int
    steps: int
    reads: tuple
    target: tuple
    c_max: float
    duration: float
    reference: tuple


class CraneEnv(gymnasium.Env):
    """The crane of ``scenario`` as a Gymnasium environment (see the module's text).

    Parameters
    ----------
    scenario : a Scenario, a shipped scenario's name ("realistic"), or what
        :func:`crane_mj.scenario.load_scenario` takes (a TOML path, a
        mapping; None for the default scenario).
    overrides : ``SECTION.KEY=VALUE`` strings (or a mapping) applied on top.
    control_period : the tick, s: a whole number of ``sim.timestep``; None
        takes the scenario's ``sim.control_period`` if it sets one, else
        :data:`CONTROL_PERIOD` (0.1 s).
    randomize : False, True (each episode drawn from :data:`RANDOM_RANGES`)
        or a mapping of ranges to draw from instead (the same keys).
    start_noise : (m, deg): the start's slides and sway angles drawn uniform
        within +/- these of the scenario's per episode (as gymnasium's MuJoCo
        environments add reset noise); (0, 0) keeps the scenario's start.
    render_mode : None or "rgb_array" (frames of ``size`` from the offscreen renderer).
    size : (width, height) of rendered frames, pixels.
    camera : "follow" (tracks the payload) or "overview".
    effort : weight ``w`` of the normalised action's square in the reward.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1 / CONTROL_PERIOD)}

    def __init__(self, scenario=None, overrides=(), *, control_period: float | None = None, randomize=False,
                 start_noise: tuple[float, float] = (0.0, 0.0), render_mode: str | None = None,
                 size: tuple[int, int] = (640, 480), camera: str = "follow", effort: float = EFFORT_WEIGHT):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        sc = _scenario(scenario, overrides)
        period = control_period if control_period is not None else (sc.sim.control_period or CONTROL_PERIOD)
        if sc.sim.control_period != period:
            sc = load_scenario(sc.to_mapping(), {"sim": {"control_period": float(period)}})
        if randomize is not False and randomize is not True and not isinstance(randomize, dict):
            raise ValueError(f"randomize must be False, True or a mapping of ranges, got {randomize!r}")
        self.scenario, self.randomize, self.start_noise = sc, randomize, tuple(start_noise)
        self.render_mode, self.size, self.camera, self.effort = render_mode, tuple(size), camera, effort
        self.dt = sc.sim.control_ratio * sc.sim.timestep  # s per env.step, as gymnasium's MujocoEnv.dt
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.dt}
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(11,), dtype=np.float64)
        self._renderer = self._scene_data = self._episode = None
        self._compiled = None
        self._compile(sc)
        self.action_scale = action_scale(sc, self.plant)
        self._scale = tuple(self.action_scale.tolist())

    def _compile(self, sc: Scenario) -> None:
        """The plant, model and data of ``sc`` (kept while the plant is the same)."""
        plant = plant_from_scenario(sc)
        if self._compiled is not None and self._compiled == plant:
            return
        if self._renderer is not None:
            self.close()
        self._compiled, self.plant = plant, plant
        self.model = build_model(plant)
        self.data = mujoco.MjData(self.model)
        self.crane = CraneState(self.model, self.data)
        self._h = float(self.model.opt.timestep)  # s per physics step
        self.has_hoist = plant.hoist is not None

    @property
    def episode_scenario(self) -> Scenario:
        """The scenario of the current episode (drawn, when randomised)."""
        return self._episode.scenario if self._episode is not None else self.scenario

    @property
    def cost_max(self) -> float:
        """``c_max`` of the current episode, m^2 (:func:`cost_bound`)."""
        return self._episode.c_max

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode.

        ``seed`` seeds ``self.np_random`` (gymnasium's rule: once, then it
        runs on), from which each episode draws its noise seeds
        (``disturbance.seed``, ``sensing.seed``), its start noise and, when
        randomised, its scenario: the same seed gives the same episode. An
        environment never seeded runs the scenario's own noise seeds, as
        ``crane-mj run`` does (its start noise and draws still random).
        ``options``: ``{"set": SECTION.KEY=VALUE strings or a mapping}``
        changes this episode's scenario (before the draw); ``{"randomize":
        False | True | ranges}`` overrides the environment's for this episode.

        Parameters
        ----------
        seed : int or None
            Seeds ``self.np_random`` once.
        options : dict or None
            ``"set"`` and ``"randomize"``, as above.

        Returns
        -------
        observation : numpy.ndarray, shape (11,)
            As :meth:`step`'s.
        info : dict
            t s (0), payload_error m.

        Raises
        ------
        ValueError
            For an unknown option.
        """
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"set", "randomize"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; allowed: 'set', 'randomize'")
        sc = self.scenario if not options.get("set") else load_scenario(self.scenario.to_mapping(), options["set"])
        randomize = options.get("randomize", self.randomize)
        rng = self.np_random
        self._seeded = getattr(self, "_seeded", False) or seed is not None
        if randomize is not False:
            sc = draw_scenario(sc, rng, randomize if isinstance(randomize, dict) else None)
        elif self._seeded:
            seeds = (int(v) for v in rng.integers(0, 2**31 - 1, size=2))
            sc = sc.replace(disturbance=dataclasses.replace(sc.disturbance, seed=next(seeds)),
                            sensing=dataclasses.replace(sc.sensing, seed=next(seeds)))
        position, sway = self.start_noise
        if position or sway:
            dx, dy = rng.uniform(-position, position, 2)
            ax, ay = np.radians(rng.uniform(-sway, sway, 2))
            i = sc.initial
            sc = sc.replace(initial=dataclasses.replace(i, x=i.x + dx, y=i.y + dy, sway_x=i.sway_x + ax,
                                                        sway_y=i.sway_y + ay))
        self._compile(sc)
        self.action_scale = action_scale(sc, self.plant)
        self._scale = tuple(self.action_scale.tolist())
        self._start(sc)
        self._sensed = self._episode.tick.sense(0)
        return self._observation(), {"t": 0.0, "payload_error": self._payload_error()}

    def _start(self, sc: Scenario) -> None:
        """Put MuJoCo at the start of ``sc`` and prepare the episode's closed
        loop as ``crane-mj run`` prepares it (its inputs, step hook and
        observer; crane_mj.sim.tick.prepare and start), with no controllers:
        the actions command the drives."""
        if self._episode is not None:
            self._episode.settings.close()  # the last episode's model settings put back
        m, d, plant = self.model, self.data, self.plant
        inputs = inputs_from_scenario(sc, plant)
        hook = build_hook(sc, plant, inputs, m, d)
        observer = build_observer(sc, m, d, self.crane, has_hoist=self.has_hoist)
        prep = prepare(m, plant, None, inputs, hook=hook, data=d, observer=observer)
        prep.free = False  # commanded by the actions: not the loop's free swing (no energy check)
        settings = contextlib.ExitStack()
        settings.enter_context(prep.model_settings())  # the env's own model: held until the next episode
        with capture_warnings(d):
            start(prep)
        tick = make_tick(prep)
        target = destination(sc)
        (iqx, ivx, iax, ivax), (iqy, ivy, iay, ivay) = prep.indices["x"], prep.indices["y"]
        reads = (iqx, ivx, iax, ivax, iqy, ivy, iay, ivay, prep.hoist_index, plant.crane.rope_length)
        self._episode = _Episode(
            scenario=sc, prep=prep, tick=tick, settings=settings, k=0, steps=inputs.steps, reads=reads,
            target=target, c_max=cost_bound(prep.travel, target, float(np.max(inputs.rope_length)), self.effort),
            duration=inputs.steps * self._h, reference=tuple(prep.window.arrays[:2]))

    def step(self, action):
        """One control tick: the commands ``action * action_scale`` held over
        ``sim.control_ratio`` physics steps.

        Parameters
        ----------
        action : array_like, shape (2,)
            Each drive's command as a fraction of its limit, clipped to [-1, 1].

        Returns
        -------
        observation : numpy.ndarray, shape (11,), float64
            [x m, x_dot m/s, theta_x rad, theta_x_dot rad/s, y, y_dot, theta_y,
            theta_y_dot, rope length m, final set point x m, y m], as sensed.
        reward : float
            m^2 s (the module's text): the sum of info's reward terms.
        terminated : bool
            On arrival (``info["is_success"]``) or failure (``info["diverged"]``).
        truncated : bool
            At ``sim.duration``.
        info : dict
            t s, payload_error m, reward_error, reward_sway, reward_effort,
            reward_failure (m^2 s), is_success, and diverged where it did.

        Raises
        ------
        RuntimeError
            Before :meth:`reset`.
        """
        if self._episode is None:
            raise RuntimeError("call reset() before step()")
        a0, a1 = float(action[0]), float(action[1])
        a0, a1 = min(max(a0, -1.0), 1.0), min(max(a1, -1.0), 1.0)  # NaN passes: MuJoCo refuses it, the episode fails
        sx, sy = self._scale
        return self._tick(a0 * sx, a1 * sy, a0 * a0 + a1 * a1)

    def step_commands(self, ux: float, uy: float):
        """:meth:`step` with the drive commands themselves, unscaled and unclipped:
        what a controller outputs.

        Parameters
        ----------
        ux, uy : float
            N, or m/s on a speed drive.

        Returns
        -------
        observation : numpy.ndarray, shape (11,), float64
            [x m, x_dot m/s, theta_x rad, theta_x_dot rad/s, y, y_dot, theta_y,
            theta_y_dot, rope length m, final set point x m, y m], as sensed.
        reward : float
            m^2 s (the module's text): the sum of info's reward terms.
        terminated : bool
            On arrival (``info["is_success"]``) or failure (``info["diverged"]``).
        truncated : bool
            At ``sim.duration``.
        info : dict
            t s, payload_error m, reward_error, reward_sway, reward_effort,
            reward_failure (m^2 s), is_success, and diverged where it did.
        """
        if self._episode is None:
            raise RuntimeError("call reset() before step()")
        sx, sy = self._scale
        ux, uy = float(ux), float(uy)
        return self._tick(ux, uy, (ux / sx) ** 2 + (uy / sy) ** 2)

    def _tick(self, ux: float, uy: float, effort: float):
        """One tick of the closed loop (crane_mj.sim.tick.Tick: the commands
        held over its physics steps, MuJoCo's warnings captured), then the
        episode's bookkeeping: (observation, reward, terminated, truncated, info)."""
        e = self._episode
        before = e.k
        with capture_warnings(self.data) as caught:
            e.k = e.tick(before, ux, uy)
        diverged = "" if e.tick.fine() else e.tick.diverged()
        if diverged:
            if caught and diverged.startswith("MuJoCo warned"):
                diverged += ": " + caught[0][0].split(" Time =")[0].strip()
        else:
            self._sensed = e.tick.sense(e.k)
        dt = (e.k - before) * self._h
        err, sway, rest = self._payload()
        w = self.effort * effort
        c = err + sway + w
        t = e.k * self._h
        info = {"t": t, "payload_error": math.sqrt(err) if err == err else math.nan}
        if c <= e.c_max:  # (False for NaN)
            terms = (-dt * err, -dt * sway, -dt * w)
        elif math.isfinite(c):  # beyond the bound (a state off the rails): each term scaled down, c_max in all
            scale = dt * e.c_max / c
            terms = (-scale * err, -scale * sway, -scale * w)
        else:
            terms = (-dt * e.c_max, 0.0, 0.0)
        failure = -e.c_max * (2.0 * e.duration - t) if diverged else 0.0
        info.update(reward_error=terms[0], reward_sway=terms[1], reward_effort=terms[2], reward_failure=failure)
        arrived = not diverged and info["payload_error"] < ARRIVAL_DISTANCE and rest < REST_SPEED
        info["is_success"] = arrived
        if diverged:
            info["diverged"] = diverged
        truncated = e.k >= e.steps and not diverged and not arrived
        reward = terms[0] + terms[1] + terms[2] + failure
        return self._observation(), reward, bool(arrived or diverged), truncated, info

    def _observation(self) -> np.ndarray:
        (a, b, c, d), (f, g, h, i), l = self._sensed
        tx, ty = self._episode.target
        return np.array((a, b, c, d, f, g, h, i, l, tx, ty), dtype=np.float64)

    def sensed(self):
        """What a whole-crane controller is called with at this tick.

        Returns
        -------
        tuple
            (t s, state_x, state_y, rope_length m, reference_x m, reference_y m),
            each state [m, m/s, rad, rad/s]; the current set points, not the final
            ones of the observation.
        """
        e = self._episode
        k = min(e.k, e.steps)
        sx, sy, l = self._sensed
        return k * self._h, sx, sy, l, float(e.reference[0][k]), float(e.reference[1][k])

    def _payload(self):
        """(|e|^2, |d|^2 m^2, largest rest speed m/s) of the exact state: the
        payload's squared error from the final set point and squared offset
        from under the trolley (:func:`crane_mj.plant.analytic.payload_offset_xyz`),
        and the largest of both slides' speeds and the payload's swing
        speeds; from scalar reads (no array made)."""
        e = self._episode
        q, v = self.data.qpos.tolist(), self.data.qvel.tolist()
        iqx, ivx, iax, ivax, iqy, ivy, iay, ivay, ih, l0 = e.reads
        l = l0 + q[ih] if ih is not None else l0
        ox, oy, _ = payload_offset_xyz(l, q[iax], q[iay], math.sin, math.cos)
        ex, ey = q[iqx] + ox - e.target[0], q[iqy] + oy - e.target[1]
        rest = max(abs(v[ivx]), abs(v[ivy]), abs(l * v[ivax]), abs(l * v[ivay]))
        return ex * ex + ey * ey, ox * ox + oy * oy, rest

    def _payload_error(self) -> float:
        return math.sqrt(self._payload()[0])

    def render(self):
        """The current frame.

        Returns
        -------
        numpy.ndarray, shape (height, width, 3), uint8, or None
            For render_mode "rgb_array" (else None).
        """
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            m = self.model
            m.vis.quality.offsamples = 0  # as crane_mj.media.video: no MSAA, shadows or reflections on software GL
            m.vis.global_.offwidth = max(m.vis.global_.offwidth, self.size[0])
            m.vis.global_.offheight = max(m.vis.global_.offheight, self.size[1])
            self._renderer = mujoco.Renderer(m, self.size[1], self.size[0])
            self._scene_data = mujoco.MjData(m)  # a copy to pose: the stepped data's kinematics stay the loop's
        sd = self._scene_data
        sd.qpos[:], sd.qvel[:] = self.data.qpos, self.data.qvel
        mujoco.mj_kinematics(self.model, sd)
        mujoco.mj_comPos(self.model, sd)
        mujoco.mj_tendon(self.model, sd)
        mujoco.mj_camlight(self.model, sd)
        self._renderer.update_scene(sd, camera=self.camera)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        return self._renderer.render().copy()

    def close(self):
        """The renderer closed and the episode's model settings put back."""
        if self._episode is not None:
            self._episode.settings.close()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def scenario_policy(env: CraneEnv, name: str | None = None):
    """A controller of the project as a policy: ``controller.name`` of the
    episode's scenario (or ``name``: "lqr", "lqr-smc", "planned", ...),
    designed as ``crane-mj run`` designs it, for each episode's scenario
    (redesigned when a randomised episode draws a new one).

    ``policy(env) -> action`` reads :meth:`CraneEnv.sensed` (the action may
    leave [-1, 1]: the env clips it); ``policy.commands(env)`` gives the
    unscaled drive commands (N, or m/s), for :meth:`CraneEnv.step_commands`.

    Parameters
    ----------
    env : CraneEnv
        The environment (or a wrapper of it).
    name : str or None
        A controller in place of the scenario's.

    Returns
    -------
    callable
        ``policy(env) -> action`` (float32, shape (2,)), with ``.commands``
        and ``.reset()``.
    """
    from .controllers.base import PerAxis
    from .sim.run import controllers_for

    held = {"scenario": None, "crane": None}

    def law(e):
        sc = e.unwrapped.episode_scenario
        if held["scenario"] is not sc:
            laws = controllers_for(sc if name is None else sc.with_controller(name))
            held["crane"] = laws if not isinstance(laws, dict) else PerAxis(laws)
            held["crane"].reset()
            held["scenario"] = sc
        return held["crane"]

    def commands(e):
        e = e.unwrapped
        return tuple(law(e)(*e.sensed())[:2])

    def policy(e):
        return (np.asarray(commands(e)) / e.unwrapped.action_scale).astype(np.float32)

    def reset():
        held["scenario"] = None

    policy.commands, policy.reset = commands, reset
    return policy


def lqr_policy(env: CraneEnv):
    """The scenario's own controller as a policy (:func:`scenario_policy` with no
    name; kept for the name's users).

    Parameters
    ----------
    env : CraneEnv

    Returns
    -------
    callable
    """
    return scenario_policy(env)


#: The registered environments: id -> the CraneEnv keywords (docs/gym.md).
REGISTERED = {
    "CraneMJ-v0": {"scenario": "realistic", "overrides": NO_HOIST_NO_WIND, "start_noise": (0.25, 0.5)},
    "CraneMJHoistWind-v0": {"scenario": "realistic", "start_noise": (0.25, 0.5)},
    "CraneMJRandom-v0": {"scenario": "realistic", "randomize": True},
}
#: Every registered scenario runs 60 s (realistic.toml's sim.duration) at CONTROL_PERIOD.
EPISODE_STEPS = 600


def _register() -> None:
    for env_id, kwargs in REGISTERED.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="crane_mj.gym:CraneEnv", kwargs=kwargs,
                               max_episode_steps=EPISODE_STEPS)


_register()

__all__ = ["CONTROL_PERIOD", "CraneEnv", "RANDOM_RANGES", "REGISTERED", "action_scale", "cost_bound", "destination",
           "draw_scenario", "lqr_policy", "scenario_policy", "shipped_scenario"]
