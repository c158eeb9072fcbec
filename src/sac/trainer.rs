//! SAC's loop as Stable-Baselines3 2.9 runs it with `train_freq=1, gradient_steps=1`
//! (`OffPolicyAlgorithm.learn`): each env step acts (uniformly random actions for the first
//! `learning_starts` steps, then a draw of the policy), stores the transition, and, once more
//! than `learning_starts` steps are done, takes the gradient steps. After every
//! `steps_per_epoch` steps, `eval_episodes` deterministic episodes (the mean's tanh) on a
//! separate env, as the study evaluates.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::learner::{SacLearner, SacState, SacStats};
use super::{ENT_COEF, SacConfig};
use crate::nn::{Actor, ActorWorkspace, ValueNet, gaussian_means, torch_init_params};
use crate::run::envs::{EpisodeState, Progress, RunEnvs};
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
    /// Epochs completed and training env steps done.
    pub progress: Progress,
    /// Networks, targets, entropy coefficient, optimisers.
    pub learner: SacState,
    /// Replay entries ever appended.
    pub replay_total: u64,
    /// Random stream positions: replay, exploration, update, train env, eval env.
    pub streams: [StreamPos; 5],
    /// The training episode in progress and the clock.
    pub episode: EpisodeState,
}

/// One SAC run's complete mutable state.
pub struct SacTrainer {
    setup: RunSetup<SacConfig>,
    learner: SacLearner,
    memory: ReplayMemory,
    replay_rng: ChaCha8Rng,
    explore_rng: ChaCha8Rng,
    update_rng: ChaCha8Rng,
    envs: RunEnvs,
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
        t.envs.reset();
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
        let (d, a) = (setup.robot.obs_dim(), setup.robot.act_dim());
        let memory =
            ReplayMemory::resume(setup.cfg.buffer_size, d, a, replay_log, snap.replay_total)?;
        let learner = SacLearner::from_state(actor, critic, snap.learner, &setup.cfg);
        let mut t = Self::assemble(setup, learner)?;
        let seed = t.setup.seed;
        t.memory = memory;
        let [replay, explore, update, train_env, eval_env] = snap.streams;
        t.replay_rng = rng::restore(seed, Purpose::Replay, replay);
        t.explore_rng = rng::restore(seed, Purpose::Noise, explore);
        t.update_rng = rng::restore(seed, Purpose::Update, update);
        t.envs
            .restore(seed, snap.progress, [train_env, eval_env], snap.episode)?;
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
            envs: RunEnvs::new(&setup)?,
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

    /// One env step: act, store the transition, reset at an episode's end.
    fn rollout_step(&mut self) -> Result<(), TrainError> {
        let cfg = &self.setup.cfg;
        let b = &mut self.act;
        if self.envs.total_steps() < cfg.learning_starts as u64 {
            // SB3 samples the action space uniformly before learning starts.
            for (x, e) in b.action.iter_mut().zip(&mut b.env_action) {
                *x = self.explore_rng.random_range(-1.0f32..=1.0);
                *e = f64::from(*x) * b.high;
            }
            for (o, &x) in b.obs32.iter_mut().zip(&self.envs.obs) {
                *o = x as f32;
            }
        } else {
            let l = &self.learner;
            b.act(
                &l.actor,
                &l.state.actor,
                &self.envs.obs,
                Some(&mut self.explore_rng),
            );
        }
        let step = self.envs.step(&b.env_action, &mut b.next_obs)?;
        for (o, &x) in b.next32.iter_mut().zip(&b.next_obs) {
            *o = x as f32;
        }
        let terminal = step.terminated || (step.truncated && cfg.timeout_terminal);
        self.memory
            .push(&b.obs32, &b.action, step.reward as f32, &b.next32, terminal);
        self.envs.advance(&step, &mut b.next_obs);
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
            if self.envs.total_steps() > cfg.learning_starts as u64 {
                for _ in 0..cfg.gradient_steps {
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
        }
        let st = &self.learner.state;
        if st
            .actor
            .iter()
            .chain(st.critics.iter().flatten())
            .any(|p| !p.is_finite())
            || !st.log_ent_coef.is_finite()
        {
            return Err(self.envs.diverged("network parameter not finite"));
        }
        // Deterministic episodes (the mean's tanh) of the current actor on the evaluation env.
        let (l, b) = (&self.learner, &mut self.act);
        let (env, rng) = self.envs.eval_env();
        let eval = run_episodes(env, rng, cfg.eval_episodes, |obs, action| {
            b.act(&l.actor, &l.state.actor, obs, None);
            action.copy_from_slice(&b.env_action);
        });
        let k = updates.max(1) as f64;
        let nan_if_none = |x: f64| if updates == 0 { f64::NAN } else { x / k };
        let ent_coef = self.learner.ent_coef();
        Ok(self.envs.close_epoch(
            eval,
            [
                nan_if_none(sum.actor_loss),
                nan_if_none(sum.critic_loss),
                nan_if_none(sum.q_mean),
            ],
            Diagnostics::new([(&ENT_COEF, ent_coef)]),
        ))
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
        self.envs.epoch()
    }
    fn next_epoch(&mut self) -> Result<EpochRecord, TrainError> {
        self.run_epoch()
    }
    fn take_snapshot(&self) -> SacSnapshot {
        let [train_env, eval_env] = self.envs.streams();
        SacSnapshot {
            setup: self.setup.clone(),
            progress: self.envs.progress(),
            learner: self.learner.state.clone(),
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
            epoch: snap.progress.epoch,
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
