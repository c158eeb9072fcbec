//! The per-epoch record of a run: what the store writes as one Parquet row per epoch. The
//! columns every algorithm has are fields; each algorithm's own diagnostics are
//! [`Diagnostics`], values of the columns it declares ([`Diagnostic`], through
//! [`super::Agent::DIAGNOSTICS`]), so one reader, report and diff serve every algorithm and a
//! new one adds its columns without touching this file.

use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};

/// One epoch of one run, as logged after its evaluation.
#[derive(Clone, Debug, Serialize)]
pub struct EpochRecord {
    /// 1-based epoch number.
    pub epoch: u32,
    /// Training-env steps so far (the algorithm's steps per epoch x epoch).
    pub step: u64,
    /// Mean undiscounted return of the evaluation episodes run after this epoch.
    pub eval_return: f64,
    /// Each evaluation episode's return.
    pub eval_returns: Vec<f64>,
    /// Each evaluation episode's length.
    pub eval_lengths: Vec<u32>,
    /// Running mean return of all training episodes finished so far (as the original logs it;
    /// NaN before the first episode ends).
    pub rollout_return: f64,
    /// Training episodes finished so far.
    pub rollout_episodes: u32,
    /// Mean actor loss over this epoch's gradient steps: DDPG -Q(s, pi(s)); SAC
    /// alpha log pi - min Q; PPO the clipped surrogate.
    pub actor_loss: f64,
    /// Mean critic loss over this epoch's gradient steps: DDPG the TD error squared plus L2;
    /// SAC 0.5 sum over the twin critics of their mean squared TD error; PPO the value loss.
    pub critic_loss: f64,
    /// Mean Q(s, a) of the (SAC: first) critic over this epoch's training batches; PPO the
    /// mean value V(s).
    pub q_mean: f64,
    /// The algorithm's own diagnostics (DDPG's parameter noise, SAC's entropy coefficient,
    /// PPO's standard deviation), each a column it declares.
    #[serde(flatten)]
    pub diagnostics: Diagnostics,
    /// Wall-clock seconds since the run started, evaluation included (volatile).
    pub wall_s: f64,
}

/// When records files began to have a diagnostic's column, which decides how an absent value
/// (NaN) compares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Since {
    /// From the first records format: every file has the column, NaN is a value (compared bit
    /// for bit like the common columns), and the column is part of an epoch's fingerprint.
    First,
    /// Added after results were published: older files lack the column and NaN means "not
    /// kept", which agrees with any value; fingerprints leave it out, so older ones still
    /// compare. A kept run never has NaN there (a non-finite value ends it as diverged).
    Later,
}

/// A diagnostic column an algorithm declares: its name in the records file and the report's
/// frame, and what it means.
#[derive(Debug, PartialEq, Eq)]
pub struct Diagnostic {
    /// The column's name (unique across algorithms and apart from the common columns).
    pub name: &'static str,
    /// What the value is and why it is kept.
    pub doc: &'static str,
    /// Whether every records file has it.
    pub since: Since,
}

impl Diagnostic {
    /// Whether two values of this column agree: by their bits, except that a [`Since::Later`]
    /// value that is NaN (not kept) agrees with any.
    pub fn same(&self, a: f64, b: f64) -> bool {
        match self.since {
            Since::First => a.to_bits() == b.to_bits(),
            Since::Later => same_diagnostic(a, b),
        }
    }
}

/// Whether two values of a [`Since::Later`] diagnostic agree: by their bits where both
/// records kept the value, and always where one did not (NaN: another algorithm, or a record
/// written before the column existed), so that a record of an older release still matches
/// its recomputation.
pub fn same_diagnostic(a: f64, b: f64) -> bool {
    a.is_nan() || b.is_nan() || a.to_bits() == b.to_bits()
}

/// An epoch's values of an algorithm's diagnostics, in its declared order. A column another
/// algorithm declares has no value here: it reads as NaN ([`Diagnostics::get`]) and is NaN in
/// the records file.
#[derive(Clone, Debug, Default)]
pub struct Diagnostics(Vec<(&'static Diagnostic, f64)>);

impl Diagnostics {
    /// The values given, in order.
    pub fn new(values: impl IntoIterator<Item = (&'static Diagnostic, f64)>) -> Self {
        Diagnostics(values.into_iter().collect())
    }

    /// The value of the column `name`, NaN where there is none.
    pub fn get(&self, name: &str) -> f64 {
        self.0
            .iter()
            .find(|(d, _)| d.name == name)
            .map_or(f64::NAN, |&(_, v)| v)
    }

    /// Sets the value of column `d` (in place if it has one, else after the others).
    pub fn set(&mut self, d: &'static Diagnostic, value: f64) {
        match self.0.iter_mut().find(|(e, _)| e.name == d.name) {
            Some((_, v)) => *v = value,
            None => self.0.push((d, value)),
        }
    }

    /// Each column with a value, and the value.
    pub fn iter(&self) -> impl Iterator<Item = (&'static Diagnostic, f64)> + '_ {
        self.0.iter().copied()
    }

    /// The columns that have a value in `self` or in `other`, each once.
    fn columns<'a>(
        &'a self,
        other: &'a Diagnostics,
    ) -> impl Iterator<Item = &'static Diagnostic> + 'a {
        let theirs = other
            .iter()
            .filter(|(d, _)| !self.iter().any(|(e, _)| e.name == d.name));
        self.iter().chain(theirs).map(|(d, _)| d)
    }
}

/// As a map from column to value (the record's JSON has each diagnostic beside the common
/// columns).
impl Serialize for Diagnostics {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (d, v) in &self.0 {
            m.serialize_entry(d.name, v)?;
        }
        m.end()
    }
}

/// Equal bits, field by field, wall time and every diagnostic included (NaN equals NaN, and
/// a column without a value is NaN): what a test means by two identical records.
/// [`EpochRecord::same_result`] is the comparison across releases.
impl PartialEq for EpochRecord {
    fn eq(&self, other: &Self) -> bool {
        self.same_result(other)
            && self
                .diagnostics
                .columns(&other.diagnostics)
                .all(|d| self.diagnostic(d.name).to_bits() == other.diagnostic(d.name).to_bits())
            && self.wall_s.to_bits() == other.wall_s.to_bits()
    }
}

impl EpochRecord {
    /// The value of the diagnostic column `name`, NaN where the record has none.
    pub fn diagnostic(&self, name: &str) -> f64 {
        self.diagnostics.get(name)
    }

    /// Whether `other` holds the same results bit for bit: every field but the volatile wall
    /// time, floats compared by their bits (so NaN equals NaN), each diagnostic as its column
    /// says ([`Diagnostic::same`]). A resumed run that recomputes epochs it had kept checks
    /// its new records with this.
    pub fn same_result(&self, other: &EpochRecord) -> bool {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        self.epoch == other.epoch
            && self.step == other.step
            && self.eval_return.to_bits() == other.eval_return.to_bits()
            && bits(&self.eval_returns) == bits(&other.eval_returns)
            && self.eval_lengths == other.eval_lengths
            && self.rollout_return.to_bits() == other.rollout_return.to_bits()
            && self.rollout_episodes == other.rollout_episodes
            && self.actor_loss.to_bits() == other.actor_loss.to_bits()
            && self.critic_loss.to_bits() == other.critic_loss.to_bits()
            && self.q_mean.to_bits() == other.q_mean.to_bits()
            && self
                .diagnostics
                .columns(&other.diagnostics)
                .all(|d| d.same(self.diagnostic(d.name), other.diagnostic(d.name)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FIRST: Diagnostic = Diagnostic {
        name: "first",
        doc: "",
        since: Since::First,
    };
    const LATER: Diagnostic = Diagnostic {
        name: "later",
        doc: "",
        since: Since::Later,
    };

    fn record(diagnostics: Diagnostics) -> EpochRecord {
        EpochRecord {
            epoch: 1,
            step: 1000,
            eval_return: 1.5,
            eval_returns: vec![1.5],
            eval_lengths: vec![1000],
            rollout_return: f64::NAN,
            rollout_episodes: 0,
            actor_loss: -0.1,
            critic_loss: 0.2,
            q_mean: 0.3,
            diagnostics,
            wall_s: 1.0,
        }
    }

    #[test]
    fn a_later_diagnostic_not_kept_agrees_and_a_first_one_does_not() {
        let kept = record(Diagnostics::new([(&FIRST, 0.2), (&LATER, 0.5)]));
        // An older record: the later column not kept.
        let older = record(Diagnostics::new([(&FIRST, 0.2)]));
        assert!(kept.same_result(&older) && older.same_result(&kept));
        assert_ne!(kept, older, "equality proper compares every value");
        // A first-format value is a value: its absence (NaN) differs.
        let without = record(Diagnostics::new([(&LATER, 0.5)]));
        assert!(!kept.same_result(&without));
        let mut moved = kept.clone();
        moved.diagnostics = Diagnostics::new([(&FIRST, 0.2), (&LATER, 0.25)]);
        assert!(!kept.same_result(&moved), "a kept later value is compared");
        // A NaN value and no value are the same record.
        let nan = record(Diagnostics::new([(&FIRST, f64::NAN)]));
        assert_eq!(nan, record(Diagnostics::default()));
    }

    #[test]
    fn the_json_has_each_diagnostic_beside_the_common_columns() {
        let v = serde_json::to_value(record(Diagnostics::new([(&FIRST, 0.2)]))).unwrap();
        assert_eq!(v["first"], 0.2);
        assert_eq!(v["q_mean"], 0.3);
        assert!(v.get("diagnostics").is_none());
    }
}
