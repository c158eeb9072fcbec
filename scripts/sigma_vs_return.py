#!/usr/bin/env python3
"""Does a cell's larger adapted parameter-noise sigma follow from its returns?

For each Ant cell of a packed store (default results/verdict-100) and of the original runs
(the flat CSV of ../shared/reference, or --csv), per seed: the mean eval return and the mean
sigma over epochs 51-100. Prints the mean sigma of both sides, the within-side correlation of a
seed's sigma with its return, and how far our seeds' sigmas lie from the original's
least-squares line of sigma on return, evaluated at our returns: the part of the sigma gap
that the returns do not account for. docs/reproduction.md, finding 8.

    .deps/venv/bin/python scripts/sigma_vs_return.py [--store results/verdict-100] [--csv PATH]
"""

import argparse
import collections
import csv
import glob
import json
import os

import numpy as np
import pyarrow.parquet as pq

FIRST, LAST = 51, 100


def ours(store, env):
    out = {}
    for cf in glob.glob(os.path.join(store, "*", "cell.json")):
        cell = json.load(open(cf))["cell"]
        if cell["env"] != env:
            continue
        seeds = {}
        for sd in glob.glob(os.path.join(os.path.dirname(cf), "seed-*")):
            t = pq.read_table(os.path.join(sd, "records.parquet")).to_pandas()
            w = t[(t.epoch >= FIRST) & (t.epoch <= LAST)]
            seeds[int(sd.rsplit("-", 1)[1])] = (w.eval_return.mean(), w.param_noise_sigma.mean())
        out[cell["arch"]] = seeds
    return out


def original(path, env):
    rows = collections.defaultdict(lambda: collections.defaultdict(list))
    with open(path) as f:
        for r in csv.DictReader(f):
            if r["env"] != env or r["train_steps"] != "25" or r["timesteps_budget"] != "1000000":
                continue
            if FIRST <= int(r["epoch"]) <= LAST and r["eval_return"] and r["param_noise_stddev"]:
                rows[r["arch"]][int(r["seed"])].append(
                    (float(r["eval_return"]), float(r["param_noise_stddev"])))
    return {a: {s: tuple(np.mean(v, axis=0)) for s, v in d.items() if v} for a, d in rows.items()}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--store", default="results/verdict-100")
    p.add_argument("--csv", default="../shared/reference/original-runs.csv")
    args = p.parse_args()
    o, u = original(args.csv, "Ant"), ours(args.store, "Ant-v2")
    print(f"Ant, per seed over epochs {FIRST}-{LAST}")
    print(f"{'cell':36} {'sigma ours':>10} {'original':>9} {'r ours':>7} {'r orig':>7} "
          f"{'ours - line':>11} {'gap left':>10}")
    for arch in sorted(set(o) & set(u)):
        xo, yo = (np.array(v) for v in zip(*o[arch].values()))
        xu, yu = (np.array(v) for v in zip(*u[arch].values()))
        k, b = np.polyfit(xo, yo, 1)
        resid = float(np.mean(yu - (k * xu + b)))
        gap = yu.mean() - yo.mean()
        share = f"{resid / gap:10.0%}" if abs(gap) > 1e-4 else f"{'-':>10}"
        print(f"{arch:36} {yu.mean():10.4f} {yo.mean():9.4f} {np.corrcoef(xu, yu)[0, 1]:+7.2f} "
              f"{np.corrcoef(xo, yo)[0, 1]:+7.2f} {resid:+11.4f} {share}")


if __name__ == "__main__":
    main()
