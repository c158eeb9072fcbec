//! SAC's loop as Stable-Baselines3 2.9 runs it with `train_freq=1, gradient_steps=1`
//! (`OffPolicyAlgorithm.learn`): each env step acts (uniformly random actions for the first
//! `learning_starts` steps, then a draw of the policy), stores the transition, and, once more
//! than `learning_starts` steps are done, takes the gradient steps. After every
//! `steps_per_epoch` steps, `eval_episodes` deterministic episodes (the mean's tanh) on a
//! separate env, as the study evaluates.

use std::time::Instant;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::learner::{SacLearner, SacState, SacStats};
use super::{ENT_COEF, SacConfig};
use crate::env::{Env, EnvState, make_env_with};
use crate::nn::{Actor, ActorWorkspace, ValueNet, gaussian_means, torch_init_params};
use crate::run::eval::run_episodes;
use crate::run::memory::{Batch, ReplayMemory};
use crate::run::rng::{self, Purpose, StreamPos};
use crate::run::{
    ActionRule, Agent, Diagnostic, Diagnostics, EpochRecord, ObsNorm, RunSetup, TrainError,
    TrainedPolicy,
};

/// Everything but the replay memory needed to continue a SAC run bit-identically.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SacSnapshot {
    /// The run this belongs to.
    pub setup: RunSetup<SacConfig>,
    /// Epochs completed.
    pub epoch: u32,
    /// Training env steps done.
    pub total_steps: u64,
    /// Networks, targets, entropy coefficient, optimisers.
    pub learner: SacState,
    /// Replay entries ever appended.
    pub replay_total: u64,
    /// Random stream positions: replay, exploration, update, train env, eval env.
    pub streams: [StreamPos; 5],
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

/// One SAC run's complete mutable state.
pub struct SacTrainer {
    setup: RunSetup<SacConfig>,
    learner: SacLearner,
    memory: ReplayMemory,
    replay_rng: ChaCha8Rng,
    explore_rng: ChaCha8Rng,
    update_rng: ChaCha8Rng,
    train_env_rng: ChaCha8Rng,
    eval_env_rng: ChaCha8Rng,
    env: Box<dyn Env>,
    eval_env: Box<dyn Env>,
    obs: Vec<f64>,
    episode: (f64, u32),
    episodes_done: (u32, f64),
    epoch: u32,
    total_steps: u64,
    wall_before: f64,
    started: Instant,
    act: Acting,
    batch: Batch,
    idx: Vec<usize>,
}

/// The buffers of one observation -> action step.
struct Acting {
    ws: ActorWorkspace,
    obs32: Vec<f32>,
    action: Vec<f32>,
    env_action: Vec<f64>,
    next_obs: Vec<f64>,
    next32: Vec<f32>,
    high: f64,
}

impl Acting {
    /// The action at `obs`: a squashed draw (`rng` given), in [-1, 1] into `action` and scaled
    /// to the robot's bound into `env_action`; or (evaluation) the mean's tanh, scaled, into
    /// `env_action` ([`ActionRule::TanhMean`]).
    fn act(&mut self, actor: &Actor, params: &[f32], obs: &[f64], rng: Option<&mut ChaCha8Rng>) {
        for (o, &x) in self.obs32.iter_mut().zip(obs) {
            *o = x as f32;
        }
        let a = self.action.len();
        let head = actor.forward(params, &self.obs32, 1, &mut self.ws);
        let (mean, log_std) = head.split_at(a);
        match rng {
            Some(rng) => {
                let noise: Vec<f64> = (0..a).map(|_| rng.sample(StandardNormal)).collect();
                let head64: Vec<f64> = mean.iter().chain(log_std).map(|&x| x.into()).collect();
                let d = super::squashed::draw(&head64, &noise, a);
                for (o, &x) in self.action.iter_mut().zip(&d.actions) {
                    *o = x as f32;
                }
            }
            None => {
                // Evaluation: the rule a SAC policy file names, so a replay of the file
                // computes the same action (`action` is left as it was: only rollouts read it).
                ActionRule::TanhMean.apply(mean, self.high, &mut self.env_action);
                return;
            }
        }
        for (e, &x) in self.env_action.iter_mut().zip(&self.action) {
            *e = f64::from(x) * self.high;
        }
    }
}

fn networks(setup: &RunSetup<SacConfig>) -> Result<(Actor, ValueNet), TrainError> {
    let cfg = &setup.cfg;
    let layout = crate::arch::layout(setup.arch, setup.robot, cfg.actor_width)
        .map_err(|e| TrainError::Layout(e.to_string()))?
        .gaussian();
    let eps = cfg.layer_norm_eps as f32;
    let actor = Actor::new(layout, cfg.layer_norm, eps);
    let w = cfg.critic_width;
    let critic = ValueNet::new(
        "qf",
        setup.robot.obs_dim() + setup.robot.act_dim(),
        &[w, w],
        cfg.layer_norm,
        eps,
    );
    Ok((actor, critic))
}

impl SacTrainer {
    /// A fresh run: initial weights (PyTorch's initialiser) from the run seed, the critic
    /// targets equal to the critics, the training env reset.
    pub fn new(setup: RunSetup<SacConfig>) -> Result<Self, TrainError> {
        let (actor, critic) = networks(&setup)?;
        let mut init = rng::stream(setup.seed, Purpose::Init);
        let actor_params = torch_init_params(actor.params_info(), &mut init);
        let critics = (0..setup.cfg.n_critics)
            .map(|_| critic.init_params(&mut init))
            .collect();
        let learner = SacLearner::new(actor, critic, actor_params, critics, &setup.cfg);
        let mut t = Self::assemble(setup, learner)?;
        let mut obs = std::mem::take(&mut t.obs);
        t.env.reset(&mut t.train_env_rng, &mut obs);
        t.obs = obs;
        Ok(t)
    }

    /// Continues a run from a snapshot and the replay log it covers.
    pub fn from_snapshot(snap: SacSnapshot, replay_log: &Batch) -> Result<Self, TrainError> {
        let setup = snap.setup.clone();
        let (actor, critic) = networks(&setup)?;
        if snap.learner.actor.len() != actor.num_params()
            || snap
                .learner
                .critics
                .iter()
                .any(|c| c.len() != critic.num_params())
        {
            return Err(TrainError::Snapshot(
                "parameter counts differ from the architecture".into(),
            ));
        }
        let cap = setup.cfg.buffer_size;
        if replay_log.rewards.len() as u64 != snap.replay_total.min(cap as u64) {
            return Err(TrainError::Snapshot(format!(
                "replay log holds {} transitions, snapshot expects {}",
                replay_log.rewards.len(),
                snap.replay_total
            )));
        }
        let learner = SacLearner::from_state(actor, critic, snap.learner, &setup.cfg);
        let mut t = Self::assemble(setup, learner)?;
        let (seed, d, a) = (
            t.setup.seed,
            t.setup.robot.obs_dim(),
            t.setup.robot.act_dim(),
        );
        t.memory = ReplayMemory::from_log(cap, d, a, replay_log, snap.replay_total);
        let s = snap.streams;
        t.replay_rng = rng::restore(seed, Purpose::Replay, s[0]);
        t.explore_rng = rng::restore(seed, Purpose::Noise, s[1]);
        t.update_rng = rng::restore(seed, Purpose::Update, s[2]);
        t.train_env_rng = rng::restore(seed, Purpose::TrainEnv, s[3]);
        t.eval_env_rng = rng::restore(seed, Purpose::EvalEnv, s[4]);
        t.env.restore_state(&snap.train_env)?;
        t.obs = snap.obs;
        t.episode = snap.episode;
        t.episodes_done = snap.episodes_done;
        t.epoch = snap.epoch;
        t.total_steps = snap.total_steps;
        t.wall_before = snap.wall_s;
        Ok(t)
    }

    fn assemble(setup: RunSetup<SacConfig>, learner: SacLearner) -> Result<Self, TrainError> {
        let (d, a) = (setup.robot.obs_dim(), setup.robot.act_dim());
        let seed = setup.seed;
        let act = Acting {
            ws: learner.actor.workspace(1),
            obs32: vec![0.0; d],
            action: vec![0.0; a],
            env_action: vec![0.0; a],
            next_obs: vec![0.0; d],
            next32: vec![0.0; d],
            high: setup.robot.action_high(),
        };
        Ok(SacTrainer {
            memory: ReplayMemory::new(setup.cfg.buffer_size, d, a),
            replay_rng: rng::stream(seed, Purpose::Replay),
            explore_rng: rng::stream(seed, Purpose::Noise),
            update_rng: rng::stream(seed, Purpose::Update),
            train_env_rng: rng::stream(seed, Purpose::TrainEnv),
            eval_env_rng: rng::stream(seed, Purpose::EvalEnv),
            env: Box::new(make_env_with(setup.robot, None, &setup.physics)?),
            eval_env: Box::new(make_env_with(setup.robot, None, &setup.physics)?),
            obs: vec![0.0; d],
            episode: (0.0, 0),
            episodes_done: (0, 0.0),
            epoch: 0,
            total_steps: 0,
            wall_before: 0.0,
            started: Instant::now(),
            act,
            batch: Batch::default(),
            idx: Vec::with_capacity(setup.cfg.batch_size),
            learner,
            setup,
        })
    }

    /// The run this trainer executes.
    pub fn setup(&self) -> &RunSetup<SacConfig> {
        &self.setup
    }

    /// The learner's parameters and optimisers.
    pub fn state(&self) -> &SacState {
        &self.learner.state
    }

    fn wall_s(&self) -> f64 {
        self.wall_before + self.started.elapsed().as_secs_f64()
    }

    fn diverged(&self, reason: &str) -> TrainError {
        TrainError::Diverged {
            epoch: self.epoch + 1,
            reason: reason.to_string(),
        }
    }

    /// One env step: act, store the transition, reset at an episode's end.
    fn rollout_step(&mut self) -> Result<(), TrainError> {
        let cfg = &self.setup.cfg;
        let b = &mut self.act;
        if self.total_steps < cfg.learning_starts as u64 {
            // SB3 samples the action space uniformly before learning starts.
            for (x, e) in b.action.iter_mut().zip(&mut b.env_action) {
                *x = self.explore_rng.random_range(-1.0f32..=1.0);
                *e = f64::from(*x) * b.high;
            }
            for (o, &x) in b.obs32.iter_mut().zip(&self.obs) {
                *o = x as f32;
            }
        } else {
            let l = &self.learner;
            b.act(
                &l.actor,
                &l.state.actor,
                &self.obs,
                Some(&mut self.explore_rng),
            );
        }
        let step = self.env.step(&b.env_action, &mut b.next_obs);
        if !step.reward.is_finite() || b.next_obs.iter().any(|x| !x.is_finite()) {
            return Err(self.diverged("observation or reward not finite"));
        }
        for (o, &x) in b.next32.iter_mut().zip(&b.next_obs) {
            *o = x as f32;
        }
        let terminal = step.terminated || (step.truncated && cfg.timeout_terminal);
        self.memory
            .push(&b.obs32, &b.action, step.reward as f32, &b.next32, terminal);
        std::mem::swap(&mut self.obs, &mut b.next_obs);
        self.episode.0 += step.reward;
        self.episode.1 += 1;
        self.total_steps += 1;
        if step.terminated || step.truncated {
            self.episodes_done.0 += 1;
            self.episodes_done.1 += self.episode.0;
            self.episode = (0.0, 0);
            let mut obs = std::mem::take(&mut self.obs);
            self.env.reset(&mut self.train_env_rng, &mut obs);
            self.obs = obs;
        }
        Ok(())
    }

    fn train_step(&mut self) -> SacStats {
        let n = self.setup.cfg.batch_size;
        self.memory
            .sample_uniform(&mut self.replay_rng, n, &mut self.idx, &mut self.batch);
        self.learner.update(&self.batch, &mut self.update_rng)
    }

    /// Runs one epoch (env steps and gradient steps) and its evaluation.
    pub fn run_epoch(&mut self) -> Result<EpochRecord, TrainError> {
        let cfg = self.setup.cfg.clone();
        let (mut sum, mut updates) = (SacStats::default(), 0usize);
        for _ in 0..cfg.steps_per_epoch {
            self.rollout_step()?;
            if self.total_steps > cfg.learning_starts as u64 {
                for _ in 0..cfg.gradient_steps {
                    let s = self.train_step();
                    if !(s.actor_loss.is_finite() && s.critic_loss.is_finite()) {
                        return Err(self.diverged("actor or critic loss not finite"));
                    }
                    sum.actor_loss += s.actor_loss;
                    sum.critic_loss += s.critic_loss;
                    sum.q_mean += s.q_mean;
                    updates += 1;
                }
            }
        }
        let st = &self.learner.state;
        if st
            .actor
            .iter()
            .chain(st.critics.iter().flatten())
            .any(|p| !p.is_finite())
            || !st.log_ent_coef.is_finite()
        {
            return Err(self.diverged("network parameter not finite"));
        }
        let (returns, lengths) = self.evaluate(cfg.eval_episodes);
        self.epoch += 1;
        let k = updates.max(1) as f64;
        let nan_if_none = |x: f64| if updates == 0 { f64::NAN } else { x / k };
        let (episodes, return_sum) = self.episodes_done;
        Ok(EpochRecord {
            epoch: self.epoch,
            step: self.total_steps,
            eval_return: returns.iter().sum::<f64>() / returns.len().max(1) as f64,
            eval_returns: returns,
            eval_lengths: lengths,
            rollout_return: if episodes == 0 {
                f64::NAN
            } else {
                return_sum / f64::from(episodes)
            },
            rollout_episodes: episodes,
            actor_loss: nan_if_none(sum.actor_loss),
            critic_loss: nan_if_none(sum.critic_loss),
            q_mean: nan_if_none(sum.q_mean),
            diagnostics: Diagnostics::new([(&ENT_COEF, self.learner.ent_coef())]),
            wall_s: self.wall_s(),
        })
    }

    /// Deterministic episodes (the mean's tanh) of the current actor on the evaluation env.
    fn evaluate(&mut self, episodes: usize) -> (Vec<f64>, Vec<u32>) {
        let (l, b) = (&self.learner, &mut self.act);
        let r = run_episodes(
            self.eval_env.as_mut(),
            &mut self.eval_env_rng,
            episodes,
            |obs, action| {
                b.act(&l.actor, &l.state.actor, obs, None);
                action.copy_from_slice(&b.env_action);
            },
        );
        (r.returns, r.lengths)
    }
}

impl Agent for SacTrainer {
    type Config = SacConfig;
    type Snapshot = SacSnapshot;
    const DIAGNOSTICS: &'static [Diagnostic] = super::DIAGNOSTICS;

    fn start(setup: RunSetup<SacConfig>) -> Result<Self, TrainError> {
        SacTrainer::new(setup)
    }
    fn resume(snap: SacSnapshot, replay_log: &Batch) -> Result<Self, TrainError> {
        SacTrainer::from_snapshot(snap, replay_log)
    }
    fn snapshot_setup(snap: &mut SacSnapshot) -> &mut RunSetup<SacConfig> {
        &mut snap.setup
    }
    fn snapshot_replay_total(snap: &SacSnapshot) -> u64 {
        snap.replay_total
    }
    fn epochs_done(&self) -> u32 {
        self.epoch
    }
    fn next_epoch(&mut self) -> Result<EpochRecord, TrainError> {
        self.run_epoch()
    }
    fn take_snapshot(&self) -> SacSnapshot {
        SacSnapshot {
            setup: self.setup.clone(),
            epoch: self.epoch,
            total_steps: self.total_steps,
            learner: self.learner.state.clone(),
            replay_total: self.memory.total_added(),
            streams: [
                rng::save(&self.replay_rng),
                rng::save(&self.explore_rng),
                rng::save(&self.update_rng),
                rng::save(&self.train_env_rng),
                rng::save(&self.eval_env_rng),
            ],
            train_env: self.env.save_state(),
            obs: self.obs.clone(),
            episode: self.episode,
            episodes_done: self.episodes_done,
            wall_s: self.wall_s(),
        }
    }
    fn replay_after(&self, since: u64) -> Batch {
        self.memory.appended_since(since)
    }
    const EXPORTS_POLICY: bool = true;
    /// The Gaussian head's means (the log-std outputs are left out: evaluation does not use
    /// them), read raw, through tanh and scaled: the policy of SAC's deterministic evaluation.
    fn trained_policy(snap: &SacSnapshot) -> Option<TrainedPolicy> {
        let s = &snap.setup;
        let (gaussian, _) = networks(s).ok()?;
        let layout = crate::arch::layout(s.arch, s.robot, s.cfg.actor_width)
            .ok()?
            .means();
        let eps = s.cfg.layer_norm_eps as f32;
        let means = Actor::new(layout.clone(), s.cfg.layer_norm, eps);
        let params = gaussian_means(
            gaussian.params_info(),
            means.params_info(),
            &snap.learner.actor,
        )
        .ok()?;
        Some(TrainedPolicy {
            algorithm: "sac".into(),
            robot: s.robot,
            arch: s.arch,
            layout,
            layer_norm: s.cfg.layer_norm,
            ln_eps: eps,
            params,
            obs_norm: ObsNorm::Raw,
            action_rule: ActionRule::TanhMean,
            action_high: s.robot.action_high(),
            seed: s.seed,
            epoch: snap.epoch,
            eval_episodes: s.cfg.eval_episodes,
        })
    }
    fn named_params(&self) -> Vec<(String, &[f32])> {
        let st = &self.learner.state;
        let mut v = vec![("actor".to_string(), st.actor.as_slice())];
        for (i, (c, t)) in st.critics.iter().zip(&st.critic_targets).enumerate() {
            v.push((format!("critic_{i}"), c.as_slice()));
            v.push((format!("critic_{i}_target"), t.as_slice()));
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::Arch;
    use crate::env::{Physics, Robot};

    #[test]
    fn a_snapshots_policy_replays_the_last_evaluation_bit_for_bit() {
        let cfg = SacConfig {
            learning_starts: 150,
            batch_size: 32,
            actor_width: 32,
            critic_width: 32,
            steps_per_epoch: 200,
            eval_episodes: 1,
            ..Default::default()
        };
        for arch in [Arch::BASELINE, Arch::COMMANDER2_CONTROLLER2] {
            let setup = RunSetup {
                robot: Robot::HALF_CHEETAH,
                arch,
                cfg: cfg.clone(),
                seed: 7,
                physics: Physics::default(),
            };
            let (mut t, p, _) = crate::run::export_check::train_export_and_replay::<SacTrainer>(
                setup,
                2,
                &format!("{arch:?}"),
            );
            // The means only: the output layers lose their log-std half.
            assert!(p.params.len() < t.learner.state.actor.len());
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            // On any observation, the file's action is the trainer's evaluation's.
            let obs: Vec<f64> = (0..Robot::HALF_CHEETAH.obs_dim())
                .map(|i| (i as f64 * 0.37).sin() * 3.0)
                .collect();
            let ours = p.act(&obs).unwrap();
            let l = &t.learner;
            t.act.act(&l.actor, &l.state.actor, &obs, None);
            assert_eq!(bits(&ours), bits(&t.act.env_action));
            assert!(ours.iter().any(|a| a.abs() > 1e-3), "a trivial action");
        }
    }
}
