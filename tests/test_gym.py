"""The Gymnasium environment: the same physics as `crane-mj run`, Gymnasium's
API contract, a reward that ranks behaviours as the task does, domain
randomisation, and quiet, headless stepping."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import crane_mj.gym as G
from crane_mj.cli import main
from crane_mj.gym import CraneEnv, lqr_policy, scenario_policy
from crane_mj.scenario import load_scenario
from crane_mj.sim.run import run_scenario

ROOT = Path(__file__).resolve().parent.parent
REALISTIC = str(ROOT / "scripts" / "scenarios" / "realistic.toml")
STATE = ("x", "x_dot", "theta_x", "theta_x_dot", "y", "y_dot", "theta_y", "theta_y_dot")
CHILD_ENV = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}


def _drive(env, policy):
    """Every observation of one episode under ``policy`` (unscaled commands)."""
    obs, _ = env.reset()
    seen, done = [obs], False
    while not done:
        obs, _, terminated, truncated, _ = env.step_commands(*policy.commands(env))
        seen.append(obs)
        done = terminated or truncated
    return np.array(seen)


@pytest.mark.parametrize("source, overrides", [
    ("realistic", [G.NO_HOIST_NO_WIND, ["sim.duration=4", "sim.control_period=0.1"]]),
    # the 1 ms tick: one physics step per env.step
    ("realistic", [G.NO_HOIST_NO_WIND, ["sim.duration=2", "sim.control_period=0.001"]]),
    # the hoist, a gust and a drive lag (the step hook), and the Kalman filter on noisy sensors (the observer)
    ("realistic", [["sim.duration=6", "wind.gust_start=1", "hoist.start=0.5", "sensing.estimator=kalman",
                    "sim.control_period=0.1"]]),
])
def test_lqr_through_the_env_is_the_run(source, overrides):
    sc = load_scenario(G.shipped_scenario(source))
    for layer in overrides:
        sc = load_scenario(sc.to_mapping(), layer)
    sc = load_scenario(sc.to_mapping(), ["controller.name=lqr"])
    env = CraneEnv(sc)
    assert env.dt == pytest.approx(sc.sim.control_period, rel=1e-12)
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
    csv = tmp_path / "run.csv"
    overrides = ["sim.duration=3", "hoist.start=0.5", "wind.gust_start=1", "sim.control_period=0.1"]
    assert main(["run", REALISTIC, *sum((["--set", o] for o in overrides), []), "--csv", str(csv), "--quiet"]) == 0
    header = [h.split(" [")[0] for h in csv.read_text().splitlines()[0].split(",")]  # "x [m]" -> "x"
    cli = np.loadtxt(csv, delimiter=",", skiprows=1)[:, [header.index(c) for c in STATE]][::100]
    env = CraneEnv(REALISTIC, overrides)
    seen = _drive(env, lqr_policy(env))
    # The CSV holds 10 significant digits: agreement to 1e-9 of each value's size (1e-12 near zero).
    assert len(seen) == len(cli)
    assert np.all(np.abs(seen[:, :8] - cli) <= 1e-9 * np.abs(cli) + 1e-12)


def test_the_shipped_scenario_is_what_the_envs_run():
    # No copy: the registered envs load realistic.toml itself; a changed friction there changes them.
    assert G.shipped_scenario("realistic") == Path(REALISTIC)
    shipped = load_scenario(REALISTIC)
    for env_id in G.REGISTERED:
        env = gymnasium.make(env_id).unwrapped
        assert env.scenario.friction == shipped.friction and env.scenario.drive_x == shipped.drive_x
    assert gymnasium.make("CraneMJHoistWind-v0").unwrapped.scenario.hoist == shipped.hoist
    assert gymnasium.make("CraneMJ-v0").unwrapped.scenario.hoist.target_length is None
    with pytest.raises(ValueError, match="no shipped scenario 'nonesuch'; shipped: .*realistic"):
        G.shipped_scenario("nonesuch")


@pytest.mark.parametrize("env_id", list(G.REGISTERED))
def test_the_tick_rl_uses(env_id):
    env = gymnasium.make(env_id)
    e = env.unwrapped
    assert e.dt == pytest.approx(G.CONTROL_PERIOD, rel=1e-12) and e.scenario.sim.control_ratio == 100
    assert env.spec.max_episode_steps == round(e.scenario.sim.duration / e.dt) == 600
    assert env.metadata["render_fps"] == pytest.approx(1.0 / e.dt, rel=1e-12)
    # A tick is 100 physics steps with the action held.
    env.reset(seed=0)
    env.step(np.array([0.3, -0.2], dtype=np.float32))
    assert e._episode.k == 100 and e.data.time == pytest.approx(0.1, rel=1e-12)
    # Another period, and the scenario's own where it sets one.
    assert CraneEnv(REALISTIC, control_period=0.02).dt == pytest.approx(0.02, rel=1e-12)
    assert CraneEnv(REALISTIC, ["sim.control_period=0.05"]).dt == pytest.approx(0.05, rel=1e-12)


def _policies(env):
    def full(e):
        return np.ones(2, dtype=np.float32)

    def nothing(e):
        return np.zeros(2, dtype=np.float32)

    return {"full force": full, "nothing": nothing, "lqr": scenario_policy(env, "lqr"),
            "planned": scenario_policy(env, "planned")}


def _episode(env, policy, seed):
    obs, info = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(env))
        total += reward
        done = terminated or truncated
    return total, info


# Four 60 s episodes each, the planned one with its optimal-control plan: 6-14 CPU s per
# environment. The developer's loop (-m "not slow") ranks them on CraneMJ-v0; the full suite
# on every registered environment (the hoist and the gust, the drawn cranes).
@pytest.mark.parametrize("env_id", [env_id if env_id == "CraneMJ-v0" else pytest.param(env_id, marks=pytest.mark.slow)
                                    for env_id in G.REGISTERED])
def test_the_reward_ranks_behaviours_as_the_task_does(env_id):
    env = gymnasium.make(env_id)
    out = {name: _episode(env, policy, seed=7) for name, policy in _policies(env).items()}
    returns = {k: v[0] for k, v in out.items()}
    assert "left its" in out["full force"][1]["diverged"]  # off the rails, not timed out
    assert out["nothing"][1]["payload_error"] > 1.0 and not out["nothing"][1]["is_success"]
    assert out["lqr"][1]["is_success"] and out["planned"][1]["is_success"]  # both deliver
    assert returns["full force"] < returns["nothing"] < returns["lqr"] < returns["planned"], returns
    # Any episode that does not fail returns at least -T c_max; a failure less.
    e = env.unwrapped
    assert returns["full force"] < -e.scenario.sim.duration * e.cost_max <= returns["nothing"]


def test_ending_early_never_pays():
    # Crashing at once from beside the rail's end against staying put the whole
    # episode right there: the crash must still score worse.
    overrides = ["initial.y=15.9", "sim.duration=20"]
    env = CraneEnv(REALISTIC, [*overrides])
    crash, info = _episode(env, lambda e: np.array([0.0, 1.0], dtype=np.float32), seed=0)
    assert "the trolley left its rails" in info["diverged"] and info["t"] < 5
    stay, info = _episode(env, lambda e: np.zeros(2, dtype=np.float32), seed=0)
    assert "diverged" not in info and info["reward_failure"] == 0.0 and crash < stay


def test_reward_terms_add_up_and_follow_their_definitions():
    # At rest on the set point: arrived at the first tick; the reward only the effort's.
    env = CraneEnv(None, ["sim.duration=1", "reference.x=0", "reference.y=0"], control_period=0.001)
    env.reset()
    dt = env.dt
    _, reward, terminated, truncated, info = env.step(np.array([0.5, 0.0], dtype=np.float32))
    assert terminated and not truncated and info["is_success"]
    assert reward == pytest.approx(-dt * 0.01 * 0.25, rel=1e-3)  # the effort term; the tick's motion adds ~1e-9
    assert info["reward_effort"] == pytest.approx(reward, rel=1e-3)
    # Hanging 1 deg off, over the set point's trolley: not at rest, and the sway's cost is (l sin theta)^2.
    env = CraneEnv(None, ["sim.duration=1", "reference.x=0", "reference.y=0", "initial.sway_x_deg=1"],
                   control_period=0.001)
    env.reset()
    _, reward, terminated, _, info = env.step(np.zeros(2, dtype=np.float32))
    l, th = env.scenario.crane.rope_length, math.radians(1.0)
    offset = l * math.sin(th)  # the payload's error and its sway are both this offset
    assert not terminated and not info["is_success"]
    assert reward == pytest.approx(-dt * 2 * offset**2, rel=1e-3)  # within 1 ms it barely moves (1e-6 rel)
    assert info["reward_error"] == pytest.approx(info["reward_sway"], rel=1e-3)
    assert info["payload_error"] == pytest.approx(offset, rel=1e-3)
    assert reward == info["reward_error"] + info["reward_sway"] + info["reward_effort"] + info["reward_failure"]


def test_cost_bound_is_the_farthest_corner():
    travel = {"x": (-10.0, 50.0), "y": (-16.0, 16.0)}
    # From (20, 8) the farthest corner is (50, -16) or (-10, -16): hypot(30, 24).
    reach = math.hypot(30.0, 24.0)
    assert G.cost_bound(travel, (20.0, 8.0), 10.0, 0.01) == pytest.approx((reach + 10) ** 2 + 100 + 0.02, rel=1e-12)


def test_passes_gymnasiums_env_checker():
    import warnings

    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make("CraneMJ-v0", overrides=["sim.duration=0.5"], render_mode="rgb_array",
                         size=(64, 48)).unwrapped  # made, so that it has a spec: the checker also tries render_mode None
    with warnings.catch_warnings():
        # The observation is unbounded on purpose (speeds and rates have no bound): the checker's warning about it.
        warnings.filterwarnings("ignore", message=".*Box observation space (minimum|maximum) value is")
        check_env(env, skip_render_check=False)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8 and frame.std() > 0  # a picture, not a blank
    env.close()


CHECK_FRESH = """
import os, warnings
assert "MUJOCO_GL" not in os.environ
import gymnasium, crane_mj.gym
from gymnasium.utils.env_checker import check_env
assert os.environ["MUJOCO_GL"] == "egl"
env = gymnasium.make("CraneMJRandom-v0", render_mode="rgb_array", size=(32, 24)).unwrapped
with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message=".*Box observation space (minimum|maximum) value is")
    check_env(env, skip_render_check=False)
print("frame", env.render().std() > 0)
"""


def test_check_env_in_a_fresh_process_without_mujoco_gl(tmp_path):
    out = subprocess.run([sys.executable, "-c", CHECK_FRESH], capture_output=True, text=True, env=CHILD_ENV,
                         cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["frame", "True"]


NAN_ACTION = """
import numpy as np, gymnasium, crane_mj.gym
env = gymnasium.make("CraneMJ-v0")
env.reset(seed=0)
obs, reward, terminated, truncated, info = env.step(np.array([np.nan, 0.0], dtype=np.float32))
print(terminated, truncated, np.isfinite(reward), info["diverged"].split()[0:2])
"""


def test_a_nan_action_ends_the_episode_quietly(tmp_path):
    out = subprocess.run([sys.executable, "-c", NAN_ACTION], capture_output=True, text=True, env=CHILD_ENV,
                         cwd=tmp_path, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stderr == ""  # MuJoCo's warning caught, as in the closed loop
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert out.stdout.split() == ["True", "False", "True", "['MuJoCo',", "'warned']"]


def test_registered_and_vectorised():
    for env_id in ("CraneMJ-v0", "CraneMJHoistWind-v0", "CraneMJRandom-v0"):
        assert env_id in gymnasium.registry
    envs = gymnasium.vector.SyncVectorEnv([lambda: gymnasium.make("CraneMJ-v0", overrides=["sim.duration=0.5"]),
                                           lambda: gymnasium.make("CraneMJHoistWind-v0", overrides=["sim.duration=0.5"])])
    obs, _ = envs.reset(seed=3)
    assert obs.shape == (2, 11)
    # The rope length of both (10 m before hoisting starts) and the set points (20 m, 8 m).
    assert np.allclose(obs[:, 8], 10.0) and np.allclose(obs[:, 9:], [20.0, 8.0])
    for _ in range(8):  # past the 5 ticks of the episode: autoreset
        obs, reward, terminated, truncated, _ = envs.step(np.ones((2, 2), dtype=np.float32) * 0.1)
        assert np.all(reward <= 0)
    envs.close()


def _trace(env, seed, options=None, ticks=30):
    obs, _ = env.reset(seed=seed, options=options)
    out = [obs]
    for _ in range(ticks):
        out.append(env.step(np.array([0.2, -0.1], dtype=np.float32))[0])
    return np.array(out)


def test_seeds_draw_the_episode():
    # The noise on a fixed scenario.
    env = CraneEnv(REALISTIC, ["disturbance.kind=white", "disturbance.std=5000"])
    a, b, c = _trace(env, 1), _trace(env, 1), _trace(env, 2)
    assert np.array_equal(a, b) and np.abs(a - c).max() > 0
    # CraneMJ-v0 itself: the start noise (its scenario has no noise to draw).
    env = gymnasium.make("CraneMJ-v0")
    a, b, c = _trace(env, 1), _trace(env, 1), _trace(env, 2)
    assert np.array_equal(a, b) and np.abs(a[0] - c[0]).max() > 0
    assert np.abs(a[0, [0, 4]]).max() <= 0.25 and np.abs(a[0, [2, 6]]).max() <= math.radians(0.5)
    # The randomised env: the same seed, the same episode (scenario and trajectory).
    env = gymnasium.make("CraneMJRandom-v0")
    a = _trace(env, 5)
    sa = env.unwrapped.episode_scenario
    b = _trace(env, 5)
    assert np.array_equal(a, b) and env.unwrapped.episode_scenario == sa
    c = _trace(env, 6)
    assert env.unwrapped.episode_scenario != sa and np.abs(a - c).max() > 0


def test_randomisation_spans_its_documented_ranges():
    base = load_scenario(REALISTIC)
    rng = np.random.default_rng(0)
    draws = [G.draw_scenario(base, rng) for _ in range(300)]
    r = G.RANDOM_RANGES
    values = {
        "start_x": [s.initial.x for s in draws], "start_y": [s.initial.y for s in draws],
        "goal_x": [s.reference.x for s in draws], "goal_y": [s.reference.y for s in draws],
        "rope_length": [s.crane.rope_length for s in draws], "payload_mass": [s.crane.payload_mass for s in draws],
        "friction_scale": [s.friction.viscous_x / base.friction.viscous_x for s in draws],
        "gust_speed": [s.wind.gust_speed for s in draws], "gust_start": [s.wind.gust_start for s in draws],
        "gust_duration": [s.wind.gust_duration for s in draws],
        "gust_direction": [math.degrees(s.wind.direction) % 360 for s in draws],
        "hoist_target": [s.hoist.target_length for s in draws if s.hoist.target_length is not None],
        "hoist_start": [s.hoist.start for s in draws if s.hoist.target_length is not None],
        "sway_noise_deg": [math.degrees(s.sensing.sway_noise) for s in draws if s.sensing.estimator == "measured"],
        "encoder_resolution": [s.sensing.encoder_resolution for s in draws if s.sensing.estimator == "measured"],
    }
    for key, v in values.items():
        low, high = r[key]
        # Within the range, and spread over it: 300 uniform draws (or ~75-150 of them) miss 10 % at either end
        # with probability below 1e-3.
        assert low - 1e-9 <= min(v) and max(v) <= high + 1e-9, key
        assert min(v) < low + 0.1 * (high - low) and max(v) > high - 0.1 * (high - low), key
    # The share of hoisting and of measured sensors: binomial(300, p) within 4 sigma.
    for key, share in (("hoist_probability", len(values["hoist_target"]) / 300),
                       ("sensing_probability", len(values["sway_noise_deg"]) / 300)):
        p = r[key]
        assert abs(share - p) < 4 * math.sqrt(p * (1 - p) / 300), key
    # The four friction coefficients are drawn apart; the noise seeds differ per draw.
    assert len({s.friction.coulomb_y / base.friction.coulomb_y for s in draws}) == 300
    assert len({s.sensing.seed for s in draws}) == 300
    with pytest.raises(ValueError, match="unknown randomisation keys \\['rope'\\]; allowed: start_x"):
        G.draw_scenario(base, rng, {"rope": (1, 2)})


def test_reset_options():
    env = gymnasium.make("CraneMJRandom-v0")
    obs, _ = env.reset(seed=0, options={"randomize": False, "set": ["reference.x=12", "reference.y=-3"]})
    assert obs[9:].tolist() == [12.0, -3.0] and env.unwrapped.episode_scenario.crane.rope_length == 10.0
    obs, _ = env.reset(seed=0, options={"randomize": {"goal_x": (7.0, 7.0), "goal_y": (1.0, 1.0)}})
    assert obs[9:].tolist() == [7.0, 1.0]
    with pytest.raises(ValueError, match="unknown reset options \\['goal'\\]; allowed: 'set', 'randomize'"):
        env.reset(options={"goal": 3})


def test_action_scale_is_the_drive_limit():
    sc = load_scenario(REALISTIC, ["sim.duration=0.1"])
    env = CraneEnv(sc)
    c = sc.crane
    # Force drives limited by their acceleration limits: (driven mass + payload) x a_max (N).
    assert env.action_scale[0] == pytest.approx((c.driven_mass("x") + c.payload_mass) * 0.3, rel=1e-12)
    assert env.action_scale[1] == pytest.approx((c.driven_mass("y") + c.payload_mass) * 0.5, rel=1e-12)
    speed = CraneEnv(REALISTIC, ["sim.duration=0.1", "drive_x.mode=speed"])
    assert speed.action_scale[0] == 1.5  # the speed limit, m/s
    # A randomised episode's payload mass changes the force limits with it.
    env = gymnasium.make("CraneMJRandom-v0").unwrapped
    env.reset(seed=1)
    c = env.episode_scenario.crane
    assert env.action_scale[1] == pytest.approx((c.driven_mass("y") + c.payload_mass) * 0.5, rel=1e-12)


def test_the_example_script_runs(capsys):
    import runpy

    module = runpy.run_path(str(ROOT / "scripts" / "gym_example.py"))
    module["main"](["--seconds", "0.5"])
    out = capsys.readouterr().out.splitlines()
    assert out[1].split()[:2] == ["policy", "return"] and [line.split()[0] for line in out[2:]] == ["random", "lqr"]


def test_the_ticks_scalar_check_agrees_with_diverged():
    # Tick.fine() (the env's per-tick check, scalar reads) must be False exactly where Tick.diverged() names a cause.
    env = CraneEnv(REALISTIC, ["sim.duration=2"])
    env.reset(seed=0)
    tick, d = env._episode.tick, env.data
    (iqx, _, iax, _), (iqy, _, iay, _) = (env.crane.axis_indices(a) for a in ("x", "y"))
    low_y, high_y = env._episode.prep.travel["y"]
    max_sway = env.scenario.sim.max_sway
    saved = d.qpos.copy(), d.qvel.copy()
    bad = {"nan qpos": lambda: d.qpos.__setitem__(iqx, np.nan), "inf qvel": lambda: d.qvel.__setitem__(0, np.inf),
           "sway": lambda: d.qpos.__setitem__(iay, -1.001 * max_sway),
           "rails": lambda: d.qpos.__setitem__(iqy, high_y + 1e-6), "rails low": lambda: d.qpos.__setitem__(iqy, low_y - 1e-6)}
    assert tick.fine() and tick.diverged() == ""
    for name, spoil in bad.items():
        spoil()
        assert not tick.fine() and tick.diverged(), name
        d.qpos[:], d.qvel[:] = saved
        assert tick.fine(), name
    # At the bound itself it goes on (as diverged's "past the bound").
    d.qpos[iax], d.qpos[iqy] = max_sway, high_y
    assert tick.fine() and tick.diverged() == ""
    d.qpos[:], d.qvel[:] = saved
    # A MuJoCo warning (a NaN command).
    _, _, terminated, _, info = env.step(np.array([np.nan, 0.0], dtype=np.float32))
    assert terminated and not tick.fine() and info["diverged"].startswith("MuJoCo warned")
    assert "Nan, Inf or huge value" in info["diverged"]  # the message captured, not printed


def test_the_shipped_policy_runs_as_a_user_controller(tmp_path):
    # The trained actor fits the env's layout: the controller's command from the loop's arguments is the
    # policy's action on the env's observation times the action scale (the same 11 numbers, in the same order).
    import runpy

    module = runpy.run_path(str(ROOT / "scripts" / "policy_controller.py"))
    policy = module["MLPPolicy"]()
    assert policy.layers[0][0].shape[0] == module["FEATURES"] and policy.mu[0].shape[1] == 2
    env = CraneEnv(REALISTIC, ["sim.duration=1"], start_noise=(0.5, 1.0))
    obs, _ = env.reset(seed=3)
    controller = module["factory"](env.episode_scenario)
    controller.reset()
    u = controller(*env.sensed())
    np.testing.assert_allclose(u, policy(obs) * env.action_scale, rtol=1e-6)
    # and `crane-mj run --controller scripts/policy_controller.py:factory` takes it.
    csv = tmp_path / "policy.csv"
    assert main(["run", REALISTIC, "--set", "sim.duration=1", "--controller",
                 str(ROOT / "scripts" / "policy_controller.py") + ":factory", "--csv", str(csv), "--quiet"]) == 0
    assert len(csv.read_text().splitlines()) > 100


def test_the_imitation_teacher_is_a_stable_lqr_that_cruises_below_the_speed_limits():
    # scripts/train_policy.py's teacher (training only): for every rope CraneMJRandom-v0 draws or hoists to, its
    # discrete LQR gain stabilises the analytic pendulum at the 0.1 s tick, and far from the goal (the error
    # saturated) its action is zero at CRUISE x the speed limit, at rest and level: it cruises there, below the limit.
    import runpy

    import scipy.linalg

    module = runpy.run_path(str(ROOT / "scripts" / "train_policy.py"))
    teacher, gain = module["teacher"], module["_gain"]
    for axis in ("x", "y"):
        for rope in (4.0, 5.0, 10.0, 15.0):
            l, b = rope, np.array([[0.0], [1.0], [0.0], [-1.0 / rope]]) * module["ACCEL"][axis]
            a = np.array([[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1], [0, 0, -9.81 / l, 0]], dtype=float)
            m = np.zeros((5, 5))
            m[:4, :4], m[:4, 4:] = a * 0.1, b * 0.1
            e = scipy.linalg.expm(m)
            k = np.array(gain(axis, int(round(rope * 20))))
            closed = e[:4, :4] - e[:4, 4:] @ k[None, :]
            assert np.max(np.abs(np.linalg.eigvals(closed))) < 1.0  # stable: every pole inside the unit circle
    cruise = {axis: module["CRUISE"] * module["VMAX"][axis] for axis in ("x", "y")}
    far = teacher([0.0, cruise["x"], 0.0, 0.0, 0.0, cruise["y"], 0.0, 0.0, 10.0, 40.0, 30.0])
    np.testing.assert_allclose(far, [0.0, 0.0], atol=1e-9)  # at the cruise speed, far away: no more push
    slow = teacher([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 10.0, 40.0, -30.0])
    assert slow[0] > 0.5 and slow[1] < -0.5  # at rest, far away: it drives towards the goal on both axes
    near = teacher([20.0, 0.0, 0.0, 0.0, 8.0, 0.0, 0.0, 0.0, 10.0, 20.0, 8.0])
    np.testing.assert_allclose(near, [0.0, 0.0], atol=1e-12)  # on the goal at rest: nothing
