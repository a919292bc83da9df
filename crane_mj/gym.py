"""A Gymnasium environment of the crane: one control tick per step.

``CraneEnv`` is built from any scenario. It steps the same pieces as
:func:`crane_mj.sim.loop.run_closed_loop` in the same order (the scenario's
inputs, step hook and observer on the model compiled for its plant), one
control tick of ``sim.control_ratio`` physics steps per ``env.step``:
driven by the scenario's LQR, its trajectory is the one ``crane-mj run``
gives (tests/test_gym.py holds the two to 1e-9).

Importing this module registers

- ``CraneMJ-v0``: the realistic crane (force limits from its acceleration
  limits, drive lag, friction) travelling 20 m on x and 8 m on y, rope 10 m,
  no hoisting, no wind, 60 s;
- ``CraneMJHoistWind-v0``: the same with the rope hoisted from 10 m to 5 m
  during travel and a 10 m/s gust across the path (scripts/scenarios/realistic.toml).

Observation (float64, 11): the sensed state of both axes as the controllers
see it, [x m, x_dot m/s, theta_x rad, theta_x_dot rad/s, y, y_dot, theta_y,
theta_y_dot, rope length m, final set point x m, y m] (the exact state with
perfect sensing, the observer's estimate and the measured rope otherwise).

Action (float32, 2) in [-1, 1]: each drive's command as a fraction of its
limit (:attr:`CraneEnv.action_scale`: the force limit in N of a force
drive, or its speed limit in m/s for ``drive_*.mode = "speed"``); beyond
[-1, 1] it is clipped.

Reward per tick of length dt_c (s):
``r = -dt_c (|e|^2 + |l theta|^2 + effort |a|^2)`` with ``e`` the payload's
horizontal error from the final set point (m), ``l theta`` the payload's
horizontal offset from under the trolley (m, small angles: the sway) and
``a`` the normalised action; ``effort`` = 0.01 by default. It is 0 only for
a payload at rest on its set point.

``terminated`` on arrival: the payload within 50 mm of the set point and at
rest (trolley speeds and the payload's swing speed below 10 mm/s), or on
divergence (MuJoCo warned, a value became non-finite, a sway past
``sim.max_sway_deg``, a slide past its rails; ``info["diverged"]`` names it).
``truncated`` at ``sim.duration``.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as exc:  # an optional dependency: say which install brings it
    raise ImportError("crane_mj.gym needs Gymnasium 1.x: pip install 'crane-mj[gym]'") from exc

from .plant import CraneState, build_model, plant_from_scenario
from .plant.model import AXIS_ACTUATORS, travel_limits
from .scenario import Scenario, load_scenario
from .sim.hooks import build_hook
from .sim.inputs import inputs_from_scenario, per_axis
from .sim.sensing import build_observer

#: Arrival: the payload within this of the set point, m, ...
ARRIVAL_DISTANCE = 0.05
#: ... with every speed (trolley and bridge, the payload's swing) below this, m/s.
REST_SPEED = 0.01
#: Weight of the normalised action's square in the reward.
EFFORT_WEIGHT = 0.01

#: The registered environments' scenarios (scripts/scenarios/realistic.toml, less its controller).
REALISTIC = {
    "sim": {"duration": 60.0},
    "reference": {"x": 20.0, "y": 8.0, "profile": "trapezoid"},
    "drive_x": {"speed_limit": 1.5, "accel_limit": 0.3, "lag": "first", "time_constant": 0.05},
    "drive_y": {"speed_limit": 1.0, "accel_limit": 0.5, "lag": "first", "time_constant": 0.05},
    "friction": {"viscous_x": 2000.0, "viscous_y": 500.0, "coulomb_x": 3000.0, "coulomb_y": 800.0},
}
HOIST_WIND = {
    **REALISTIC,
    "hoist": {"target_length": 5.0, "start": 4.0, "speed_limit": 0.5, "accel_limit": 0.2},
    "wind": {"gust_speed": 10.0, "direction_deg": 90.0, "gust_start": 10.0, "gust_duration": 8.0},
}
#: Command scale where a drive has no limit: a force of this acceleration times
#: the moved mass (N), or this speed (m/s) for a speed drive.
UNLIMITED_ACCEL = 1.0
UNLIMITED_SPEED = 1.0


class CraneEnv(gymnasium.Env):
    """The crane of ``scenario`` as a Gymnasium environment (see the module's text).

    Parameters
    ----------
    scenario : a Scenario, or what :func:`crane_mj.scenario.load_scenario`
        takes (a TOML path, a mapping; None for the default scenario).
    overrides : ``SECTION.KEY=VALUE`` strings applied on top.
    render_mode : None or "rgb_array" (frames of ``size`` from the offscreen renderer).
    size : (width, height) of rendered frames, pixels.
    camera : "follow" (tracks the payload) or "overview".
    effort : weight of the normalised action's square in the reward.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, scenario=None, overrides=(), *, render_mode: str | None = None, size=(640, 480),
                 camera: str = "follow", effort: float = EFFORT_WEIGHT):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        if overrides:
            sc = load_scenario(sc.to_mapping(), overrides)
        self.scenario, self.render_mode, self.size, self.camera, self.effort = sc, render_mode, tuple(size), camera, effort
        self.plant = plant_from_scenario(sc)
        self.model = build_model(self.plant)
        self.data = mujoco.MjData(self.model)
        self.crane = CraneState(self.model, self.data)
        self.has_hoist = self.plant.hoist is not None
        self.action_scale = np.array([self._scale(a) for a in ("x", "y")])
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(11,), dtype=np.float64)
        self._renderer = None
        self._scene_data = None
        self._episode = None

    def _scale(self, axis: str) -> float:
        drive = self.scenario.drive(axis)
        if drive.mode == "speed":
            return drive.speed_limit if drive.speed_limit is not None else UNLIMITED_SPEED
        limit = self.plant.motor(axis).force_limit
        if limit is not None:
            return float(limit)
        return UNLIMITED_ACCEL * (self.plant.crane.driven_mass(axis) + self.plant.crane.payload_mass)

    def reset(self, *, seed: int | None = None, options=None):
        """Start an episode at the scenario's initial state.

        ``seed``: None runs the scenario's own noise (``disturbance.seed``,
        ``sensing.seed``); an integer seeds ``self.np_random``, which draws
        both seeds for this episode (a different noise per seed, the same
        for the same seed).
        """
        super().reset(seed=seed)
        sc = self.scenario
        if seed is not None:
            d_seed, s_seed = (int(v) for v in self.np_random.integers(0, 2**31 - 1, size=2))
            sc = sc.replace(disturbance=dataclasses.replace(sc.disturbance, seed=d_seed),
                            sensing=dataclasses.replace(sc.sensing, seed=s_seed))
        m, d = self.model, self.data
        inputs = inputs_from_scenario(sc, self.plant)
        mujoco.mj_resetData(m, d)
        m.opt.wind[:] = 0.0
        self.crane.set_generalized(inputs.initial)
        mujoco.mj_forward(m, d)
        hook = build_hook(sc, self.plant, inputs, m, d)
        observer = build_observer(sc, m, d, self.crane, has_hoist=self.has_hoist)
        if observer is not None:
            observer.reset()
        zeros = np.zeros(len(inputs.t))
        ref = [per_axis(inputs.reference, a, zeros) for a in ("x", "y")]
        self._episode = _Episode(
            inputs=inputs, hook=hook, observer=observer, k=0,
            reference=[r.tolist() for r in ref], matched=[per_axis(inputs.matched, a, zeros).tolist() for a in ("x", "y")],
            target=_destination(sc), warnings=int(d.warning.number.sum()),
            indices=[self.crane.axis_indices(a) for a in ("x", "y")],
            hoist=self.crane.qpos_index["hoist"] if self.has_hoist else None,
            actuators=[m.actuator(AXIS_ACTUATORS[a]).id for a in ("x", "y")], travel=travel_limits(m))
        self._sensed = self._sense()
        return self._observation(), {"t": 0.0}

    def _sense(self):
        """(state_x, state_y, rope_length) the controllers see at this tick,
        as the closed loop computes them."""
        e, d = self._episode, self.data
        q, v = d.qpos.tolist(), d.qvel.tolist()
        if e.observer is not None:
            return e.observer(e.k, q, v)
        (iqx, ivx, iax, ivax), (iqy, ivy, iay, ivay) = e.indices
        l0 = self.plant.crane.rope_length
        l = l0 + q[e.hoist] if e.hoist is not None else l0
        return (q[iqx], v[ivx], q[iax], v[ivax]), (q[iqy], v[ivy], q[iay], v[ivay]), l

    def _observation(self) -> np.ndarray:
        sx, sy, l = self._sensed
        return np.array([*sx, *sy, l, *self._episode.target], dtype=np.float64)

    def sensed(self):
        """(t s, state_x, state_y, rope_length m, reference_x m, reference_y m)
        at this tick: what a whole-crane controller is called with (the
        current set points, not the final ones of the observation)."""
        e = self._episode
        k = min(e.k, e.inputs.steps)
        sx, sy, l = self._sensed
        return k * float(self.model.opt.timestep), sx, sy, l, e.reference[0][k], e.reference[1][k]

    def step(self, action):
        """One control tick: hold the commands ``action * action_scale`` over
        ``sim.control_ratio`` physics steps; (observation, reward,
        terminated, truncated, info)."""
        if self._episode is None:
            raise RuntimeError("call reset() before step()")
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
        ux, uy = (float(v) for v in a * self.action_scale)
        return self.step_commands(ux, uy, a)

    def step_commands(self, ux: float, uy: float, action=None):
        """:meth:`step` with the drive commands themselves (N, or m/s on a
        speed drive), unscaled and unclipped: what a controller outputs."""
        e, m, d = self._episode, self.model, self.data
        if action is None:
            action = np.array([ux, uy]) / self.action_scale
        n, ratio, hook = e.inputs.steps, e.inputs.control_ratio, e.hook
        ctrl = d.ctrl
        iux, iuy = e.actuators
        wx, wy = e.matched
        stop = min(e.k + ratio, n)
        for k in range(e.k, stop):
            if hook is None:
                ctrl[iux] = ux + wx[k]
                ctrl[iuy] = uy + wy[k]
            else:
                ctrl[iux], ctrl[iuy] = hook(k, ux, uy, wx[k], wy[k])
            mujoco.mj_step(m, d)
        dt_c = (stop - e.k) * float(m.opt.timestep)
        e.k = stop
        diverged = self._diverged()
        truncated = e.k >= n and not diverged
        if not diverged:
            self._sensed = self._sense()
        payload, rates = self._payload()
        err = payload - np.array(e.target)
        sway = payload - self._trolley()
        reward = -dt_c * float(err @ err + sway @ sway + self.effort * float(np.dot(action, action)))
        arrived = bool(np.hypot(*err) < ARRIVAL_DISTANCE and np.all(np.abs(rates) < REST_SPEED))
        info = {"t": e.k * float(m.opt.timestep), "payload_error": float(np.hypot(*err))}
        if diverged:
            info["diverged"] = diverged
            reward = -dt_c * 1e3 if not math.isfinite(reward) else reward
        return self._observation(), reward, bool(arrived or diverged), bool(truncated and not arrived), info

    def _trolley(self) -> np.ndarray:
        q = self.data.qpos
        (iqx, _, _, _), (iqy, _, _, _) = self._episode.indices
        return np.array([q[iqx], q[iqy]])

    def _payload(self):
        """The payload's horizontal position (m, exact state) and the speeds
        that must vanish at rest: both slides' and the payload's swing (m/s)."""
        e, q, v = self._episode, self.data.qpos, self.data.qvel
        (iqx, ivx, iax, ivax), (iqy, ivy, iay, ivay) = e.indices
        l = self.plant.crane.rope_length + (q[e.hoist] if e.hoist is not None else 0.0)
        a, b = q[iax], q[iay]
        ox, oy = l * math.sin(a), l * math.cos(a) * math.sin(b)
        return (np.array([q[iqx] + ox, q[iqy] + oy]),
                np.array([v[ivx], v[ivy], l * v[ivax], l * v[ivay]]))

    def _diverged(self) -> str:
        """Why the episode cannot go on ("" if it can)."""
        e, d = self._episode, self.data
        if int(d.warning.number.sum()) != e.warnings:
            return "MuJoCo warned (it resets an unstable state)"
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            return "the state became non-finite"
        (iqx, _, iax, _), (iqy, _, iay, _) = e.indices
        if max(abs(d.qpos[iax]), abs(d.qpos[iay])) > e.inputs.max_sway:
            return f"the sway passed sim.max_sway_deg = {math.degrees(e.inputs.max_sway):g}"
        for axis, i in (("x", iqx), ("y", iqy)):
            low, high = e.travel[axis]
            if not low <= d.qpos[i] <= high:
                return f"the {'bridge' if axis == 'x' else 'trolley'} left its rails ({axis} = {d.qpos[i]:.3g} m)"
        return ""

    def render(self):
        """The current frame, (height, width, 3) uint8, for render_mode "rgb_array" (else None)."""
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
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


@dataclasses.dataclass
class _Episode:
    """What one episode steps with (built by :meth:`CraneEnv.reset`)."""

    inputs: object
    hook: object
    observer: object
    k: int
    reference: list
    matched: list
    target: tuple
    warnings: int
    indices: list
    hoist: int | None
    actuators: list
    travel: dict


def _destination(sc: Scenario) -> tuple[float, float]:
    """Where the payload is to go, m: the last waypoint, or the set point."""
    ref = sc.reference
    return (float(ref.waypoints[-1][1]), float(ref.waypoints[-1][2])) if ref.waypoints else (float(ref.x), float(ref.y))


def lqr_policy(env: CraneEnv):
    """The scenario's own controller (``controller.name``, designed as
    ``crane-mj run`` designs it) as a policy: ``policy(env) -> action``
    reading :meth:`CraneEnv.sensed`; its ``commands(env)`` gives the
    unscaled drive commands."""
    from .controllers.base import PerAxis
    from .sim.run import controllers_for

    laws = controllers_for(env.scenario)
    crane = laws if not isinstance(laws, dict) else PerAxis(laws)
    crane.reset()

    def commands(e):
        return tuple(crane(*e.sensed())[:2])

    def policy(e):
        return (np.asarray(commands(e)) / e.action_scale).astype(np.float32)

    policy.commands, policy.reset = commands, crane.reset
    return policy


def _register() -> None:
    for env_id, scenario in (("CraneMJ-v0", REALISTIC), ("CraneMJHoistWind-v0", HOIST_WIND)):
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="crane_mj.gym:CraneEnv", kwargs={"scenario": scenario})


_register()

__all__ = ["CraneEnv", "HOIST_WIND", "REALISTIC", "lqr_policy"]
