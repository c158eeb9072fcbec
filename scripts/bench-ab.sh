#!/usr/bin/env bash
# A/B training throughput of two wsrl binaries on this noisy shared machine.
#
#   scripts/bench-ab.sh OLD_BIN NEW_BIN [ENV] [ROUNDS] [STEPS]
#
# Each round runs `bench train` of both binaries at the same time, one per core (cores
# swapped every round), so both see the same moment of machine load; it prints each round's
# steps/s and NEW/OLD ratio, then the medians. Absolute figures are lower than a lone run's
# (the two share L3 and memory bandwidth): the ratio is the figure to trust.
# Build the old binary with e.g. `git worktree add /tmp/old COMMIT && cargo build --release`.
set -euo pipefail
old=$1 new=$2 env=${3:-HalfCheetah-v2} rounds=${4:-6} steps=${5:-20000}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
rate() { python3 -c 'import json,sys; print(round(json.load(open(sys.argv[1]))["steps_per_s"]))' "$1"; }
ro=() rn=() ratios=()
for r in $(seq "$rounds"); do
    co=$((r % 2)) cn=$(((r + 1) % 2))
    taskset -c $co "$old" bench train --env "$env" --steps "$steps" --json 2>/dev/null >"$tmp/old" &
    taskset -c $cn "$new" bench train --env "$env" --steps "$steps" --json 2>/dev/null >"$tmp/new" &
    wait
    o=$(rate "$tmp/old") n=$(rate "$tmp/new")
    ro+=("$o") rn+=("$n") ratios+=("$(python3 -c "print(round($n / $o, 3))")")
    echo "round $r: old $o new $n steps/s, ratio ${ratios[-1]}"
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}'; }
echo "$env: old median $(median "${ro[@]}"), new median $(median "${rn[@]}"), median ratio $(median "${ratios[@]}")"
