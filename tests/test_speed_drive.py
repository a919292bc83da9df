"""The speed-controlled drive (a frequency converter's speed loop, in
crane_mj.sim.hooks.SpeedLoop) and the controllers that command it, against
the speed loop's closed-form response and where it meets the rest: force
limits (anti-windup), the ramp and clamp, a matched disturbance, shaped
open-loop travel while hoisting."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

import crane_mj.scenario as scn
from crane_mj.analysis.simulate import simulate
from crane_mj.controllers.base import Controller
from crane_mj.errors import UsageError
from crane_mj.plant import build_model, plant_from_scenario
from crane_mj.sim.hooks import build_hook
from crane_mj.sim.inputs import inputs_from_scenario
from crane_mj.sim.loop import run_closed_loop

SPEED = Path(__file__).resolve().parent.parent / "scripts" / "scenarios" / "realistic_speed.toml"


class _Constant(Controller):
    """Commands one speed, m/s."""

    def __init__(self, value):
        self.value = value

    def __call__(self, t, s, r, l=None):
        return self.value


def _run(layer, command):
    """The x axis on a speed drive commanded ``command`` m/s from t = 0 (a 1 kg
    payload: the drive sees its moved mass alone)."""
    sc = scn.resolve(({"crane": {"payload_mass": 1.0}, "reference": {"x": 0.0}, **layer,
                       "drive_x": {"mode": "speed", **layer.get("drive_x", {})}}, "t"))
    plant = plant_from_scenario(sc)
    model = build_model(plant)
    data = mujoco.MjData(model)
    inputs = inputs_from_scenario(sc, plant)
    return run_closed_loop(model, plant, {"x": _Constant(command)}, inputs,
                           hook=build_hook(sc, plant, inputs, model, data), data=data)


def test_speed_loop_step_response_is_the_critically_damped_pi():
    # M v' = kp e + ki int e, kp = 2 w M, ki = w^2 M: V / R = (2 w s + w^2) / (s + w)^2,
    # whose step response is v(t) = 1 - exp(-w t) + w t exp(-w t) (overshoot e^-2 at t = 2 / w).
    w = 5.0
    tr = _run({"sim": {"duration": 3.0}, "drive_x": {"speed_bandwidth": w}}, 1.0)
    t = tr.t
    exact = 1.0 - np.exp(-w * t) + w * t * np.exp(-w * t)
    # 0.5 % of the step: the PI reads the speed at each 1 ms step's start (an O(w dt) lag).
    np.testing.assert_allclose(tr["x_dot"], exact, rtol=0, atol=0.005)
    assert tr["x_dot"].max() == pytest.approx(1.0 + math.exp(-2.0), abs=0.005)


def test_ramp_and_speed_clamp():
    tr = _run({"sim": {"duration": 8.0}, "drive_x": {"accel_limit": 0.2, "speed_limit": 0.5}}, 2.0)
    a = np.gradient(tr["x_dot"], tr.t)
    # The ramp's rate: a ramp is a step in acceleration, which the PI follows as it
    # follows a step in speed, overshooting by e^-2 (1 % for the discrete PI).
    assert a.max() < 0.2 * (1 + math.exp(-2.0)) * 1.01 and a.max() > 0.2
    # Where the ramp meets the clamp the PI overshoots by its ramp-tracking error's
    # peak, max a t exp(-w t) = a / (w e) (5 % for the discrete PI).
    assert 0.5 < tr["x_dot"].max() < 0.5 + 1.05 * 0.2 / (5.0 * math.e)
    assert tr["x_dot"][-1] == pytest.approx(0.5, abs=1e-3)


def test_anti_windup_holds_the_integrator_at_the_force_limit():
    # A 1 m/s step with force for 0.05 m/s^2 only: 20 s at the limit. Integrating all
    # along, the PI would wind up w^2 M x 10 m s of error and overshoot by metres per second.
    mass = 240_001.0
    tr = _run({"sim": {"duration": 40.0}, "drive_x": {"force_limit": 0.05 * mass}}, 1.0)
    assert np.abs(tr["u_x"]).max() <= 0.05 * mass * (1 + 1e-12)
    assert tr["x_dot"].max() < 1.02  # achieved 1.000: it leaves the limit with no integral to unwind
    assert tr["x_dot"][-1] == pytest.approx(1.0, abs=1e-3)


def test_a_matched_disturbance_enters_after_the_speed_loop_which_rejects_it():
    tr = _run({"sim": {"duration": 12.0}, "disturbance": {"kind": "step", "amplitude": 2e4, "start": 4.0}}, 0.5)
    k = np.searchsorted(tr.t, 4.0)
    # The applied force is the speed loop's plus the disturbance: it steps by w at its start.
    assert tr["u_x"][k] - tr["u_x"][k - 1] == pytest.approx(2e4, rel=1e-3)
    assert tr["x_dot"][-1] == pytest.approx(0.5, abs=1e-3)  # the integral takes it out
    assert tr["x_dot"][k:].max() > 0.5 + 0.005  # it was felt


def test_speed_mode_accel_limit_is_the_ramp_not_a_force_limit():
    sc = scn.resolve(({"drive_x": {"mode": "speed", "accel_limit": 0.3}}, "t"))
    assert plant_from_scenario(sc).motor("x").force_limit is None
    sc = scn.resolve(({"drive_x": {"accel_limit": 0.3}}, "t"))
    assert plant_from_scenario(sc).motor("x").force_limit == pytest.approx(0.3 * 256_000.0)


def test_shaped_open_loop_travel_on_speed_drives_cancels_the_sway_while_hoisting():
    """The industry's baseline on realistic_speed.toml (realistic.toml on
    speed drives, no gust): the servo feeds the shaped set point's rate to
    the speed loops while the hoist shortens the rope 10 -> 5 m."""
    out = {}
    for shaper in ("none", "zv", "zvd"):
        tr = simulate(scn.load_scenario(SPEED, [f"shaping.shaper={shaper}", "sim.duration=36"])).trajectory
        late = tr.t > 30.0  # the shaped moves end by 24.9 s; what swings after is residual
        out[shaper] = 1e3 * np.hypot(tr["payload_dx"], tr["payload_dy"])[late].max()
        if shaper != "none":
            # Planned slower by the shaper's compression, the move keeps to the drives' limits and arrives.
            assert np.abs(tr["x_dot"]).max() < 1.5 and np.abs(tr["y_dot"]).max() < 1.0
            assert tr["x"][-1] == pytest.approx(20.0, abs=2e-3) and tr["y"][-1] == pytest.approx(8.0, abs=2e-3)
    # achieved: 799 mm unshaped, 40 mm ZV, 33 mm ZVD
    assert out["zv"] <= 50.0 and out["zvd"] <= 50.0
    assert out["none"] >= 5 * max(out["zv"], out["zvd"])


def test_a_feedback_law_commands_the_speed_drive():
    # LQR's force, over the driven mass, is the rate of the speed reference.
    m = simulate(scn.load_scenario(SPEED, ["controller.name=lqr", "sim.duration=35"])).metrics["payload"]
    assert m["time_to_50mm"] is not None and m["time_to_50mm"] < 32.0  # achieved 28.7 s


def test_speed_loop_bandwidth_must_fit_the_timestep():
    with pytest.raises(UsageError, match="speed_bandwidth x sim.timestep"):
        scn.resolve(({"drive_x": {"mode": "speed", "speed_bandwidth": 600.0}}, "t"))
