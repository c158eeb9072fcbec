#!/usr/bin/env python3
"""How well the grid estimate's model of an epoch's cost (wall = a + b x evaluation steps, as
`src/grid/estimate.rs` fits it) predicts later epochs, on published runs: fitted on each run's
epochs 1..K, it prices epochs K+1..N at their actual evaluation lengths; the plain rate of
epochs 1..K (the estimate before the model) prices them at the same per-epoch cost. Prints
predicted/actual for both.

    .deps/venv/bin/python scripts/estimate_check.py results/verdict-100 --env Humanoid-v2
"""
import argparse
import glob
import json
import os

import numpy as np
import pandas as pd


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("store")
    ap.add_argument("--env", default="Humanoid-v2")
    ap.add_argument("--fit-epochs", type=int, default=50, help="K: epochs fitted on")
    args = ap.parse_args()
    rows = []
    for cell_json in sorted(glob.glob(os.path.join(args.store, "*", "cell.json"))):
        cell = json.load(open(cell_json))
        if cell["cell"]["env"] != args.env:
            continue
        for rec in sorted(glob.glob(os.path.join(os.path.dirname(cell_json), "seed-*",
                                                 "records.parquet"))):
            df = pd.read_parquet(rec, columns=["wall_s", "eval_lengths"])
            wall = np.diff(np.concatenate([[0.0], df["wall_s"].to_numpy()]))
            steps = np.array([float(sum(x)) for x in df["eval_lengths"]])
            k = args.fit_epochs
            if len(wall) <= k:
                continue
            x, y = steps[:k], wall[:k]
            slope = np.cov(x, y, bias=True)[0, 1] / np.var(x) if np.var(x) > 0 else 0.0
            slope = max(slope, 0.0)  # the estimate drops a negative slope
            later = slice(k, len(wall))
            actual = wall[later].sum()
            n = len(wall) - k
            at_rate = y.mean() * n
            model = at_rate + slope * (steps[later].sum() - n * x.mean())
            rows.append((cell["cell"]["arch"], rec.split(os.sep)[-2], at_rate / actual,
                         model / actual, steps[later].mean() / steps[:k].mean()))
    d = pd.DataFrame(rows, columns=["arch", "seed", "rate/actual", "model/actual",
                                    "eval steps later/earlier"])
    print(f"{len(d)} runs of {args.env} in {args.store}, fitted on epochs 1-{args.fit_epochs}")
    print(d.drop(columns=["arch", "seed"]).describe(percentiles=[0.1, 0.5, 0.9]).round(3)
          .to_string())


if __name__ == "__main__":
    main()
