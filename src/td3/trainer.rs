//! TD3's loop as Stable-Baselines3 2.9 runs it with `train_freq=1, gradient_steps=1` and
//! rl-zoo's `NormalActionNoise` (`OffPolicyAlgorithm.collect_rollouts`, `_sample_action`):
//! each env step acts (uniformly random actions for the first `learning_starts` steps, then
//! the actor's), adds the Gaussian action noise to the action in [-1, 1] and clips it there
//! (warm-up actions too, as SB3 does), stores that action, and, once more than
//! `learning_starts` steps are done, takes the gradient steps. After every `steps_per_epoch`
//! steps, `eval_episodes` noise-free episodes on a separate env, through the shared
//! [`crate::run::eval::evaluate`] and [`Policy`] (tanh outputs times the action bound; no
//! observation normalisation), so the policy a run exports replays them bit for bit.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::learner::{Td3Learner, Td3State, Td3Stats};
use super::{ACTOR_UPDATES, Td3Config};
use crate::arch::{ArchForm, Commander};
use crate::nn::{Actor, ActorLayout, ValueNet, torch_init_params};
use crate::run::envs::{EpisodeState, Progress, RunEnvs};
use crate::run::eval::evaluate;
use crate::run::memory::{Batch, ReplayMemory};
use crate::run::normalizer::ObsNormalizer;
use crate::run::policy::Policy;
use crate::run::rng::{self, Purpose, StreamPos};
use crate::run::{
    ActionRule, Agent, Diagnostic, Diagnostics, EpochRecord, ObsNorm, RunSetup, TrainError,
    TrainedPolicy,
};

/// Everything but the replay memory needed to continue a TD3 run bit-identically.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Td3Snapshot {
    /// The run this belongs to.
    pub setup: RunSetup<Td3Config>,
    /// Epochs completed and training env steps done.
    pub progress: Progress,
    /// Networks, targets, optimisers, update count.
    pub learner: Td3State,
    /// Replay entries ever appended.
    pub replay_total: u64,
    /// Random stream positions: replay, exploration, update, train env, eval env.
    pub streams: [StreamPos; 5],
    /// The training episode in progress and the clock.
    pub episode: EpisodeState,
}

/// One TD3 run's complete mutable state.
pub struct Td3Trainer {
    setup: RunSetup<Td3Config>,
    learner: Td3Learner,
    memory: ReplayMemory,
    replay_rng: ChaCha8Rng,
    explore_rng: ChaCha8Rng,
    update_rng: ChaCha8Rng,
    envs: RunEnvs,
    policy: Policy,
    normalizer: ObsNormalizer,
    act: Acting,
    batch: Batch,
    idx: Vec<usize>,
}

/// The buffers of one training step beyond the [`Policy`]'s.
struct Acting {
    obs32: Vec<f32>,
    action: Vec<f32>,
    env_action: Vec<f64>,
    next_obs: Vec<f64>,
    next32: Vec<f32>,
}

/// The normaliser TD3 evaluates with: none (SB3's TD3 sees raw observations), so it only casts
/// to f32; its clip never applies.
fn no_normalizer(obs_dim: usize) -> ObsNormalizer {
    ObsNormalizer::new(obs_dim, f64::from(f32::MAX), false)
}

/// The actor's layout of `setup`'s architecture on its robot: the architecture's form with
/// its commander's layers as wide as [`Td3Config::commander_widths`] says (the baseline's two:
/// SB3's `[400, 300]`); a commander of declared widths keeps them.
pub fn actor_layout(setup: &RunSetup<Td3Config>) -> Result<ActorLayout, TrainError> {
    let (arch, robot) = (setup.arch, setup.robot);
    let err = |reason: String| TrainError::Layout(format!("{arch} does not fit {robot}: {reason}"));
    let form = arch.form().ok_or_else(|| {
        err("its declaration was not read here (run it from the spec that declares it)".into())
    })?;
    let commander = match &form.commander {
        Commander::Layers(n) => Commander::Widths(setup.cfg.commander_widths(*n)),
        Commander::Widths(w) => Commander::Widths(w.clone()),
    };
    let form = ArchForm {
        commander,
        ..form.clone()
    };
    form.layout(robot, setup.cfg.actor_widths[0]).map_err(err)
}

fn networks(setup: &RunSetup<Td3Config>) -> Result<(Actor, ValueNet), TrainError> {
    let actor = Actor::new(actor_layout(setup)?, false, 0.0);
    let critic = ValueNet::new(
        "qf",
        setup.robot.obs_dim() + setup.robot.act_dim(),
        &setup.cfg.critic_widths,
        false,
        0.0,
    );
    Ok((actor, critic))
}

impl Td3Trainer {
    /// A fresh run: initial weights (PyTorch's initialiser) from the run seed, every target
    /// equal to its network, the training env reset.
    pub fn new(setup: RunSetup<Td3Config>) -> Result<Self, TrainError> {
        let (actor, critic) = networks(&setup)?;
        let mut init = rng::stream(setup.seed, Purpose::Init);
        let actor_params = torch_init_params(actor.params_info(), &mut init);
        let critics = (0..setup.cfg.n_critics)
            .map(|_| critic.init_params(&mut init))
            .collect();
        let learner = Td3Learner::new(actor, critic, actor_params, critics, &setup.cfg);
        let mut t = Self::assemble(setup, learner)?;
        t.envs.reset();
        Ok(t)
    }

    /// Continues a run from a snapshot and the replay log it covers.
    pub fn from_snapshot(snap: Td3Snapshot, replay_log: &Batch) -> Result<Self, TrainError> {
        let setup = snap.setup.clone();
        let (actor, critic) = networks(&setup)?;
        let l = &snap.learner;
        if l.actor.len() != actor.num_params()
            || l.actor_target.len() != actor.num_params()
            || l.critics.len() != setup.cfg.n_critics
            || l.critic_targets.len() != setup.cfg.n_critics
            || l.critics
                .iter()
                .chain(&l.critic_targets)
                .any(|c| c.len() != critic.num_params())
        {
            return Err(TrainError::Snapshot(
                "parameter counts differ from the architecture".into(),
            ));
        }
        let (d, a) = (setup.robot.obs_dim(), setup.robot.act_dim());
        let memory =
            ReplayMemory::resume(setup.cfg.buffer_size, d, a, replay_log, snap.replay_total)?;
        let learner = Td3Learner::from_state(actor, critic, snap.learner, &setup.cfg);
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

    fn assemble(setup: RunSetup<Td3Config>, learner: Td3Learner) -> Result<Self, TrainError> {
        let (d, a) = (setup.robot.obs_dim(), setup.robot.act_dim());
        let seed = setup.seed;
        let act = Acting {
            obs32: vec![0.0; d],
            action: vec![0.0; a],
            env_action: vec![0.0; a],
            next_obs: vec![0.0; d],
            next32: vec![0.0; d],
        };
        Ok(Td3Trainer {
            memory: ReplayMemory::new(setup.cfg.buffer_size, d, a),
            replay_rng: rng::stream(seed, Purpose::Replay),
            explore_rng: rng::stream(seed, Purpose::Noise),
            update_rng: rng::stream(seed, Purpose::Update),
            envs: RunEnvs::new(&setup)?,
            policy: Policy::new(&learner.actor, setup.robot.action_high()),
            normalizer: no_normalizer(d),
            act,
            batch: Batch::default(),
            idx: Vec::with_capacity(setup.cfg.batch_size),
            learner,
            setup,
        })
    }

    /// The run this trainer executes.
    pub fn setup(&self) -> &RunSetup<Td3Config> {
        &self.setup
    }

    /// The learner's parameters and optimisers.
    pub fn state(&self) -> &Td3State {
        &self.learner.state
    }

    /// One env step: act (with the action noise), store the transition, reset at an
    /// episode's end.
    fn rollout_step(&mut self) -> Result<(), TrainError> {
        let cfg = &self.setup.cfg;
        let b = &mut self.act;
        for (o, &x) in b.obs32.iter_mut().zip(&self.envs.obs) {
            *o = x as f32;
        }
        if self.envs.total_steps() < cfg.learning_starts as u64 {
            // SB3 samples the action space uniformly before learning starts.
            for x in &mut b.action {
                *x = self.explore_rng.random_range(-1.0f32..=1.0);
            }
        } else {
            let l = &self.learner;
            self.policy
                .act(&l.actor, &l.state.actor, &self.normalizer, &self.envs.obs);
            b.action.copy_from_slice(self.policy.action());
        }
        // NormalActionNoise: N(0, std) in float32, added to the scaled action, clipped.
        let std = cfg.action_noise_std;
        let high = self.setup.robot.action_high();
        for (x, e) in b.action.iter_mut().zip(&mut b.env_action) {
            let noise = (self.explore_rng.sample::<f64, _>(StandardNormal) * std) as f32;
            *x = (*x + noise).clamp(-1.0, 1.0);
            *e = f64::from(*x) * high;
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

    fn train_step(&mut self) -> Td3Stats {
        let n = self.setup.cfg.batch_size;
        self.memory
            .sample_uniform(&mut self.replay_rng, n, &mut self.idx, &mut self.batch);
        self.learner.update(&self.batch, &mut self.update_rng)
    }

    /// Runs one epoch (env steps and gradient steps) and its evaluation.
    pub fn run_epoch(&mut self) -> Result<EpochRecord, TrainError> {
        let cfg = self.setup.cfg.clone();
        let (mut critic_loss, mut q_mean, mut updates) = (0.0f64, 0.0f64, 0usize);
        let (mut actor_loss, mut actor_updates) = (0.0f64, 0usize);
        for _ in 0..cfg.steps_per_epoch {
            self.rollout_step()?;
            if self.envs.total_steps() > cfg.learning_starts as u64 {
                for _ in 0..cfg.gradient_steps {
                    let s = self.train_step();
                    if !(s.critic_loss.is_finite() && s.actor_loss.is_none_or(f64::is_finite)) {
                        return Err(self.envs.diverged("actor or critic loss not finite"));
                    }
                    critic_loss += s.critic_loss;
                    q_mean += s.q_mean;
                    updates += 1;
                    if let Some(l) = s.actor_loss {
                        actor_loss += l;
                        actor_updates += 1;
                    }
                }
            }
        }
        let st = &self.learner.state;
        if st
            .actor
            .iter()
            .chain(st.critics.iter().flatten())
            .any(|p| !p.is_finite())
        {
            return Err(self.envs.diverged("network parameter not finite"));
        }
        // Noise-free episodes of the current actor on the evaluation env.
        let l = &self.learner;
        let (env, rng) = self.envs.eval_env();
        let eval = evaluate(
            env,
            rng,
            &l.actor,
            &l.state.actor,
            &self.normalizer,
            cfg.eval_episodes,
            &mut self.policy,
        );
        let mean = |sum: f64, k: usize| if k == 0 { f64::NAN } else { sum / k as f64 };
        let actor_updates_so_far = self.learner.actor_updates() as f64;
        Ok(self.envs.close_epoch(
            eval,
            [
                mean(actor_loss, actor_updates),
                mean(critic_loss, updates),
                mean(q_mean, updates),
            ],
            Diagnostics::new([(&ACTOR_UPDATES, actor_updates_so_far)]),
        ))
    }
}

impl Agent for Td3Trainer {
    type Config = Td3Config;
    type Snapshot = Td3Snapshot;
    const DIAGNOSTICS: &'static [Diagnostic] = super::DIAGNOSTICS;
    const EXPORTS_POLICY: bool = true;

    fn start(setup: RunSetup<Td3Config>) -> Result<Self, TrainError> {
        Td3Trainer::new(setup)
    }
    fn resume(snap: Td3Snapshot, replay_log: &Batch) -> Result<Self, TrainError> {
        Td3Trainer::from_snapshot(snap, replay_log)
    }
    fn snapshot_setup(snap: &mut Td3Snapshot) -> &mut RunSetup<Td3Config> {
        &mut snap.setup
    }
    fn snapshot_replay_total(snap: &Td3Snapshot) -> u64 {
        snap.replay_total
    }
    fn epochs_done(&self) -> u32 {
        self.envs.epoch()
    }
    fn next_epoch(&mut self) -> Result<EpochRecord, TrainError> {
        self.run_epoch()
    }
    fn take_snapshot(&self) -> Td3Snapshot {
        let [train_env, eval_env] = self.envs.streams();
        Td3Snapshot {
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
    /// The actor as evaluation runs it: tanh outputs (clipping them changes nothing) times the
    /// robot's action bound, observations as they are.
    fn trained_policy(snap: &Td3Snapshot) -> Option<TrainedPolicy> {
        let s = &snap.setup;
        let layout = actor_layout(s).ok()?;
        Some(TrainedPolicy {
            algorithm: "td3".into(),
            robot: s.robot,
            arch: s.arch,
            layout,
            layer_norm: false,
            ln_eps: 0.0,
            params: snap.learner.actor.clone(),
            obs_norm: ObsNorm::Raw,
            action_rule: ActionRule::ClipTanh,
            action_high: s.robot.action_high(),
            seed: s.seed,
            epoch: snap.progress.epoch,
            eval_episodes: s.cfg.eval_episodes,
        })
    }
    fn named_params(&self) -> Vec<(String, &[f32])> {
        let st = &self.learner.state;
        let mut v = vec![
            ("actor".to_string(), st.actor.as_slice()),
            ("actor_target".to_string(), st.actor_target.as_slice()),
        ];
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
    use crate::run::MemorySink;

    fn setup(arch: Arch) -> RunSetup<Td3Config> {
        RunSetup {
            robot: Robot::HALF_CHEETAH,
            arch,
            cfg: Td3Config {
                learning_starts: 150,
                batch_size: 16,
                actor_widths: vec![24, 16],
                critic_widths: vec![24, 16],
                steps_per_epoch: 200,
                eval_episodes: 1,
                ..Default::default()
            },
            seed: 11,
            physics: Physics::default(),
        }
    }

    #[test]
    fn the_baseline_is_sb3s_mlp_and_a_commander_takes_the_first_width() {
        let s = RunSetup {
            cfg: Td3Config::default(),
            ..setup(Arch::BASELINE)
        };
        assert_eq!(actor_layout(&s).unwrap().trunk, [400, 300]);
        let s = RunSetup {
            arch: Arch::COMMANDER2_CONTROLLER2,
            ..s
        };
        assert_eq!(actor_layout(&s).unwrap().trunk, [400]);
        let s = RunSetup {
            arch: Arch::COMMANDER1_CONTROLLER2,
            ..s
        };
        assert!(actor_layout(&s).unwrap().trunk.is_empty());
    }

    #[test]
    fn a_snapshots_policy_replays_the_last_evaluation_bit_for_bit() {
        for arch in [Arch::BASELINE, Arch::COMMANDER2_CONTROLLER1] {
            // The evaluation, and the episode `wsrl render` films, replayed bit for bit.
            let (_, p, rec) = crate::run::export_check::train_export_and_replay::<Td3Trainer>(
                setup(arch),
                2,
                &format!("{arch}"),
            );
            assert!(rec.actor_loss.is_finite() && rec.critic_loss.is_finite());
            // 250 steps past the warm-up, one critic update each, the actor every second.
            assert_eq!(rec.diagnostic("actor_updates"), 125.0);
            assert_eq!((p.epoch, p.algorithm.as_str()), (2, "td3"));
        }
    }

    #[test]
    fn a_resumed_run_continues_bit_for_bit() {
        let mut whole = Td3Trainer::new(setup(Arch::COMMANDER2_CONTROLLER2)).unwrap();
        let mut sink = MemorySink::default();
        whole.train_to(3, &mut sink).unwrap();
        let mut first = Td3Trainer::new(setup(Arch::COMMANDER2_CONTROLLER2)).unwrap();
        first.train_to(1, &mut MemorySink::default()).unwrap();
        let log = first.replay_after(0);
        let mut resumed = Td3Trainer::from_snapshot(first.take_snapshot(), &log).unwrap();
        let mut rest = MemorySink::default();
        resumed.train_to(3, &mut rest).unwrap();
        assert!(
            sink.records[1..]
                .iter()
                .zip(&rest.records)
                .all(|(a, b)| a.same_result(b))
        );
        assert_eq!(whole.state(), resumed.state());
    }
}
