#!/usr/bin/env python3
"""One Stable-Baselines3 run on a gymnasium v4 robot, logged as wsrl logs its runs.

The reference side of issue 20's and 38's comparisons (`just sb3-compare`): SB3's SAC, PPO or
TD3 with the hyperparameters of wsrl's own cell (read from `wsrl spec show --json`, so the two cannot
drift; or given as JSON), on one thread, evaluated every `--eval-every` env steps with
`--eval-episodes` deterministic episodes on a separate env, as wsrl evaluates. Writes a CSV of
`algorithm,env,seed,epoch,step,eval_return,wall_s` (atomically, at the end).

    wsrl spec show experiments/beyond/sac-reference.toml --json > cells.json
    python scripts/sb3_reference.py --cells cells.json --env HalfCheetah-v4 --seed 0 \
        --steps 100000 --out results/sb3-reference/sac/HalfCheetah-v4-seed0.csv
"""
import argparse
import csv
import json
import os
import sys
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DDPG, PPO, SAC, TD3
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize


class Evaluate(BaseCallback):
    """Every `every` steps: `episodes` deterministic episodes on `eval_env` (observations
    normalised with the training statistics when the run normalises them)."""

    def __init__(self, eval_env, every, episodes, rows, started):
        super().__init__()
        self.eval_env, self.every, self.episodes = eval_env, every, episodes
        self.rows, self.started = rows, started

    def _on_step(self):
        if self.num_timesteps % self.every != 0:
            return True
        norm = self.model.get_vec_normalize_env()
        returns = []
        for _ in range(self.episodes):
            obs, _ = self.eval_env.reset()
            done, ret = False, 0.0
            while not done:
                o = norm.normalize_obs(obs) if norm is not None else obs
                action, _ = self.model.predict(o, deterministic=True)
                obs, r, term, trunc, _ = self.eval_env.step(action)
                ret += float(r)
                done = term or trunc
            returns.append(ret)
        wall = time.perf_counter() - self.started
        self.rows.append((self.num_timesteps // self.every, self.num_timesteps,
                          float(np.mean(returns)), wall))
        if len(self.rows) % 10 == 0:  # a run takes up to an hour: say where it is
            print(f"step {self.num_timesteps}: eval return {np.mean(returns):.0f}, "
                  f"{self.num_timesteps / wall:.1f} steps/s", file=sys.stderr, flush=True)
        return True


# gymnasium's robot -> our v2 robot of the same model and rules (parity-tested).
OURS = {"HalfCheetah-v4": "HalfCheetah-v2", "Walker2d-v4": "Walker2d-v2", "Ant-v4": "Ant-v2",
        "Humanoid-v4": "Humanoid-v2"}


# What a v4 robot needs to be our v2 one: Ant-v4 leaves the 84 contact forces out of its
# observation (27 entries, not v2's 111) unless asked (scripts/parity.py makes it the same way).
V2_KWARGS = {"Ant-v4": {"use_contact_forces": True}}


def make(env_id):
    """The gymnasium robot `env_id` with v2's observation."""
    return gym.make(env_id, **V2_KWARGS.get(env_id, {}))


def baseline_widths(widths):
    """The baseline's two hidden layers under TD3: its commander layers take `actor_widths` in
    order, the last repeated (src/td3/config.rs `commander_widths`)."""
    return [widths[min(i, len(widths) - 1)] for i in range(2)]


def from_cells(path, env_id, act_dim):
    """(algorithm, SB3 constructor arguments, VecNormalize arguments, eval every, eval
    episodes) of the baseline cell of our robot `env_id` in a `wsrl spec show --json`
    document. What SB3 cannot express is refused, not silently dropped."""
    doc = json.load(open(path))
    cells = [c for c in doc["cells"] if c["env"] == OURS[env_id] and c["arch"] == "baseline"]
    if len(cells) != 1:
        sys.exit(f"{path}: {len(cells)} baseline cells of {OURS[env_id]} (need one)")
    spec = cells[0]["spec"]
    width = lambda w: [w, w]
    if "sac" in spec:
        c = spec["sac"]
        if c["layer_norm"] or c["timeout_terminal"]:
            sys.exit(f"{path}: layer_norm and timeout_terminal have no SB3 SAC equivalent")
        hp = {"learning_rate": c["learning_rate"], "buffer_size": c["buffer_size"],
              "learning_starts": c["learning_starts"], "batch_size": c["batch_size"],
              "tau": c["tau"], "gamma": c["gamma"], "train_freq": 1,
              "gradient_steps": c["gradient_steps"],
              "ent_coef": f"auto_{c['initial_ent_coef']}",
              "target_entropy": c["target_entropy_per_dim"] * act_dim,
              "policy_kwargs": {"net_arch": {"pi": width(c["actor_width"]),
                                             "qf": width(c["critic_width"])},
                                "n_critics": c["n_critics"]}}
        return "sac", hp, {}, c["steps_per_epoch"], c["eval_episodes"]
    if "ppo" in spec:
        c = spec["ppo"]
        hp = {"learning_rate": c["learning_rate"], "n_steps": c["n_steps"],
              "batch_size": c["batch_size"], "n_epochs": c["n_epochs"], "gamma": c["gamma"],
              "gae_lambda": c["gae_lambda"], "clip_range": c["clip_range"],
              "ent_coef": c["ent_coef"], "vf_coef": c["vf_coef"],
              "max_grad_norm": c["max_grad_norm"],
              "policy_kwargs": {"log_std_init": c["log_std_init"], "ortho_init": False,
                                "activation_fn": "relu",
                                "net_arch": {"pi": width(c["actor_width"]),
                                             "vf": width(c["value_width"])},
                                "optimizer_kwargs": {"eps": c["adam_eps"]}}}
        norm = {}
        if c["normalize_observations"] or c["normalize_rewards"]:
            norm = {"norm_obs": c["normalize_observations"],
                    "norm_reward": c["normalize_rewards"], "gamma": c["gamma"],
                    "clip_obs": c["normalize_clip"], "clip_reward": c["normalize_clip"]}
        return "ppo", hp, norm, c["steps_per_epoch"], c["eval_episodes"]
    if "td3" in spec:
        c = spec["td3"]
        if c["timeout_terminal"]:
            sys.exit(f"{path}: timeout_terminal has no SB3 TD3 equivalent")
        # SB3's TD3 builds its actor of net_arch["pi"] as our baseline's trunk (the commander
        # widths of a baseline are actor_widths as they are, two layers: [400, 300]).
        hp = {"learning_rate": c["learning_rate"], "buffer_size": c["buffer_size"],
              "learning_starts": c["learning_starts"], "batch_size": c["batch_size"],
              "tau": c["tau"], "gamma": c["gamma"], "train_freq": 1,
              "gradient_steps": c["gradient_steps"], "policy_delay": c["policy_delay"],
              "target_policy_noise": c["target_policy_noise"],
              "target_noise_clip": c["target_noise_clip"],
              "action_noise_std": c["action_noise_std"],
              "policy_kwargs": {"net_arch": {"pi": baseline_widths(c["actor_widths"]),
                                             "qf": c["critic_widths"]},
                                "n_critics": c["n_critics"]}}
        return "td3", hp, {}, c["steps_per_epoch"], c["eval_episodes"]
    if "ddpg" in spec:
        # Only for timing (scripts/sb3_throughput.py): SB3's DDPG has no parameter-space
        # noise, layer norm, observation normalisation or critic L2, so it stands in with
        # Gaussian action noise of the same initial scale and the same networks, batch and
        # schedule (`train_steps` updates every `rollout_steps` env steps). It does less work
        # per step than ours, so the ratio it gives is an underestimate.
        c = spec["ddpg"]
        hp = {"learning_rate": c["critic_lr"], "buffer_size": c["memory_limit"],
              "learning_starts": c["rollout_steps"], "batch_size": c["batch_size"],
              "tau": c["tau"], "gamma": c["gamma"],
              "train_freq": (c["rollout_steps"], "step"), "gradient_steps": c["train_steps"],
              "action_noise_std": c["param_noise"]["initial_sigma"],
              "policy_kwargs": {"net_arch": {"pi": width(c["actor_width"]),
                                             "qf": width(c["critic_width"])}}}
        steps_per_epoch = c["cycles_per_epoch"] * c["rollout_steps"]
        return "ddpg", hp, {}, steps_per_epoch, c["eval_episodes"]
    sys.exit(f"{path}: the {OURS[env_id]} cell is not SAC's, PPO's, TD3's or DDPG's")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algorithm", choices=["sac", "ppo", "td3", "ddpg"])
    ap.add_argument("--cells", help="`wsrl spec show --json` output: the hyperparameters")
    ap.add_argument("--env", required=True, help="a gymnasium id, e.g. HalfCheetah-v4")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--steps", type=int, required=True)
    ap.add_argument("--hyperparameters", default="{}", help="JSON: SB3 constructor arguments")
    ap.add_argument("--normalize", default="{}",
                    help="JSON: VecNormalize arguments (PPO); empty = no normalisation")
    ap.add_argument("--eval-every", type=int, default=1000)
    ap.add_argument("--eval-episodes", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()

    torch.set_num_threads(args.threads)
    hp = json.loads(args.hyperparameters)
    if args.cells:
        act_dim = make(args.env).action_space.shape[0]
        args.algorithm, hp, norm_kwargs, args.eval_every, args.eval_episodes = from_cells(
            args.cells, args.env, act_dim)
        args.normalize = json.dumps(norm_kwargs)
    if args.algorithm is None:
        sys.exit("--algorithm or --cells is needed")
    policy_kwargs = hp.pop("policy_kwargs", {})
    if "activation_fn" in policy_kwargs:
        policy_kwargs["activation_fn"] = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[
            policy_kwargs["activation_fn"]]
    env = DummyVecEnv([lambda: make(args.env)])
    norm = json.loads(args.normalize)
    if norm:
        env = VecNormalize(env, **norm)
    eval_env = make(args.env)
    eval_env.reset(seed=args.seed + 10_000)
    cls = {"sac": SAC, "ppo": PPO, "td3": TD3, "ddpg": DDPG}[args.algorithm]
    if "action_noise_std" in hp:
        n = env.action_space.shape[0]
        hp["action_noise"] = NormalActionNoise(np.zeros(n), hp.pop("action_noise_std") * np.ones(n))
    if "train_freq" in hp and isinstance(hp["train_freq"], list):
        hp["train_freq"] = tuple(hp["train_freq"])
    model = cls("MlpPolicy", env, seed=args.seed, device="cpu", verbose=0,
                policy_kwargs=policy_kwargs, **hp)
    rows = []
    started = time.perf_counter()
    model.learn(total_timesteps=args.steps,
                callback=Evaluate(eval_env, args.eval_every, args.eval_episodes, rows, started))
    tmp = args.out + ".tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["algorithm", "env", "seed", "epoch", "step", "eval_return", "wall_s"])
        for epoch, step, ret, wall in rows:
            w.writerow([args.algorithm, args.env, args.seed, epoch, step, repr(ret), f"{wall:.3f}"])
    os.replace(tmp, args.out)
    print(f"{args.out}: {len(rows)} evaluations, {args.steps / (time.perf_counter() - started):.1f} "
          "steps/s (evaluation included)", file=sys.stderr)


if __name__ == "__main__":
    main()
