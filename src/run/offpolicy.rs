//! The off-policy loop Stable-Baselines3 2.9 runs for SAC and TD3 with `train_freq=1`
//! (`OffPolicyAlgorithm.collect_rollouts` and `learn`), written once: each env step acts
//! (uniformly random actions for the first `learning_starts` steps, then the algorithm's
//! behaviour policy), lets the algorithm perturb the action (TD3's action noise; warm-up
//! actions too, as SB3 does), stores the transition, and, once more than `learning_starts`
//! steps are done, takes the gradient steps on uniform replay batches. After every
//! `steps_per_epoch` steps, the algorithm's noise-free evaluation on the evaluation env.
//!
//! An algorithm brings its learner, how it acts, evaluates and exports its policy
//! ([`OffPolicy`]); the memory, the three random streams (replay, exploration, update), the
//! envs, the snapshot and the [`Agent`] impl are this file's. SAC and TD3 kept near-twin copies
//! of all of it before.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::envs::{EpisodeState, Progress, RunEnvs};
use super::eval::EvalResult;
use super::memory::{Batch, ReplayMemory};
use super::rng::{self, Purpose, StreamPos};
use super::{Agent, Diagnostic, Diagnostics, EpochRecord, RunSetup, TrainError, TrainedPolicy};
use crate::env::{Env, EnvRng};

/// The loop's schedule, from an algorithm's hyperparameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Schedule {
    /// Replay capacity (transitions).
    pub buffer_size: usize,
    /// Env steps of uniformly random actions before the first gradient step.
    pub learning_starts: usize,
    /// Transitions per gradient step.
    pub batch_size: usize,
    /// Gradient steps per env step once learning has started.
    pub gradient_steps: usize,
    /// Env steps per epoch (each epoch ends with an evaluation).
    pub steps_per_epoch: usize,
    /// Noise-free episodes per evaluation.
    pub eval_episodes: usize,
    /// Whether a time-limit truncation is stored as terminal (no bootstrap).
    pub timeout_terminal: bool,
}

/// What one gradient step reports, in the record's common columns.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// The actor's loss, if this step updated the actor (TD3 delays it).
    pub actor_loss: Option<f64>,
    /// The critics' loss.
    pub critic_loss: f64,
    /// Mean Q of the batch.
    pub q_mean: f64,
}

/// An off-policy algorithm on SB3's loop: its learner, behaviour policy and evaluation.
pub trait OffPolicy: Sized {
    /// The algorithm's hyperparameters.
    type Config: Clone + PartialEq + std::fmt::Debug + Serialize + DeserializeOwned;
    /// Its networks, targets and optimisers: what a snapshot keeps of it.
    type State: Clone + PartialEq + std::fmt::Debug + Serialize + DeserializeOwned;
    /// Its own diagnostic columns of the record.
    const DIAGNOSTICS: &'static [Diagnostic];

    /// The loop's schedule from `cfg`.
    fn schedule(cfg: &Self::Config) -> Schedule;
    /// Fresh networks (initial weights drawn from `init`, the run's init stream).
    fn init(setup: &RunSetup<Self::Config>, init: &mut ChaCha8Rng) -> Result<Self, TrainError>;
    /// Rebuilt from a snapshot's state (an error if it does not fit the architecture).
    fn from_state(setup: &RunSetup<Self::Config>, state: Self::State) -> Result<Self, TrainError>;
    /// Its state.
    fn state(&self) -> &Self::State;
    /// The behaviour policy's action in [-1, 1] at `obs` (`obs32`: the same in f32), after
    /// warm-up; `rng` is the exploration stream.
    fn act(&mut self, obs: &[f64], obs32: &[f32], rng: &mut ChaCha8Rng, action: &mut [f32]);
    /// Applied to every action before the env, warm-up actions included (TD3's action
    /// noise); by default nothing.
    fn perturb(&self, _rng: &mut ChaCha8Rng, _action: &mut [f32]) {}
    /// One gradient step on `batch`.
    fn update(&mut self, batch: &Batch, rng: &mut ChaCha8Rng) -> UpdateStats;
    /// False if a parameter the algorithm trains is NaN or infinite.
    fn params_finite(&self) -> bool;
    /// The epoch's noise-free episodes on the evaluation env (what the exported policy
    /// replays).
    fn evaluate(&mut self, env: &mut dyn Env, rng: &mut EnvRng, episodes: usize) -> EvalResult;
    /// Its diagnostics at the end of an epoch.
    fn diagnostics(&self) -> Diagnostics;
    /// The policy a snapshot holds, as evaluation runs it.
    fn trained_policy(snap: &OffPolicySnapshot<Self::Config, Self::State>)
    -> Option<TrainedPolicy>;
    /// Its parameters by name (the finished run's manifest keeps their digests).
    fn named_params(&self) -> Vec<(String, &[f32])>;
}

/// Everything but the replay memory needed to continue an off-policy run bit-identically.
///
/// The fields are in the order SAC's and TD3's own snapshots had them (bincode lays a struct
/// out as its fields), so their checkpoints read as before.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OffPolicySnapshot<C, S> {
    /// The run this belongs to.
    pub setup: RunSetup<C>,
    /// Epochs completed and training env steps done.
    pub progress: Progress,
    /// The algorithm's networks, targets and optimisers.
    pub learner: S,
    /// Replay entries ever appended.
    pub replay_total: u64,
    /// Random stream positions: replay, exploration, update, train env, eval env.
    pub streams: [StreamPos; 5],
    /// The training episode in progress and the clock.
    pub episode: EpisodeState,
}

/// One off-policy run's complete mutable state.
pub struct OffPolicyTrainer<L: OffPolicy> {
    setup: RunSetup<L::Config>,
    schedule: Schedule,
    learner: L,
    memory: ReplayMemory,
    replay_rng: ChaCha8Rng,
    explore_rng: ChaCha8Rng,
    update_rng: ChaCha8Rng,
    envs: RunEnvs,
    step: StepBuffers,
    batch: Batch,
    idx: Vec<usize>,
}

/// The buffers of one env step.
struct StepBuffers {
    obs32: Vec<f32>,
    action: Vec<f32>,
    env_action: Vec<f64>,
    next_obs: Vec<f64>,
    next32: Vec<f32>,
}

/// Sums of the epoch's gradient steps' stats.
#[derive(Default)]
struct EpochSums {
    actor_loss: f64,
    actor_updates: usize,
    critic_loss: f64,
    q_mean: f64,
    updates: usize,
}

impl<L: OffPolicy> OffPolicyTrainer<L> {
    /// A fresh run: initial weights from the run seed's init stream, the training env reset.
    pub fn new(setup: RunSetup<L::Config>) -> Result<Self, TrainError> {
        let mut init = rng::stream(setup.seed, Purpose::Init);
        let learner = L::init(&setup, &mut init)?;
        let (d, a) = (setup.robot.obs_dim(), setup.robot.act_dim());
        let memory = ReplayMemory::new(L::schedule(&setup.cfg).buffer_size, d, a);
        let mut t = Self::assemble(setup, learner, memory)?;
        t.envs.reset();
        Ok(t)
    }

    /// Continues a run from a snapshot and the replay log it covers.
    pub fn from_snapshot(
        snap: OffPolicySnapshot<L::Config, L::State>,
        replay_log: &Batch,
    ) -> Result<Self, TrainError> {
        let setup = snap.setup;
        let learner = L::from_state(&setup, snap.learner)?;
        let (d, a) = (setup.robot.obs_dim(), setup.robot.act_dim());
        let buffer = L::schedule(&setup.cfg).buffer_size;
        let memory = ReplayMemory::resume(buffer, d, a, replay_log, snap.replay_total)?;
        let mut t = Self::assemble(setup, learner, memory)?;
        let seed = t.setup.seed;
        let [replay, explore, update, train_env, eval_env] = snap.streams;
        t.replay_rng = rng::restore(seed, Purpose::Replay, replay);
        t.explore_rng = rng::restore(seed, Purpose::Noise, explore);
        t.update_rng = rng::restore(seed, Purpose::Update, update);
        t.envs
            .restore(seed, snap.progress, [train_env, eval_env], snap.episode)?;
        Ok(t)
    }

    fn assemble(
        setup: RunSetup<L::Config>,
        learner: L,
        memory: ReplayMemory,
    ) -> Result<Self, TrainError> {
        let (d, a) = (setup.robot.obs_dim(), setup.robot.act_dim());
        let seed = setup.seed;
        let schedule = L::schedule(&setup.cfg);
        Ok(OffPolicyTrainer {
            memory,
            replay_rng: rng::stream(seed, Purpose::Replay),
            explore_rng: rng::stream(seed, Purpose::Noise),
            update_rng: rng::stream(seed, Purpose::Update),
            envs: RunEnvs::new(&setup)?,
            step: StepBuffers {
                obs32: vec![0.0; d],
                action: vec![0.0; a],
                env_action: vec![0.0; a],
                next_obs: vec![0.0; d],
                next32: vec![0.0; d],
            },
            batch: Batch::default(),
            idx: Vec::with_capacity(schedule.batch_size),
            schedule,
            learner,
            setup,
        })
    }

    /// The run this trainer executes.
    pub fn setup(&self) -> &RunSetup<L::Config> {
        &self.setup
    }

    /// The algorithm: its learner and acting buffers (tests act with it).
    pub fn learner_mut(&mut self) -> &mut L {
        &mut self.learner
    }

    /// The learner's parameters and optimisers.
    pub fn state(&self) -> &L::State {
        self.learner.state()
    }

    /// One env step: act, store the transition, reset at an episode's end.
    fn rollout_step(&mut self) -> Result<(), TrainError> {
        let s = &mut self.step;
        for (o, &x) in s.obs32.iter_mut().zip(&self.envs.obs) {
            *o = x as f32;
        }
        if self.envs.total_steps() < self.schedule.learning_starts as u64 {
            // SB3 samples the action space uniformly before learning starts.
            for x in &mut s.action {
                *x = self.explore_rng.random_range(-1.0f32..=1.0);
            }
        } else {
            self.learner.act(
                &self.envs.obs,
                &s.obs32,
                &mut self.explore_rng,
                &mut s.action,
            );
        }
        self.learner.perturb(&mut self.explore_rng, &mut s.action);
        let high = self.setup.robot.action_high();
        for (e, &x) in s.env_action.iter_mut().zip(&s.action) {
            *e = f64::from(x) * high;
        }
        let step = self.envs.step(&s.env_action, &mut s.next_obs)?;
        for (o, &x) in s.next32.iter_mut().zip(&s.next_obs) {
            *o = x as f32;
        }
        let terminal = step.terminated || (step.truncated && self.schedule.timeout_terminal);
        self.memory
            .push(&s.obs32, &s.action, step.reward as f32, &s.next32, terminal);
        self.envs.advance(&step, &mut s.next_obs);
        Ok(())
    }

    fn train_step(&mut self) -> UpdateStats {
        let n = self.schedule.batch_size;
        self.memory
            .sample_uniform(&mut self.replay_rng, n, &mut self.idx, &mut self.batch);
        self.learner.update(&self.batch, &mut self.update_rng)
    }

    /// Runs one epoch (env steps and gradient steps) and its evaluation.
    pub fn run_epoch(&mut self) -> Result<EpochRecord, TrainError> {
        let sched = self.schedule;
        let mut sum = EpochSums::default();
        for _ in 0..sched.steps_per_epoch {
            self.rollout_step()?;
            if self.envs.total_steps() > sched.learning_starts as u64 {
                for _ in 0..sched.gradient_steps {
                    let s = self.train_step();
                    if !(s.critic_loss.is_finite() && s.actor_loss.is_none_or(f64::is_finite)) {
                        return Err(self.envs.diverged("actor or critic loss not finite"));
                    }
                    sum.critic_loss += s.critic_loss;
                    sum.q_mean += s.q_mean;
                    sum.updates += 1;
                    if let Some(l) = s.actor_loss {
                        sum.actor_loss += l;
                        sum.actor_updates += 1;
                    }
                }
            }
        }
        if !self.learner.params_finite() {
            return Err(self.envs.diverged("network parameter not finite"));
        }
        let (env, rng) = self.envs.eval_env();
        let eval = self.learner.evaluate(env, rng, sched.eval_episodes);
        let mean = |sum: f64, k: usize| if k == 0 { f64::NAN } else { sum / k as f64 };
        let diagnostics = self.learner.diagnostics();
        Ok(self.envs.close_epoch(
            eval,
            [
                mean(sum.actor_loss, sum.actor_updates),
                mean(sum.critic_loss, sum.updates),
                mean(sum.q_mean, sum.updates),
            ],
            diagnostics,
        ))
    }
}

impl<L: OffPolicy> Agent for OffPolicyTrainer<L> {
    type Config = L::Config;
    type Snapshot = OffPolicySnapshot<L::Config, L::State>;
    const DIAGNOSTICS: &'static [Diagnostic] = L::DIAGNOSTICS;
    const EXPORTS_POLICY: bool = true;

    fn start(setup: RunSetup<L::Config>) -> Result<Self, TrainError> {
        Self::new(setup)
    }
    fn resume(snap: Self::Snapshot, replay_log: &Batch) -> Result<Self, TrainError> {
        Self::from_snapshot(snap, replay_log)
    }
    fn snapshot_setup(snap: &mut Self::Snapshot) -> &mut RunSetup<L::Config> {
        &mut snap.setup
    }
    fn snapshot_replay_total(snap: &Self::Snapshot) -> u64 {
        snap.replay_total
    }
    fn epochs_done(&self) -> u32 {
        self.envs.epoch()
    }
    fn next_epoch(&mut self) -> Result<EpochRecord, TrainError> {
        self.run_epoch()
    }
    fn take_snapshot(&self) -> Self::Snapshot {
        let [train_env, eval_env] = self.envs.streams();
        OffPolicySnapshot {
            setup: self.setup.clone(),
            progress: self.envs.progress(),
            learner: self.learner.state().clone(),
            replay_total: self.memory.total_added(),
            streams: [
                rng::save(&self.replay_rng),
                rng::save(&self.explore_rng),
                rng::save(&self.update_rng),
                train_env,
                eval_env,
            ],
            episode: self.envs.episode_state(),
        }
    }
    fn replay_after(&self, since: u64) -> Batch {
        self.memory.appended_since(since)
    }
    fn trained_policy(snap: &Self::Snapshot) -> Option<TrainedPolicy> {
        L::trained_policy(snap)
    }
    fn named_params(&self) -> Vec<(String, &[f32])> {
        self.learner.named_params()
    }
}
