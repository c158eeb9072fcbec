//! PPO's loop as Stable-Baselines3 2.9 runs it with one env under `VecNormalize`
//! (`OnPolicyAlgorithm.collect_rollouts`): each env step draws an action from the Gaussian,
//! steps the env with it clipped to the robot's bound, normalises the reward (and, at a time
//! limit, adds gamma V of the final observation), and after `n_steps` steps computes GAE and
//! updates. After every `steps_per_epoch` steps, `eval_episodes` deterministic episodes (the
//! mean) on a separate env, with the training statistics of the normaliser.

use std::time::Instant;

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::learner::{PpoLearner, PpoState, PpoStats, Rollout, gae};
use super::normalize::{self, VecNormalize};
use super::{ACTION_STD, PpoConfig};
use crate::env::{Env, EnvState, make_env_with};
use crate::nn::{Actor, ActorOutput, ActorWorkspace, ValueNet, ValueWorkspace, torch_init_params};
use crate::run::eval::run_episodes;
use crate::run::memory::Batch;
use crate::run::rng::{self, Purpose, StreamPos};
use crate::run::{
    ActionRule, Agent, Diagnostic, Diagnostics, EpochRecord, ObsNorm, RunSetup, TrainError,
    TrainedPolicy,
};

/// Everything needed to continue a PPO run bit-identically (it keeps no replay memory: the
/// rollout in progress is part of the snapshot).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PpoSnapshot {
    /// The run this belongs to.
    pub setup: RunSetup<PpoConfig>,
    /// Epochs completed.
    pub epoch: u32,
    /// Training env steps done.
    pub total_steps: u64,
    /// Networks, log-stds, optimisers.
    pub learner: PpoState,
    /// Observation and return statistics.
    pub normalizer: VecNormalize,
    /// The rollout collected since the last update.
    pub rollout: Rollout,
    /// Random stream positions: minibatches, actions, train env, eval env.
    pub streams: [StreamPos; 4],
    /// Physics of the training env mid-episode.
    pub train_env: EnvState,
    /// The current raw training observation.
    pub obs: Vec<f64>,
    /// Whether it begins an episode.
    pub episode_start: bool,
    /// Return and length of the running training episode.
    pub episode: (f64, u32),
    /// Finished training episodes and the sum of their returns.
    pub episodes_done: (u32, f64),
    /// Wall seconds spent before this snapshot.
    pub wall_s: f64,
}

/// One PPO run's complete mutable state.
pub struct PpoTrainer {
    setup: RunSetup<PpoConfig>,
    learner: PpoLearner,
    normalizer: VecNormalize,
    rollout: Rollout,
    minibatch_rng: ChaCha8Rng,
    action_rng: ChaCha8Rng,
    train_env_rng: ChaCha8Rng,
    eval_env_rng: ChaCha8Rng,
    env: Box<dyn Env>,
    eval_env: Box<dyn Env>,
    obs: Vec<f64>,
    episode_start: bool,
    episode: (f64, u32),
    episodes_done: (u32, f64),
    epoch: u32,
    total_steps: u64,
    wall_before: f64,
    started: Instant,
    bufs: Bufs,
}

/// Per-step buffers.
struct Bufs {
    actor_ws: ActorWorkspace,
    value_ws: ValueWorkspace,
    norm: Vec<f32>,
    action: Vec<f32>,
    env_action: Vec<f64>,
    next_obs: Vec<f64>,
    high: f64,
}

/// The actor's layer-norm epsilon (unused: PPO's networks have no layer norm, as SB3's).
const ACTOR_LN_EPS: f32 = 1e-5;

fn networks(setup: &RunSetup<PpoConfig>) -> Result<(Actor, ValueNet), TrainError> {
    let cfg = &setup.cfg;
    let mut layout = crate::arch::layout(setup.arch, setup.robot, cfg.actor_width)
        .map_err(|e| TrainError::Layout(e.to_string()))?;
    layout.output = ActorOutput::Linear;
    let actor = Actor::new(layout, false, ACTOR_LN_EPS);
    let w = cfg.value_width;
    let value = ValueNet::new("vf", setup.robot.obs_dim(), &[w, w], false, 1e-5);
    Ok((actor, value))
}

impl PpoTrainer {
    /// A fresh run: weights by PyTorch's initialiser (`ortho_init=False`) from the run seed,
    /// the training env reset and its first observation counted by the normaliser.
    pub fn new(setup: RunSetup<PpoConfig>) -> Result<Self, TrainError> {
        let (actor, value) = networks(&setup)?;
        let mut init = rng::stream(setup.seed, Purpose::Init);
        let actor_params = torch_init_params(actor.params_info(), &mut init);
        let value_params = value.init_params(&mut init);
        let learner = PpoLearner::new(actor, value, actor_params, value_params, &setup.cfg);
        let mut t = Self::assemble(setup, learner)?;
        let mut obs = std::mem::take(&mut t.obs);
        t.env.reset(&mut t.train_env_rng, &mut obs);
        t.normalizer.observe(&obs);
        t.obs = obs;
        Ok(t)
    }

    /// Continues a run from a snapshot.
    pub fn from_snapshot(snap: PpoSnapshot) -> Result<Self, TrainError> {
        let setup = snap.setup.clone();
        let (actor, value) = networks(&setup)?;
        if snap.learner.actor.len() != actor.num_params()
            || snap.learner.value.len() != value.num_params()
        {
            return Err(TrainError::Snapshot(
                "parameter counts differ from the architecture".into(),
            ));
        }
        let learner = PpoLearner::from_state(actor, value, snap.learner, &setup.cfg);
        let mut t = Self::assemble(setup, learner)?;
        let seed = t.setup.seed;
        let s = snap.streams;
        t.minibatch_rng = rng::restore(seed, Purpose::Replay, s[0]);
        t.action_rng = rng::restore(seed, Purpose::Noise, s[1]);
        t.train_env_rng = rng::restore(seed, Purpose::TrainEnv, s[2]);
        t.eval_env_rng = rng::restore(seed, Purpose::EvalEnv, s[3]);
        t.env.restore_state(&snap.train_env)?;
        t.normalizer = snap.normalizer;
        t.rollout = snap.rollout;
        t.obs = snap.obs;
        t.episode_start = snap.episode_start;
        t.episode = snap.episode;
        t.episodes_done = snap.episodes_done;
        t.epoch = snap.epoch;
        t.total_steps = snap.total_steps;
        t.wall_before = snap.wall_s;
        Ok(t)
    }

    fn assemble(setup: RunSetup<PpoConfig>, learner: PpoLearner) -> Result<Self, TrainError> {
        let (d, a) = (setup.robot.obs_dim(), setup.robot.act_dim());
        let (seed, cfg) = (setup.seed, &setup.cfg);
        let bufs = Bufs {
            actor_ws: learner.actor.workspace(1),
            value_ws: learner.value.workspace(1),
            norm: vec![0.0; d],
            action: vec![0.0; a],
            env_action: vec![0.0; a],
            next_obs: vec![0.0; d],
            high: setup.robot.action_high(),
        };
        Ok(PpoTrainer {
            normalizer: VecNormalize::new(
                d,
                cfg.normalize_observations,
                cfg.normalize_rewards,
                cfg.gamma,
                cfg.normalize_clip,
            ),
            rollout: Rollout::default(),
            minibatch_rng: rng::stream(seed, Purpose::Replay),
            action_rng: rng::stream(seed, Purpose::Noise),
            train_env_rng: rng::stream(seed, Purpose::TrainEnv),
            eval_env_rng: rng::stream(seed, Purpose::EvalEnv),
            env: Box::new(make_env_with(setup.robot, None, &setup.physics)?),
            eval_env: Box::new(make_env_with(setup.robot, None, &setup.physics)?),
            obs: vec![0.0; d],
            episode_start: true,
            episode: (0.0, 0),
            episodes_done: (0, 0.0),
            epoch: 0,
            total_steps: 0,
            wall_before: 0.0,
            started: Instant::now(),
            bufs,
            learner,
            setup,
        })
    }

    /// The run this trainer executes.
    pub fn setup(&self) -> &RunSetup<PpoConfig> {
        &self.setup
    }

    /// The learner's parameters and optimisers.
    pub fn state(&self) -> &PpoState {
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

    /// V of the raw observation `obs`, normalised with the current statistics.
    fn value_of(&mut self, obs: &[f64]) -> f64 {
        let b = &mut self.bufs;
        self.normalizer.normalize_obs(obs, &mut b.norm);
        let l = &self.learner;
        f64::from(l.value.forward(&l.state.value, &b.norm, 1, &mut b.value_ws)[0])
    }

    /// One env step of the stochastic policy into the rollout; an update when it is full.
    fn rollout_step(&mut self) -> Result<Option<PpoStats>, TrainError> {
        let cfg = self.setup.cfg.clone();
        let obs = std::mem::take(&mut self.obs);
        let value = self.value_of(&obs);
        self.obs = obs;
        let b = &mut self.bufs;
        let l = &self.learner;
        let mean = l.actor.forward(&l.state.actor, &b.norm, 1, &mut b.actor_ws);
        for ((x, &m), &ls) in b.action.iter_mut().zip(mean).zip(&l.state.log_std) {
            let eps: f64 = StandardNormal.sample(&mut self.action_rng);
            *x = (f64::from(m) + f64::from(ls).exp() * eps) as f32;
        }
        let log_prob = PpoLearner::log_prob(mean, &l.state.log_std, &b.action);
        for (e, &x) in b.env_action.iter_mut().zip(&b.action) {
            *e = f64::from(x).clamp(-b.high, b.high);
        }
        let step = self.env.step(&b.env_action, &mut b.next_obs);
        if !step.reward.is_finite() || b.next_obs.iter().any(|x| !x.is_finite()) {
            return Err(self.diverged("observation or reward not finite"));
        }
        let done = step.terminated || step.truncated;
        let r = &mut self.rollout;
        r.obs.extend_from_slice(&b.norm);
        r.actions.extend_from_slice(&b.action);
        r.log_probs.push(log_prob);
        r.values.push(value);
        r.episode_starts.push(self.episode_start);
        let mut reward = self.normalizer.reward(step.reward, done);
        self.episode.0 += step.reward;
        self.episode.1 += 1;
        self.total_steps += 1;
        if done {
            let terminal = std::mem::take(&mut self.bufs.next_obs);
            self.env.reset(&mut self.train_env_rng, &mut self.obs);
            self.normalizer.observe(&self.obs);
            if step.truncated && !step.terminated {
                // SB3 bootstraps a time limit from V(final observation), normalised after
                // the statistics took in the reset one.
                reward += cfg.gamma * self.value_of(&terminal);
            }
            self.bufs.next_obs = terminal;
            self.episodes_done.0 += 1;
            self.episodes_done.1 += self.episode.0;
            self.episode = (0.0, 0);
        } else {
            self.normalizer.observe(&self.bufs.next_obs);
            std::mem::swap(&mut self.obs, &mut self.bufs.next_obs);
        }
        self.rollout.rewards.push(reward);
        self.episode_start = done;
        if self.rollout.len() < cfg.n_steps {
            return Ok(None);
        }
        let obs = std::mem::take(&mut self.obs);
        let last_value = self.value_of(&obs);
        self.obs = obs;
        let rollout = std::mem::take(&mut self.rollout);
        let (adv, ret) = gae(
            &rollout,
            last_value,
            self.episode_start,
            cfg.gamma,
            cfg.gae_lambda,
        );
        Ok(Some(self.learner.update(
            &rollout,
            &adv,
            &ret,
            &mut self.minibatch_rng,
        )))
    }

    /// Runs one epoch (env steps and the updates they complete) and its evaluation.
    pub fn run_epoch(&mut self) -> Result<EpochRecord, TrainError> {
        let cfg = self.setup.cfg.clone();
        let mut sum = PpoStats::default();
        let mut updates = 0usize;
        for _ in 0..cfg.steps_per_epoch {
            if let Some(s) = self.rollout_step()? {
                if !(s.policy_loss.is_finite() && s.value_loss.is_finite()) {
                    return Err(self.diverged("policy or value loss not finite"));
                }
                sum.policy_loss += s.policy_loss;
                sum.value_loss += s.value_loss;
                sum.value_mean += s.value_mean;
                updates += 1;
            }
        }
        let st = &self.learner.state;
        if st
            .actor
            .iter()
            .chain(&st.log_std)
            .chain(&st.value)
            .any(|p| !p.is_finite())
        {
            return Err(self.diverged("network parameter not finite"));
        }
        let (returns, lengths) = self.evaluate(cfg.eval_episodes);
        self.epoch += 1;
        let per = |x: f64| {
            if updates == 0 {
                f64::NAN
            } else {
                x / updates as f64
            }
        };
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
            // The clipped surrogate, the value loss and mean V of the updates in the epoch.
            actor_loss: per(sum.policy_loss),
            critic_loss: per(sum.value_loss),
            q_mean: per(sum.value_mean),
            diagnostics: Diagnostics::new([(&ACTION_STD, self.learner.action_std())]),
            wall_s: self.wall_s(),
        })
    }

    /// Deterministic episodes (the mean, clipped) with the training statistics, not updated.
    fn evaluate(&mut self, episodes: usize) -> (Vec<f64>, Vec<u32>) {
        let (l, b, norm) = (&self.learner, &mut self.bufs, &self.normalizer);
        let r = run_episodes(
            self.eval_env.as_mut(),
            &mut self.eval_env_rng,
            episodes,
            |obs, action| {
                norm.normalize_obs(obs, &mut b.norm);
                let mean = l.actor.forward(&l.state.actor, &b.norm, 1, &mut b.actor_ws);
                // The rule a PPO policy file names, so a replay of the file acts the same.
                ActionRule::ClipMean.apply(mean, b.high, action);
            },
        );
        (r.returns, r.lengths)
    }
}

impl Agent for PpoTrainer {
    type Config = PpoConfig;
    type Snapshot = PpoSnapshot;
    const DIAGNOSTICS: &'static [Diagnostic] = super::DIAGNOSTICS;

    fn start(setup: RunSetup<PpoConfig>) -> Result<Self, TrainError> {
        PpoTrainer::new(setup)
    }
    fn resume(snap: PpoSnapshot, _replay_log: &Batch) -> Result<Self, TrainError> {
        PpoTrainer::from_snapshot(snap)
    }
    fn snapshot_setup(snap: &mut PpoSnapshot) -> &mut RunSetup<PpoConfig> {
        &mut snap.setup
    }
    fn snapshot_replay_total(_: &PpoSnapshot) -> u64 {
        0
    }
    fn epochs_done(&self) -> u32 {
        self.epoch
    }
    fn next_epoch(&mut self) -> Result<EpochRecord, TrainError> {
        self.run_epoch()
    }
    fn take_snapshot(&self) -> PpoSnapshot {
        PpoSnapshot {
            setup: self.setup.clone(),
            epoch: self.epoch,
            total_steps: self.total_steps,
            learner: self.learner.state.clone(),
            normalizer: self.normalizer.clone(),
            rollout: self.rollout.clone(),
            streams: [
                rng::save(&self.minibatch_rng),
                rng::save(&self.action_rng),
                rng::save(&self.train_env_rng),
                rng::save(&self.eval_env_rng),
            ],
            train_env: self.env.save_state(),
            obs: self.obs.clone(),
            episode_start: self.episode_start,
            episode: self.episode,
            episodes_done: self.episodes_done,
            wall_s: self.wall_s(),
        }
    }
    fn replay_after(&self, _since: u64) -> Batch {
        Batch::default()
    }
    const EXPORTS_POLICY: bool = true;
    /// The Gaussian's mean (its state-independent log-std is left out: evaluation does not
    /// use it) on observations normalised with the training's `VecNormalize` statistics, as
    /// they are in f64, clipped to the action bounds: the policy of PPO's deterministic
    /// evaluation.
    fn trained_policy(snap: &PpoSnapshot) -> Option<TrainedPolicy> {
        let s = &snap.setup;
        let (actor, _) = networks(s).ok()?;
        let n = &snap.normalizer;
        let obs_norm = match &n.obs {
            Some(o) => ObsNorm::MeanVar {
                mean: o.mean.clone(),
                var: o.var.clone(),
                clip: n.clip,
                eps: normalize::EPS,
            },
            None => ObsNorm::Raw,
        };
        Some(TrainedPolicy {
            algorithm: "ppo".into(),
            robot: s.robot,
            arch: s.arch,
            layout: actor.layout().clone(),
            layer_norm: actor.layer_norm(),
            ln_eps: ACTOR_LN_EPS,
            params: snap.learner.actor.clone(),
            obs_norm,
            action_rule: ActionRule::ClipMean,
            action_high: s.robot.action_high(),
            seed: s.seed,
            epoch: snap.epoch,
            eval_episodes: s.cfg.eval_episodes,
        })
    }
    fn named_params(&self) -> Vec<(String, &[f32])> {
        let st = &self.learner.state;
        vec![
            ("actor".to_string(), st.actor.as_slice()),
            ("log_std".to_string(), st.log_std.as_slice()),
            ("value".to_string(), st.value.as_slice()),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arch::Arch;
    use crate::env::{Physics, Robot};

    #[test]
    fn a_snapshots_policy_replays_the_last_evaluation_bit_for_bit() {
        let cfg = PpoConfig {
            n_steps: 150,
            batch_size: 64,
            n_epochs: 3,
            actor_width: 32,
            value_width: 32,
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
            let (mut t, p, _) = crate::run::export_check::train_export_and_replay::<PpoTrainer>(
                setup,
                2,
                &format!("{arch:?}"),
            );
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            // On any observation, the file's action is what the trainer's evaluation takes,
            // with the training's statistics.
            let obs: Vec<f64> = (0..Robot::HALF_CHEETAH.obs_dim())
                .map(|i| (i as f64 * 0.37).sin() * 3.0)
                .collect();
            let ours = p.act(&obs).unwrap();
            let b = &mut t.bufs;
            t.normalizer.normalize_obs(&obs, &mut b.norm);
            let l = &t.learner;
            let mean = l.actor.forward(&l.state.actor, &b.norm, 1, &mut b.actor_ws);
            let want: Vec<f64> = mean
                .iter()
                .map(|&m| f64::from(m).clamp(-b.high, b.high))
                .collect();
            assert_eq!(bits(&ours), bits(&want));
            assert!(ours.iter().any(|a| a.abs() > 1e-3), "a trivial action");
        }
    }
}
