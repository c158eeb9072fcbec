//! A replayed evaluation told episode by episode: how long each episode lasted, why it ended
//! (the time limit, or the task's health check with the quantity that failed it), what each
//! reward term paid per step, and how much of the action sat at its bounds. A seed's mean
//! return mixes all of these; this is what turns "seed 1 returned -1084" into "it pays -3 a
//! step with every action at a bound, and its episodes end when the torso rises above 1.0".

use serde::Serialize;

use crate::env::{Env, Physics};

use super::trained::{Acting, PlayError, TrainedPolicy};

/// An action component counts as at its bound within this share of its control range.
pub const AT_BOUND: f64 = 0.01;

/// One replayed episode, explained.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EpisodeStory {
    /// Undiscounted return: the evaluation's, bit for bit.
    pub ret: f64,
    /// Steps.
    pub length: u32,
    /// `"the time limit"`, or the task's reason for terminating (`Env`'s end reason).
    pub ended: String,
    /// Each reward term's mean per step, in the task's order (they sum to `ret / length`).
    pub per_step: Vec<(&'static str, f64)>,
    /// Share of action components within [`AT_BOUND`] of their control range's ends, over
    /// the episode: 1.0 is a saturated (bang-bang) policy.
    pub at_bound: f64,
}

impl TrainedPolicy {
    /// The `episodes` episodes of epoch `epoch`'s evaluation (0: the policy's own), as
    /// [`TrainedPolicy::evaluate`] runs them, each explained.
    pub fn explain(
        &self,
        epoch: u32,
        episodes: usize,
        physics: &Physics,
    ) -> Result<Vec<EpisodeStory>, PlayError> {
        let mut acting = Acting::new(self).map_err(PlayError::Policy)?;
        let (mut env, mut rng) = self.eval_env_at(epoch, physics)?;
        let ranges = env.sim().model().actuator_ctrlrange().to_vec();
        let mut obs = vec![0.0; env.obs_dim()];
        let mut out = Vec::with_capacity(episodes);
        for _ in 0..episodes {
            env.reset(&mut rng, &mut obs);
            let (mut ret, mut length, mut bound) = (0.0, 0u32, 0usize);
            let mut sums: Vec<(&'static str, f64)> = Vec::new();
            let ended = loop {
                let action = acting.act(&obs).to_vec();
                bound += action
                    .iter()
                    .zip(&ranges)
                    .filter(|(a, [lo, hi])| {
                        let slack = AT_BOUND * (hi - lo);
                        **a <= lo + slack || **a >= hi - slack
                    })
                    .count();
                let step = env.step(&action, &mut obs);
                ret += step.reward;
                length += 1;
                if sums.is_empty() {
                    sums = step.terms.iter().map(|(n, _)| (n, 0.0)).collect();
                }
                for (s, (_, v)) in sums.iter_mut().zip(step.terms.iter()) {
                    s.1 += v;
                }
                if step.terminated {
                    break env
                        .end_reason()
                        .unwrap_or_else(|| "terminated (no reason given)".into());
                }
                if step.truncated {
                    break "the time limit".into();
                }
            };
            let n = f64::from(length);
            out.push(EpisodeStory {
                ret,
                length,
                ended,
                per_step: sums.into_iter().map(|(k, s)| (k, s / n)).collect(),
                at_bound: bound as f64 / (n * ranges.len() as f64),
            });
        }
        Ok(out)
    }
}
