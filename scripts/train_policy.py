"""Train a SAC policy on CraneMJRandom-v0 (scripts/eval_policy.py measures it).

    pip install torch --index-url https://download.pytorch.org/whl/cpu   # the CPU build (docs/gym.md)
    pip install -e '.[rl]'
    python scripts/train_policy.py train --minutes 25        # writes scripts/policy_weights.npz (+ the SB3 zip)
    python scripts/eval_policy.py --episodes 100             # the table of docs/gym.md

Training: stable-baselines3's SAC on two subprocess copies of
CraneMJRandom-v0 (domain randomisation: every episode draws its start,
goal, rope, hoist, payload mass, friction, gust and sensors), for a wall-clock
budget. The policy sees scripts/policy_controller.features of the
observation and learns on a monotone transform of the environment's cost
rate, ``-dt log(1 + c / c0)`` (c0 = (50 mm)^2: metres far away and
millimetres near the goal weigh alike), with a failure paying the worst
rate for ever after, discounted, ``-dt log(1 + c_max / c0) / (1 - gamma)``:
as in the environment's own reward, ending early never pays.

Evaluation: scripts/eval_policy.py (held-out episodes, the policy beside
LQR-SMC and the planned tracker).
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
C0 = 0.05**2  # m^2: the arrival band squared
GAMMA = 0.99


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
    args = ap.parse_args(argv)
    train(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
