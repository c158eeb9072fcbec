#!/usr/bin/env python3
"""Our runs of a spec's cells against Stable-Baselines3's runs of the same robots (issue 20).

For each robot of the spec (its `baseline` cell): the per-seed learning curves of ours (from
the store) and of SB3 (CSV files of scripts/sb3_reference.py), and two statistics per seed,
compared between the two implementations:

  * final: the mean evaluation return over the last `--window` evaluations (the verdict's
    statistic, issue 8);
  * curve: the mean over all evaluations (area under the learning curve / epochs).

For each statistic: both means, the difference with a 90% percentile-bootstrap interval and
the two-sided permutation-test p (scipy.stats.bootstrap / permutation_test, the same
estimators as the reproduction verdict). "Equal within noise" means p >= 0.05; with 3 seeds
a test has little power, so the interval is printed too: it says how large a difference the
seeds could have hidden. Writes `OUT/summary.json` and `OUT/curves.png` (mean and 25-75
percentile band across seeds, as the paper's figures).

    python scripts/sb3_compare.py --wsrl BIN --spec experiments/beyond/sac-reference.toml \
        --store runs --sb3 results/sb3-reference/sac --out reports/sb3-sac
"""
import argparse
import glob
import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import scipy.stats as st

# Our v2 robot -> the gymnasium robot SB3 ran (same model and rules; parity-tested).
GYMNASIUM = {"HalfCheetah-v2": "HalfCheetah-v4", "Walker2d-v2": "Walker2d-v4",
             "Ant-v2": "Ant-v4", "Humanoid-v2": "Humanoid-v4"}


def our_cells(wsrl, spec, profile):
    """(short hash, env, arch) of the spec's cells, as `wsrl spec hash` lists them."""
    cmd = [wsrl, "spec", "hash", spec] + (["--profile", profile] if profile else [])
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return [tuple(line.split()[:3]) for line in out.splitlines() if line.strip()]


def our_curves(store, short_hash):
    """seed index -> (steps, eval returns) of every done run of the cell in the store (a
    partial or failed run would cut every curve to its length)."""
    runs = {}
    for path in sorted(glob.glob(os.path.join(store, short_hash, "seed-*", "records.parquet"))):
        with open(os.path.join(os.path.dirname(path), "manifest.json")) as f:
            if json.load(f).get("status") != "done":
                continue
        seed = int(path.split(os.sep)[-2].split("-")[1])
        d = pd.read_parquet(path, columns=["step", "eval_return"])
        runs[seed] = (d["step"].to_numpy(), d["eval_return"].to_numpy())
    return runs


def sb3_curves(folder, env):
    runs = {}
    for path in sorted(glob.glob(os.path.join(folder, f"{env}-seed*.csv"))):
        d = pd.read_csv(path)
        runs[int(d["seed"].iloc[0])] = (d["step"].to_numpy(), d["eval_return"].to_numpy())
    return runs


def common_length(*groups):
    return min(len(r[1]) for g in groups for r in g.values())


def compare(a, b, rng):
    """Means, difference a - b with a 90% bootstrap interval, permutation p."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    diff = lambda x, y, axis=-1: np.mean(x, axis=axis) - np.mean(y, axis=axis)
    boot = st.bootstrap((a, b), diff, confidence_level=0.9, n_resamples=9999,
                        method="percentile", random_state=rng)
    perm = st.permutation_test((a, b), diff, n_resamples=9999, alternative="two-sided",
                               random_state=rng)
    return {"ours_mean": a.mean(), "sb3_mean": b.mean(), "difference": a.mean() - b.mean(),
            "ci90": [boot.confidence_interval.low, boot.confidence_interval.high],
            "p": float(perm.pvalue), "ours": a.tolist(), "sb3": b.tolist(),
            "relative_difference": (a.mean() - b.mean()) / abs(b.mean())}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--wsrl", required=True)
    ap.add_argument("--spec", required=True)
    ap.add_argument("--profile")
    ap.add_argument("--store", required=True)
    ap.add_argument("--sb3", required=True, help="folder of <gym id>-seed<i>.csv files")
    ap.add_argument("--out", required=True)
    ap.add_argument("--window", type=int, default=10)
    ap.add_argument("--min-seeds", type=int, default=3)
    args = ap.parse_args()
    rng = np.random.default_rng(20)
    algorithm = os.path.basename(os.path.normpath(args.sb3)).upper()
    summary = {"spec": args.spec, "store": args.store, "sb3": args.sb3, "window": args.window,
               "test": "two-sided permutation test on per-seed means; 90% percentile bootstrap "
                       "interval of the difference (scipy.stats)", "robots": []}
    panels = []
    for short, env, arch in our_cells(args.wsrl, args.spec, args.profile):
        if arch != "baseline" or env not in GYMNASIUM:
            continue
        ours, sb3 = our_curves(args.store, short), sb3_curves(args.sb3, GYMNASIUM[env])
        if len(ours) < args.min_seeds or len(sb3) < args.min_seeds:
            print(f"{env}: {len(ours)} of our runs, {len(sb3)} of SB3's: fewer than "
                  f"{args.min_seeds}, skipped", file=sys.stderr)
            continue
        n = common_length(ours, sb3)
        steps = next(iter(ours.values()))[0][:n]
        for side, runs in [("ours", ours), ("SB3", sb3)]:
            for seed, (s, _) in runs.items():
                if not np.array_equal(s[:n], steps):
                    sys.exit(f"{env}: {side} seed {seed} evaluates at steps {s[:n].tolist()}, "
                             f"not {steps.tolist()} (another schedule's run?)")
        row = {"env": env, "sb3_env": GYMNASIUM[env], "cell": short, "evaluations": n,
               "steps": int(next(iter(ours.values()))[0][n - 1]),
               "seeds": {"ours": sorted(ours), "sb3": sorted(sb3)}}
        w = min(args.window, n)
        row["final"] = compare([r[1][n - w:n].mean() for r in ours.values()],
                               [r[1][n - w:n].mean() for r in sb3.values()], rng)
        row["curve"] = compare([r[1][:n].mean() for r in ours.values()],
                               [r[1][:n].mean() for r in sb3.values()], rng)
        row["equal_within_noise"] = bool(row["final"]["p"] >= 0.05 and row["curve"]["p"] >= 0.05)
        summary["robots"].append(row)
        panels.append((env, n, ours, sb3))
        for name in ["final", "curve"]:
            c = row[name]
            print(f"{env} {name:5s} (n={len(c['ours'])} vs {len(c['sb3'])}): ours "
                  f"{c['ours_mean']:8.1f}  SB3 {c['sb3_mean']:8.1f}  difference "
                  f"{c['difference']:+8.1f} [90% CI {c['ci90'][0]:+.1f}, {c['ci90'][1]:+.1f}]  "
                  f"p = {c['p']:.3f}")
    os.makedirs(args.out, exist_ok=True)
    tmp = os.path.join(args.out, "summary.json.tmp")
    with open(tmp, "w") as f:
        json.dump(summary, f, indent=2)
    os.replace(tmp, os.path.join(args.out, "summary.json"))
    if panels:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4), squeeze=False)
        for ax, (env, n, ours, sb3) in zip(axes[0], panels):
            for label, runs, color in [("wsrl", ours, "tab:blue"), ("Stable-Baselines3", sb3,
                                                                      "tab:orange")]:
                steps = next(iter(runs.values()))[0][:n] / 1000
                y = np.array([r[1][:n] for r in runs.values()])
                ax.plot(steps, y.mean(0), color=color, label=f"{label} ({len(runs)} seeds)")
                ax.fill_between(steps, *np.percentile(y, [25, 75], axis=0), color=color,
                                alpha=0.2)
            ax.set_title(f"{algorithm}, {env} (SB3: {GYMNASIUM[env]})")
            ax.set_xlabel("env steps (thousands)")
            ax.set_ylabel("evaluation return")
            ax.legend()
        fig.tight_layout()
        fig.savefig(os.path.join(args.out, "curves.png"), dpi=90)
    print(f"{args.out}/summary.json" + (", curves.png" if panels else ""), file=sys.stderr)


if __name__ == "__main__":
    main()
