//! Checkpoint blobs of format version 2, whose records laid out a fixed array of the four
//! diagnostic columns there were (DDPG's two, SAC's `ent_coef`, PPO's `action_std`): read so
//! that a run checkpointed by an older release still resumes and extends. Version 1's records
//! become these first ([`super::v1`]).

use serde::{Deserialize, Serialize};

use super::{Body, SegmentRef};
use crate::run::{Diagnostics, EpochRecord};
use crate::spec::Algorithm;

/// The diagnostic columns of the version 2 layout, in its order.
pub(crate) const V2_DIAGNOSTICS: [&str; 4] = [
    "param_noise_sigma",
    "param_noise_distance",
    "ent_coef",
    "action_std",
];

/// [`Body`] as version 2 laid it out: the same fields, the records as [`RecordV2`].
#[derive(Serialize, Deserialize)]
pub(crate) struct BodyV2<S> {
    pub cell_hash: String,
    pub seed_index: u32,
    pub epoch: u32,
    pub state_type: String,
    pub obs_dim: u32,
    pub act_dim: u32,
    pub replay_total: u64,
    pub segments: Vec<SegmentRef>,
    pub records: Vec<RecordV2>,
    pub state: S,
}

/// An [`EpochRecord`] of version 2, field for field.
#[derive(Serialize, Deserialize)]
pub(crate) struct RecordV2 {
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
    /// The [`V2_DIAGNOSTICS`], in order.
    pub diagnostics: [f64; 4],
    pub wall_s: f64,
}

impl RecordV2 {
    /// The record; a diagnostic's value is kept where it is not NaN (as the records file
    /// reads it), and an error if a column of the layout is no algorithm's any more.
    pub(crate) fn into_record(self) -> Result<EpochRecord, String> {
        let mut values = Vec::new();
        for (name, v) in V2_DIAGNOSTICS.into_iter().zip(self.diagnostics) {
            let d = Algorithm::diagnostic(name)
                .ok_or_else(|| format!("the checkpoint's diagnostic `{name}` is no algorithm's"))?;
            if v.to_bits() != f64::NAN.to_bits() {
                values.push((d, v));
            }
        }
        Ok(EpochRecord {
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
            diagnostics: Diagnostics::new(values),
            wall_s: self.wall_s,
        })
    }

    /// The record in this layout, as version 2 wrote it (tests write such blobs).
    #[cfg(test)]
    pub(crate) fn of(r: &EpochRecord) -> RecordV2 {
        RecordV2 {
            epoch: r.epoch,
            step: r.step,
            eval_return: r.eval_return,
            eval_returns: r.eval_returns.clone(),
            eval_lengths: r.eval_lengths.clone(),
            rollout_return: r.rollout_return,
            rollout_episodes: r.rollout_episodes,
            actor_loss: r.actor_loss,
            critic_loss: r.critic_loss,
            q_mean: r.q_mean,
            diagnostics: V2_DIAGNOSTICS.map(|name| r.diagnostic(name)),
            wall_s: r.wall_s,
        }
    }
}

impl<S> BodyV2<S> {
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
                .map(RecordV2::into_record)
                .collect::<Result<_, _>>()?,
            state: self.state,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The record as version 2 was first written: the struct itself, one field per column.
    #[derive(Serialize)]
    struct Flat {
        epoch: u32,
        step: u64,
        eval_return: f64,
        eval_returns: Vec<f64>,
        eval_lengths: Vec<u32>,
        rollout_return: f64,
        rollout_episodes: u32,
        actor_loss: f64,
        critic_loss: f64,
        q_mean: f64,
        param_noise_sigma: f64,
        param_noise_distance: f64,
        ent_coef: f64,
        action_std: f64,
        wall_s: f64,
    }

    #[test]
    fn the_layout_is_the_bytes_version_2_wrote() {
        let r = &crate::store::records::sample_records(3)[2];
        let flat = Flat {
            epoch: r.epoch,
            step: r.step,
            eval_return: r.eval_return,
            eval_returns: r.eval_returns.clone(),
            eval_lengths: r.eval_lengths.clone(),
            rollout_return: r.rollout_return,
            rollout_episodes: r.rollout_episodes,
            actor_loss: r.actor_loss,
            critic_loss: r.critic_loss,
            q_mean: r.q_mean,
            param_noise_sigma: r.diagnostic("param_noise_sigma"),
            param_noise_distance: r.diagnostic("param_noise_distance"),
            ent_coef: r.diagnostic("ent_coef"),
            action_std: r.diagnostic("action_std"),
            wall_s: r.wall_s,
        };
        let config = bincode::config::standard();
        assert_eq!(
            bincode::serde::encode_to_vec(RecordV2::of(r), config).unwrap(),
            bincode::serde::encode_to_vec(flat, config).unwrap()
        );
    }

    #[test]
    fn a_version_2_record_reads_unchanged() {
        let r = &crate::store::records::sample_records(3)[1];
        let back = RecordV2::of(r).into_record().unwrap();
        assert_eq!(&back, r);
    }
}
