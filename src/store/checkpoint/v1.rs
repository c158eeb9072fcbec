//! Checkpoint blobs of format version 1, written before the records kept SAC's `ent_coef`
//! and PPO's `action_std`: read so that a run checkpointed by an older release still
//! resumes and extends, its earlier epochs' two diagnostics NaN ("not kept").

use serde::{Deserialize, Serialize};

use super::{Body, SegmentRef};
use crate::run::EpochRecord;

/// [`Body`] as version 1 laid it out: the same fields, the records without the two.
#[derive(Serialize, Deserialize)]
pub(crate) struct BodyV1<S> {
    pub cell_hash: String,
    pub seed_index: u32,
    pub epoch: u32,
    pub state_type: String,
    pub obs_dim: u32,
    pub act_dim: u32,
    pub replay_total: u64,
    pub segments: Vec<SegmentRef>,
    pub records: Vec<RecordV1>,
    pub state: S,
}

/// An [`EpochRecord`] of version 1: every field but `ent_coef` and `action_std`, in order.
#[derive(Serialize, Deserialize)]
pub(crate) struct RecordV1 {
    pub epoch: u32,
    pub step: u64,
    pub eval_return: f64,
    pub eval_returns: Vec<f64>,
    pub eval_lengths: Vec<u32>,
    pub rollout_return: f64,
    pub rollout_episodes: u32,
    pub actor_loss: f64,
    pub critic_loss: f64,
    pub q_mean: f64,
    pub param_noise_sigma: f64,
    pub param_noise_distance: f64,
    pub wall_s: f64,
}

impl From<RecordV1> for EpochRecord {
    fn from(r: RecordV1) -> Self {
        EpochRecord {
            epoch: r.epoch,
            step: r.step,
            eval_return: r.eval_return,
            eval_returns: r.eval_returns,
            eval_lengths: r.eval_lengths,
            rollout_return: r.rollout_return,
            rollout_episodes: r.rollout_episodes,
            actor_loss: r.actor_loss,
            critic_loss: r.critic_loss,
            q_mean: r.q_mean,
            param_noise_sigma: r.param_noise_sigma,
            param_noise_distance: r.param_noise_distance,
            ent_coef: f64::NAN,
            action_std: f64::NAN,
            wall_s: r.wall_s,
        }
    }
}

impl<S> From<BodyV1<S>> for Body<S> {
    fn from(b: BodyV1<S>) -> Self {
        Body {
            cell_hash: b.cell_hash,
            seed_index: b.seed_index,
            epoch: b.epoch,
            state_type: b.state_type,
            obs_dim: b.obs_dim,
            act_dim: b.act_dim,
            replay_total: b.replay_total,
            segments: b.segments,
            records: b.records.into_iter().map(EpochRecord::from).collect(),
            state: b.state,
        }
    }
}
