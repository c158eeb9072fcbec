//! PPO's loop as Stable-Baselines3 2.9 runs it with one env under `VecNormalize`
//! (`OnPolicyAlgorithm.collect_rollouts`): each env step draws an action from the Gaussian,
//! steps the env with it clipped to the robot's bound, normalises the reward (and, at a time
//! limit, adds gamma V of the final observation), and after `n_steps` steps computes GAE and
//! updates. After every `steps_per_epoch` steps, `eval_episodes` deterministic episodes (the
//! mean) on a separate env, with the training statistics of the normaliser.

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::learner::{PpoLearner, PpoState, PpoStats, Rollout, gae};
use super::normalize::{self, VecNormalize};
use super::{ACTION_STD, PpoConfig};
use crate::env::EnvState;
use crate::nn::{Actor, ActorOutput, ActorWorkspace, ValueNet, ValueWorkspace, torch_init_params};
use crate::run::envs::{EpisodeState, Progress, RunEnvs};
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
    /// Epochs completed and training env steps done.
    pub progress: Progress,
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
    envs: RunEnvs,
    episode_start: bool,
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
        t.envs.reset();
        t.normalizer.observe(&t.envs.obs);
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
        let [minibatch, action, train_env, eval_env] = snap.streams;
        t.minibatch_rng = rng::restore(seed, Purpose::Replay, minibatch);
        t.action_rng = rng::restore(seed, Purpose::Noise, action);
        let episode = EpisodeState {
            train_env: snap.train_env,
            obs: snap.obs,
            episode: snap.episode,
            episodes_done: snap.episodes_done,
            wall_s: snap.wall_s,
        };
        t.envs
            .restore(seed, snap.progress, [train_env, eval_env], episode)?;
        t.normalizer = snap.normalizer;
        t.rollout = snap.rollout;
        t.episode_start = snap.episode_start;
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
            envs: RunEnvs::new(&setup)?,
            episode_start: true,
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
        let obs = std::mem::take(&mut self.envs.obs);
        let value = self.value_of(&obs);
        self.envs.obs = obs;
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
        let step = self.envs.step(&b.env_action, &mut b.next_obs)?;
        let done = step.terminated || step.truncated;
        let r = &mut self.rollout;
        r.obs.extend_from_slice(&b.norm);
        r.actions.extend_from_slice(&b.action);
        r.log_probs.push(log_prob);
        r.values.push(value);
        r.episode_starts.push(self.episode_start);
        let mut reward = self.normalizer.reward(step.reward, done);
        // The next observation, or after an episode's end the reset one.
        self.envs.advance(&step, &mut self.bufs.next_obs);
        self.normalizer.observe(&self.envs.obs);
        if step.truncated && !step.terminated {
            // SB3 bootstraps a time limit from V(final observation), normalised after the
            // statistics took in the reset one.
            let terminal = std::mem::take(&mut self.bufs.next_obs);
            reward += cfg.gamma * self.value_of(&terminal);
            self.bufs.next_obs = terminal;
        }
        self.rollout.rewards.push(reward);
        self.episode_start = done;
        if self.rollout.len() < cfg.n_steps {
            return Ok(None);
        }
        let obs = std::mem::take(&mut self.envs.obs);
        let last_value = self.value_of(&obs);
        self.envs.obs = obs;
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
                    return Err(self.envs.diverged("policy or value loss not finite"));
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
            return Err(self.envs.diverged("network parameter not finite"));
        }
        // Deterministic episodes (the mean, clipped) with the training statistics, not updated.
        let (l, b, norm) = (&self.learner, &mut self.bufs, &self.normalizer);
        let (env, rng) = self.envs.eval_env();
        let eval = run_episodes(env, rng, cfg.eval_episodes, |obs, action| {
            norm.normalize_obs(obs, &mut b.norm);
            let mean = l.actor.forward(&l.state.actor, &b.norm, 1, &mut b.actor_ws);
            // The rule a PPO policy file names, so a replay of the file acts the same.
            ActionRule::ClipMean.apply(mean, b.high, action);
        });
        let per = |x: f64| {
            if updates == 0 {
                f64::NAN
            } else {
                x / updates as f64
            }
        };
        let action_std = self.learner.action_std();
        Ok(self.envs.close_epoch(
            eval,
            // The clipped surrogate, the value loss and mean V of the updates in the epoch.
            [
                per(sum.policy_loss),
                per(sum.value_loss),
                per(sum.value_mean),
            ],
            Diagnostics::new([(&ACTION_STD, action_std)]),
        ))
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
        self.envs.epoch()
    }
    fn next_epoch(&mut self) -> Result<EpochRecord, TrainError> {
        self.run_epoch()
    }
    fn take_snapshot(&self) -> PpoSnapshot {
        let [train_env, eval_env] = self.envs.streams();
        // PPO's snapshot keeps the episode's fields flat (its `episode_start` sits among them).
        let e = self.envs.episode_state();
        PpoSnapshot {
            setup: self.setup.clone(),
            progress: self.envs.progress(),
            learner: self.learner.state.clone(),
            normalizer: self.normalizer.clone(),
            rollout: self.rollout.clone(),
            streams: [
                rng::save(&self.minibatch_rng),
                rng::save(&self.action_rng),
                train_env,
                eval_env,
            ],
            train_env: e.train_env,
            obs: e.obs,
            episode_start: self.episode_start,
            episode: e.episode,
            episodes_done: e.episodes_done,
            wall_s: e.wall_s,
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
            epoch: snap.progress.epoch,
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
