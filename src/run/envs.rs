//! A run's two environments and what every algorithm counts alike on them: the training env
//! with its episode in progress, the evaluation env, the epochs and env steps done, the
//! finished training episodes and the wall clock. DDPG, SAC, TD3 and PPO each kept a copy of
//! this bookkeeping; a trainer now holds one [`RunEnvs`] and brings only its learner and how
//! it acts.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::agent::{RunSetup, TrainError};
use super::eval::EvalResult;
use super::record::{Diagnostics, EpochRecord};
use super::rng::{self, Purpose, StreamPos};
use crate::env::{Env, EnvRng, EnvState, StepOutcome, make_env_with};

/// The training and evaluation envs of one run, with the run's progress on them.
pub struct RunEnvs {
    train: Box<dyn Env>,
    train_rng: EnvRng,
    eval: Box<dyn Env>,
    eval_rng: EnvRng,
    /// The current training observation (raw, as the env wrote it).
    pub obs: Vec<f64>,
    episode: (f64, u32),
    episodes_done: (u32, f64),
    epoch: u32,
    total_steps: u64,
    wall_before: f64,
    started: Instant,
}

/// Epochs completed and training env steps done: the fields after the setup in every snapshot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Epochs completed.
    pub epoch: u32,
    /// Training env steps done.
    pub total_steps: u64,
}

/// The training episode in progress and the clock, as DDPG's, SAC's and TD3's snapshots end.
///
/// A checkpoint is bincode, which lays a nested struct out as its fields in order, so these
/// five in this order read the checkpoints written when they were the snapshots' own fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeState {
    /// Physics of the training env mid-episode.
    pub train_env: EnvState,
    /// The current training observation.
    pub obs: Vec<f64>,
    /// Return and length of the running training episode.
    pub episode: (f64, u32),
    /// Finished training episodes and the sum of their returns.
    pub episodes_done: (u32, f64),
    /// Wall seconds spent before this snapshot.
    pub wall_s: f64,
}

impl RunEnvs {
    /// Both envs of `setup`'s robot and physics, their random streams from its seed, nothing
    /// done yet; the training env is not reset (a fresh run calls [`Self::reset`]).
    pub fn new<C>(setup: &RunSetup<C>) -> Result<Self, TrainError> {
        let seed = setup.seed;
        Ok(RunEnvs {
            train: Box::new(make_env_with(setup.robot, None, &setup.physics)?),
            train_rng: rng::stream(seed, Purpose::TrainEnv),
            eval: Box::new(make_env_with(setup.robot, None, &setup.physics)?),
            eval_rng: rng::stream(seed, Purpose::EvalEnv),
            obs: vec![0.0; setup.robot.obs_dim()],
            episode: (0.0, 0),
            episodes_done: (0, 0.0),
            epoch: 0,
            total_steps: 0,
            wall_before: 0.0,
            started: Instant::now(),
        })
    }

    /// Resets the training env into [`Self::obs`]: a fresh run's first episode.
    pub fn reset(&mut self) {
        self.train.reset(&mut self.train_rng, &mut self.obs);
    }

    /// Continues where a snapshot left off: the progress, the two env streams' positions
    /// (training, evaluation), the training env mid-episode and the clock.
    pub fn restore(
        &mut self,
        seed: u64,
        progress: Progress,
        [train, eval]: [StreamPos; 2],
        state: EpisodeState,
    ) -> Result<(), TrainError> {
        self.train_rng = rng::restore(seed, Purpose::TrainEnv, train);
        self.eval_rng = rng::restore(seed, Purpose::EvalEnv, eval);
        self.train.restore_state(&state.train_env)?;
        self.obs = state.obs;
        self.episode = state.episode;
        self.episodes_done = state.episodes_done;
        self.epoch = progress.epoch;
        self.total_steps = progress.total_steps;
        self.wall_before = state.wall_s;
        Ok(())
    }

    /// Epochs completed and training env steps done.
    pub fn progress(&self) -> Progress {
        Progress {
            epoch: self.epoch,
            total_steps: self.total_steps,
        }
    }

    /// Epochs completed.
    pub fn epoch(&self) -> u32 {
        self.epoch
    }

    /// Training env steps done.
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }

    /// The positions of the training and the evaluation env's streams, for a snapshot.
    pub fn streams(&self) -> [StreamPos; 2] {
        [rng::save(&self.train_rng), rng::save(&self.eval_rng)]
    }

    /// The training episode in progress and the clock, for a snapshot.
    pub fn episode_state(&self) -> EpisodeState {
        EpisodeState {
            train_env: self.train.save_state(),
            obs: self.obs.clone(),
            episode: self.episode,
            episodes_done: self.episodes_done,
            wall_s: self.wall_s(),
        }
    }

    /// Wall seconds spent on the run, over all its sessions.
    fn wall_s(&self) -> f64 {
        self.wall_before + self.started.elapsed().as_secs_f64()
    }

    /// The error that ends a run in the epoch under way because `reason` is not finite.
    pub fn diverged(&self, reason: &str) -> TrainError {
        TrainError::Diverged {
            epoch: self.epoch + 1,
            reason: reason.to_string(),
        }
    }

    /// One training env step with `action` (in the robot's control range), the next
    /// observation into `next_obs`; a reward or observation that is not finite is divergence.
    pub fn step(
        &mut self,
        action: &[f64],
        next_obs: &mut [f64],
    ) -> Result<StepOutcome, TrainError> {
        let step = self.train.step(action, next_obs);
        if !step.reward.is_finite() || next_obs.iter().any(|x| !x.is_finite()) {
            return Err(self.diverged("observation or reward not finite"));
        }
        Ok(step)
    }

    /// Ends a step: counts its reward; if the episode goes on, `next_obs` becomes the current
    /// observation; if it ended, counts the episode and resets the env into [`Self::obs`],
    /// leaving the final observation in `next_obs` (for an algorithm that bootstraps from
    /// it). Returns whether the episode ended.
    pub fn advance(&mut self, step: &StepOutcome, next_obs: &mut Vec<f64>) -> bool {
        self.episode.0 += step.reward;
        self.episode.1 += 1;
        self.total_steps += 1;
        let done = step.terminated || step.truncated;
        if done {
            self.episodes_done.0 += 1;
            self.episodes_done.1 += self.episode.0;
            self.episode = (0.0, 0);
            self.reset();
        } else {
            std::mem::swap(&mut self.obs, next_obs);
        }
        done
    }

    /// The evaluation env and its stream, for [`super::eval::evaluate`] or
    /// [`super::eval::run_episodes`].
    pub fn eval_env(&mut self) -> (&mut dyn Env, &mut EnvRng) {
        (self.eval.as_mut(), &mut self.eval_rng)
    }

    /// Closes an epoch: counts it and writes its record from its evaluation, its losses (as
    /// the algorithm averages them) and the algorithm's own diagnostics. The rollout return is
    /// the mean over every training episode finished so far (NaN before the first).
    pub fn close_epoch(
        &mut self,
        eval: EvalResult,
        [actor_loss, critic_loss, q_mean]: [f64; 3],
        diagnostics: Diagnostics,
    ) -> EpochRecord {
        self.epoch += 1;
        let (episodes, return_sum) = self.episodes_done;
        EpochRecord {
            epoch: self.epoch,
            step: self.total_steps,
            eval_return: eval.mean_return(),
            eval_returns: eval.returns,
            eval_lengths: eval.lengths,
            rollout_return: if episodes == 0 {
                f64::NAN
            } else {
                return_sum / f64::from(episodes)
            },
            rollout_episodes: episodes,
            actor_loss,
            critic_loss,
            q_mean,
            diagnostics,
            wall_s: self.wall_s(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The layout DDPG's, SAC's and TD3's snapshots had before [`Progress`] and
    /// [`EpisodeState`] were split out (here with a stand-in for the fields between).
    #[derive(Serialize, Deserialize, PartialEq, Debug)]
    struct Flat {
        setup: String,
        epoch: u32,
        total_steps: u64,
        learner: Vec<f32>,
        train_env: EnvState,
        obs: Vec<f64>,
        episode: (f64, u32),
        episodes_done: (u32, f64),
        wall_s: f64,
    }

    #[derive(Serialize, Deserialize, PartialEq, Debug)]
    struct Nested {
        setup: String,
        progress: Progress,
        learner: Vec<f32>,
        episode: EpisodeState,
    }

    #[test]
    fn a_nested_snapshot_is_byte_for_byte_the_flat_one() {
        let train_env = EnvState {
            physics: vec![0.25, -1.5, f64::MIN_POSITIVE],
            elapsed_steps: 417,
        };
        let flat = Flat {
            setup: "cell".into(),
            epoch: 588,
            total_steps: 588_000,
            learner: vec![1.0, -2.5],
            train_env: train_env.clone(),
            obs: vec![0.1, 0.2],
            episode: (12.5, 417),
            episodes_done: (611, -1234.5),
            wall_s: 1822.75,
        };
        let nested = Nested {
            setup: "cell".into(),
            progress: Progress {
                epoch: 588,
                total_steps: 588_000,
            },
            learner: vec![1.0, -2.5],
            episode: EpisodeState {
                train_env,
                obs: vec![0.1, 0.2],
                episode: (12.5, 417),
                episodes_done: (611, -1234.5),
                wall_s: 1822.75,
            },
        };
        let config = bincode::config::standard();
        let bytes = bincode::serde::encode_to_vec(&flat, config).unwrap();
        assert_eq!(
            bytes,
            bincode::serde::encode_to_vec(&nested, config).unwrap()
        );
        let (back, used): (Nested, usize) =
            bincode::serde::decode_from_slice(&bytes, config).unwrap();
        assert_eq!((back, used), (nested, bytes.len()));
    }
}
