#!/usr/bin/env python3
"""Compare one cell of ours across two report folders, on the verdict's statistic.

Used for physics experiments: the same env and architecture under two settings (e.g. MuJoCo
3.17's model and 1.50's contact margins and capsule inertias) are different cells with
different hashes, reported from different stores, so `wsrl diff` (which pairs cells by hash)
does not compare them. This reads each report's `verdicts` (per seed: the mean eval return over
the verdict window) and prints both means, the difference with a 90% percentile-bootstrap
interval and the two-sided permutation p, with the same estimators as the verdict
(scipy.stats.bootstrap and permutation_test), and how much of the gap to the original the
change closes.

    .deps/venv/bin/python scripts/compare_cells.py A/report.json B/report.json ENV ARCH
"""

import json
import sys

import numpy as np
import scipy.stats as st


def cell(path, env, arch):
    doc = json.load(open(path))
    found = [v for v in doc["verdicts"] if v["env"] == env and v["arch"] == arch]
    if len(found) != 1:
        sys.exit(f"{path}: {len(found)} verdicts for {env} {arch} (need exactly one)")
    v = found[0]
    ours = np.array([s["value"] for s in v["ours"]])
    original = np.array([s["value"] for s in v["original"]])
    return v, ours, original


def main():
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    a_path, b_path, env, arch = sys.argv[1:]
    va, a, orig = cell(a_path, env, arch)
    vb, b, _ = cell(b_path, env, arch)
    if va["window"] != vb["window"]:
        sys.exit(f"windows differ: {va['window']} vs {vb['window']}")
    diff = lambda x, y, axis=-1: np.mean(x, axis=axis) - np.mean(y, axis=axis)
    boot = st.bootstrap(
        (b, a), diff, confidence_level=0.90, method="percentile",
        n_resamples=10000, random_state=np.random.default_rng(0),
    )
    perm = st.permutation_test(
        (b, a), diff, permutation_type="independent", n_resamples=100000,
        random_state=np.random.default_rng(0),
    )
    gap_a, gap_b = a.mean() - orig.mean(), b.mean() - orig.mean()
    print(f"{env} {arch}, {va['window']['first']}-{va['window']['last']} (verdict window)")
    print(f"  A {va['physics'] if 'physics' in va else 'MuJoCo 3.17'}: mean {a.mean():.0f} (n {len(a)}), "
          f"verdict: {va['label']}")
    print(f"  B {vb['physics'] if 'physics' in vb else 'MuJoCo 3.17'}: mean {b.mean():.0f} (n {len(b)}), "
          f"verdict: {vb['label']}")
    print(f"  original: mean {orig.mean():.0f} (n {len(orig)})")
    print(f"  B - A: {b.mean() - a.mean():+.0f} [{boot.confidence_interval.low:.0f}, "
          f"{boot.confidence_interval.high:.0f}] (90%), permutation p {perm.pvalue:.3f}")
    print(f"  gap to the original: A {gap_a:+.0f}, B {gap_b:+.0f} "
          f"({100 * (1 - gap_b / gap_a):.0f}% of A's gap closed)" if gap_a else "")


if __name__ == "__main__":
    main()
