//! Driving `wsrl grid run` from a test: spec files, foreground and background grids, and a
//! store's results with wall times left out (what must be bit-identical).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use wsrl::spec::resolve_file;
use wsrl::store::{RunState, Store};

pub const BIN: &str = env!("CARGO_BIN_EXE_wsrl");

/// Writes spec `name` into `dir`.
pub fn spec(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, body).expect("write spec");
    p
}

/// `wsrl grid run` of `spec` on `store` (quiet) with `extra` arguments, not yet started.
pub fn grid_command(spec: &Path, store: &Path, extra: &[&str]) -> Command {
    let mut cmd = Command::new(BIN);
    cmd.args(["grid", "run"])
        .arg(spec)
        .arg("--store")
        .arg(store)
        .args(["--quiet"])
        .args(extra);
    cmd
}

/// Runs `wsrl grid run` of `spec` on `store` to its end (quiet).
pub fn grid(spec: &Path, store: &Path, extra: &[&str]) -> std::process::Output {
    grid_command(spec, store, extra)
        .output()
        .expect("wsrl runs")
}

/// Starts `wsrl grid run` of `spec` on `store` in the background (quiet, stdout discarded).
pub fn spawn_grid(spec: &Path, store: &Path, extra: &[&str], stderr: Stdio) -> std::process::Child {
    grid_command(spec, store, extra)
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .expect("spawn")
}

/// What `wsrl grid status` of `spec` on `store` prints.
pub fn grid_status(spec: &Path, store: &Path) -> String {
    let out = Command::new(BIN)
        .args(["grid", "status"])
        .arg(spec)
        .arg("--store")
        .arg(store)
        .output()
        .expect("status runs");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Every run of `spec` in `store`: (env, arch, seed) -> (records without wall time, digests).
pub fn results(spec: &Path, store: &Path) -> Vec<(String, String, u32, String, String)> {
    let exp = resolve_file(spec, None).expect("spec resolves");
    let store = Store::open(store).expect("store");
    let mut out = Vec::new();
    for cell in &exp.cells {
        for &seed in &cell.seeds {
            assert!(
                matches!(
                    store.run_state(&cell.hash, seed, cell.epochs),
                    RunState::Done { .. }
                ),
                "{} seed {seed}: {}",
                cell.spec.arch,
                store.run_state(&cell.hash, seed, cell.epochs)
            );
            let mut recs = store.read_records(&cell.hash, seed).expect("records");
            for r in &mut recs {
                r.wall_s = 0.0;
            }
            let m = store
                .read_manifest(&cell.hash, seed)
                .expect("manifest")
                .expect("present");
            // DDPG's four networks, SAC's five, PPO's three.
            assert!(
                m.final_params.len() >= 3,
                "final parameter digests recorded"
            );
            out.push((
                cell.spec.env.to_string(),
                cell.spec.arch.to_string(),
                seed,
                format!("{recs:?}"),
                format!("{:?}", m.final_params),
            ));
        }
    }
    out
}

/// Waits until a checkpoint appears anywhere in `store`; false after `deadline`.
pub fn wait_for_checkpoint(store: &Path, deadline: Duration) -> bool {
    let t = Instant::now();
    while t.elapsed() < deadline {
        let found = walk(store).iter().any(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("checkpoint-"))
        });
        if found {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// Every file under `dir`.
pub fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(walk(&p));
            } else {
                out.push(p);
            }
        }
    }
    out
}

/// A pseudo-random delay from the clock: the kill lands at a different point each time.
pub fn random_delay(max_ms: u64) -> Duration {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    Duration::from_millis(u64::from(nanos) % max_ms)
}
