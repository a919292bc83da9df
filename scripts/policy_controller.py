"""The policy trained by scripts/train_policy.py as a crane-mj controller.

    crane-mj run scripts/scenarios/realistic.toml --set sim.control_period=0.1 \\
        --controller scripts/policy_controller.py:factory --video policy.mp4

``factory(scenario)`` returns a whole-crane controller that runs the trained
actor (stable-baselines3's SAC actor, imitation then SAC-trained by
train_policy.py; its deterministic action, tanh of the mean) in numpy from
``scripts/policy_weights.npz`` (the actor's layers, exported by
train_policy.py; neither torch nor stable-baselines3 is needed to run it).
The network alone acts: the teacher it imitated at training is not in it.
Set CRANE_MJ_POLICY to another .npz to run another policy.

The policy was trained at the environments' 0.1 s tick: at a shorter
``sim.control_period`` the controller holds each action for 0.1 s itself,
so it acts as it was trained at any period that divides 0.1 s. Its action
times the drives' limits (crane_mj.gym.action_scale of the scenario) is the
command, as in the environment.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from crane_mj.controllers.base import CraneController

HERE = Path(__file__).resolve().parent
WEIGHTS = HERE / "policy_weights.npz"
#: The tick the policy was trained at, s (crane_mj.gym.CONTROL_PERIOD).
POLICY_PERIOD = 0.1


def features(obs) -> np.ndarray:
    """What the policy sees, from the environment's 11 observations: each
    axis's trolley error from the final set point (/10 m, and its tanh at
    0.25 m for the last metres), speed, payload offset l sin(theta) (m) and
    its rate l theta_dot (m/s), and the rope length ((l - 10) / 5); float32 (11,)."""
    x, xd, ax, axd, y, yd, ay, ayd, l, gx, gy = (float(v) for v in obs)
    ex, ey = x - gx, y - gy
    f = (ex / 10.0, math.tanh(ex / 0.25), xd / 1.5, l * math.sin(ax), l * axd,
         ey / 10.0, math.tanh(ey / 0.25), yd, l * math.sin(ay), l * ayd, (l - 10.0) / 5.0)
    return np.clip(np.array(f, dtype=np.float32), -10.0, 10.0)


FEATURES = 11


class MLPPolicy:
    """The SAC actor's deterministic action in numpy: ReLU layers, then
    tanh of the mean's linear layer. ``weights``: an .npz with arrays
    W0, b0, W1, b1, ..., Wmu, bmu (float32, y = x @ W + b)."""

    def __init__(self, weights: str | os.PathLike = WEIGHTS):
        path = Path(weights)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no trained policy; run scripts/train_policy.py to make one")
        with np.load(path) as z:
            n = sum(1 for k in z.files if k.startswith("W") and k != "Wmu")
            self.layers = [(z[f"W{i}"], z[f"b{i}"]) for i in range(n)]
            self.mu = (z["Wmu"], z["bmu"])

    def __call__(self, obs) -> np.ndarray:
        h = features(obs)
        for w, b in self.layers:
            h = np.maximum(h @ w + b, 0.0)
        return np.tanh(h @ self.mu[0] + self.mu[1])


class PolicyController(CraneController):
    """The trained policy as a whole-crane controller for ``scenario``."""

    name = "policy"

    def __init__(self, scenario, policy: MLPPolicy):
        from crane_mj.gym import action_scale, destination

        self.policy, self.scale, self.target = policy, action_scale(scenario), destination(scenario)
        self.held = None
        self.next_t = 0.0

    def reset(self) -> None:
        self.held = None
        self.next_t = 0.0

    def __call__(self, t, state_x, state_y, rope_length, reference_x, reference_y):
        if self.held is None or t >= self.next_t - 1e-9:
            obs = (*state_x, *state_y, rope_length, *self.target)
            a = self.policy(obs)
            self.held = (float(a[0] * self.scale[0]), float(a[1] * self.scale[1]))
            self.next_t = (round(t / POLICY_PERIOD) + 1) * POLICY_PERIOD
        return self.held


_loaded: dict = {}


def factory(scenario) -> PolicyController:
    """The trained policy (CRANE_MJ_POLICY, else scripts/policy_weights.npz) for ``scenario``."""
    path = os.environ.get("CRANE_MJ_POLICY", str(WEIGHTS))
    if path not in _loaded:
        _loaded[path] = MLPPolicy(path)
    return PolicyController(scenario, _loaded[path])
