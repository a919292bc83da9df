"""Train a SAC policy on CraneMJRandom-v0 and measure it beside LQR-SMC and the planned tracker.

    pip install torch --index-url https://download.pytorch.org/whl/cpu   # the CPU build (docs/gym.md)
    pip install -e '.[rl]'
    python scripts/train_policy.py train --minutes 25        # writes scripts/policy_weights.npz (+ the SB3 zip)
    python scripts/train_policy.py evaluate --episodes 100   # the table of docs/gym.md

Training: stable-baselines3's SAC on two subprocess copies of
CraneMJRandom-v0 (domain randomisation: every episode draws its start,
goal, rope, hoist, payload mass, friction, gust and sensors), for a wall-clock
budget. The policy sees scripts/policy_controller.features of the
observation and learns on a monotone transform of the environment's cost
rate, ``-dt log(1 + c / c0)`` (c0 = (50 mm)^2: metres far away and
millimetres near the goal weigh alike), with a failure paying the worst
rate for ever after, discounted, ``-dt log(1 + c_max / c0) / (1 - gamma)``:
as in the environment's own reward, ending early never pays.

Evaluation: held-out episodes (seeds 1 000 000 and up; training draws from
seeds 0 and 1 on), each run by ``crane-mj run``'s loop (run_scenario) for
the trained policy (scripts/policy_controller.py:factory), LQR-SMC and the
planned tracker, scored by crane_mj.analysis.metrics.payload_metrics.
Arrival: the payload ends within 50 mm of the goal and stays (time to
+/- 50 mm exists) and the slides stop (slower than 2 cm/s). A run that
diverges (leaves the rails, ...) counts as not arrived.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
C0 = 0.05**2  # m^2: the arrival band squared
GAMMA = 0.99
HELD_OUT = 1_000_000
RESULTS = HERE / "policy_eval.json"


def _controller_module():
    spec = importlib.util.spec_from_file_location("policy_controller", HERE / "policy_controller.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def make_env(rank: int, seed: int):
    """A thunk: CraneMJRandom-v0 with the policy's features and the training reward."""
    def thunk():
        import gymnasium

        import crane_mj.gym  # noqa: F401 - registers the ids

        env = TrainingView(gymnasium.make("CraneMJRandom-v0"))
        env.reset(seed=seed + rank)
        return env
    return thunk


def _training_view():
    import gymnasium

    features = _controller_module().features

    class View(gymnasium.Wrapper):
        """The policy's features as the observation; the training reward
        (the module's text) from the environment's reward terms."""

        def __init__(self, env):
            super().__init__(env)
            n = _controller_module().FEATURES
            self.observation_space = gymnasium.spaces.Box(-10.0, 10.0, shape=(n,), dtype=np.float32)

        def reset(self, **kwargs):
            obs, info = self.env.reset(**kwargs)
            return features(obs), info

        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            e = self.env.unwrapped
            worst = e.dt * math.log1p(e.cost_max / C0)
            if info.get("diverged"):
                r = -worst / (1.0 - GAMMA)
            else:
                c = -(info["reward_error"] + info["reward_sway"] + info["reward_effort"]) / e.dt
                r = -e.dt * math.log1p(c / C0)
            return features(obs), r, terminated, truncated, info

    return View


class _Lazy:
    def __call__(self, env):
        return _training_view()(env)


TrainingView = _Lazy()


def export_weights(model, path: Path) -> None:
    """The SAC actor's layers as an .npz for policy_controller.MLPPolicy (written to a temporary name, then renamed)."""
    import torch

    actor = model.policy.actor
    linears = [m for m in actor.latent_pi if isinstance(m, torch.nn.Linear)]
    arrays = {}
    for i, layer in enumerate(linears):
        arrays[f"W{i}"] = layer.weight.detach().numpy().T.astype(np.float32)
        arrays[f"b{i}"] = layer.bias.detach().numpy().astype(np.float32)
    arrays["Wmu"] = actor.mu.weight.detach().numpy().T.astype(np.float32)
    arrays["bmu"] = actor.mu.bias.detach().numpy().astype(np.float32)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


def train(args) -> None:
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    torch.set_num_threads(1)
    vec = SubprocVecEnv if args.envs > 1 else DummyVecEnv  # one env: one process, nothing forked
    envs = vec([make_env(i, args.seed) for i in range(args.envs)])
    model = SAC("MlpPolicy", envs, gamma=GAMMA, learning_rate=args.lr, buffer_size=300_000, batch_size=128,
                learning_starts=args.warmup, train_freq=1, gradient_steps=1, tau=0.01,
                policy_kwargs={"net_arch": [128, 128]}, seed=args.seed, verbose=0)
    deadline = time.monotonic() + 60.0 * args.minutes
    out = Path(args.weights)

    class Budget(BaseCallback):
        """Stop at the wall-clock budget; export the actor every few minutes
        (a run cut short still leaves a policy); print progress."""

        def __init__(self):
            super().__init__()
            self.last = time.monotonic()
            self.returns, self.arrived = [], []

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    self.returns.append(info["episode"]["r"])
                    self.arrived.append(bool(info.get("is_success")))
            now = time.monotonic()
            if now - self.last > 120:
                self.last = now
                export_weights(self.model, out)
                recent = self.arrived[-50:]
                print(f"{self.num_timesteps:8d} steps, {len(self.arrived)} episodes, arrived (last {len(recent)}) "
                      f"{np.mean(recent) if recent else 0:.0%}, {(deadline - now) / 60:.1f} min left", flush=True)
            return now < deadline

    from stable_baselines3.common.vec_env import VecMonitor

    model.set_env(VecMonitor(envs))
    model.learn(total_timesteps=args.steps, callback=Budget())
    export_weights(model, out)
    model.save(str(out.with_suffix("")) + "_sb3")
    print(f"{model.num_timesteps} steps; the actor in {out}")
    envs.close()


def _episode_metrics(sc) -> dict:
    """Arrival, time to +/- 50 mm (s) and residual sway (mm) of one run of ``sc``."""
    from crane_mj.analysis.metrics import payload_metrics
    from crane_mj.errors import DivergenceError, UsageError
    from crane_mj.sim.run import run_scenario

    try:
        traj = run_scenario(sc)
    except (DivergenceError, UsageError) as exc:
        return {"arrived": False, "why": str(exc).splitlines()[0]}
    m = payload_metrics(traj)
    arrived = m["time_to_50mm"] is not None and m["stop_time"] is not None
    return {"arrived": arrived, "time_to_50mm": m["time_to_50mm"], "residual_sway_mm": m["residual_sway_mm"]}


def evaluate(args) -> dict:
    """Each controller on the same held-out episodes; the table printed and saved."""
    import gymnasium

    import crane_mj.gym  # noqa: F401 - registers the ids
    from crane_mj.scenario import load_scenario

    os.environ["CRANE_MJ_POLICY"] = str(Path(args.weights).resolve())
    env = gymnasium.make("CraneMJRandom-v0").unwrapped
    names = {"SAC policy": f"{HERE / 'policy_controller.py'}:factory", "LQR-SMC": "lqr-smc", "planned tracker": "planned"}
    names = {k: v for k, v in names.items() if k in args.controllers}
    rows = {k: [] for k in names}
    for i in range(args.episodes):
        env.reset(seed=HELD_OUT + i)
        sc = env.episode_scenario
        sc = load_scenario(sc.to_mapping(), {"sim": {"record_every": 10}})  # metrics at 10 ms: 10x less to keep
        for label, name in names.items():
            rows[label].append(_episode_metrics(sc.with_controller(name)))
        print(f"episode {i + 1}/{args.episodes}: " + ", ".join(
            f"{k} {'arrived' if v[-1]['arrived'] else 'missed'}" for k, v in rows.items()), flush=True)
    table = {label: summarise(r) for label, r in rows.items()}
    previous = json.loads(RESULTS.read_text()) if RESULTS.is_file() else {}
    previous.update({"episodes": args.episodes, "table": {**previous.get("table", {}), **table}})
    tmp = RESULTS.with_suffix(".tmp")
    tmp.write_text(json.dumps(previous, indent=1))
    os.replace(tmp, RESULTS)
    print_table(previous["table"], args.episodes)
    return table


def summarise(rows: list) -> dict:
    """Arrival rate, the median and 90th percentile of the time to +/- 50 mm
    (s) and the median residual sway (mm) over the arrived episodes."""
    ok = [r for r in rows if r["arrived"]]
    t50 = [r["time_to_50mm"] for r in ok]
    sway = [r["residual_sway_mm"] for r in ok if r["residual_sway_mm"] is not None]
    return {"arrival": len(ok) / len(rows), "t50_median": float(np.median(t50)) if t50 else None,
            "t50_p90": float(np.percentile(t50, 90)) if t50 else None,
            "sway_median_mm": float(np.median(sway)) if sway else None,
            "diverged": sum(1 for r in rows if "why" in r)}


def print_table(table: dict, episodes: int) -> None:
    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    print(f"\n{episodes} held-out CraneMJRandom-v0 episodes")
    print("| controller | arrival | time to +/- 50 mm, median (p90) s | residual sway, median mm | diverged |")
    print("| --- | --- | --- | --- | --- |")
    for label, s in table.items():
        print(f"| {label} | {s['arrival']:.0%} | {f(s['t50_median'], '.1f')} ({f(s['t50_p90'], '.1f')}) | "
              f"{f(s['sway_median_mm'], '.0f')} | {s['diverged']} |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train SAC for a wall-clock budget")
    t.add_argument("--minutes", type=float, default=25.0, help="wall-clock budget (default 25)")
    t.add_argument("--steps", type=int, default=2_000_000, help="at most this many environment steps")
    t.add_argument("--envs", type=int, default=2,
                   help="environments (default 2, in subprocesses; 1: in this process, for a shared machine)")
    t.add_argument("--lr", type=float, default=3e-4)
    t.add_argument("--warmup", type=int, default=3_000, help="random steps before learning")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--weights", default=str(HERE / "policy_weights.npz"))
    e = sub.add_parser("evaluate", help="the held-out table")
    e.add_argument("--episodes", type=int, default=100)
    e.add_argument("--weights", default=str(HERE / "policy_weights.npz"))
    e.add_argument("--controllers", nargs="+", default=["SAC policy", "LQR-SMC", "planned tracker"])
    args = ap.parse_args(argv)
    if args.command == "train":
        train(args)
    else:
        if "SAC policy" in args.controllers and not Path(args.weights).is_file():
            print(f"error: {args.weights}: no trained policy (run the train command first)", file=sys.stderr)
            return 2
        evaluate(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
