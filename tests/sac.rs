//! SAC runs through the real binary as DDPG's do: the same bits whatever `--jobs`, and after a
//! `kill -9` and resume; a resumed run continues its replay memory, random streams, entropy
//! coefficient and optimisers exactly. Small networks and epochs, so that it takes seconds.

use std::process::Stdio;
use std::time::Duration;

use wsrl::spec::{Algorithm, resolve_file};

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

#[test]
fn sac_runs_give_the_same_bits_at_any_jobs_and_after_kill_9() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = spec(tmp.path(), "sac", SMALL_SAC);
    let exp = resolve_file(&s, None).expect("spec resolves");
    assert!(
        exp.cells
            .iter()
            .all(|c| matches!(c.spec.algorithm, Algorithm::Sac(_)))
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
    // Training happened: the records after learning starts carry losses, and the manifests
    // the digests of the actor and both critics and their targets.
    assert!(
        base.iter()
            .all(|r| r.3.contains("critic_loss: ") && r.4.contains("critic_1_target"))
    );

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
    assert_eq!(base, results(&s, &killed), "a resumed SAC run differs");
}
