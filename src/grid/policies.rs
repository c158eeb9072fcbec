//! Policy files for done runs that have none: taken from the checkpoint a run keeps at its
//! last epoch, so that runs finished before runs kept a policy (or by an older binary) still
//! ship one when packed. The only place besides the runner that decodes an algorithm's
//! checkpoint state, which is why it is in `grid` (which knows the algorithms) and not in
//! `store` (which does not).

use serde::Serialize;

use crate::ddpg::{Trainer, TrainerSnapshot};
use crate::run::Agent;
use crate::spec::Algorithm;
use crate::store::{POLICY_FILE, RunState, Store, StoreError, policy};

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
        let exported = match &m.cell.algorithm {
            Algorithm::Ddpg(_) => policy::final_state::<TrainerSnapshot>(&run.dir, m)?
                .map(|(snap, ret)| (Trainer::trained_policy(&snap), ret)),
            Algorithm::Sac(_) | Algorithm::Ppo(_) => {
                out.unsupported.push(name);
                continue;
            }
        };
        match exported {
            Some((Some(p), eval_return)) => {
                let origin = policy::PolicyOrigin {
                    cell: m.cell_hash.to_hex(),
                    seed_index: m.seed_index,
                    eval_return,
                };
                policy::write(&run.dir.join(POLICY_FILE), &p, &origin)?;
                out.written.push(name);
            }
            Some((None, _)) => out.unsupported.push(name),
            None => out.no_checkpoint.push(name),
        }
    }
    Ok(out)
}
