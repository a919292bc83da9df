"""The Gymnasium environment: the same physics as `crane-mj run`, Gymnasium's
API contract, and the documented reward, termination and action scale."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from crane_mj.cli import main
from crane_mj.gym import HOIST_WIND, REALISTIC, CraneEnv, lqr_policy
from crane_mj.scenario import load_scenario
from crane_mj.sim.run import run_scenario

ROOT = Path(__file__).resolve().parent.parent
STATE = ("x", "x_dot", "theta_x", "theta_x_dot", "y", "y_dot", "theta_y", "theta_y_dot")


def _drive(env, policy):
    """Every observation of one episode under ``policy`` (unscaled commands)."""
    obs, _ = env.reset()
    seen, done = [obs], False
    while not done:
        obs, _, terminated, truncated, _ = env.step_commands(*policy.commands(env))
        seen.append(obs)
        done = terminated or truncated
    return np.array(seen)


@pytest.mark.parametrize("mapping, overrides", [
    (REALISTIC, ["sim.duration=4"]),
    # the hoist, a gust and a drive lag (the step hook), and the Kalman filter on noisy sensors (the observer)
    (HOIST_WIND, ["sim.duration=6", "wind.gust_start=1", "hoist.start=0.5", "sensing.estimator=kalman"]),
])
def test_lqr_through_the_env_is_the_run(mapping, overrides):
    sc = load_scenario(mapping, [*overrides, "controller.name=lqr"])
    env = CraneEnv(sc)
    seen = _drive(env, lqr_policy(env))
    traj = run_scenario(sc)  # what `crane-mj run` runs (crane_mj.analysis.simulate)
    ratio = sc.sim.control_ratio
    exact = np.column_stack([traj[c] for c in STATE])[::ratio]
    assert len(seen) == len(exact)
    if sc.sensing.is_perfect():
        # Same operations in the same order: equal but for rounding (1e-9 m or rad, the bound).
        assert np.abs(seen[:, :8] - exact).max() < 1e-9
    else:
        # The observation is the estimate: the true state must still match, via the commands it caused.
        est = np.column_stack([traj[f"est_{c}"] for c in STATE])[::ratio]
        assert np.abs(seen[:, :8] - est).max() < 1e-9
    assert np.abs(env.data.qpos[env.crane.axis_indices("x")[0]] - traj["x"][-1]) < 1e-9


def test_lqr_through_the_env_matches_the_cli_csv(tmp_path):
    # The realistic scenario as it is: per-axis designs scheduled over the rope, hoisting, wind, friction.
    csv, path = tmp_path / "run.csv", str(ROOT / "scripts" / "scenarios" / "realistic.toml")
    overrides = ["sim.duration=3", "hoist.start=0.5", "wind.gust_start=1"]
    assert main(["run", path, *sum((["--set", o] for o in overrides), []), "--csv", str(csv), "--quiet"]) == 0
    header = [h.split(" [")[0] for h in csv.read_text().splitlines()[0].split(",")]  # "x [m]" -> "x"
    cli = np.loadtxt(csv, delimiter=",", skiprows=1)[:, [header.index(c) for c in STATE]]
    env = CraneEnv(path, overrides)
    seen = _drive(env, lqr_policy(env))
    # The CSV holds 10 significant digits: agreement to 1e-9 of each value's size (1e-12 near zero).
    assert len(seen) == len(cli)
    assert np.all(np.abs(seen[:, :8] - cli) <= 1e-9 * np.abs(cli) + 1e-12)


def test_passes_gymnasiums_env_checker():
    import warnings

    from gymnasium.utils.env_checker import check_env

    import crane_mj.gym  # noqa: F401 - registers the ids

    env = gymnasium.make("CraneMJ-v0", overrides=["sim.duration=0.5", "disturbance.kind=white"], render_mode="rgb_array",
                         size=(64, 48)).unwrapped  # made, so that it has a spec: the checker also tries render_mode None
    with warnings.catch_warnings():
        # The observation is unbounded on purpose (speeds and rates have no bound): the checker's warning about it.
        warnings.filterwarnings("ignore", message=".*Box observation space (minimum|maximum) value is")
        check_env(env, skip_render_check=False)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0  # a picture, not a blank
    env.close()


def test_registered_and_vectorised():
    import crane_mj.gym  # noqa: F401 - registers the ids

    for env_id in ("CraneMJ-v0", "CraneMJHoistWind-v0"):
        assert env_id in gymnasium.registry
    envs = gymnasium.vector.SyncVectorEnv([lambda: gymnasium.make("CraneMJ-v0", overrides=["sim.duration=0.05"]),
                                           lambda: gymnasium.make("CraneMJHoistWind-v0", overrides=["sim.duration=0.05"])])
    obs, _ = envs.reset(seed=3)
    assert obs.shape == (2, 11)
    # The rope length of both (10 m before hoisting starts) and the set points (20 m, 8 m).
    assert np.allclose(obs[:, 8], 10.0) and np.allclose(obs[:, 9:], [20.0, 8.0])
    for _ in range(60):  # past the 50 ticks of the episode: autoreset
        obs, reward, terminated, truncated, _ = envs.step(np.ones((2, 2), dtype=np.float32))
        assert np.all(reward <= 0)
    envs.close()


def test_seeds_draw_the_noise():
    env = CraneEnv(REALISTIC, ["sim.duration=0.3", "disturbance.kind=white", "disturbance.std=5000"])

    def episode(seed):
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(300):
            out.append(env.step(np.zeros(2, dtype=np.float32))[0])
        return np.array(out)

    a, b, c = episode(1), episode(1), episode(2)
    assert np.array_equal(a, b)
    assert np.abs(a - c).max() > 0


def test_action_scale_is_the_drive_limit():
    sc = load_scenario(REALISTIC, ["sim.duration=0.1"])
    env = CraneEnv(sc)
    c = sc.crane
    # Force drives limited by their acceleration limits: (driven mass + payload) x a_max (N).
    assert env.action_scale[0] == pytest.approx((c.driven_mass("x") + c.payload_mass) * 0.3, rel=1e-12)
    assert env.action_scale[1] == pytest.approx((c.driven_mass("y") + c.payload_mass) * 0.5, rel=1e-12)
    speed = CraneEnv(REALISTIC, ["sim.duration=0.1", "drive_x.mode=speed"])
    assert speed.action_scale[0] == 1.5  # the speed limit, m/s


def test_reward_and_arrival_follow_their_definitions():
    # At rest on the set point: arrived at the first tick; the reward only the effort's.
    env = CraneEnv(None, ["sim.duration=1", "reference.x=0", "reference.y=0"])
    env.reset()
    dt = env.model.opt.timestep * env.scenario.sim.control_ratio
    _, reward, terminated, truncated, info = env.step(np.array([0.5, 0.0], dtype=np.float32))
    assert terminated and not truncated
    assert reward == pytest.approx(-dt * 0.01 * 0.25, rel=1e-3)  # the effort term; the tick's motion adds ~1e-9
    # Hanging 1 deg off, over the set point's trolley: not at rest, and the sway's cost is (l sin theta)^2.
    env = CraneEnv(None, ["sim.duration=1", "reference.x=0", "reference.y=0", "initial.sway_x_deg=1"])
    env.reset()
    _, reward, terminated, _, info = env.step(np.zeros(2, dtype=np.float32))
    l, th = env.scenario.crane.rope_length, math.radians(1.0)
    offset = l * math.sin(th)  # the payload's error and its sway are both this offset
    assert not terminated
    assert reward == pytest.approx(-dt * 2 * offset**2, rel=1e-3)  # within the tick it barely moves (1e-6 rel)
    assert info["payload_error"] == pytest.approx(offset, rel=1e-3)


def test_the_example_script_runs(capsys):
    import runpy

    module = runpy.run_path(str(ROOT / "scripts" / "gym_example.py"))
    module["main"](["--seconds", "0.5"])
    out = capsys.readouterr().out.splitlines()
    assert out[1].split()[:2] == ["policy", "return"] and [line.split()[0] for line in out[2:]] == ["random", "lqr"]
