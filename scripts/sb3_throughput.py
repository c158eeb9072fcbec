#!/usr/bin/env python3
"""Training throughput of our SAC, PPO, TD3 or DDPG against Stable-Baselines3's, side by side.

The same spec (the algorithm's reference cell on one robot, a short schedule) is run by wsrl
(`wsrl grid run`, one worker: one thread) and by SB3 (scripts/sb3_reference.py, one torch
thread), alternately for `--rounds` rounds so that a change of the machine's speed hits both;
each side's time is its training loop's (env steps, updates, evaluation; not the process's
start, which for SB3 is seconds of importing torch): ours the last record's `wall_s`, SB3's
the time `model.learn` took. Prints each round's env steps per second and the ratio, and the
median ratio.

    python scripts/sb3_throughput.py --wsrl BIN --algorithm sac --env HalfCheetah-v2
"""
import argparse
import glob
import json
import os
import statistics
import subprocess
import sys
import tempfile

import pandas as pd

HERE = os.path.dirname(os.path.abspath(__file__))
# Where scripts/setup.py puts the venvs (a worktree's WSRL_DEPS may be another clone's .deps/).
DEPS = os.environ.get("WSRL_DEPS", os.path.join(HERE, os.pardir, ".deps"))
GYMNASIUM = {"HalfCheetah-v2": "HalfCheetah-v4", "Walker2d-v2": "Walker2d-v4",
             "Ant-v2": "Ant-v4", "Humanoid-v2": "Humanoid-v4"}
# A short schedule of the reference settings: SAC and TD3 train from their 1001st step (the
# real networks, batch and update rule; only the warm-up is shorter), PPO as configured.
# DDPG as the paper's cells run it (SB3's stand-in lacks parameter noise, layer norm and
# observation normalisation: see sb3_reference.py; the ratio is an underestimate).
SCHEDULE = {"sac": "learning_starts = 1000\n", "td3": "learning_starts = 1000\n", "ppo": "",
            "ddpg": ""}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--wsrl", required=True)
    ap.add_argument("--algorithm", choices=["sac", "ppo", "td3", "ddpg"], required=True)
    ap.add_argument("--env", default="HalfCheetah-v2")
    ap.add_argument("--epochs", type=int, default=5, help="of 1000 env steps")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--python", default=os.path.join(DEPS, "sb3-venv", "bin", "python"),
                    help="the SB3 venv's python (default: $WSRL_DEPS/sb3-venv, setup.py's)")
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="wsrl-sb3-throughput-")
    spec = os.path.join(tmp, "throughput.toml")
    with open(spec, "w") as f:
        f.write(f'algorithm = "{args.algorithm}"\nenvs = ["{args.env}"]\narchs = ["baseline"]\n'
                f'epochs = {args.epochs}\nseeds = [0]\n[hyperparameters]\neval_episodes = 1\n'
                + SCHEDULE[args.algorithm])
    cells = os.path.join(tmp, "cells.json")
    with open(cells, "w") as f:
        subprocess.run([args.wsrl, "spec", "show", spec, "--json"], check=True, stdout=f)
    steps = args.epochs * 1000
    env1 = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    ratios = []
    for k in range(args.rounds):
        store = os.path.join(tmp, f"store{k}")
        subprocess.run([args.wsrl, "grid", "run", spec, "--store", store, "--jobs", "1",
                        "--quiet"], check=True, env=env1,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        records = glob.glob(os.path.join(store, "*", "seed-0", "records.parquet"))
        ours = steps / pd.read_parquet(records[0], columns=["wall_s"])["wall_s"].iloc[-1]
        out = os.path.join(tmp, f"sb3-{k}.csv")
        subprocess.run([args.python, "-W", "ignore", os.path.join(HERE, "sb3_reference.py"),
                        "--cells", cells, "--env", GYMNASIUM[args.env], "--seed", "0",
                        "--steps", str(steps), "--out", out], check=True, env=env1,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        sb3 = steps / pd.read_csv(out)["wall_s"].iloc[-1]
        ratios.append(ours / sb3)
        print(f"round {k + 1}: wsrl {ours:7.1f} steps/s, SB3 {sb3:7.1f} steps/s, "
              f"ratio {ours / sb3:.2f}x", flush=True)
    print(json.dumps({"algorithm": args.algorithm, "env": args.env, "steps": steps,
                      "median_ratio": statistics.median(ratios), "ratios": ratios}))


if __name__ == "__main__":
    sys.exit(main())
