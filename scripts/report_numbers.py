#!/usr/bin/env python3
"""Every number of two reports' report.json, compared: how many, how many differ, and the
largest difference (absolute and relative to the value's scale, max(|a|, 1)).

    python3 scripts/report_numbers.py A/report.json B/report.json [--tol 1e-12]

Exits 1 if any number differs by more than --tol (relative), or if the two documents differ
in shape (a key or list entry on one side only, a number against a non-number). Timestamps
and wall-clock fields (`generated`, `*_s`, `wall*`) are left out: they change every run.
Used to show that a change of how the analysis computes (e.g. polars' kernels for the curve
statistics) leaves every published number where it was.
"""

import argparse
import json
import math
import sys

SKIP_KEYS = {"generated"}


def skipped(key):
    return key in SKIP_KEYS or key.endswith("_s") or key.startswith("wall")


def walk(a, b, path, out):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if skipped(k):
                continue
            if k not in a or k not in b:
                out["shape"].append(f"{path}.{k}: on one side only")
                continue
            walk(a[k], b[k], f"{path}.{k}", out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out["shape"].append(f"{path}: {len(a)} entries against {len(b)}")
        for i, (x, y) in enumerate(zip(a, b)):
            walk(x, y, f"{path}[{i}]", out)
    elif isinstance(a, bool) or isinstance(b, bool):
        if a != b:
            out["shape"].append(f"{path}: {a!r} against {b!r}")
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)):
        out["numbers"] += 1
        if a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)):
            return
        d = abs(a - b)
        rel = d / max(abs(a), 1.0)
        out["differ"] += 1
        if rel > out["max_rel"][0]:
            out["max_rel"] = (rel, d, path, a, b)
    elif (a is None) != (b is None) or type(a) is not type(b):
        out["shape"].append(f"{path}: {a!r} against {b!r}")
    elif a != b:
        out["strings"].append(f"{path}: {a!r} against {b!r}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--tol", type=float, default=1e-12)
    args = ap.parse_args()
    a = json.load(open(args.a))
    b = json.load(open(args.b))
    out = {"numbers": 0, "differ": 0, "max_rel": (0.0, 0.0, "", 0, 0), "shape": [], "strings": []}
    walk(a, b, "", out)
    rel, d, path, x, y = out["max_rel"]
    print(
        f"{args.b}: {out['numbers']} numbers, {out['differ']} not bit-identical, largest "
        f"relative difference {rel:.2e} (absolute {d:.2e}{f' at {path}: {x!r} vs {y!r}' if path else ''}); "
        f"{len(out['strings'])} strings differ, {len(out['shape'])} shape differences"
    )
    for line in (out["shape"] + out["strings"])[:10]:
        print("  " + line)
    bad = rel > args.tol or out["shape"]
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
