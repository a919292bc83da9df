"""The Gymnasium loop on the crane: a random policy and the LQR policy side by side.

Trains nothing; shows reset/step/returns on ``CraneMJ-v0`` (the realistic
crane, 20 m x 8 m) and prints each policy's return, ticks, and where the
payload ended.
Run: python scripts/gym_example.py [--seconds 60] [--seed 0]
"""

from __future__ import annotations

import argparse

import gymnasium
import numpy as np

import crane_mj.gym  # noqa: F401 - registers CraneMJ-v0
from crane_mj.gym import lqr_policy


def episode(env, policy, seed: int):
    """(return, ticks, final payload error m, why it ended) of one episode."""
    obs, info = env.reset(seed=seed)
    total, ticks, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(env.unwrapped))
        total += reward
        ticks += 1
        done = terminated or truncated
    why = info.get("diverged") or ("arrived" if terminated else "time up")
    return total, ticks, info["payload_error"], why


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="episode length, s (default 60: LQR arrives at 31 s)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    env = gymnasium.make("CraneMJ-v0", overrides=[f"sim.duration={args.seconds}"])
    rng = np.random.default_rng(args.seed)
    policies = {"random": lambda e: rng.uniform(-1, 1, 2).astype(np.float32), "lqr": lqr_policy(env.unwrapped)}
    print(f"CraneMJ-v0, {args.seconds:g} s episodes, reward -dt (|e|^2 + |l theta|^2 + 0.01 |a|^2)")
    print(f"{'policy':8} {'return':>12} {'ticks':>7} {'payload error m':>16}  end")
    for name, policy in policies.items():
        total, ticks, err, why = episode(env, policy, args.seed)
        print(f"{name:8} {total:12.1f} {ticks:7d} {err:16.3f}  {why}")
    env.close()


if __name__ == "__main__":
    main()
