#!/usr/bin/env python3
"""One Stable-Baselines3 run on a gymnasium v4 robot, logged as wsrl logs its runs.

The reference side of issue 20's comparison (`just sb3-compare`): SB3's SAC (or PPO) with the
hyperparameters wsrl's spec gives its own runs (passed in as JSON, so the two cannot drift),
on one thread, evaluated every `--eval-every` env steps with `--eval-episodes` deterministic
episodes on a separate env, as wsrl evaluates. Writes a CSV of
`algorithm,env,seed,epoch,step,eval_return,wall_s` (atomically, at the end).

    python scripts/sb3_reference.py --algorithm sac --env HalfCheetah-v4 --seed 0 \
        --steps 100000 --hyperparameters '{"learning_starts": 10000}' --out sac-hc-0.csv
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
from stable_baselines3 import PPO, SAC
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
        self.rows.append((self.num_timesteps // self.every, self.num_timesteps,
                          float(np.mean(returns)), time.perf_counter() - self.started))
        return True


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algorithm", choices=["sac", "ppo"], required=True)
    ap.add_argument("--env", required=True, help="a gymnasium id, e.g. HalfCheetah-v4")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--steps", type=int, required=True)
    ap.add_argument("--hyperparameters", default="{}", help="JSON: SB3 constructor arguments")
    ap.add_argument("--normalize", default="{}",
                    help="JSON: VecNormalize arguments (PPO); empty = no normalisation")
    ap.add_argument("--eval-every", type=int, default=1000)
    ap.add_argument("--eval-episodes", type=int, default=5)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()

    torch.set_num_threads(1)
    hp = json.loads(args.hyperparameters)
    policy_kwargs = hp.pop("policy_kwargs", {})
    if "activation_fn" in policy_kwargs:
        policy_kwargs["activation_fn"] = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[
            policy_kwargs["activation_fn"]]
    env = DummyVecEnv([lambda: gym.make(args.env)])
    norm = json.loads(args.normalize)
    if norm:
        env = VecNormalize(env, **norm)
    eval_env = gym.make(args.env)
    eval_env.reset(seed=args.seed + 10_000)
    cls = {"sac": SAC, "ppo": PPO}[args.algorithm]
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
