#!/usr/bin/env bash
# `just test-slurm`: the Slurm path tested against a real one-node Slurm on this machine.
#
#   scripts/slurm-test.sh WSRL_BINARY
#
# Starts a one-node cluster (scripts/slurm-local.sh; installs slurm-wlm and munge when missing,
# as root), then, on a tiny grid (HalfCheetah, 2 architectures x 2 seeds x 3 epochs; for
# the cancel, the same grid with epochs enough for runs of about 8 s on this machine):
#   1. `grid run` locally: the reference results;
#   2. `grid submit --slurm`, wait: every task COMPLETED and the store holds bit-identical
#      results (records minus wall times, final parameter digests); submitting again submits
#      nothing;
#   3. a fresh store: submit, `scancel` one task while it trains: it checkpoints on SIGTERM
#      and its run is left partial; the others complete (tried again on a new store, at most
#      three times, when Slurm delivers the signal only after the run's last epoch);
#   4. a lock on that run as a task killed on another node leaves it (host `node-b`, the
#      cancelled job's id), then submit again: the new task sees that the job has ended,
#      breaks the lock, resumes from the checkpoint, and the store again holds exactly the
#      reference results.
# The daemons are stopped at the end (by their pid files), whatever happens. Loopback only.
# KEEP=1 keeps the temporary folder (it is also kept when a check fails).
set -euo pipefail

src_bin=${1:?usage: slurm-test.sh WSRL_BINARY}
here=$(cd "$(dirname "$0")" && pwd)
t_start=$SECONDS
work=$(mktemp -d /tmp/wsrl-slurm-test.XXXXXX)
cluster=$work/cluster
passed=0

cleanup() {
    local rc=$?
    trap - EXIT INT TERM
    "$here/slurm-local.sh" stop "$cluster" || true
    if [ "$rc" -eq 0 ] && [ -z "${KEEP:-}" ]; then
        rm -rf "$work"
    else
        echo "slurm-test: kept $work" >&2
    fi
    exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

step() { echo "== $* ($((SECONDS - t_start)) s)"; }
ok() {
    passed=$((passed + 1))
    echo "ok: $*"
}
fail() {
    echo "FAILED: $*" >&2
    echo "slurm-test: $passed passed, 1 failed"
    exit 1
}

# The binary of other worktrees' builds may change under us: run a private copy.
bin=$work/bin/wsrl
install -D -m 0755 "$src_bin" "$bin"

step "one-node cluster"
"$here/slurm-local.sh" start "$cluster"
export SLURM_CONF=$cluster/slurm.conf

spec=$work/tiny.toml
cat >"$spec" <<'EOF'
name = "tiny"
description = "2 cells x 2 seeds x 3 epochs of HalfCheetah: the Slurm test grid"
envs = ["HalfCheetah-v2"]
archs = ["baseline", "commander2-controller2"]
epochs = 3
seeds = [0, 1]
EOF

# status JSON of a store (with Slurm states unless "--no-slurm" is passed after the store).
status_json() { "$bin" grid status "$spec" --store "$1" --json "${@:2}"; }

# Waits until Slurm lists job $1 no more (pending, running or completing), at most $2 s.
wait_job() {
    local jid=$1 limit=$2 t0=$SECONDS
    while [ -n "$(squeue -h -j "$jid" -o %T 2>/dev/null || true)" ]; do
        if [ $((SECONDS - t0)) -gt "$limit" ]; then
            squeue -j "$jid" >&2 || true
            fail "job $jid still queued or running after $limit s"
        fi
        sleep 0.5
    done
    echo "job $jid ended after $((SECONDS - t0)) s"
}

# Compares two stores' done runs: same runs, all done, equal digests.
same_results() {
    status_json "$1" --no-slurm --digests >"$work/a.json"
    status_json "$2" --no-slurm --digests >"$work/b.json"
    python3 - "$work/a.json" "$work/b.json" <<'EOF'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
key = lambda r: (r["cell"], r["seed"])
for rows in (a, b):
    for r in rows:
        assert r["state"].startswith("done"), f"{r['arch']} seed {r['seed']}: {r['state']}"
        assert r["records_digest"] and r["params_digest"], r
pick = lambda rows: sorted((key(r), r["records_digest"], r["params_digest"]) for r in rows)
if pick(a) != pick(b):
    for x, y in zip(pick(a), pick(b)):
        print("  ", "same" if x == y else "DIFFERENT", x[0][0][:12], "seed", x[0][1], file=sys.stderr)
    sys.exit(1)
print(f"{len(a)} runs bit-identical (records minus wall_s, final parameters)")
EOF
}

step "local reference: grid run"
t0=$(date +%s.%N)
"$bin" grid run "$spec" --store "$work/local" --jobs 2 --quiet
t1=$(date +%s.%N)
# The cancel test needs runs that train for several seconds, whatever this machine's speed
# (3 epochs took 5 s on one machine, 0.5 s on another, and the cancel came too late): its
# grid's epochs are set so that a run lasts about 8 s, by this run's epoch time
# (4 runs x 3 epochs on 2 workers).
read -r epoch_s cancel_epochs < <(python3 -c "
import math, sys
e = max(($t1 - $t0) * 2 / 12, 0.01)
print(f'{e:.3f}', min(max(3, math.ceil(8 / e)), 200))")
echo "local grid run: $(python3 -c "print(f'{$t1 - $t0:.1f}')") s, ${epoch_s} s an epoch"

step "submit the grid to Slurm"
t0=$SECONDS
jid=$("$bin" grid submit "$spec" --slurm --store "$work/a" --time 00:10:00)
[ -n "$jid" ] || fail "grid submit printed no job id"
wait_job "$jid" 180
echo "slurm grid: $((SECONDS - t0)) s from submission to the last task's end"
"$bin" grid status "$spec" --store "$work/a"
status_json "$work/a" >"$work/a-slurm.json"
python3 - "$work/a-slurm.json" <<'EOF' || fail "not every task COMPLETED"
import json, sys
rows = json.load(open(sys.argv[1]))
states = [(r.get("slurm") or {}).get("state") for r in rows]
assert len(rows) == 4 and all(s == "COMPLETED" for s in states), states
EOF
ok "4 array tasks COMPLETED (sacct -c)"
same_results "$work/local" "$work/a" || fail "Slurm results differ from the local run"
ok "Slurm store identical to the local run"
again=$("$bin" grid submit "$spec" --slurm --store "$work/a" 2>"$work/again.err")
[ -z "$again" ] && grep -q "nothing to submit" "$work/again.err" ||
    fail "a done grid was submitted again: '$again' $(cat "$work/again.err")"
ok "a done grid submits nothing"

# Submits the grid into store $1, cancels one task while it trains and checks that it
# checkpointed; returns 1 if the cancel came too late to test anything. (The body is not
# indented: it holds here-documents.)
cancel_one() {
local b=$1
jid=$("$bin" grid submit "$spec" --slurm --store "$b" --time 00:10:00)
t0=$SECONDS
victim=""
while [ -z "$victim" ]; do
    [ $((SECONDS - t0)) -lt 60 ] || fail "no task started training within 60 s"
    status_json "$b" >"$b-poll.json"
    victim=$(python3 - "$b-poll.json" <<'EOF'
import json, sys
for r in json.load(open(sys.argv[1])):
    if r["state"].startswith("running") and r.get("slurm"):
        print(r["slurm"]["job"], r["cell"], r["seed"])
        break
EOF
)
    [ -n "$victim" ] || sleep 0.2
done
read -r vjob vcell vseed <<<"$victim"
# Into its first epochs, well before the last one ends (a run lasts about 8 s).
sleep 0.5
t_cancel=$(date +%s.%N)
scancel "$vjob"
echo "scancel $vjob (cell ${vcell:0:12} seed $vseed)"
wait_job "$jid" 180
"$bin" grid status "$spec" --store "$b"
status_json "$b" >"$b-after.json"
read -r vstate vsl voutcome vended < <(python3 - "$b-after.json" "$vcell" "$vseed" \
    "$b/slurm" "${vjob#*_}" <<'EOF'
import glob, json, sys
rows = json.load(open(sys.argv[1]))
cell, seed = sys.argv[2], int(sys.argv[3])
r = next(r for r in rows if r["cell"] == cell and r["seed"] == seed)
others = [x for x in rows if x is not r]
assert all(x["state"].startswith("done") for x in others), [x["state"] for x in others]
assert all(x["slurm"]["state"] == "COMPLETED" for x in others), [x["slurm"] for x in others]
rec = json.load(open(glob.glob(f"{sys.argv[4]}/*/task-{sys.argv[5]}.json")[0]))
print(r["state"].replace(" ", "_"), r["slurm"]["state"].split()[0],
      (rec["outcome"] or "none").replace(" ", "_"), rec["ended"] or "none")
EOF
)
echo "cancelled run: state $vstate, Slurm $vsl, task says $voutcome"
case $vstate in
partial_at_epoch_*_of_"$cancel_epochs") ;;
done_*)
    # The signal reached the task after its last epoch (Slurm's delivery lags under load):
    # nothing was tested, so the caller tries again on a fresh store.
    echo "the cancel landed after the run's last epoch; trying again"
    return 1
    ;;
*) fail "the cancelled run is $vstate, not partial before epoch $cancel_epochs" ;;
esac
[ "$vsl" = CANCELLED ] || fail "Slurm says $vsl for the cancelled task"
case $voutcome in interrupted*) ;; *) fail "the task did not checkpoint on SIGTERM: $voutcome" ;; esac
python3 - "$t_cancel" "$vended" <<'EOF'
import datetime, sys
t_cancel = float(sys.argv[1])
ended = datetime.datetime.fromisoformat(sys.argv[2].replace("Z", "+00:00")).timestamp()
print(f"SIGTERM to checkpointed exit: {ended - t_cancel:.1f} s (KillWait is 30 s)")
EOF
ok "scancel: SIGTERM checkpointed the run ($vstate), the 3 others COMPLETED"
return 0
}

step "submit, then scancel one task while it trains"
# The same cells with $cancel_epochs epochs (a run of about 8 s), and their local reference.
spec=$work/tiny-long.toml
sed "s/^epochs = 3$/epochs = $cancel_epochs/" "$work/tiny.toml" >"$spec"
"$bin" grid run "$spec" --store "$work/local-long" --jobs 2 --quiet
echo "cancel grid: $cancel_epochs epochs a run; its local reference in $((SECONDS - t_start)) s"
for attempt in 1 2 3; do
    b=$work/b$attempt
    cancel_one "$b" && break
    [ "$attempt" -lt 3 ] || fail "three cancels in a row landed after the run's last epoch"
done

step "a lock left on another node by the cancelled job, then resubmit"
vdir=$b/${vcell:0:12}/seed-$vseed
raw_job=$(python3 -c 'import glob,json,sys; print(json.load(open(glob.glob(sys.argv[1])[0]))["slurm_job_id"])' \
    "$b/slurm/*/task-${vjob#*_}.json")
# What a task SIGKILLed on node-b leaves: its lock, and a manifest that says running.
python3 - "$vdir/manifest.json" <<'EOF'
import json, sys
m = json.load(open(sys.argv[1]))
m["status"] = "running"
json.dump(m, open(sys.argv[1], "w"), indent=2)
EOF
cat >"$vdir/lock" <<EOF
{"pid": 4242, "host": "node-b", "since": "2026-01-01T00:00:00.000Z", "proc_start": null,
 "token": "left-by-a-killed-task", "slurm_job": "$raw_job"}
EOF
"$bin" grid status "$spec" --store "$b" --no-slurm >"$b-forged.txt"
grep "seed  *$vseed: running.*node-b" "$b-forged.txt" ||
    fail "the lock does not show as running on node-b: $(cat "$b-forged.txt")"
jid=$("$bin" grid submit "$spec" --slurm --store "$b" --time 00:10:00 2>"$work/resubmit.err")
cat "$work/resubmit.err"
[ -n "$jid" ] || fail "the resubmission printed no job id"
grep -q "slurm: 1 tasks" "$work/resubmit.err" || fail "the resubmission is not of the one partial run"
wait_job "$jid" 120
"$bin" grid status "$spec" --store "$b"
log=$(ls "$b"/slurm/*/logs/"${jid}"_0.out)
grep -q "removed the lock of Slurm job $raw_job" "$log" || fail "the stale lock was not broken: $(cat "$log")"
grep -q "done (resumed from epoch" "$log" || fail "the run did not resume from its checkpoint: $(cat "$log")"
sessions=$(python3 -c 'import json,sys; print(len(json.load(open(sys.argv[1]))["sessions"]))' "$vdir/manifest.json")
[ "$sessions" = 2 ] || fail "the cancelled run has $sessions sessions, not 2"
ok "the stale lock of the ended job was broken and the run resumed from its checkpoint"
same_results "$work/local-long" "$b" || fail "results after cancel + resubmit differ from the local run"
ok "after scancel + resubmit the store is identical to the local run"

step "done"
echo "slurm-test: $passed passed, 0 failed ($((SECONDS - t_start)) s)"
