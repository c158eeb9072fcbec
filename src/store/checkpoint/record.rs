//! An [`EpochRecord`] as a checkpoint blob (version 2) lays it out: the common fields, then a
//! value for each diagnostic column there was when the layout was fixed (NaN where the run's
//! algorithm has none), then the wall time. Bincode has no names, so the layout is this struct
//! and a new diagnostic column needs a new blob version (the test beside it fails until then).

use serde::de::Error as _;
use serde::ser::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::run::{Diagnostics, EpochRecord};
use crate::spec::Algorithm;

/// The diagnostic columns of the version 2 layout, in its order.
pub(crate) const V2_DIAGNOSTICS: [&str; 4] = [
    "param_noise_sigma",
    "param_noise_distance",
    "ent_coef",
    "action_std",
];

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
    /// The record in this layout; an error if it has a diagnostic the layout has no place for.
    pub(crate) fn of(r: &EpochRecord) -> Result<RecordV2, String> {
        if let Some((d, _)) = r
            .diagnostics
            .iter()
            .find(|(d, _)| !V2_DIAGNOSTICS.contains(&d.name))
        {
            return Err(format!(
                "the checkpoint layout has no place for the diagnostic `{}`",
                d.name
            ));
        }
        Ok(RecordV2 {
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
        })
    }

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
}

/// `Body::records` as version 2 writes them (`#[serde(serialize_with)]`).
pub(crate) fn serialize<S: Serializer>(records: &[EpochRecord], s: S) -> Result<S::Ok, S::Error> {
    records
        .iter()
        .map(RecordV2::of)
        .collect::<Result<Vec<_>, String>>()
        .map_err(S::Error::custom)?
        .serialize(s)
}

/// `Body::records` as version 2 wrote them (`#[serde(deserialize_with)]`).
pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<EpochRecord>, D::Error> {
    Vec::<RecordV2>::deserialize(d)?
        .into_iter()
        .map(RecordV2::into_record)
        .collect::<Result<_, _>>()
        .map_err(D::Error::custom)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_layout_has_a_place_for_every_diagnostic() {
        let declared: Vec<&str> = Algorithm::diagnostics().map(|d| d.name).collect();
        assert_eq!(
            declared, V2_DIAGNOSTICS,
            "a diagnostic column was added or moved: checkpoint blobs need a new version \
             (keep reading this one as it is)"
        );
    }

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
            bincode::serde::encode_to_vec(RecordV2::of(r).unwrap(), config).unwrap(),
            bincode::serde::encode_to_vec(flat, config).unwrap()
        );
    }

    #[test]
    fn a_record_goes_through_the_layout_unchanged() {
        let r = &crate::store::records::sample_records(3)[1];
        let back = RecordV2::of(r).unwrap().into_record().unwrap();
        assert_eq!(&back, r);
    }
}
