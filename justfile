# wsrl: the two commands are `just demo` and `just test`; `just reproduce [PROFILE]` is the study.

set shell := ["bash", "-euo", "pipefail", "-c"]

root := justfile_directory()
deps := env_var_or_default("WSRL_DEPS", root / ".deps")
export CARGO_TARGET_DIR := env_var_or_default("CARGO_TARGET_DIR", env_var("HOME") / ".cache/wsrl-target")
export MUJOCO_DYNAMIC_LINK_DIR := deps / "mujoco/lib"
export WSRL_ASSETS := deps / "assets"
export WSRL_DEPS := deps
# WSRL_BIN: a prebuilt binary instead (with `just --no-deps`, or JUST_NO_DEPS=true, nothing is built;
# the variable reaches the nested `just` of sb3-compare, where `--set bin` would not).
bin := env_var_or_default("WSRL_BIN", CARGO_TARGET_DIR / "release/wsrl")
# Where the paper-scale grid keeps its checkpoints between sessions (outside the clone).
paper_store := env_var_or_default("WSRL_PAPER_STORE", env_var("HOME") / "wsrl-paper")

default:
    @just --list

# Fetch MuJoCo 3.17.0 and the robot models from PyPI into .deps/ (idempotent, <1 s when done).
setup:
    @python3 scripts/setup.py

# The Python venv (mujoco, gymnasium, scipy, rliable) the parity and statistics tests compare against.
setup-venv: setup
    @python3 scripts/setup.py --venv

# Build the release binary (cargo shows its progress; a first build on 2 cores takes minutes, see the README's timing table).
build: setup
    cargo build --release

# The demo: setup, build, a 50-epoch grid (HalfCheetah, Walker2d; baseline vs commander2-controller2; 2 seeds) and its HTML report beside the original runs, in reports/demo/.
demo:
    @echo "== demo 1/4: setup (MuJoCo 3.17.0 and the 2018 gym robot models from PyPI into .deps/; once)"
    @python3 scripts/setup.py
    @echo "== demo 2/4: build the release binary (cold: see the README's timing table; then seconds)"
    cargo build --release --timings
    @echo "where the build went: {{CARGO_TARGET_DIR}}/cargo-timings/cargo-timing.html"
    @echo "== demo 3/4: train 8 runs x 50 epochs on every core (the estimate first, then a line or bar per run)"
    {{bin}} grid run experiments/demo.toml
    @echo "== demo 4/4: the report, with the original runs' same 50 epochs"
    {{bin}} report experiments/demo.toml --out reports/demo --compare original
    @echo "report: {{root}}/reports/demo/index.html"

# The smoke grid (every figure-3 cell, 2 epochs, 2 seeds: does each run end to end) and its report in reports/smoke/.
smoke: build
    {{bin}} grid run experiments/smoke.toml
    {{bin}} report experiments/smoke.toml --out reports/smoke --compare original
    @echo "report: {{root}}/reports/smoke/index.html"

# Screenshot a report page in headless Chromium (default: the demo report) to DIR/shot.png.
report-shot DIR="reports/demo":
    test -f {{DIR}}/index.html || {{bin}} report experiments/demo.toml --out {{DIR}} --compare original
    chromium --headless --no-sandbox --disable-gpu --disable-background-networking --disable-component-update --disable-sync --no-first-run --user-data-dir="$(mktemp -d)" --screenshot={{DIR}}/shot.png --window-size=1400,4000 "file://$(realpath {{DIR}})/index.html" 2>/dev/null
    @echo "screenshot: {{DIR}}/shot.png"

# The whole default test suite (unit, integration, parity, golden snapshots, Slurm), built in the release profile so that it reuses `just build`'s (and `just demo`'s) compiled dependencies. The parity venv's downloads and Slurm's packages install beside the test build: the build uses the cores, they mostly the network.
test: setup
    #!/usr/bin/env bash
    set -euo pipefail
    logs=$(mktemp -d)
    echo "== test 1/3: build the tests (release profile: reuses the demo's compiled dependencies); beside it, the parity venv and Slurm's packages"
    python3 scripts/setup.py --venv >"$logs/venv.log" 2>&1 & venv=$!
    scripts/slurm-local.sh install >"$logs/slurm.log" 2>&1 & slurm=$!
    cargo test --release --no-run
    wait "$venv" || { cat "$logs/venv.log" >&2; echo "test: the parity venv failed to build" >&2; exit 1; }
    wait "$slurm" || { cat "$logs/slurm.log" >&2; echo "test: Slurm's packages failed to install" >&2; exit 1; }
    cat "$logs/venv.log" "$logs/slurm.log" >&2
    echo "== test 2/3: the suite (unit, integration, parity against gymnasium, golden snapshots; several minutes)"
    cargo test --release --quiet --no-fail-fast 2>&1
    echo "== test 3/3: Slurm, against a real one-node Slurm on this machine"
    scripts/slurm-test.sh {{bin}}

# The study itself: every experiment in experiments/paper/ at PROFILE (default: paper scale), against the shipped original runs.
reproduce PROFILE="paper": build
    {{bin}} grid run experiments/paper/*.toml --profile {{PROFILE}} --dry-run
    {{bin}} grid run experiments/paper/*.toml --profile {{PROFILE}}
    {{bin}} report experiments/paper/*.toml --profile {{PROFILE}} --out reports/paper-{{PROFILE}} --compare original

# The published reproduction verdict: the report of results/verdict-100/ (10 seeds x 100 epochs of every paper cell) against the shipped original runs, into reports/verdict-100/.
verdict: build
    {{bin}} report experiments/paper/figure3.toml experiments/paper/figure5.toml experiments/paper/humanoid-mirrored.toml --profile verdict --store results/verdict-100 --compare original --out reports/verdict-100

# The paper's open question (issue 20): figure 3 under PPO and SAC at the quick profile (100 epochs, 3 seeds) and PPO's at the verdict profile (10 seeds), reports of the published results/beyond-100/ into reports/beyond-ppo/, beyond-ppo-10/ and beyond-sac/; the claims table answers "does weight sharing help?" per robot.
beyond: build
    {{bin}} report experiments/beyond/figure3-ppo.toml --profile quick --store results/beyond-100 --out reports/beyond-ppo
    {{bin}} report experiments/beyond/figure3-ppo.toml --profile verdict --store results/beyond-100 --out reports/beyond-ppo-10
    {{bin}} report experiments/beyond/figure3-sac.toml --profile quick --store results/beyond-100 --out reports/beyond-sac

# One part of the beyond grids (e.g. `just beyond-run ppo env=Ant-v2`, `just beyond-run ppo seed=3..10 verdict` for the 10-seed profile's other seeds, or several filters in one quoted argument, all of which a run must pass: `just beyond-run sac "env=Ant-v2 arch=baseline seed=5..10" verdict`): run it into runs/, then add its done runs to results/beyond-100/.
beyond-run ALGO ONLY PROFILE="quick": build
    {{bin}} grid run experiments/beyond/figure3-{{ALGO}}.toml --profile {{PROFILE}} $(printf -- '--only %s ' {{ONLY}})
    {{bin}} store pack runs results/beyond-100 --spec experiments/beyond/figure3-{{ALGO}}.toml --profile {{PROFILE}} $(printf -- '--only %s ' {{ONLY}})

# Does Ant's difference follow MuJoCo's version? Reports of results/mujoco150-100/ (experiments/physics/: Ant with MuJoCo 1.50's contact margins and capsule inertias, and its MuJoCo 3.17 control, 20 seeds each) against the shipped original runs, and the two compared.
verdict-physics: build setup-venv
    {{bin}} report experiments/physics/ant-mujoco150.toml --profile seeds20 --store results/mujoco150-100 --compare original --out reports/ant-mujoco150-100
    {{bin}} report experiments/physics/ant-mujoco317.toml --profile seeds20 --store results/mujoco150-100 --compare original --out reports/ant-mujoco317-100
    .deps/venv/bin/python scripts/compare_cells.py reports/ant-mujoco317-100/report.json reports/ant-mujoco150-100/report.json Ant-v2 commander2-controller1

# Does Humanoid's slower climb follow MuJoCo's version? Reports of commander1-controller2 to epoch 750 with MuJoCo 1.50's model options (results/humanoid-mujoco150-750/) and with 3.17's (figure 3's cell read from results/paper-1000/), 5 seeds each, against the shipped original runs, and the two compared.
humanoid-physics: build setup-venv
    {{bin}} report experiments/physics/humanoid-mujoco150.toml --store results/humanoid-mujoco150-750 --compare original --out reports/humanoid-mujoco150-750
    {{bin}} report experiments/physics/humanoid-mujoco317.toml --store results/paper-1000 --compare original --out reports/humanoid-mujoco317-750
    .deps/venv/bin/python scripts/compare_cells.py reports/humanoid-mujoco317-750/report.json reports/humanoid-mujoco150-750/report.json Humanoid-v2 commander1-controller2

# One part of the verdict grid (e.g. `just verdict-run env=Ant-v2`, or `just verdict-run "env=Ant-v2 seed=0..5"`: several filters in one quoted argument, all of which a run must pass): run it into runs/, then add its done runs to results/verdict-100/.
verdict-run ONLY: build
    {{bin}} grid run experiments/paper/figure3.toml experiments/paper/figure5.toml experiments/paper/humanoid-mirrored.toml --profile verdict $(printf -- '--only %s ' {{ONLY}})
    {{bin}} store pack runs results/verdict-100 --spec experiments/paper/figure3.toml --spec experiments/paper/figure5.toml --spec experiments/paper/humanoid-mirrored.toml --profile verdict $(printf -- '--only %s ' {{ONLY}})

# The study at its own budget (issue 36): the report of the published results/paper-1000/ (1000 epochs; Humanoid 3000) against the original runs, into reports/paper/ (gaits included).
paper-report: build
    {{bin}} report experiments/paper/figure3.toml experiments/paper/figure5.toml experiments/paper/humanoid-mirrored.toml --profile paper --store results/paper-1000 --compare original --out reports/paper

# One part of the paper-scale grid into STORE (outside the clone: its checkpoints outlive a session), starting only runs that end within WITHIN: `just paper-run "env=Ant-v2 seed=0,1" 2h30m`. The published runs are unpacked into STORE first (a new machine's store then plans only what is not yet published); the done runs are then packed into results/paper-1000/, each checked (its first 100 epochs equal results/verdict-100/'s, its policy replays its last evaluation to the same bits), and their final checkpoints (0.9-3.1 GB a run) deleted from STORE. `scripts/paper_pack.py --commit --every 240` does the packing beside a running grid.
paper-run ONLY WITHIN="2h30m" STORE=paper_store: build
    {{bin}} store unpack results/paper-1000 {{STORE}}
    {{bin}} grid run experiments/paper/figure3.toml experiments/paper/figure5.toml experiments/paper/humanoid-mirrored.toml --profile paper --store {{STORE}} --finish-within {{WITHIN}} $(printf -- '--only %s ' {{ONLY}})
    python3 scripts/paper_pack.py --bin {{bin}} --store {{STORE}}

# Remake reference/original-runs.parquet from the flat CSV of the original runs, and check it reads back identical.
reference CSV="../shared/reference/original-runs.csv": build
    {{bin}} import-baselines --write-reference reference/original-runs.parquet {{CSV}}

# Slurm: submit, scancel, resubmit against a real one-node Slurm here (installs it if missing; ~1 min).
test-slurm BIN=bin: setup
    cargo build --release --quiet
    scripts/slurm-test.sh {{BIN}}

# The Stable-Baselines3 venv (SB3 2.9.2, torch, gymnasium's v4 robots) of the reference runs; several GB, only for `sb3-*`.
setup-sb3: setup
    @python3 scripts/setup.py --sb3

# SB3's runs of SPEC's baseline cells (their hyperparameters read from the spec) for each gymnasium robot of ENVS, SEEDS (SB3 seeds), one thread each, into results/sb3-reference/ (runs already there of STEPS steps are kept; of any other length, refused).
sb3-reference SPEC ENVS="HalfCheetah-v4 Walker2d-v4" SEEDS="0 1 2" STEPS="100000": build setup-sb3
    @case "{{ENVS}} {{SEEDS}} {{STEPS}}" in *=*) echo "sb3-reference: ENVS, SEEDS and STEPS are positional (just sb3-reference SPEC Walker2d-v4 \"0 1 2\" 100000), not NAME=VALUE" >&2; exit 1;; esac
    {{bin}} spec show {{SPEC}} --json > {{deps}}/sb3-cells-{{file_stem(SPEC)}}.json.$$ && mv {{deps}}/sb3-cells-{{file_stem(SPEC)}}.json.$$ {{deps}}/sb3-cells-{{file_stem(SPEC)}}.json
    for env in {{ENVS}}; do for seed in {{SEEDS}}; do \
      algo=$(python3 -c "import json; d=json.load(open('{{deps}}/sb3-cells-{{file_stem(SPEC)}}.json')); print(next(k for k in ('sac', 'ppo', 'td3', 'ddpg') if k in d['cells'][0]['spec']))"); \
      out=results/sb3-reference/$algo/$env-seed$seed.csv; mkdir -p results/sb3-reference/$algo; \
      if [ -f $out ]; then last=$(tail -n 1 $out | cut -d, -f5); \
        if [ "$last" != "{{STEPS}}" ]; then echo "$out: ends at step $last, not {{STEPS}} (a smaller run's?): move it away to rerun" >&2; exit 1; fi; \
        echo "$out: kept"; continue; fi; \
      OMP_NUM_THREADS=1 {{deps}}/sb3-venv/bin/python -W ignore scripts/sb3_reference.py --cells {{deps}}/sb3-cells-{{file_stem(SPEC)}}.json --env $env --seed $seed --steps {{STEPS}} --out $out; \
    done; done

# Issue 20's reference checks: our runs of ALGO's reference spec (experiments/beyond/ALGO-reference.toml: the baseline on HalfCheetah and Walker2d, 3 seeds x 100k steps) against SB3's with the same hyperparameters; curves and tests into reports/sb3-ALGO/. SAC takes hours on 2 cores: run parts with `grid run --only` and `just sb3-reference SPEC Walker2d-v4` first (parameters are positional: `just sb3-compare ppo results/beyond-100`).
sb3-compare ALGO="sac" STORE="runs": build setup-sb3
    @case "{{ALGO}} {{STORE}}" in *=*) echo "sb3-compare: ALGO and STORE are positional (just sb3-compare ppo results/beyond-100), not NAME=VALUE: STORE=x would train into a store named 'STORE=x'" >&2; exit 1;; esac
    test -f {{STORE}}/PACKED.json || {{bin}} grid run experiments/beyond/{{ALGO}}-reference.toml --store {{STORE}}
    just sb3-reference experiments/beyond/{{ALGO}}-reference.toml
    {{deps}}/sb3-venv/bin/python scripts/sb3_compare.py --wsrl {{bin}} --spec experiments/beyond/{{ALGO}}-reference.toml --store {{STORE}} --sb3 results/sb3-reference/{{ALGO}} --out reports/sb3-{{ALGO}}

# Long learning checks (real training, 3 seeds x 100 epochs); not in the default suite.
learn-check: setup
    cargo test --release --quiet --test learning -- --ignored --nocapture --test-threads 1

# Redraw the module graph in docs/architecture.md from the source's `use` lines (tests/module_graph.rs checks it).
module-graph:
    WSRL_DRAW_MODULE_GRAPH=1 cargo test --release --quiet --test module_graph

# Benchmarks: env overhead, DDPG update efficiency, training throughput.
bench: build
    {{bin}} bench env
    {{bin}} bench update --env Ant-v2 --arch baseline
    {{bin}} bench train --env Ant-v2 --arch baseline --steps 20000
    {{bin}} bench train --env HalfCheetah-v2 --arch baseline --steps 20000

# Format, lint and test, as before every commit.
check: setup-venv
    cargo fmt --check
    cargo clippy --all-targets --quiet -- -D warnings
    just test
