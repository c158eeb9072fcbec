//! Policy files for done runs that have none: taken from the checkpoint a run keeps at its
//! last epoch, so that runs finished before runs kept a policy (or by an older binary) still
//! ship one when packed. The only place besides the runner that decodes an algorithm's
//! checkpoint state (as the trainer `spec::Algorithm::with_agent` picks), which is why it is
//! in `grid` and not in `store`, which knows no trainer.

use std::path::Path;

use serde::Serialize;

use crate::run::{Agent, TrainedPolicy, WithAgent};
use crate::store::{Manifest, POLICY_FILE, RunState, Store, StoreError, policy};

/// What [`export_policies`] did, run by run (`<cell>/seed-<i>`).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PolicyExport {
    /// Policy files written.
    pub written: Vec<String>,
    /// Done runs without a policy file and without a checkpoint at their last epoch.
    pub no_checkpoint: Vec<String>,
    /// Done runs of an algorithm that does not export its policy yet.
    pub unsupported: Vec<String>,
}

/// Writes `policy.safetensors` for every done run of `store` that lacks one and keeps a
/// checkpoint at its last epoch. Runs that have one are left as they are.
pub fn export_policies(store: &Store) -> Result<PolicyExport, StoreError> {
    let mut out = PolicyExport::default();
    if store.is_packed() {
        return Ok(out);
    }
    for run in store.list()? {
        let (RunState::Done { .. }, Some(m)) = (&run.state, &run.manifest) else {
            continue;
        };
        if run.dir.join(POLICY_FILE).exists() {
            continue;
        }
        let name = format!("{}/seed-{}", run.cell_dir, run.seed_index);
        let exported = m.cell.algorithm.with_agent(FinalPolicy {
            run_dir: &run.dir,
            manifest: m,
        })?;
        match exported {
            Exported::Unsupported => {
                out.unsupported.push(name);
                continue;
            }
            Exported::Policy(Some(p), eval_return) => {
                let origin = policy::PolicyOrigin {
                    cell: m.cell_hash.to_hex(),
                    seed_index: m.seed_index,
                    eval_return,
                };
                policy::write(&run.dir.join(POLICY_FILE), &p, &origin)?;
                out.written.push(name);
            }
            Exported::Policy(None, _) => out.unsupported.push(name),
            Exported::NoCheckpoint => out.no_checkpoint.push(name),
        }
    }
    Ok(out)
}

/// What a done run's final checkpoint gives for its policy file.
enum Exported {
    /// The algorithm exports no policy (its checkpoint is not read).
    Unsupported,
    /// No checkpoint at the run's last epoch.
    NoCheckpoint,
    /// The checkpoint's policy, if its state has one, and the last epoch's eval return.
    Policy(Option<Box<TrainedPolicy>>, f64),
}

/// Reads a run's final checkpoint as the state of whichever trainer its algorithm has.
struct FinalPolicy<'a> {
    run_dir: &'a Path,
    manifest: &'a Manifest,
}

impl WithAgent for FinalPolicy<'_> {
    type Output = Result<Exported, StoreError>;
    fn with<A: Agent>(self, _: &A::Config) -> Self::Output {
        if !A::EXPORTS_POLICY {
            return Ok(Exported::Unsupported);
        }
        Ok(
            match policy::final_state::<A::Snapshot>(self.run_dir, self.manifest)? {
                Some((snap, ret)) => Exported::Policy(A::trained_policy(&snap).map(Box::new), ret),
                None => Exported::NoCheckpoint,
            },
        )
    }
}
