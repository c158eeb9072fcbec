#!/usr/bin/env python3
"""Pack the paper-scale grid's done runs into results/paper-1000/, check each new one, commit it.

The paper-scale grid (issue 36) runs for days across sessions whose machines may not come back,
so every finished run must reach git at once, and only after two checks:

- `wsrl diff results/verdict-100 results/paper-1000`: the run's first epochs equal the published
  100-epoch run's bit for bit ("they agree on the first 100"), so the verdict report stays true;
- `wsrl play RUN --check`: its policy file replays its last evaluation to the same bits.

A run that fails either stops the script (exit 1) with the run left packed but uncommitted for a
person to look at. Checked runs are committed one commit each (`--commit`), then the store's
checkpoints of packed runs are pruned (`wsrl store prune`). With `--every SECONDS` it repeats
until the file `--stop-file` exists, so it can run beside the grid.

    python3 scripts/paper_pack.py --bin BIN --store ~/wsrl-paper --commit --every 240
"""
import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKED = "results/paper-1000"
VERDICT = "results/verdict-100"
SPECS = ["experiments/paper/figure3.toml", "experiments/paper/figure5.toml",
         "experiments/paper/humanoid-mirrored.toml"]


def runs_in(folder):
    """The (cell, seed folder) pairs of a packed folder that hold records."""
    out = set()
    if not os.path.isdir(folder):
        return out
    for cell in os.listdir(folder):
        path = os.path.join(folder, cell)
        if not os.path.isdir(path):
            continue
        for seed in os.listdir(path):
            if seed.startswith("seed-") and os.path.exists(
                    os.path.join(path, seed, "records.parquet")):
                out.add((cell, seed))
    return out


def run(cmd, check=True):
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if check and proc.returncode != 0:
        sys.exit(f"paper_pack: `{' '.join(cmd)}` failed ({proc.returncode}):\n"
                 f"{proc.stdout}{proc.stderr}")
    return proc


def committed(cell, seed):
    rel = f"{PACKED}/{cell}/{seed}/records.parquet"
    return run(["git", "ls-files", "--error-unmatch", rel], check=False).returncode == 0


def check_run(args, diff, cell, seed):
    """One line saying what was checked, or exit 1 naming what failed."""
    meta = json.load(open(os.path.join(ROOT, PACKED, cell, "cell.json")))
    env, arch = meta["cell"]["env"], meta["cell"]["arch"]
    index = int(seed.split("-")[1])
    status = None
    for c in diff["cells"]:
        if c["env"] == env and c["arch"] == arch:
            for s in c["seeds"]:
                if s["seed_index"] == index and s["status"]["kind"] != "only_in_a":
                    status = s
    what = f"{env} {arch} {seed}"
    if status is None:
        sys.exit(f"paper_pack: {what}: no published 100-epoch run to compare with in {VERDICT}")
    st = status["status"]
    epochs_a, epochs_b = status["epochs_a"], status["epochs_b"]
    agree = (st["kind"] == "changed" and st.get("first_epoch") == epochs_a + 1
             and not st.get("fields") and epochs_b > epochs_a)
    if not agree:
        sys.exit(f"paper_pack: {what}: the first {epochs_a} epochs differ from {VERDICT}'s: "
                 f"{json.dumps(st)}")
    play = run([args.bin, "play", os.path.join(PACKED, cell, seed), "--check"], check=False)
    if play.returncode != 0:
        sys.exit(f"paper_pack: {what}: `wsrl play --check` failed:\n{play.stdout}{play.stderr}")
    return (f"{env} {arch} {seed} at {epochs_b} epochs (first {epochs_a} epochs equal "
            f"verdict-100's, play --check the same bits)")


def once(args):
    before = runs_in(os.path.join(ROOT, PACKED))
    pack = [args.bin, "store", "pack", args.store, PACKED, "--profile", "paper"]
    for spec in SPECS:
        pack += ["--spec", spec]
    run(pack)
    new = sorted(r for r in runs_in(os.path.join(ROOT, PACKED))
                 if r not in before or not committed(*r))
    if new:
        diff = json.loads(run([args.bin, "diff", VERDICT, PACKED, "--json"]).stdout)
        for cell, seed in new:
            line = check_run(args, diff, cell, seed)
            print("paper_pack:", line, flush=True)
            if args.commit:
                paths = [f"{PACKED}/{cell}/{seed}", f"{PACKED}/{cell}/cell.json",
                         f"{PACKED}/PACKED.json"]
                run(["git", "add", "--"] + paths)
                run(["git", "commit", "--quiet", "-m", f"{PACKED}: {line}", "--"] + paths)
    run([args.bin, "store", "prune", args.store, "--packed-in", PACKED])
    return len(new)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", required=True, help="the wsrl binary the grid runs")
    ap.add_argument("--store", required=True, help="the grid's store (outside the clone)")
    ap.add_argument("--commit", action="store_true", help="commit each checked run")
    ap.add_argument("--every", type=float, help="repeat every SECONDS until --stop-file exists (one last round after it appears)")
    ap.add_argument("--stop-file", default=os.path.expanduser("~/wsrl-grid/STOP"))
    args = ap.parse_args()
    args.bin = os.path.abspath(os.path.expanduser(args.bin))
    args.store = os.path.abspath(os.path.expanduser(args.store))
    while True:
        n = once(args)
        print(f"paper_pack: {n} new run(s) packed at {time.strftime('%H:%M:%S')}", flush=True)
        if args.every is None or os.path.exists(args.stop_file):
            return
        # A stop file found after the sleep still gets one more round: the runs the stopped
        # grid finished last are packed before the packer exits.
        time.sleep(args.every)


if __name__ == "__main__":
    main()
