"""Train the crane policy on CraneMJRandom-v0 (scripts/eval_policy.py measures it).

    pip install torch --index-url https://download.pytorch.org/whl/cpu   # the CPU build (docs/gym.md)
    pip install -e '.[rl]'                                   # stable-baselines3 (and torch)
    python scripts/train_policy.py train --minutes 24 --finetune-minutes 6
    python scripts/eval_policy.py --episodes 100             # the table of docs/gym.md

The policy is stable-baselines3's SAC actor (two 128-unit ReLU layers, then
tanh of the mean) on scripts/policy_controller.features of the observation.
Trained in two phases, within one wall-clock budget:

1. **Imitation (DAgger).** The actor learns to act as a teacher that
   exists only here, at training: a per-axis LQR of the analytic pendulum
   (:func:`teacher`, gain-scheduled on the observed rope length, its position
   error saturated so that it cruises below the drive's speed limit). The
   first round's episodes are the teacher's own; every later round's are the
   actor's (with the teacher acting in a decaying share ``beta`` of the ticks),
   and every observation visited is labelled with the teacher's action; the
   actor is fitted by least squares to all labels so far (DAgger, Ross et al.
   2011). Episodes run in ``--envs`` worker processes.
2. **RL fine-tuning (SAC).** SB3's SAC goes on from the imitated actor on
   CraneMJRandom-v0 with a monotone transform of the environment's cost,
   ``-dt log(1 + c / c0)`` (c0 = (50 mm)^2: metres far away and millimetres
   near the goal weigh alike; a failure pays the worst rate for ever after,
   ``-dt log(1 + c_max / c0) / (1 - gamma)``, so ending early never pays),
   its critic first learning alone for ``--critic-warmup`` steps (a random
   critic would unteach the actor). The actor it ends with is kept only if it
   does at least as well as the imitated one on ``--check`` training-side
   episodes (seeds 500 000 + i, not the held-out 1 000 000 + i).

At evaluation the actor alone acts (scripts/policy_controller.py, numpy): the
teacher is not in it. Writes scripts/policy_weights.npz (the actor's layers)
and a JSON log beside it (policy_training.json: steps, episodes, wall time,
load average per phase).
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import json
import math
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
C0 = 0.05**2  # m^2: the arrival band squared
GAMMA = 0.99
G = 9.81
DT = 0.1  # s: the environments' tick (crane_mj.gym.CONTROL_PERIOD)
#: realistic.toml's drives (every CraneMJRandom-v0 episode keeps them): accel limit m/s^2 (action 1), speed limit m/s.
ACCEL = {"x": 0.3, "y": 0.5}
VMAX = {"x": 1.5, "y": 1.0}
#: The teacher's LQR weights: position error (per m^2) and payload offset l theta (per m^2), action 1.
Q_POSITION, Q_OFFSET = 4.0, 4.0
#: The teacher cruises at this fraction of the speed limit (its saturated error's steady speed).
CRUISE = 0.9
CHECK_SEEDS = 500_000
#: s: a round of episodes that takes longer than this has hung (TimeoutError).
ROUND_TIMEOUT = 1800.0


def _controller_module():
    spec = importlib.util.spec_from_file_location("policy_controller", HERE / "policy_controller.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@functools.lru_cache(maxsize=4096)
def _gain(axis: str, rope_cm5: int) -> tuple:
    """The discrete LQR gain (per unit action) of one axis at rope length rope_cm5 / 20 m:
    the trolley as an acceleration input (action 1 = the drive's accel limit),
    the payload a pendulum below it, zero-order hold at DT."""
    import scipy.linalg

    l = rope_cm5 / 20.0
    a = np.array([[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1], [0, 0, -G / l, 0]], dtype=float)
    b = np.array([[0.0], [1.0], [0.0], [-1.0 / l]]) * ACCEL[axis]
    m = np.zeros((5, 5))
    m[:4, :4], m[:4, 4:] = a * DT, b * DT
    e = scipy.linalg.expm(m)
    ad, bd = e[:4, :4], e[:4, 4:]
    q = np.diag([Q_POSITION, 0.0, Q_OFFSET * l * l, 0.0])
    r = np.array([[1.0]])
    p = scipy.linalg.solve_discrete_are(ad, bd, q, r)
    return tuple(np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)[0])


def teacher(obs) -> np.ndarray:
    """The imitation phase's teacher: each axis's LQR action on the observation
    (float32 (2,), clipped to [-1, 1]), its error from the final set point
    saturated at the distance whose steady speed is CRUISE x the speed limit."""
    x, xd, ax, axd, y, yd, ay, ayd, l, gx, gy = (float(v) for v in obs)
    out = []
    for axis, (p, v, a, ad, g) in (("x", (x, xd, ax, axd, gx)), ("y", (y, yd, ay, ayd, gy))):
        k = _gain(axis, max(20, int(round(l * 20))))
        d = CRUISE * VMAX[axis] * k[1] / k[0]
        e = min(max(p - g, -d), d)
        out.append(-(k[0] * e + k[1] * v + k[2] * a + k[3] * ad))
    return np.clip(np.array(out, dtype=np.float32), -1.0, 1.0)


def actor_arrays(actor) -> dict:
    """The SB3 SAC actor's layers as numpy arrays (policy_controller.MLPPolicy's layout, y = x @ W + b)."""
    import torch

    linears = [m for m in actor.latent_pi if isinstance(m, torch.nn.Linear)]
    arrays = {}
    for i, layer in enumerate(linears):
        arrays[f"W{i}"] = layer.weight.detach().cpu().numpy().T.astype(np.float32)
        arrays[f"b{i}"] = layer.bias.detach().cpu().numpy().astype(np.float32)
    arrays["Wmu"] = actor.mu.weight.detach().cpu().numpy().T.astype(np.float32)
    arrays["bmu"] = actor.mu.bias.detach().cpu().numpy().astype(np.float32)
    return arrays


def save_arrays(arrays: dict, path: Path) -> None:
    """``arrays`` as an .npz (written to a temporary name, then renamed)."""
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


def _act(arrays, obs, features):
    h = features(obs)
    n = sum(1 for k in arrays if k.startswith("W") and k != "Wmu")
    for i in range(n):
        h = np.maximum(h @ arrays[f"W{i}"] + arrays[f"b{i}"], 0.0)
    return np.tanh(h @ arrays["Wmu"] + arrays["bmu"])


_WORKER = {}


def rollout(job):
    """One CraneMJRandom-v0 episode (seed, actor arrays or None for the teacher,
    beta: the share of ticks the teacher acts): the features seen, the
    teacher's labels, and (arrived, steps, final payload error m)."""
    seed, arrays, beta = job
    if "env" not in _WORKER:
        import warnings

        import gymnasium

        import crane_mj.gym  # noqa: F401 - registers the ids

        warnings.filterwarnings("ignore", module="crane_mj")
        _WORKER["env"] = gymnasium.make("CraneMJRandom-v0")
        _WORKER["features"] = _controller_module().features
    env, features = _WORKER["env"], _WORKER["features"]
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    seen, labels = [], []
    done, info, n = False, {}, 0
    while not done:
        label = teacher(obs)
        seen.append(features(obs))
        labels.append(label)
        act = label if arrays is None or rng.uniform() < beta else _act(arrays, obs, features)
        obs, _, terminated, truncated, info = env.step(act)
        done, n = terminated or truncated, n + 1
    return np.array(seen, np.float32), np.array(labels, np.float32), (bool(info.get("is_success")), n,
                                                                       float(info.get("payload_error", math.nan)))


def fit(actor, x: np.ndarray, y: np.ndarray, steps: int, lr: float, rng) -> float:
    """``steps`` Adam steps of the actor's deterministic action towards the labels
    (mean squared error, batches of 512); the last 100 steps' mean loss."""
    import torch

    opt = torch.optim.Adam([p for n, p in actor.named_parameters() if not n.startswith("log_std")], lr=lr)
    xt, yt = torch.as_tensor(x), torch.as_tensor(y)
    losses = []
    for _ in range(steps):
        idx = torch.as_tensor(rng.integers(0, len(x), 512))
        pred = torch.tanh(actor.mu(actor.latent_pi(xt[idx])))
        loss = torch.mean((pred - yt[idx]) ** 2)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    return float(np.mean(losses[-100:]))


def make_env(rank: int, seed: int):
    """A thunk: CraneMJRandom-v0 with the policy's features and the fine-tuning reward."""
    def thunk():
        import gymnasium

        import crane_mj.gym  # noqa: F401 - registers the ids

        env = _training_view()(gymnasium.make("CraneMJRandom-v0"))
        env.reset(seed=seed + rank)
        return env
    return thunk


def _training_view():
    import gymnasium

    module = _controller_module()

    class View(gymnasium.Wrapper):
        """The policy's features as the observation; the fine-tuning reward
        (the module's text) from the environment's reward terms."""

        def __init__(self, env):
            super().__init__(env)
            self.observation_space = gymnasium.spaces.Box(-10.0, 10.0, shape=(module.FEATURES,), dtype=np.float32)

        def reset(self, **kwargs):
            obs, info = self.env.reset(**kwargs)
            return module.features(obs), info

        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            e = self.env.unwrapped
            worst = e.dt * math.log1p(e.cost_max / C0)
            if info.get("diverged"):
                r = -worst / (1.0 - GAMMA)
            else:
                c = -(info["reward_error"] + info["reward_sway"] + info["reward_effort"]) / e.dt
                r = -e.dt * math.log1p(c / C0)
            return module.features(obs), r, terminated, truncated, info

    return View


def _load() -> float:
    return os.getloadavg()[0]


def imitate(args, actor, pool, deadline: float, log: dict) -> dict:
    """Phase 1 (DAgger) until ``deadline``: the actor's arrays at the end."""
    rng = np.random.default_rng(args.seed)
    xs, ys = [], []
    seed, rounds, steps, arrays = args.seed, 0, 0, None
    per_round = 4 * args.envs
    t0, loads = time.monotonic(), [_load()]
    while arrays is None or time.monotonic() < deadline:  # at least one round
        beta = 1.0 if arrays is None else 0.5 * 0.6 ** (rounds - 1)
        jobs = [(seed + i, arrays, beta) for i in range(per_round)]
        seed += per_round
        results = list(pool.map(rollout, jobs, timeout=ROUND_TIMEOUT))
        for x, y, _ in results:
            xs.append(x)
            ys.append(y)
        steps += sum(len(x) for x, _, _ in results)
        arrived = sum(r[2][0] for r in results)
        loss = fit(actor, np.concatenate(xs), np.concatenate(ys), args.fit_steps, args.lr, rng)
        arrays = actor_arrays(actor)
        save_arrays(arrays, Path(args.weights))
        rounds += 1
        loads.append(_load())
        print(f"round {rounds}: {'teacher' if beta == 1.0 else f'actor (beta {beta:.2f})'} arrived {arrived}/"
              f"{per_round}, {steps} steps, loss {loss:.2e}, {(deadline - time.monotonic()) / 60:.1f} min left",
              flush=True)
    log["imitation"] = {"rounds": rounds, "episodes": seed - args.seed, "steps": steps,
                        "minutes": (time.monotonic() - t0) / 60, "load_average": [min(loads), max(loads)]}
    return arrays


def check(pool, arrays, n: int) -> int:
    """Arrivals of the actor alone in ``n`` training-side episodes (seeds CHECK_SEEDS + i)."""
    jobs = [(CHECK_SEEDS + i, arrays, 0.0) for i in range(n)]
    return sum(r[2][0] for r in pool.map(rollout, jobs, timeout=ROUND_TIMEOUT))


def finetune(args, model, deadline: float, log: dict) -> int:
    """Phase 2 (SAC) until ``deadline``: the environment steps it took."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    envs = model.get_env()
    actor = model.policy.actor
    with torch.no_grad():  # exploration near the imitated action: std 0.1 of the action range
        actor.log_std.weight.zero_()
        actor.log_std.bias.fill_(math.log(0.1))
    frozen = [p for p in actor.parameters()]
    for p in frozen:
        p.requires_grad_(False)
    t0, loads = time.monotonic(), [_load()]

    class Budget(BaseCallback):
        """The critic learns alone for --critic-warmup steps, then the actor too; stop at the deadline."""

        def __init__(self):
            super().__init__()
            self.episodes, self.arrived, self.last = 0, 0, time.monotonic()

        def _on_step(self) -> bool:
            if self.num_timesteps >= args.critic_warmup and not frozen[0].requires_grad:
                for p in frozen:
                    p.requires_grad_(True)
            for info in self.locals["infos"]:
                if "episode" in info:
                    self.episodes += 1
                    self.arrived += bool(info.get("is_success"))
            now = time.monotonic()
            if now - self.last > 60:
                self.last = now
                loads.append(_load())
                print(f"SAC {self.num_timesteps} steps, {self.arrived}/{self.episodes} episodes arrived, "
                      f"{(deadline - now) / 60:.1f} min left", flush=True)
            return now < deadline

    budget = Budget()
    model.learn(total_timesteps=10_000_000, callback=budget, reset_num_timesteps=True)
    for p in frozen:
        p.requires_grad_(True)
    envs.close()
    steps = int(model.num_timesteps)
    log["finetune"] = {"steps": steps, "actor_steps": max(0, steps - args.critic_warmup), "episodes": budget.episodes,
                       "arrived": budget.arrived,
                       "minutes": (time.monotonic() - t0) / 60, "load_average": [min(loads), max(loads + [_load()])]}
    return int(model.num_timesteps)


def train(args) -> None:
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    start = time.monotonic()
    # the imitation's workers first, before SB3's; a worker that dies raises BrokenProcessPool (no silent hang)
    pool = ProcessPoolExecutor(args.envs, mp_context=multiprocessing.get_context("spawn"))
    budget = 60.0 * (args.minutes + args.finetune_minutes)
    vec = SubprocVecEnv if args.envs > 1 else DummyVecEnv  # fine-tuning's environments (seeds 900 000 + i)
    envs = VecMonitor(vec([make_env(i, args.seed + 900_000) for i in range(args.envs)]))
    model = SAC("MlpPolicy", envs, gamma=GAMMA, learning_rate=args.sac_lr,
                buffer_size=200_000, batch_size=256, learning_starts=256, train_freq=1, gradient_steps=1,
                tau=0.005, ent_coef="auto_0.01", policy_kwargs={"net_arch": [128, 128]}, seed=args.seed, verbose=0)
    log = {"envs": args.envs, "load_average_start": _load()}
    out = Path(args.weights)
    with pool:
        imitated = imitate(args, model.policy.actor, pool, start + 60.0 * args.minutes, log)
        kept = imitated
        if args.finetune_minutes > 0:
            check_time = 2 * args.check * 10.0 / args.envs  # s: about 10 s an episode on a loaded machine
            finetune(args, model, start + budget - check_time, log)
            tuned = actor_arrays(model.policy.actor)
            a, b = check(pool, imitated, args.check), check(pool, tuned, args.check)
            log["check"] = {"episodes": args.check, "imitated_arrived": a, "finetuned_arrived": b}
            kept = tuned if b >= a else imitated
            log["kept"] = "finetuned" if b >= a else "imitated"
            print(f"check on {args.check} training-side episodes: imitated {a}, fine-tuned {b} arrived; "
                  f"kept the {log['kept']}", flush=True)
    save_arrays(kept, out)
    log["minutes"] = (time.monotonic() - start) / 60
    log["load_average_end"] = _load()
    tmp = out.with_name("policy_training.json.tmp")
    tmp.write_text(json.dumps(log, indent=1))
    os.replace(tmp, out.with_name("policy_training.json"))
    print(json.dumps(log), flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="imitation, then SAC fine-tuning, for a wall-clock budget")
    t.add_argument("--minutes", type=float, default=24.0, help="imitation phase's wall-clock budget (default 24)")
    t.add_argument("--finetune-minutes", type=float, default=6.0,
                   help="SAC fine-tuning's budget, its check included (default 6; 0: none)")
    t.add_argument("--envs", type=int, default=2, help="worker processes / environments (default 2)")
    t.add_argument("--fit-steps", type=int, default=1500, help="Adam steps per imitation round")
    t.add_argument("--lr", type=float, default=1e-3, help="imitation's learning rate")
    t.add_argument("--sac-lr", type=float, default=1e-4, help="SAC's learning rate")
    t.add_argument("--critic-warmup", type=int, default=3000, help="SAC steps with the actor frozen")
    t.add_argument("--check", type=int, default=10, help="training-side episodes to choose the actor by")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--weights", default=str(HERE / "policy_weights.npz"))
    args = ap.parse_args(argv)
    for name in ("minutes", "finetune_minutes"):
        if getattr(args, name) < 0 or not math.isfinite(getattr(args, name)):
            ap.error(f"--{name.replace('_', '-')} must be a finite number >= 0")
    if args.envs < 1 or args.check < 1 or args.fit_steps < 1:
        ap.error("--envs, --check and --fit-steps must be at least 1")
    train(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
