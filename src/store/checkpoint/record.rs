//! An [`EpochRecord`] as a checkpoint blob (version 3) lays it out: the common fields, then
//! the diagnostics the record has values of, each by its column's name, then the wall time.
//! Named, so that an algorithm that declares a new diagnostic column needs no new blob
//! version; versions 1 and 2 laid out a fixed set of columns ([`super::v1`], [`super::v2`]).

use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::run::{Diagnostics, EpochRecord};
use crate::spec::Algorithm;

/// An [`EpochRecord`] of version 3, field for field.
#[derive(Serialize, Deserialize)]
pub(crate) struct RecordV3 {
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
    /// (column name, value) of each diagnostic the record has, in its order.
    pub diagnostics: Vec<(String, f64)>,
    pub wall_s: f64,
}

impl RecordV3 {
    /// The record in this layout.
    pub(crate) fn of(r: &EpochRecord) -> RecordV3 {
        RecordV3 {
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
            diagnostics: r
                .diagnostics
                .iter()
                .map(|(d, v)| (d.name.to_string(), v))
                .collect(),
            wall_s: r.wall_s,
        }
    }

    /// The record; an error if a diagnostic it names is no algorithm's.
    pub(crate) fn into_record(self) -> Result<EpochRecord, String> {
        let diagnostics = self
            .diagnostics
            .iter()
            .map(|(name, v)| {
                Algorithm::diagnostic(name).map(|d| (d, *v)).ok_or_else(|| {
                    format!("the checkpoint's diagnostic `{name}` is no algorithm's")
                })
            })
            .collect::<Result<Vec<_>, String>>()?;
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
            diagnostics: Diagnostics::new(diagnostics),
            wall_s: self.wall_s,
        })
    }
}

/// `Body::records` as version 3 writes them (`#[serde(serialize_with)]`).
pub(crate) fn serialize<S: Serializer>(records: &[EpochRecord], s: S) -> Result<S::Ok, S::Error> {
    records
        .iter()
        .map(RecordV3::of)
        .collect::<Vec<_>>()
        .serialize(s)
}

/// `Body::records` as version 3 wrote them (`#[serde(deserialize_with)]`).
pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<EpochRecord>, D::Error> {
    Vec::<RecordV3>::deserialize(d)?
        .into_iter()
        .map(RecordV3::into_record)
        .collect::<Result<_, _>>()
        .map_err(D::Error::custom)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_algorithms_record_goes_through_the_layout_unchanged() {
        // The sample records carry some algorithms' diagnostics; a record with a value of
        // every column any algorithm declares goes through too (a new algorithm's columns
        // need no blob version of their own).
        for r in &crate::store::records::sample_records(3) {
            let back = RecordV3::of(r).into_record().unwrap();
            assert_eq!(&back, r);
        }
        let mut r = crate::store::records::sample_records(1).remove(0);
        for (k, d) in Algorithm::diagnostics().enumerate() {
            r.diagnostics.set(d, 0.5 + k as f64);
        }
        assert!(Algorithm::diagnostics().all(|d| r.diagnostic(d.name).is_finite()));
        assert_eq!(RecordV3::of(&r).into_record().unwrap(), r);
    }

    #[test]
    fn a_diagnostic_no_algorithm_declares_is_an_error_naming_it() {
        let r = &crate::store::records::sample_records(1)[0];
        let mut v3 = RecordV3::of(r);
        v3.diagnostics.push(("gone".into(), 1.0));
        let e = v3.into_record().unwrap_err();
        assert!(e.contains("`gone`"), "{e}");
    }
}
