//! The training loop of the original (`training.py`, ddpg-spec §10): epochs of 20 cycles, each
//! a 50-step rollout of the perturbed actor followed by 25 gradient steps, then evaluation.
//!
//! The trainer knows nothing of files: after each epoch it hands the record to a
//! [`RunSink`], which may take a [`TrainerSnapshot`] (plus the new replay entries) to
//! checkpoint, or stop the run.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::learner::{Learner, LearnerState, UpdateStats};
use super::noise::{AdaptiveParamNoise, action_distance};
use super::{DdpgConfig, NoiseRefresh, PARAM_NOISE_DISTANCE, PARAM_NOISE_SIGMA};
use crate::nn::{Actor, ActorWorkspace, Critic};
use crate::run::envs::{EpisodeState, Progress, RunEnvs};
use crate::run::eval::evaluate;
use crate::run::memory::{Batch, ReplayMemory};
use crate::run::normalizer::ObsNormalizer;
use crate::run::policy::Policy;
use crate::run::rng::{self, Purpose, StreamPos};
use crate::run::trained::{ActionRule, ObsNorm, TrainedPolicy};
use crate::run::{Agent, Diagnostic, Diagnostics, EpochRecord, RunSetup, RunSink, TrainError};

/// Everything but the replay memory needed to continue a run bit-identically.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainerSnapshot {
    /// The run this belongs to.
    pub setup: RunSetup<DdpgConfig>,
    /// Epochs completed and training env steps done.
    pub progress: Progress,
    /// Networks, targets, optimisers.
    pub learner: LearnerState,
    /// The behaviour (perturbed) actor as last refreshed.
    pub perturbed: Vec<f32>,
    /// Observation statistics.
    pub normalizer: ObsNormalizer,
    /// Parameter-noise sigma.
    pub noise: AdaptiveParamNoise,
    /// Replay entries ever appended (the log must hold exactly these).
    pub replay_total: u64,
    /// Random stream positions: replay, noise, train env, eval env.
    pub streams: [StreamPos; 4],
    /// The training episode in progress and the clock.
    pub episode: EpisodeState,
}

/// One run's complete mutable state.
pub struct Trainer {
    setup: RunSetup<DdpgConfig>,
    learner: Learner,
    perturbed: Vec<f32>,
    adaptive: Vec<f32>,
    normalizer: ObsNormalizer,
    noise: AdaptiveParamNoise,
    memory: ReplayMemory,
    replay_rng: ChaCha8Rng,
    noise_rng: ChaCha8Rng,
    envs: RunEnvs,
    buf: Buffers,
}

/// Preallocated per-step and per-update buffers.
struct Buffers {
    policy: Policy,
    adapt_ws: ActorWorkspace,
    next_obs: Vec<f64>,
    next32: Vec<f32>,
    batch: Batch,
    idx: Vec<usize>,
    adapt_obs: Vec<f32>,
    adapt_norm: Vec<f32>,
    adapt_mu: Vec<f32>,
}

fn networks(setup: &RunSetup<DdpgConfig>) -> Result<(Actor, Critic), TrainError> {
    let cfg = &setup.cfg;
    let layout = crate::arch::layout(setup.arch, setup.robot, cfg.actor_width)
        .map_err(|e| TrainError::Layout(e.to_string()))?;
    let eps = cfg.layer_norm_eps as f32;
    let actor = Actor::new(layout, cfg.layer_norm, eps);
    let critic = Critic::new(
        setup.robot.obs_dim(),
        setup.robot.act_dim(),
        cfg.critic_width,
        cfg.layer_norm,
        eps,
    );
    Ok((actor, critic))
}

impl Trainer {
    /// A fresh run: initial weights from the run seed, targets equal to the online nets, the
    /// behaviour actor perturbed with the initial sigma, the training env reset.
    pub fn new(setup: RunSetup<DdpgConfig>) -> Result<Self, TrainError> {
        let (actor, critic) = networks(&setup)?;
        let mut init = rng::stream(setup.seed, Purpose::Init);
        let actor_params = actor.init_params(&mut init);
        let critic_params = critic.init_params(&mut init);
        let learner = Learner::new(actor, critic, actor_params, critic_params, &setup.cfg);
        let mut t = Self::assemble(setup, learner)?;
        t.refresh_perturbed();
        t.envs.reset();
        Ok(t)
    }

    /// Continues a run from a snapshot and the replay log it covers.
    pub fn from_snapshot(snap: TrainerSnapshot, replay_log: &Batch) -> Result<Self, TrainError> {
        let setup = snap.setup.clone();
        let (actor, critic) = networks(&setup)?;
        if snap.learner.actor.len() != actor.num_params()
            || snap.learner.critic.len() != critic.num_params()
        {
            return Err(TrainError::Snapshot(
                "parameter counts differ from the architecture".into(),
            ));
        }
        let (d, a) = (setup.robot.obs_dim(), setup.robot.act_dim());
        let memory =
            ReplayMemory::resume(setup.cfg.memory_limit, d, a, replay_log, snap.replay_total)?;
        let learner = Learner::from_state(actor, critic, snap.learner, &setup.cfg);
        let mut t = Self::assemble(setup, learner)?;
        let seed = t.setup.seed;
        t.memory = memory;
        t.perturbed = snap.perturbed;
        t.normalizer = snap.normalizer;
        t.normalizer.refresh();
        t.noise = snap.noise;
        let [replay, noise, train_env, eval_env] = snap.streams;
        t.replay_rng = rng::restore(seed, Purpose::Replay, replay);
        t.noise_rng = rng::restore(seed, Purpose::Noise, noise);
        t.envs
            .restore(seed, snap.progress, [train_env, eval_env], snap.episode)?;
        Ok(t)
    }

    fn assemble(setup: RunSetup<DdpgConfig>, learner: Learner) -> Result<Self, TrainError> {
        let (d, a) = (setup.robot.obs_dim(), setup.robot.act_dim());
        let cfg = &setup.cfg;
        let seed = setup.seed;
        let n_actor = learner.actor.num_params();
        let buf = Buffers {
            policy: Policy::new(&learner.actor, setup.robot.action_high()),
            adapt_ws: learner.actor.workspace(cfg.batch_size),
            next_obs: vec![0.0; d],
            next32: vec![0.0; d],
            batch: Batch::default(),
            idx: Vec::with_capacity(cfg.batch_size),
            adapt_obs: Vec::with_capacity(cfg.batch_size * d),
            adapt_norm: vec![0.0; cfg.batch_size * d],
            adapt_mu: vec![0.0; cfg.batch_size * a],
        };
        Ok(Trainer {
            perturbed: learner.state.actor.clone(),
            adaptive: vec![0.0; n_actor],
            normalizer: ObsNormalizer::new(d, cfg.obs_clip, cfg.normalize_observations),
            noise: AdaptiveParamNoise::new(&cfg.param_noise),
            memory: ReplayMemory::new(cfg.memory_limit, d, a),
            replay_rng: rng::stream(seed, Purpose::Replay),
            noise_rng: rng::stream(seed, Purpose::Noise),
            envs: RunEnvs::new(&setup)?,
            learner,
            setup,
            buf,
        })
    }

    /// The run this trainer executes.
    pub fn setup(&self) -> &RunSetup<DdpgConfig> {
        &self.setup
    }

    /// Epochs completed so far.
    pub fn epoch(&self) -> u32 {
        self.envs.epoch()
    }

    /// The online actor's parameters.
    pub fn actor_params(&self) -> &[f32] {
        &self.learner.state.actor
    }

    /// All network parameters (actor, actor target, critic, critic target), for checksums.
    pub fn learner_state(&self) -> &LearnerState {
        &self.learner.state
    }

    /// Current parameter-noise sigma.
    pub fn sigma(&self) -> f64 {
        self.noise.sigma
    }

    /// Replay transitions appended after the first `since` (for incremental checkpoints).
    pub fn replay_since(&self, since: u64) -> Batch {
        self.memory.appended_since(since)
    }

    /// A snapshot of everything but the replay memory.
    pub fn snapshot(&self) -> TrainerSnapshot {
        let [train_env, eval_env] = self.envs.streams();
        TrainerSnapshot {
            setup: self.setup.clone(),
            progress: self.envs.progress(),
            learner: self.learner.state.clone(),
            perturbed: self.perturbed.clone(),
            normalizer: self.normalizer.clone(),
            noise: self.noise.clone(),
            replay_total: self.memory.total_added(),
            streams: [
                rng::save(&self.replay_rng),
                rng::save(&self.noise_rng),
                train_env,
                eval_env,
            ],
            episode: self.envs.episode_state(),
        }
    }

    fn refresh_perturbed(&mut self) {
        let infos = self.learner.actor.params_info();
        self.noise.perturb(
            &self.learner.state.actor,
            infos,
            &mut self.perturbed,
            &mut self.noise_rng,
        );
    }

    /// One rollout step of the perturbed actor; stores the transition.
    fn rollout_step(&mut self) -> Result<(), TrainError> {
        let b = &mut self.buf;
        b.policy.act(
            &self.learner.actor,
            &self.perturbed,
            &self.normalizer,
            &self.envs.obs,
        );
        let step = self.envs.step(b.policy.env_action(), &mut b.next_obs)?;
        for (o, &x) in b.next32.iter_mut().zip(&b.next_obs) {
            *o = x as f32;
        }
        let terminal = step.terminated || (step.truncated && self.setup.cfg.timeout_terminal);
        let reward = (step.reward * self.setup.cfg.reward_scale) as f32;
        self.memory.push(
            b.policy.obs32(),
            b.policy.action(),
            reward,
            &b.next32,
            terminal,
        );
        self.normalizer.update(b.policy.obs32());
        if self.envs.advance(&step, &mut b.next_obs) {
            // A new episode, a new perturbation of the behaviour actor.
            self.refresh_perturbed();
        }
        Ok(())
    }

    /// Measures the action distance of a freshly perturbed copy on a sampled batch and
    /// adapts sigma (ddpg-spec §8).
    fn adapt_noise(&mut self) -> f64 {
        let n = self.setup.cfg.batch_size;
        let b = &mut self.buf;
        self.memory
            .sample_obs(&mut self.replay_rng, n, &mut b.idx, &mut b.adapt_obs);
        self.normalizer.normalize(&b.adapt_obs, &mut b.adapt_norm);
        let infos = self.learner.actor.params_info();
        self.noise.perturb(
            &self.learner.state.actor,
            infos,
            &mut self.adaptive,
            &mut self.noise_rng,
        );
        let mu = self.learner.actor.forward(
            &self.learner.state.actor,
            &b.adapt_norm,
            n,
            &mut b.adapt_ws,
        );
        b.adapt_mu.copy_from_slice(mu);
        let mu_tilde =
            self.learner
                .actor
                .forward(&self.adaptive, &b.adapt_norm, n, &mut b.adapt_ws);
        let distance = action_distance(&b.adapt_mu, mu_tilde);
        self.noise.adapt(distance);
        distance
    }

    fn train_step(&mut self) -> UpdateStats {
        let n = self.setup.cfg.batch_size;
        let b = &mut self.buf;
        self.memory
            .sample(&mut self.replay_rng, n, &mut b.idx, &mut b.batch);
        // Raw observations are stored; they are normalised with the current statistics.
        self.normalizer.normalize_in_place(&mut b.batch.obs0);
        self.normalizer.normalize_in_place(&mut b.batch.obs1);
        self.learner.update(&b.batch)
    }

    /// Runs one epoch (cycles of rollout and training) and its evaluation.
    pub fn run_epoch(&mut self) -> Result<EpochRecord, TrainError> {
        let cfg = self.setup.cfg.clone();
        let (mut sum, mut updates) = (UpdateStats::default(), 0usize);
        let mut last_cycle_distances = Vec::new();
        for _ in 0..cfg.cycles_per_epoch {
            if cfg.param_noise.refresh == NoiseRefresh::Cycle {
                self.refresh_perturbed();
            }
            for _ in 0..cfg.rollout_steps {
                self.rollout_step()?;
            }
            last_cycle_distances.clear();
            for i in 0..cfg.train_steps {
                if self.memory.len() >= cfg.batch_size
                    && i % cfg.param_noise.adaptation_interval == 0
                {
                    last_cycle_distances.push(self.adapt_noise());
                }
                // The sampling rule needs three entries; the original never trains on fewer.
                if self.memory.len() < 3 {
                    continue;
                }
                let s = self.train_step();
                if !(s.actor_loss.is_finite() && s.critic_loss.is_finite()) {
                    return Err(self.envs.diverged("actor or critic loss not finite"));
                }
                sum.actor_loss += s.actor_loss;
                sum.critic_loss += s.critic_loss;
                sum.q_mean += s.q_mean;
                updates += 1;
            }
        }
        if self
            .learner
            .state
            .actor
            .iter()
            .chain(&self.learner.state.critic)
            .any(|p| !p.is_finite())
        {
            return Err(self.envs.diverged("network parameter not finite"));
        }
        let (env, rng) = self.envs.eval_env();
        let eval = evaluate(
            env,
            rng,
            &self.learner.actor,
            &self.learner.state.actor,
            &self.normalizer,
            cfg.eval_episodes,
            &mut self.buf.policy,
        );
        // Means over the epoch's updates (every epoch has some: its first rollout leaves the
        // memory more than the three entries sampling needs).
        let k = updates.max(1) as f64;
        let losses = [sum.actor_loss / k, sum.critic_loss / k, sum.q_mean / k];
        let diagnostics = Diagnostics::new([
            (&PARAM_NOISE_SIGMA, self.noise.sigma),
            (
                &PARAM_NOISE_DISTANCE,
                if last_cycle_distances.is_empty() {
                    f64::NAN
                } else {
                    last_cycle_distances.iter().sum::<f64>() / last_cycle_distances.len() as f64
                },
            ),
        ]);
        Ok(self.envs.close_epoch(eval, losses, diagnostics))
    }

    /// Trains until `epochs` are complete or the sink says stop; returns the epochs done.
    pub fn train(
        &mut self,
        epochs: u32,
        sink: &mut dyn RunSink<Trainer>,
    ) -> Result<u32, TrainError> {
        self.train_to(epochs, sink)
    }
}

impl Agent for Trainer {
    type Config = DdpgConfig;
    type Snapshot = TrainerSnapshot;
    const DIAGNOSTICS: &'static [Diagnostic] = super::DIAGNOSTICS;
    const EXPORTS_POLICY: bool = true;

    fn start(setup: RunSetup<DdpgConfig>) -> Result<Self, TrainError> {
        Trainer::new(setup)
    }
    fn resume(snap: TrainerSnapshot, replay_log: &Batch) -> Result<Self, TrainError> {
        Trainer::from_snapshot(snap, replay_log)
    }
    fn snapshot_setup(snap: &mut TrainerSnapshot) -> &mut RunSetup<DdpgConfig> {
        &mut snap.setup
    }
    fn snapshot_replay_total(snap: &TrainerSnapshot) -> u64 {
        snap.replay_total
    }
    fn epochs_done(&self) -> u32 {
        self.envs.epoch()
    }
    fn next_epoch(&mut self) -> Result<EpochRecord, TrainError> {
        self.run_epoch()
    }
    fn take_snapshot(&self) -> TrainerSnapshot {
        self.snapshot()
    }
    fn replay_after(&self, since: u64) -> Batch {
        self.replay_since(since)
    }
    fn trained_policy(snap: &TrainerSnapshot) -> Option<TrainedPolicy> {
        let s = &snap.setup;
        let layout = crate::arch::layout(s.arch, s.robot, s.cfg.actor_width).ok()?;
        let mut normalizer = snap.normalizer.clone();
        normalizer.refresh();
        Some(TrainedPolicy {
            algorithm: "ddpg".into(),
            robot: s.robot,
            arch: s.arch,
            layout,
            layer_norm: s.cfg.layer_norm,
            ln_eps: s.cfg.layer_norm_eps as f32,
            params: snap.learner.actor.clone(),
            obs_norm: ObsNorm::MeanStd {
                enabled: normalizer.enabled(),
                mean: normalizer.mean().to_vec(),
                std: normalizer.std().to_vec(),
                clip: normalizer.clip(),
            },
            action_rule: ActionRule::ClipTanh,
            action_high: s.robot.action_high(),
            seed: s.seed,
            epoch: snap.progress.epoch,
            eval_episodes: s.cfg.eval_episodes,
        })
    }
    fn named_params(&self) -> Vec<(String, &[f32])> {
        let st = &self.learner.state;
        [
            ("actor", &st.actor),
            ("actor_target", &st.actor_target),
            ("critic", &st.critic),
            ("critic_target", &st.critic_target),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.as_slice()))
        .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::Arch;
    use crate::env::{Physics, Robot};

    #[test]
    fn a_snapshots_policy_replays_the_last_evaluation_bit_for_bit() {
        let cfg = DdpgConfig {
            cycles_per_epoch: 2,
            eval_episodes: 2,
            ..Default::default()
        };
        let setup = RunSetup {
            robot: Robot::HALF_CHEETAH,
            arch: Arch::COMMANDER2_CONTROLLER2,
            cfg,
            seed: 7,
            physics: Physics::default(),
        };
        let (t, p, rec) =
            crate::run::export_check::train_export_and_replay::<Trainer>(setup, 3, "ddpg");
        assert_eq!(p.epoch, 3);
        // The helper replayed the policy's own epoch's evaluation, both episodes of it.
        assert_eq!(rec.eval_lengths.len(), 2);
        // The first action is the trainer's own policy's.
        let obs: Vec<f64> = (0..Robot::HALF_CHEETAH.obs_dim())
            .map(|i| (i as f64 * 0.37).sin())
            .collect();
        let ours = p.act(&obs).unwrap();
        let actor = p.actor().unwrap();
        let mut direct = Policy::new(&actor, Robot::HALF_CHEETAH.action_high());
        let snap = t.take_snapshot();
        let mut norm = snap.normalizer.clone();
        norm.refresh();
        direct.act(&actor, t.actor_params(), &norm, &obs);
        assert_eq!(ours, direct.env_action());
    }
}
