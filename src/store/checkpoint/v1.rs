//! Checkpoint blobs of format version 1, written before the records kept SAC's `ent_coef`
//! and PPO's `action_std`: read so that a run checkpointed by an older release still
//! resumes and extends, its earlier epochs' two diagnostics NaN ("not kept").

use serde::{Deserialize, Serialize};

use super::v2::RecordV2;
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

impl RecordV1 {
    /// The record, its two later diagnostics NaN ("not kept").
    fn into_record(self) -> Result<EpochRecord, String> {
        RecordV2 {
            epoch: self.epoch,
            step: self.step,
            eval_return: self.eval_return,
            eval_returns: self.eval_returns,
            eval_lengths: self.eval_lengths,
            rollout_return: self.rollout_return,
            rollout_episodes: self.rollout_episodes,
            actor_loss: self.actor_loss,
            critic_loss: self.critic_loss,
            q_mean: self.q_mean,
            diagnostics: [
                self.param_noise_sigma,
                self.param_noise_distance,
                f64::NAN,
                f64::NAN,
            ],
            wall_s: self.wall_s,
        }
        .into_record()
    }
}

impl<S> BodyV1<S> {
    /// The body as this release holds it.
    pub(crate) fn into_body(self) -> Result<Body<S>, String> {
        Ok(Body {
            cell_hash: self.cell_hash,
            seed_index: self.seed_index,
            epoch: self.epoch,
            state_type: self.state_type,
            obs_dim: self.obs_dim,
            act_dim: self.act_dim,
            replay_total: self.replay_total,
            segments: self.segments,
            records: self
                .records
                .into_iter()
                .map(RecordV1::into_record)
                .collect::<Result<_, _>>()?,
            state: self.state,
        })
    }
}
