//! What TD3 brings to the shared off-policy loop ([`crate::run::offpolicy`], SB3 2.9's
//! `OffPolicyAlgorithm` with `train_freq=1, gradient_steps=1`): its learner, the actor's action
//! as the behaviour action, and rl-zoo's `NormalActionNoise` (`_sample_action`): Gaussian noise
//! of std `action_noise_std` added to every action in [-1, 1], the loop's uniform warm-up
//! actions too, as SB3 does, and clipped there. Evaluation is noise-free, through the shared
//! [`crate::run::eval::evaluate`] and [`Policy`] (tanh outputs times the action bound; no
//! observation normalisation), so the policy a run exports replays it bit for bit.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::learner::{Td3Learner, Td3State};
use super::{ACTOR_UPDATES, Td3Config};
use crate::arch::{ArchForm, Commander};
use crate::env::{Env, EnvRng};
use crate::nn::{Actor, ActorLayout, ValueNet, torch_init_params};
use crate::run::eval::{EvalResult, evaluate};
use crate::run::memory::Batch;
use crate::run::normalizer::ObsNormalizer;
use crate::run::offpolicy::{
    OffPolicy, OffPolicySnapshot, OffPolicyTrainer, Schedule, UpdateStats,
};
use crate::run::policy::Policy;
use crate::run::{
    ActionRule, Diagnostic, Diagnostics, ObsNorm, RunSetup, TrainError, TrainedPolicy,
};

/// Everything but the replay memory needed to continue a TD3 run bit-identically.
pub type Td3Snapshot = OffPolicySnapshot<Td3Config, Td3State>;

/// One TD3 run's complete mutable state: SB3's off-policy loop around [`Td3`].
pub type Td3Trainer = OffPolicyTrainer<Td3>;

/// TD3 on the off-policy loop: the learner, the acting buffers and the action noise's std.
pub struct Td3 {
    learner: Td3Learner,
    policy: Policy,
    normalizer: ObsNormalizer,
    noise_std: f64,
}

impl Td3 {
    fn around(learner: Td3Learner, setup: &RunSetup<Td3Config>) -> Self {
        Td3 {
            policy: Policy::new(&learner.actor, setup.robot.action_high()),
            normalizer: no_normalizer(setup.robot.obs_dim()),
            noise_std: setup.cfg.action_noise_std,
            learner,
        }
    }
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

impl OffPolicy for Td3 {
    type Config = Td3Config;
    type State = Td3State;
    const DIAGNOSTICS: &'static [Diagnostic] = super::DIAGNOSTICS;

    fn schedule(cfg: &Td3Config) -> Schedule {
        Schedule {
            buffer_size: cfg.buffer_size,
            learning_starts: cfg.learning_starts,
            batch_size: cfg.batch_size,
            gradient_steps: cfg.gradient_steps,
            steps_per_epoch: cfg.steps_per_epoch,
            eval_episodes: cfg.eval_episodes,
            timeout_terminal: cfg.timeout_terminal,
        }
    }

    /// Initial weights by PyTorch's initialiser, every target equal to its network.
    fn init(setup: &RunSetup<Td3Config>, init: &mut ChaCha8Rng) -> Result<Self, TrainError> {
        let (actor, critic) = networks(setup)?;
        let actor_params = torch_init_params(actor.params_info(), init);
        let critics = (0..setup.cfg.n_critics)
            .map(|_| critic.init_params(init))
            .collect();
        let learner = Td3Learner::new(actor, critic, actor_params, critics, &setup.cfg);
        Ok(Td3::around(learner, setup))
    }

    fn from_state(setup: &RunSetup<Td3Config>, state: Td3State) -> Result<Self, TrainError> {
        let (actor, critic) = networks(setup)?;
        let n = setup.cfg.n_critics;
        if state.actor.len() != actor.num_params()
            || state.actor_target.len() != actor.num_params()
            || state.critics.len() != n
            || state.critic_targets.len() != n
            || state
                .critics
                .iter()
                .chain(&state.critic_targets)
                .any(|c| c.len() != critic.num_params())
        {
            return Err(TrainError::Snapshot(
                "parameter counts differ from the architecture".into(),
            ));
        }
        let learner = Td3Learner::from_state(actor, critic, state, &setup.cfg);
        Ok(Td3::around(learner, setup))
    }

    fn state(&self) -> &Td3State {
        &self.learner.state
    }

    /// The actor's action at `obs`.
    fn act(&mut self, obs: &[f64], _obs32: &[f32], _rng: &mut ChaCha8Rng, action: &mut [f32]) {
        let l = &self.learner;
        self.policy
            .act(&l.actor, &l.state.actor, &self.normalizer, obs);
        action.copy_from_slice(self.policy.action());
    }

    /// NormalActionNoise: N(0, std) in float32, added to the action, clipped to [-1, 1].
    fn perturb(&self, rng: &mut ChaCha8Rng, action: &mut [f32]) {
        for x in action {
            let noise = (rng.sample::<f64, _>(StandardNormal) * self.noise_std) as f32;
            *x = (*x + noise).clamp(-1.0, 1.0);
        }
    }

    fn update(&mut self, batch: &Batch, rng: &mut ChaCha8Rng) -> UpdateStats {
        let s = self.learner.update(batch, rng);
        UpdateStats {
            actor_loss: s.actor_loss,
            critic_loss: s.critic_loss,
            q_mean: s.q_mean,
        }
    }

    fn params_finite(&self) -> bool {
        let st = &self.learner.state;
        st.actor
            .iter()
            .chain(st.critics.iter().flatten())
            .all(|p| p.is_finite())
    }

    /// Noise-free episodes of the current actor.
    fn evaluate(&mut self, env: &mut dyn Env, rng: &mut EnvRng, episodes: usize) -> EvalResult {
        let l = &self.learner;
        evaluate(
            env,
            rng,
            &l.actor,
            &l.state.actor,
            &self.normalizer,
            episodes,
            &mut self.policy,
        )
    }

    fn diagnostics(&self) -> Diagnostics {
        let actor_updates = self.learner.actor_updates() as f64;
        Diagnostics::new([(&ACTOR_UPDATES, actor_updates)])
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
    use crate::run::{Agent, MemorySink};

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
