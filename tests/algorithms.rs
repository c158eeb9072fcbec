//! SAC, PPO and TD3 runs through the real binary as DDPG's do: the same bits whatever `--jobs`,
//! and after a `kill -9` and resume; a resumed run continues its replay memory (SAC, TD3) or
//! rollout in progress and normaliser (PPO), random streams, optimisers and (TD3) the count
//! that decides the delayed actor updates exactly. Small networks and
//! epochs, so that each takes seconds.

use std::process::Stdio;
use std::time::Duration;

use wsrl::spec::resolve_file;

mod common;
use common::grid_cli::{grid, random_delay, results, spawn_grid, spec, wait_for_checkpoint};

const SMALL_SAC: &str = r#"
algorithm = "sac"
envs = ["HalfCheetah-v2", "Walker2d-v2"]
archs = ["baseline", "commander2-controller2"]
epochs = 4
seeds = [0, 1]

[hyperparameters]
learning_starts = 150
batch_size = 32
actor_width = 32
critic_width = 32
steps_per_epoch = 200
eval_episodes = 1
"#;

// Rollouts of 150 steps in epochs of 200: checkpoints fall mid-rollout, and every epoch updates.
const SMALL_PPO: &str = r#"
algorithm = "ppo"
envs = ["HalfCheetah-v2", "Walker2d-v2"]
archs = ["baseline", "commander2-controller2"]
epochs = 4
seeds = [0, 1]

[hyperparameters]
n_steps = 150
batch_size = 64
n_epochs = 3
actor_width = 32
value_width = 32
steps_per_epoch = 200
eval_episodes = 1
"#;

// Warm-up ends mid-epoch 1, and epochs 1 and 3 end after an odd number of updates: a resumed
// run must know whether its next update is the actor's.
const SMALL_TD3: &str = r#"
algorithm = "td3"
envs = ["HalfCheetah-v2", "Walker2d-v2"]
archs = ["baseline", "commander2-controller2"]
epochs = 4
seeds = [0, 1]

[hyperparameters]
learning_starts = 150
batch_size = 32
actor_widths = [32, 24]
critic_widths = [32, 24]
steps_per_epoch = 201
eval_episodes = 1
"#;

#[test]
fn sac_runs_give_the_same_bits_at_any_jobs_and_after_kill_9() {
    same_bits_at_any_jobs_and_after_kill_9(SMALL_SAC, "sac", "critic_1_target");
}

#[test]
fn ppo_runs_give_the_same_bits_at_any_jobs_and_after_kill_9() {
    same_bits_at_any_jobs_and_after_kill_9(SMALL_PPO, "ppo", "log_std");
}

#[test]
fn td3_runs_give_the_same_bits_at_any_jobs_and_after_kill_9() {
    same_bits_at_any_jobs_and_after_kill_9(SMALL_TD3, "td3", "actor_target");
}

fn same_bits_at_any_jobs_and_after_kill_9(body: &str, algorithm: &str, a_param: &str) {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), algorithm, body);
    let exp = resolve_file(&s, None).expect("spec resolves");
    assert!(
        exp.cells
            .iter()
            .all(|c| c.spec.algorithm.name() == algorithm)
    );
    let one = tmp.path().join("one");
    let out = grid(&s, &one, &["--jobs", "1"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let two = tmp.path().join("two");
    assert!(grid(&s, &two, &["--jobs", "2"]).status.success());
    let base = results(&s, &one);
    assert_eq!(base, results(&s, &two), "--jobs 1 and 2 differ");
    // Training happened: the last epochs' records carry finite losses, and the manifests
    // the digests of the algorithm's own parameters.
    assert!(base.iter().all(|r| r.4.contains(a_param)), "{base:?}");
    let store = wsrl::store::Store::open(&one).expect("store");
    for c in &exp.cells {
        for &seed in &c.seeds {
            let recs = store.read_records(&c.hash, seed).expect("records");
            let last = recs.last().expect("a record");
            assert!(
                last.critic_loss.is_finite() && last.actor_loss.is_finite(),
                "{last:?}"
            );
            // Each epoch keeps the algorithm's own diagnostic (SAC's and PPO's exploration
            // scale, TD3's actor updates), and only its own.
            let (kept, other) = match algorithm {
                "sac" => ("ent_coef", "action_std"),
                "ppo" => ("action_std", "ent_coef"),
                _ => ("actor_updates", "ent_coef"),
            };
            assert!(
                recs.iter().all(|r| {
                    let v = r.diagnostic(kept);
                    v > 0.0 && v.is_finite() && r.diagnostic(other).is_nan()
                }),
                "{recs:?}"
            );
        }
    }

    let killed = tmp.path().join("killed");
    let mut child = spawn_grid(
        &s,
        &killed,
        &["--checkpoint-every", "1", "--jobs", "2"],
        Stdio::null(),
    );
    assert!(
        wait_for_checkpoint(&killed, Duration::from_secs(120)),
        "a first checkpoint appears"
    );
    let delay = random_delay(1500);
    std::thread::sleep(delay);
    let _ = child.kill(); // SIGKILL
    let _ = child.wait();
    eprintln!("killed {} ms after the first checkpoint", delay.as_millis());
    let resumed = grid(&s, &killed, &["--checkpoint-every", "1"]);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert_eq!(
        base,
        results(&s, &killed),
        "a resumed {algorithm} run differs"
    );
    // The exploration diagnostics too (outside the fingerprints `results` compares).
    let resumed = wsrl::store::Store::open(&killed).expect("store");
    for c in &exp.cells {
        for &seed in &c.seeds {
            let (a, b) = (
                store.read_records(&c.hash, seed).expect("records"),
                resumed.read_records(&c.hash, seed).expect("records"),
            );
            assert!(
                a.len() == b.len() && a.iter().zip(&b).all(|(x, y)| x.same_result(y)),
                "a resumed {algorithm} run's records differ"
            );
        }
    }
}
